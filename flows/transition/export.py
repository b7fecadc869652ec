"""Export: the complete scene and the transition reconstruction as PLY, and a fly-through MP4
(PyAV, H.264) along each region's arc from the front to the rear view."""

from __future__ import annotations

import json
import os

import numpy as np

from engine.artifacts import FileSet, Scene
from engine.geometry import pose_error
from engine.settings import as_settings
from engine.stages import Renderer
from flows.transition.anchoring import AnchoringResult
from flows.transition.composition import Composite
from flows.transition.reconstruction import final_scene
from flows.transition.settings import ExportSettings


def write_ply(scene: Scene, path: str) -> None:
    import open3d as o3d

    m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.asarray(scene.mesh.vertices, np.float64)),
                                  o3d.utility.Vector3iVector(np.asarray(scene.mesh.faces, np.int32)))
    if scene.mesh.vertex_colors is not None:
        m.vertex_colors = o3d.utility.Vector3dVector(np.asarray(scene.mesh.vertex_colors, np.float64))
    o3d.io.write_triangle_mesh(path, m)


def write_mp4(frames: list[np.ndarray], path: str, fps: int = 15) -> None:
    import av

    h, w = frames[0].shape[:2]
    with av.open(path, "w") as container:
        stream = container.add_stream("libx264", rate=fps)
        stream.width, stream.height = w - w % 2, h - h % 2
        stream.pix_fmt = "yuv420p"
        for img in frames:
            u8 = (np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8)[: stream.height, : stream.width]
            for packet in stream.encode(av.VideoFrame.from_ndarray(np.ascontiguousarray(u8), format="rgb24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)


def export(composite: Composite, recon: Scene, results: list[AnchoringResult], renderer: Renderer,
           params, ctx=None) -> FileSet:
    """Step (not cached): PLY files and the fly-through video into the run directory (the
    working directory without a run; `params`: the `export` section)."""
    settings = as_settings(params, ExportSettings)
    out_dir = ctx.out_dir if ctx is not None else "."
    os.makedirs(out_dir, exist_ok=True)
    files = []
    final = final_scene(composite, recon)
    if recon.mesh is not None and len(recon.mesh.faces):
        write_ply(recon, os.path.join(out_dir, "transition_tsdf.ply"))
        files.append("transition_tsdf.ply")
    write_ply(final, os.path.join(out_dir, "scene.ply"))
    files.append("scene.ply")
    n = settings.flythrough_frames
    if n > 1:
        images = []
        for r in results:
            for pose in r.arc.poses(r.start.pose, r.end.pose, n):
                images.append(renderer.render(final, r.start.camera, pose).image)
        if images:
            write_mp4(images, os.path.join(out_dir, "flythrough.mp4"), settings.fps)
            files.append("flythrough.mp4")
    write_localization(results, os.path.join(out_dir, "localization.json"))
    files.append("localization.json")
    return FileSet(files, out_dir)


def write_localization(results: list[AnchoringResult], path: str) -> None:
    """Per-frame localization evidence with its error against the generator's poses (evaluation
    output only; nothing upstream reads it)."""
    regions = {}
    for r in results:
        frames = []
        for lf in r.localized:
            rot, trans = pose_error(lf.anchor.pose, lf.gt_pose)
            frames.append({"video": lf.video, "index": lf.index, "direction": lf.direction,
                           "rot_err_deg": rot, "trans_err_m": trans, "inliers": lf.stats.inliers,
                           "reprojection_px": lf.stats.reprojection_error,
                           "balance": lf.stats.balance})
        regions[r.region] = {"frames": frames, "unlocalized": r.unlocalized, "videos": r.videos,
                             "iterations": r.iterations, "met": r.met, "closed": r.closed,
                             "attempted": r.attempted}
    with open(path, "w") as f:
        json.dump(regions, f, indent=1)
