"""`doorway eval anchors`: do anchors rendered from a captured room localize real photographs?

    doorway eval anchors scene_source=NAME scene_source.path=DIR [--renderers A,B] [--hold-out K]
                         [--width W] [--out OUT] [capture.KEY=VALUE ...] [localizer.KEY=VALUE ...]

Progressive Anchoring localizes each generated frame against an anchor rendered from the
captured rooms. Whether that works on a user's own capture is measured here with the capture's
own photographs standing in for generated frames (they look like the room, and their poses are
known). Every K-th frame of the capture's RGB-D sequence (default 4) is held out; the others
go through the capture stage (`capture`, default `fusion`: TSDF mesh, aligned, with photographs
kept for image-based rendering). Each held-out photograph is then localized (`localizer`,
default `sift_pnp`; a capture is one space, so its A/B balance gate and cap are off) against an
anchor rendered at the pose of the nearest kept frame (camera distance + 0.5 m per radian of
viewing angle), once per renderer (default `raycast`: the TSDF's colours, and
`captured_views`: the kept photographs projected onto the mesh). A second render at the
photograph's true pose is compared with the photograph (PSNR / SSIM where the mesh is hit).

It prints, and writes to OUT/anchors.md (OUT default outputs/eval/anchors):

    | renderer | localized | inliers (median) | reprojection px (median) | rotation deg (median) |
      translation cm (median) | PSNR dB | SSIM |
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics

import numpy as np

from engine.artifacts import SPACE_A, Frame, SceneData
from engine.errors import ConfigError, InputError

COLUMNS = ("renderer", "localized", "inliers (median)", "reprojection px (median)",
           "rotation deg (median)", "translation cm (median)", "PSNR dB", "SSIM")


def _settings(rest: list[str], stage: str) -> tuple[str | None, dict]:
    """(plugin name, settings) from `stage=NAME` and `stage.KEY=VALUE` arguments (YAML values)."""
    import yaml

    name, settings = None, {}
    for arg in rest:
        key, _, value = arg.partition("=")
        if key == stage:
            name = value
        elif key.startswith(stage + "."):
            settings[key[len(stage) + 1:]] = yaml.safe_load(value)
    return name, settings


def split_held_out(data: SceneData, every: int) -> tuple[SceneData, list[Frame]]:
    """(the capture without its held-out frames, the held-out frames). Frame k is held out when
    k % every == every // 2."""
    seq = next((q for q in data.sequences if any(f.depth is not None for f in q.frames)), None)
    if seq is None:
        raise InputError(f"doorway eval anchors: '{data.name}' has no RGB-D sequence; the "
                         "evaluation needs posed frames with depth (rgbd, nerfstudio with depth, "
                         "COLMAP with MVS depth maps)")
    frames = [f for f in seq.frames if f.depth is not None and f.pose is not None
              and np.all(np.isfinite(f.pose))]
    kept, held = [], []
    for k, f in enumerate(frames):
        (held if k % every == every // 2 and kept else kept).append(f)
    if not held:
        raise InputError(f"doorway eval anchors: '{data.name}' has {len(frames)} posed RGB-D "
                         f"frames, too few to hold out every {every}-th one; lower --hold-out")
    rest = [q for q in data.sequences if q is not seq]
    return dataclasses.replace(data, sequences=[dataclasses.replace(seq, frames=kept), *rest]), held


def to_world(frame: Frame, record: dict) -> Frame:
    """A capture-frame photograph moved into the aligned world by the capture stage's similarity
    T_world_capture (depth scaled with it)."""
    from engine.geometry import similarity_pose

    A = np.asarray(record["T_world_capture"], np.float64)
    s = float(np.cbrt(np.linalg.det(A[:3, :3])))
    return dataclasses.replace(frame, pose=similarity_pose(A, frame.pose),
                               depth=np.asarray(frame.depth, np.float32) * s)


def _resized(frame: Frame, width: int) -> Frame:
    import cv2

    factor = min(1.0, width / frame.camera.width)
    if factor >= 1.0:
        return frame
    camera = frame.camera.scaled(factor)
    image = cv2.resize(np.asarray(frame.image, np.float32), (camera.width, camera.height),
                       interpolation=cv2.INTER_AREA)
    return Frame(image=image, camera=camera, pose=frame.pose, name=frame.name)


def evaluate(scene, held: list[Frame], anchor_poses: list[np.ndarray], renderer, localizer,
             psnr, ssim) -> dict:
    """One renderer's row: localization of each held-out photograph against the anchor rendered
    at its neighbour's pose, and the render at its own pose against the photograph."""
    from engine.geometry import pose_error

    located, inliers, reproj, rot, trans, p, s = 0, [], [], [], [], [], []
    for photo, anchor_pose in zip(held, anchor_poses, strict=True):
        anchor = renderer.render(scene, photo.camera, anchor_pose)
        loc = localizer.localize(dataclasses.replace(photo, depth=None), anchor)
        inliers.append(loc.inliers)
        if loc.success and loc.pose is not None:
            located += 1
            reproj.append(loc.reprojection_error)
            r, t = pose_error(loc.pose, photo.pose)
            rot.append(r)
            trans.append(100.0 * t)
        view = renderer.render(scene, photo.camera, photo.pose)
        hit = view.depth > 0
        if hit.any():
            p.append(psnr.compute(view.image, photo.image, hit).values["psnr"])
            s.append(ssim.compute(view.image, photo.image, hit).values["ssim"])

    def med(values):
        return statistics.median(values) if values else float("nan")

    return {"localized": located / len(held), "frames": len(held), "inliers": med(inliers),
            "reprojection_px": med(reproj), "rotation_deg": med(rot), "translation_cm": med(trans),
            "psnr": float(np.mean(p)) if p else float("nan"),
            "ssim": float(np.mean(s)) if s else float("nan")}


def render_table(rows: list[tuple[str, dict]], title: str) -> str:
    lines = [title, "", "| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for name, r in rows:
        lines.append(f"| `{name}` | {r['localized']:.0%} of {r['frames']} | {r['inliers']:.0f} | "
                     f"{r['reprojection_px']:.2f} | {r['rotation_deg']:.2f} | "
                     f"{r['translation_cm']:.1f} | {r['psnr']:.2f} | {r['ssim']:.3f} |")
    return "\n".join(lines)


def anchors_command(args: list[str]) -> int:
    from engine import scene_ops
    from engine.geometry import viewpoint_order
    from engine.registry import registry

    parser = argparse.ArgumentParser(prog="doorway eval anchors",
                                     description="Localize a capture's held-out photographs against rendered anchors")
    parser.add_argument("--renderers", default="raycast,captured_views")
    parser.add_argument("--hold-out", type=int, default=4, help="hold out every K-th frame")
    parser.add_argument("--width", type=int, default=320, help="photograph and anchor width (px)")
    parser.add_argument("--out", default=os.path.join("outputs", "eval", "anchors"))
    opts, rest = parser.parse_known_args(args)
    stages = ("scene_source", "capture", "localizer")
    bad = [a for a in rest if "=" not in a or a.split("=")[0].split(".")[0] not in stages]
    if bad:
        raise ConfigError(f"doorway eval anchors: '{bad[0]}' is not scene_source=..., "
                          "scene_source.KEY=..., capture.KEY=... or localizer.KEY=...")
    if opts.hold_out < 2:
        raise ConfigError(f"doorway eval anchors: --hold-out {opts.hold_out}; give K >= 2")
    source_name, source_settings = _settings(rest, "scene_source")
    if source_name is None:
        raise ConfigError("doorway eval anchors: name the capture, e.g. scene_source=rgbd "
                          "scene_source.path=DIR")
    capture_name, capture_settings = _settings(rest, "capture")
    localizer_name, localizer_settings = _settings(rest, "localizer")
    reg = registry()
    renderers = [(name, reg.build("renderer", name, {})) for name in opts.renderers.split(",") if name]
    localizer = reg.build("localizer", localizer_name or "sift_pnp",
                          {"min_balance": 0.0, "cap_floor": 1_000_000, **localizer_settings})
    data = reg.build("scene_source", source_name, source_settings).load()
    kept, held = split_held_out(data, opts.hold_out)
    built = reg.build("capture", capture_name or "fusion", capture_settings).build(kept)
    record = built.meta.get("capture", {"T_world_capture": np.eye(4).tolist()})
    scene = scene_ops.compose([(built.scene, SPACE_A)], name=built.scene.name)
    kept_frames = next(q for q in built.sequences if q.frames).frames
    held = [_resized(to_world(f, record), opts.width) for f in held]
    kept_poses = [np.asarray(f.pose) for f in kept_frames]
    anchor_poses = [kept_poses[viewpoint_order(kept_poses, f.pose, 0.5)[0]] for f in held]
    psnr, ssim = reg.build("metric", "psnr"), reg.build("metric", "ssim")
    rows = [(name, evaluate(scene, held, anchor_poses, r, localizer, psnr, ssim))
            for name, r in renderers]
    title = (f"Anchors on {source_settings.get('path', source_name)}: {len(held)} held-out "
             f"photographs (every {opts.hold_out}th), {len(kept_frames)} kept, "
             f"{len(scene.views)} as views, {opts.width} px")
    table = render_table(rows, title)
    os.makedirs(opts.out, exist_ok=True)
    with open(os.path.join(opts.out, "anchors.md"), "w") as f:
        f.write(table + "\n")
    print(table)
    return 0 if any(r["localized"] > 0 for _, r in rows) else 1
