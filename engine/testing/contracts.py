"""The stage contracts as executable checks.

`check_plugin(spec, tmp_dir)` builds the plugin from its spec (config defaults + the spec's
`test_overrides` + what its `fixture` writes), runs it on small sample inputs and asserts what every
plugin of that stage must guarantee: output types, shapes, dtypes, value ranges, conventions and
determinism under a fixed seed. Third-party packages call it from their own tests:

    from engine.testing import check_plugin, specs_of_package
    @pytest.mark.parametrize("spec", specs_of_package("my-package"), ids=str)
    def test_contract(spec, tmp_path):
        check_plugin(spec, tmp_path)
"""

from __future__ import annotations

import dataclasses
import importlib
import os
from collections.abc import Callable

import numpy as np

from engine import geometry
from engine.artifacts import (
    AnchoringProgress, CameraPath, DensityMap, FileSet, Floorplan, Frame, FrameSequence, InpaintRequest, Localization,
    SEM, SEMANTIC_CLASSES, Metrics, NavGraph, Panorama, PoseTrack, Scene, SceneData, VideoRequest,
)
from engine.errors import InputError
from engine.registry import PluginSpec, field_docs
from engine.stages import STAGES
from engine.testing import samples


class ContractError(AssertionError):
    pass


def expect(condition: bool, spec: PluginSpec, message: str) -> None:
    if not condition:
        raise ContractError(f"{spec.stage}/{spec.name} ({spec.package}): {message}")


def build(spec: PluginSpec, tmp_dir: str, **overrides):
    values = dict(spec.test_overrides)
    if spec.fixture:
        module, _, attr = spec.fixture.rpartition(".")
        values.update(getattr(importlib.import_module(module), attr)(str(tmp_dir)))
    values.update(overrides)
    cls = spec.load_class()
    return cls(cls.Config(**values))


def check_declaration(spec: PluginSpec) -> type:
    """What every plugin owes regardless of stage: the right base class, the declared config,
    documented fields, constructible from defaults plus overrides."""
    cls = spec.load_class()
    stage_cls = STAGES[spec.stage]
    expect(isinstance(cls, type) and issubclass(cls, stage_cls), spec,
           f"{spec.target_path} must subclass engine.stages.{stage_cls.__name__}")
    expect(cls.Config is spec.config, spec,
           f"{cls.__name__}.Config is {cls.Config.__name__}, the spec declares {spec.config.__name__}")
    expect(dataclasses.is_dataclass(spec.config), spec, "config must be a dataclass")
    expect(bool(spec.description) and "\n" not in spec.description, spec,
           "description must be one line")
    undocumented = [f.name for f in field_docs(spec.config) if not f.doc]
    expect(not undocumented, spec, f"config fields without a docstring: {', '.join(undocumented)}")
    return cls


def check_plugin(spec: PluginSpec, tmp_dir: str) -> None:
    check_declaration(spec)
    CHECKS[spec.stage](spec, str(tmp_dir))


# -- per stage ----------------------------------------------------------------------------------


def _check_frame(spec, frame: Frame, width: int | None = None, height: int | None = None) -> None:
    expect(isinstance(frame, Frame), spec, f"expected a Frame, got {type(frame).__name__}")
    img = frame.image
    expect(img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.float32, spec,
           f"image must be HxWx3 float32, got {img.shape} {img.dtype}")
    expect(np.isfinite(img).all() and img.min() >= 0.0 and img.max() <= 1.0, spec,
           "image values must be finite and in [0, 1]")
    if width is not None:
        expect(img.shape[:2] == (height, width), spec, f"image is {img.shape[:2]}, expected {(height, width)}")
    _check_pose(spec, frame.pose)
    if frame.depth is not None:
        _check_depth(spec, frame.depth, img.shape[:2])


def _check_depth(spec, depth: np.ndarray, shape) -> None:
    expect(depth.shape == tuple(shape) and depth.dtype == np.float32, spec,
           f"depth must be {tuple(shape)} float32, got {depth.shape} {depth.dtype}")
    expect(np.isfinite(depth).all() and (depth >= 0).all(), spec,
           "depth must be finite and >= 0 (0 marks invalid)")


def _check_pose(spec, pose: np.ndarray) -> None:
    expect(pose.shape == (4, 4), spec, f"pose must be 4x4, got {pose.shape}")
    R = pose[:3, :3]
    expect(np.allclose(R.T @ R, np.eye(3), atol=1e-5) and np.isclose(np.linalg.det(R), 1, atol=1e-5),
           spec, "pose rotation must be orthonormal with det +1 (T_world_cam)")
    expect(np.allclose(pose[3], [0, 0, 0, 1]), spec, "pose last row must be [0 0 0 1]")


def _check_panorama(spec, pano: Panorama) -> None:
    expect(isinstance(pano, Panorama), spec, f"expected a Panorama, got {type(pano).__name__}")
    h, w = pano.image.shape[:2]
    expect(w == 2 * h, spec, f"equirectangular images must be 2:1, got {w}x{h}")
    expect(pano.image.dtype == np.float32 and pano.image.min() >= 0 and pano.image.max() <= 1, spec,
           "panorama image must be float32 in [0, 1]")
    _check_pose(spec, pano.pose)
    if pano.depth is not None:
        _check_depth(spec, pano.depth, (h, w))


def check_scene_source(spec, tmp_dir) -> None:
    a = build(spec, tmp_dir).load()
    b = build(spec, tmp_dir).load()
    expect(isinstance(a, SceneData), spec, f"load() must return SceneData, got {type(a).__name__}")
    expect(a.scene is not None or a.sequences or a.panoramas or a.points is not None, spec,
           "load() returned an empty SceneData")
    for seq in a.sequences:
        for f in seq.frames:
            _check_frame(spec, f)
    for p in a.panoramas:
        _check_panorama(spec, p)
    if a.scene is not None and a.scene.mesh is not None:
        m = a.scene.mesh
        expect(m.vertices.ndim == 2 and m.vertices.shape[1] == 3, spec, "mesh vertices must be Nx3")
        expect(m.faces.min() >= 0 and m.faces.max() < len(m.vertices), spec, "faces index outside vertices")
    expect(_same(a, b), spec, "two loads with the same config differ (must be deterministic)")
    parts = build(spec, tmp_dir).parts()
    expect(isinstance(parts, list) and all(
        isinstance(p, tuple) and len(p) == 2 and isinstance(p[0], str) and isinstance(p[1], dict)
        for p in parts), spec, "parts() must return a list of (name, settings overrides)")
    expect(len({name for name, _ in parts}) == len(parts), spec, "parts() names must be unique")


def check_capture(spec, tmp_dir) -> None:
    """A z-up box room mesh (floor at z = 0) in, a mesh scene in the same world out."""
    room = samples.box_room_scene()
    data = SceneData(name="box_room", scene=room, meta={"format": "mesh"})
    a = build(spec, tmp_dir).build(data)
    b = build(spec, tmp_dir).build(data)
    expect(isinstance(a, SceneData), spec, f"build() must return SceneData, got {type(a).__name__}")
    expect(a.scene is not None and a.scene.mesh is not None and len(a.scene.mesh.faces) > 0, spec,
           "build() must return a scene with a mesh")
    v = np.asarray(a.scene.mesh.vertices)
    expect(abs(float(v[:, 2].min())) < 0.05, spec,
           f"the floor must be at z = 0, the lowest vertex is at z = {v[:, 2].min():.3f}")
    expect(abs(float(np.ptp(v[:, 2])) - samples.ROOM_HEIGHT) < 0.05, spec,
           "a z-up room must stay z up (its height changed)")
    expect(_same(a, b), spec, "two builds of the same data differ (must be deterministic)")


def check_renderer(spec, tmp_dir) -> None:
    r = build(spec, tmp_dir)
    scene = samples.box_room_scene()
    cam = samples.camera(64, 48)
    pose = geometry.look_at(np.array([0.0, 0.0, 1.25]), np.array([1.0, 0.0, 1.25]))
    f = r.render(scene, cam, pose)
    _check_frame(spec, f, 64, 48)
    expect(f.depth is not None, spec, "renderers must return depth")
    # The camera looks at the wall x = +2 from x = 0: the centre pixel's z-depth is 2 m.
    centre = f.depth[24, 32]
    expect(abs(centre - samples.ROOM_HALF) < 0.05, spec, f"centre z-depth {centre:.3f}, expected 2.0 (z-depth)")
    pano = r.render_panorama(scene, 64, geometry.yaw_pose(np.array([0.0, 0.0, 1.6])))
    _check_panorama(spec, pano)
    truth = samples.panorama(32).depth
    valid = pano.depth > 0
    expect(valid.mean() > 0.95, spec, "panorama inside a closed room must hit almost everywhere")
    err = np.median(np.abs(pano.depth[valid] - truth[valid]))
    expect(err < 0.05, spec, f"panorama depth must be range along the ray (median error {err:.3f} m)")


def check_inpainter(spec, tmp_dir) -> None:
    p = build(spec, tmp_dir)
    view = samples.frame(64, 48)
    req = InpaintRequest(view=view, prompt="a plain wall", candidates=2, seed=3,
                         context=samples.box_room_scene())
    out = p.inpaint(req)
    expect(isinstance(out, list) and len(out) == 2, spec,
           f"expected 2 candidates, got {len(out) if isinstance(out, list) else out}")
    keep = ~view.mask
    for cand in out:
        _check_frame(spec, cand, 64, 48)
        diff = np.abs(cand.image[keep] - view.image[keep]).mean()
        expect(diff < 0.02, spec, f"pixels outside the mask changed (mean abs diff {diff:.3f})")
    again = p.inpaint(req)
    expect(len(again) == len(out)
           and all(np.allclose(a.image, b.image) for a, b in zip(out, again, strict=True)), spec,
           "same request and seed must give the same candidates")


def check_depth(spec, tmp_dir) -> None:
    p = build(spec, tmp_dir)
    f = samples.frame(64, 48)
    d = p.estimate(f)
    _check_depth(spec, d, (48, 64))
    expect((d > 0).mean() > 0.5, spec, "depth estimate is mostly invalid on a textured plane")


def check_pano_depth(spec, tmp_dir) -> None:
    p = build(spec, tmp_dir)
    pano = samples.panorama(32)
    d = p.estimate(pano)
    _check_depth(spec, d, pano.image.shape[:2])
    mapped, unmapped = p.estimate_for_map(pano)
    expect(np.array_equal(mapped, d), spec, "estimate_for_map must return estimate's range")
    expect(unmapped is None or (isinstance(unmapped, np.ndarray) and unmapped.dtype == bool
                                and unmapped.shape == pano.image.shape[:2]), spec,
           "estimate_for_map's mask must be None or an HxW bool array of the panorama's size")


def check_pano_semantics(spec, tmp_dir) -> None:
    p = build(spec, tmp_dir)
    pano = samples.panorama(32)
    pano.semantic = np.full(pano.image.shape[:2], SEM["wall"], np.uint8)
    labels = p.labels(pano)
    if labels is None:
        return
    expect(isinstance(labels, np.ndarray) and labels.shape == pano.image.shape[:2], spec,
           f"labels must be an HxW array of the panorama's size {pano.image.shape[:2]}, got "
           f"{getattr(labels, 'shape', type(labels).__name__)}")
    expect(labels.dtype == np.uint8, spec, f"labels must be uint8 SEM codes, got {labels.dtype}")
    expect(int(labels.max()) < len(SEMANTIC_CLASSES), spec, f"label {int(labels.max())} is no SEM code")
    expect(np.array_equal(labels, p.labels(pano)), spec, "labels must be deterministic")


def check_video(spec, tmp_dir) -> None:
    p = build(spec, tmp_dir)
    start, end = samples.frame(64, 48, seed=0, with_mask=False), samples.frame(64, 48, seed=0, with_mask=False)
    end.pose = geometry.look_at(np.array([0.0, 0.2, 0.0]), np.array([1.0, 0.2, 0.0]))
    traj = geometry.interpolate_poses(start.pose, end.pose, np.linspace(0, 1, 5))
    seq = p.generate(VideoRequest(start, end, frames=5, seed=1, trajectory=traj,
                                  context=samples.box_room_scene()))
    expect(isinstance(seq, FrameSequence), spec, f"generate() must return FrameSequence, got {type(seq).__name__}")
    expect(len(seq.frames) == 5, spec, f"asked for 5 frames, got {len(seq.frames)}")
    for f in seq.frames:
        _check_frame(spec, f, 64, 48)


def check_localizer(spec, tmp_dir) -> None:
    p = build(spec, tmp_dir)
    anchor = samples.frame(160, 120, with_mask=False)
    loc = p.localize(anchor, anchor)
    expect(isinstance(loc, Localization), spec, f"expected Localization, got {type(loc).__name__}")
    if loc.success:
        _check_pose(spec, loc.pose)
        r, t = geometry.pose_error(loc.pose, anchor.pose)
        expect(r < 1.0 and t < 0.05, spec,
               f"the anchor against itself must localize at its pose ({r:.2f} deg, {t:.3f} m)")
    else:
        expect(bool(loc.reason), spec, "a failed localization must say why")


def check_pose_estimator(spec, tmp_dir) -> None:
    p = build(spec, tmp_dir)
    seq = samples.sequence(5, 160, 120)
    track = p.estimate(seq, seq.frames[0], seq.frames[-1])
    expect(isinstance(track, PoseTrack), spec, f"expected PoseTrack, got {type(track).__name__}")
    expect(len(track.poses) == len(track.registered) == 5, spec, "one pose and flag per frame")
    for pose, ok in zip(track.poses, track.registered, strict=True):
        if ok:
            _check_pose(spec, pose)


def check_reconstructor(spec, tmp_dir) -> None:
    r = build(spec, tmp_dir)
    frames = samples.sequence(3, 64, 48).frames
    scene = r.reconstruct(frames)
    expect(isinstance(scene, Scene), spec, f"expected Scene, got {type(scene).__name__}")
    expect(scene.mesh is not None or scene.tsdf is not None, spec, "reconstruction is empty")


def check_anchoring_policy(spec, tmp_dir) -> None:
    p = build(spec, tmp_dir)
    for frames in (2, 3, 16, 17):
        passes = p.passes(frames)
        expect(isinstance(passes, list) and passes, spec, "passes() returns a non-empty list")
        seen: list[int] = []
        for order, direction in passes:
            order = list(order)
            expect(direction in ("forward", "backward"), spec, "a pass is forward or backward")
            expect(all(0 < i < frames for i in order), spec,
                   "a pass localizes generated frames 1..frames-1 (0 is the front keyframe's own)")
            step = 1 if direction == "forward" else -1
            expect(all(b - a == step for a, b in zip(order, order[1:], strict=False)), spec,
                   "a forward pass walks up one frame at a time, a backward pass down")
            seen += order
        expect(len(seen) == len(set(seen)), spec, "each frame in at most one pass")
    last = 15
    done = AnchoringProgress(1, 16, last - 1, last, 0, 0.1)
    expect(p.next_step(done) == "done", spec, "nothing left between the passes: done")
    for gap in (0.0, 0.3, 5.0):
        step = p.next_step(AnchoringProgress(1, 16, 3, 12, 8, gap))
        expect(step in ("done", "close", "densify"), spec, "next_step() is done, close or densify")


def check_density_map(spec, tmp_dir) -> None:
    p = build(spec, tmp_dir)
    pano = samples.panorama(64)  # one panorama of a box room
    ranges, poses = [np.asarray(pano.depth, np.float32)], [np.asarray(pano.pose, float)]
    maps = p.maps(ranges, poses, name="home")
    expect(isinstance(maps, tuple) and len(maps) == 2 and all(isinstance(m, DensityMap) for m in maps),
           spec, "maps() returns (full, below) DensityMaps")
    full, below = maps
    expect(full.density.shape == below.density.shape and list(full.origin) == list(below.origin)
           and list(full.scale) == list(below.scale), spec, "the two maps share one grid")
    for m in maps:
        expect(np.isfinite(m.density).all() and m.density.min() >= 0 and m.density.max() <= 1, spec,
               "density must be in [0, 1]")
    expect(full.density.max() > 0, spec, "a room's panorama gives a non-empty full map")
    cam = full.to_pixels(np.asarray(pano.pose)[None, :2, 3])[0]
    expect(0 <= cam[0] < full.density.shape[1] and 0 <= cam[1] < full.density.shape[0], spec,
           "the camera lies on the map's grid")
    again = p.on_grid(ranges, poses, full)
    expect(isinstance(again, np.ndarray) and again.shape == full.density.shape, spec,
           "on_grid() counts on the given grid's pixels")
    expect(np.isfinite(again).all() and again.min() >= 0 and again.max() <= 1, spec,
           "on_grid() density must be in [0, 1]")
    try:
        p.maps([np.zeros_like(ranges[0])], poses, name="empty")
    except InputError as err:
        expect("empty" in str(err), spec, "an empty map's error names the home")
    else:
        expect(False, spec, "ranges with no valid pixel raise InputError")


def check_denoiser(spec, tmp_dir) -> None:
    p = build(spec, tmp_dir)
    dm = samples.density_map(64)
    out = p.denoise(dm)
    expect(isinstance(out, DensityMap), spec, f"expected DensityMap, got {type(out).__name__}")
    expect(out.density.shape == dm.density.shape, spec, "denoising must keep the map size")
    expect(np.isfinite(out.density).all() and out.density.min() >= 0 and out.density.max() <= 1, spec,
           "density must stay in [0, 1]")
    expect(list(out.origin) == list(dm.origin) and list(out.scale) == list(dm.scale), spec,
           "denoising must keep the map's world origin and scale")


def _check_openings_typed(spec, fp: Floorplan) -> None:
    for op in fp.openings:
        expect(op.segment.shape == (2, 2) and op.kind in ("door", "window"), spec,
               "openings are 2x2 segments typed door or window")


def check_segmenter(spec, tmp_dir) -> None:
    p = build(spec, tmp_dir)
    fp = p.segment(samples.density_map(64))
    expect(isinstance(fp, Floorplan), spec, f"expected Floorplan, got {type(fp).__name__}")
    for room in fp.rooms:
        expect(room.polygon.ndim == 2 and room.polygon.shape[1] == 2 and len(room.polygon) >= 3, spec,
               "room polygons must be Kx2 with K >= 3 (metres)")
    _check_openings_typed(spec, fp)


def check_openings(spec, tmp_dir) -> None:
    p = build(spec, tmp_dir)
    fp = samples.nav_graph().floorplan  # two rooms joined by a door
    pano = samples.panorama(64)
    labels = [np.zeros(pano.image.shape[:2], np.uint8)]
    ranges = [np.full(pano.image.shape[:2], 1.5, np.float32)]
    out = p.place(fp, labels, ranges, [geometry.make_pose(np.eye(3), [1.5, 1.5, 1.6])])
    expect(isinstance(out, Floorplan), spec, f"expected Floorplan, got {type(out).__name__}")
    expect(len(out.rooms) == len(fp.rooms) and all(
        np.allclose(a.polygon, b.polygon) for a, b in zip(out.rooms, fp.rooms, strict=True)), spec,
        "placing openings keeps the floorplan's rooms")
    _check_openings_typed(spec, out)


def check_graph_builder(spec, tmp_dir) -> None:
    p = build(spec, tmp_dir)
    fp = samples.nav_graph().floorplan  # two rooms joined by a door
    positions = [np.array([1.5, 1.5, 1.6]), np.array([4.5, 1.5, 1.6]), np.array([4.5, 2.4, 1.6])]
    names = ["pano0", "pano1", "pano2"]
    g = p.build(fp, positions, names)
    expect(isinstance(g, NavGraph), spec, f"expected NavGraph, got {type(g).__name__}")
    ids = [n.node_id for n in g.nodes]
    expect(ids == sorted(set(ids)) and set(ids) <= {0, 1, 2}, spec,
           "node ids are the capture positions' indices, each once, in order")
    for n in g.nodes:
        expect(np.allclose(n.position, positions[n.node_id]) and n.panorama == names[n.node_id], spec,
               "a node keeps its capture position and panorama name")
    pairs = {(a.source, a.target) for a in g.arcs}
    for a in g.arcs:
        expect(a.source in ids and a.target in ids and a.source != a.target, spec,
               "arcs join two distinct nodes of the graph")
        expect((a.target, a.source) in pairs, spec, "every arc has its way back")
        expect(a.door == -1 or 0 <= a.door < len(fp.openings), spec,
               "GraphArc.door is -1 or an index into the floorplan's openings")
    expect(all(isinstance(u, str) for u in g.unreachable), spec, "unreachable holds one line each")
    again = p.build(fp, positions, names)
    expect([(a.source, a.target, a.door) for a in again.arcs] ==
           [(a.source, a.target, a.door) for a in g.arcs], spec, "the same input gives the same graph")


def check_path_planner(spec, tmp_dir) -> None:
    p = build(spec, tmp_dir)
    g = samples.nav_graph()
    path = p.plan(g.nodes[0], g.nodes[1], g.floorplan.openings[0], g.floorplan, {})
    expect(isinstance(path, CameraPath) and len(path.poses) >= 2, spec, "plan() must return a CameraPath")
    for pose in path.poses:
        _check_pose(spec, pose)
    expect(np.allclose(path.poses[0][:3, 3], g.nodes[0].position, atol=1e-6)
           and np.allclose(path.poses[-1][:3, 3], g.nodes[1].position, atol=1e-6), spec,
           "paths start at the source node and end at the target node")


def check_view_synth(spec, tmp_dir) -> None:
    p = build(spec, tmp_dir)
    pano = samples.panorama(32)
    out = p.synthesize(pano, pano.pose)
    _check_panorama(spec, out)
    written = ~out.mask if out.mask is not None else np.ones(out.image.shape[:2], bool)
    expect(written.mean() > 0.9, spec, "synthesising at the source pose must write almost every pixel")
    err = np.abs(out.image[written] - pano.image[written]).mean()
    expect(err < 0.05, spec, f"synthesising at the source pose must reproduce it (error {err:.3f})")


def check_upsampler(spec, tmp_dir) -> None:
    p = build(spec, tmp_dir)
    img = samples.textured_image(32, 16)
    out = p.upsample(img, 2)
    expect(out.shape == (32, 64, 3) and out.dtype == np.float32, spec,
           f"2x of 32x16 must be 64x32x3 float32, got {out.shape}")


def check_exporter(spec, tmp_dir) -> None:
    p = build(spec, tmp_dir)
    out_dir = os.path.join(tmp_dir, "export")
    files = p.export(samples.nav_graph(), {}, out_dir)
    expect(isinstance(files, FileSet) and files.files, spec, "export() must list the files it wrote")
    for rel in files.files:
        expect(os.path.exists(os.path.join(out_dir, rel)), spec, f"listed file {rel} does not exist")


def check_metric(spec, tmp_dir) -> None:
    p = build(spec, tmp_dir)
    example = getattr(p, "example_inputs", None)
    expect(callable(example), spec, "metric plugins provide example_inputs() -> (prediction, reference, mask)")
    pred, ref, mask = example()
    m = p.compute(pred, ref, mask)
    expect(isinstance(m, Metrics), spec, f"compute() must return Metrics, got {type(m).__name__}")
    expect(bool(m.values) or bool(m.unavailable), spec, "compute() returned no value and no reason")
    expect(all(isinstance(v, float) for v in m.values.values()), spec, "metric values must be floats")
    expect(all(isinstance(r, str) and r for r in m.unavailable.values()), spec,
           "an unavailable metric must give its reason")
    expect(_same(m, p.compute(pred, ref, mask)), spec, "metrics must be deterministic")


CHECKS: dict[str, Callable[[PluginSpec, str], None]] = {
    "scene_source": check_scene_source, "capture": check_capture, "renderer": check_renderer,
    "inpainter": check_inpainter,
    "depth": check_depth, "pano_depth": check_pano_depth, "pano_semantics": check_pano_semantics,
    "video": check_video,
    "localizer": check_localizer, "pose_estimator": check_pose_estimator,
    "reconstructor": check_reconstructor, "denoiser": check_denoiser, "segmenter": check_segmenter,
    "openings": check_openings, "density_map": check_density_map,
    "anchoring_policy": check_anchoring_policy, "graph_builder": check_graph_builder,
    "path_planner": check_path_planner,
    "view_synth": check_view_synth, "upsampler": check_upsampler,
    "exporter": check_exporter, "metric": check_metric,
}
assert set(CHECKS) == set(STAGES), "every stage needs a contract check"


def _same(a, b) -> bool:
    """Deep equality of artifacts (arrays compared with NaN == NaN)."""
    if dataclasses.is_dataclass(a):
        return type(a) is type(b) and all(_same(getattr(a, f.name), getattr(b, f.name))
                                          for f in dataclasses.fields(a))
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.shape == b.shape and np.array_equal(a, b, equal_nan=a.dtype.kind == "f")
    if isinstance(a, (list, tuple)):
        return isinstance(b, (list, tuple)) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, float) and isinstance(b, float) and np.isnan(a) and np.isnan(b):
        return True
    return a == b
