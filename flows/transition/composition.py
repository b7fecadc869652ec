"""Scene composition S = S'_A (+) S'_B (+) T (TranSpace section 4.1).

Each anchor scene is turned (yaw) and cut by a plane at its own `cut` coordinate, keeping the
side away from the transition, then moved so that the passage axis is world +x: A ends at
x = -depth/2, B starts at x = +depth/2, both centred on y = 0. The transition region T between
them is a set of labelled placeholder boxes (space label 3, semantic "transition"), subdivided
into BASE (the floor slab) and LEFT / RIGHT (the two sides of the opening). The structure presets
(wing wall, pony wall, internal window) only differ in the LEFT / RIGHT boxes.

Where each anchor is cut (`layout.placement`): `extent` cuts at `keep_fraction` of the scene's x
extent (the generated rooms' layout); `geometry` reads the room from its mesh, as captured rooms
need: the floor footprint (robust percentiles of the floor faces), the obstacles on it (faces
that are neither floor, ceiling nor the room's outer walls), and for each of the four walls the
free floor in a strip in front of it; the anchor is turned so that the wall with the most free
floor faces the transition, and cut `cut_inset` inside that wall (the wall goes, the free floor
in front of it stays for the keyframe cameras). `auto` (default) takes `geometry` for captures
(scenes with meta['capture']) and `extent` otherwise. An explicit cut_a / cut_b always wins."""

from __future__ import annotations

import dataclasses
from dataclasses import field

import numpy as np
from scipy.spatial.transform import Rotation

from engine import scene_ops
from engine.artifacts import SEM, SPACE_A, SPACE_B, SPACE_T, Material, Scene, SceneData, artifact
from engine.errors import ConfigError, InputError
from engine.geometry import make_pose
from engine.settings import as_settings
from engine.stages import SceneSource
from flows.transition.settings import STRUCTURES as STRUCTURE_SCHEMAS
from flows.transition.settings import LayoutSettings, StructureSettings

STRUCTURES = ("wing_wall", "pony_wall", "internal_window")
PLACEHOLDER = "placeholder"  # Material.params key marking a T placeholder box (value: region index)


@artifact
class RegionSpec:
    """One sub-region of T: BASE (floor) or LEFT / RIGHT (the structure's two sides)."""

    name: str
    boxes: list[np.ndarray]  # each 2x3 [lo, hi], world metres
    kind: str = "wall"  # "floor" | "wall"
    side: float = 0.0  # +1 LEFT (y > 0), -1 RIGHT, 0 BASE

    @property
    def lo(self) -> np.ndarray:
        return np.min([b[0] for b in self.boxes], axis=0)

    @property
    def hi(self) -> np.ndarray:
        return np.max([b[1] for b in self.boxes], axis=0)

    @property
    def centre(self) -> np.ndarray:
        return 0.5 * (self.lo + self.hi)


@artifact
class Composite:
    """The composite scene with its transition blueprint."""

    scene: Scene
    regions: list[RegionSpec]
    structure: str
    prompt: str
    opening: list[float] = field(default_factory=lambda: [-0.7, 0.7])  # y range of the passage
    depth: float = 0.5  # T extent along the passage axis (x)
    height: float = 2.5  # T height
    placement: dict = field(default_factory=dict)  # per anchor: how it was turned and cut

    def region(self, name: str) -> RegionSpec:
        for r in self.regions:
            if r.name == name:
                return r
        raise InputError(f"no transition sub-region '{name}'; have {[r.name for r in self.regions]}")

    @property
    def boxes(self) -> list[np.ndarray]:
        return [b for r in self.regions for b in r.boxes]


def load_scene(source: SceneSource, ctx=None) -> SceneData:
    """Step: one anchor scene from its scene-source plugin."""
    return source.load()  # the capture step (flows.transition.capture) makes it a mesh scene


def _yaw(scene: Scene, yaw_deg: float) -> Scene:
    if not yaw_deg:
        return scene
    return scene_ops.transform_scene(scene, make_pose(Rotation.from_euler("z", yaw_deg, degrees=True)
                                                      .as_matrix(), np.zeros(3)))


def _place(scene: Scene, cut: float | None, keep: str, x_target: float, name: str,
           keep_fraction: float = 0.75, robust: bool = False) -> Scene:
    """Cut `scene` at x = cut (its own frame; None = where `keep_fraction` of its x extent stays),
    keep one side, move the cut to x_target, the kept part's y-centre to 0 and its floor to z = 0."""
    lo, hi = scene_ops.bounds(scene)
    if cut is None:
        f = keep_fraction if keep == "negative" else 1.0 - keep_fraction
        x_cut = lo[0] + f * (hi[0] - lo[0])
    else:
        x_cut = float(cut)
    if not lo[0] < x_cut < hi[0]:
        raise ConfigError(f"transition.layout cut for scene '{scene.name}' at x={x_cut:.2f} lies "
                          f"outside the scene (x from {lo[0]:.2f} to {hi[0]:.2f}); set it inside")
    kept = scene_ops.prune(scene, [x_cut, 0, 0], [1, 0, 0], keep=keep)
    # robust: a captured room's extent and floor from its floor faces; else the mesh bounds
    klo, khi = room_extent(kept) if robust else scene_ops.bounds(kept)
    z0 = floor_height(kept) if robust else klo[2]
    T = make_pose(np.eye(3), [x_target - x_cut, -0.5 * (klo[1] + khi[1]), -z0])
    return dataclasses.replace(scene_ops.transform_scene(kept, T), name=name)


def _floor_faces(scene: Scene) -> np.ndarray:
    sem = scene_ops.face_labels(scene.mesh, "face_semantic")
    return sem == SEM["floor"]


def floor_height(scene: Scene) -> float:
    """z of the floor: the median height of the floor faces when there are any (a captured mesh
    has noise and floaters below its floor), else the lowest vertex."""
    floor = _floor_faces(scene)
    if floor.sum() >= 20:
        v = np.asarray(scene.mesh.vertices)[np.asarray(scene.mesh.faces)[floor]]
        return float(np.median(v[:, :, 2]))
    return float(scene_ops.bounds(scene)[0][2])


def room_extent(scene: Scene, pct: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the room: x, y from the floor faces' 1st / 99th percentiles (a few floaters do
    not widen a captured room), z from the mesh; the mesh bounds when no floor is labelled."""
    lo, hi = scene_ops.bounds(scene)
    floor = _floor_faces(scene)
    if floor.sum() >= 20:
        c = np.asarray(scene.mesh.vertices)[np.asarray(scene.mesh.faces)[floor]].mean(axis=1)
        lo, hi = lo.copy(), hi.copy()
        lo[:2] = np.percentile(c[:, :2], pct, axis=0)
        hi[:2] = np.percentile(c[:, :2], 100 - pct, axis=0)
    return lo, hi


def free_floor_side(scene: Scene, keep: str, strip: float, inset: float,
                    cell: float = 0.1) -> tuple[float, float, list[dict]]:
    """(yaw in degrees, cut x in the turned frame, the score of every side): the wall whose
    strip of floor (`strip` metres deep, the room's width) holds the most free floor, turned to
    face the transition (+x for the anchor that keeps the negative side, -x for the other)."""
    mesh = scene.mesh
    faces = np.asarray(mesh.faces)
    centres = np.asarray(mesh.vertices)[faces].mean(axis=1)
    sem = scene_ops.face_labels(mesh, "face_semantic")
    z0 = floor_height(scene)
    floor = sem == SEM["floor"]
    scores, best = [], None
    for yaw in (0.0, 90.0, 180.0, 270.0):
        a = np.radians(yaw)
        R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        xy = centres[:, :2] @ R.T
        if keep == "positive":
            xy = -xy  # the transition lies at -x: mirror, score, mirror the cut back
        f = xy[floor]
        if len(f) < 20:
            break
        (x0, y0), (x1, y1) = np.percentile(f, 1, axis=0), np.percentile(f, 99, axis=0)
        wall_x = x1
        in_strip = lambda p, wall_x=wall_x, y0=y0, y1=y1: (p[:, 0] > wall_x - strip) \
            & (p[:, 0] < wall_x - inset) & (p[:, 1] > y0) & (p[:, 1] < y1)  # noqa: E731
        # obstacles: anything standing on the floor inside the room, away from its outer walls
        z = centres[:, 2] - z0
        inner = (xy[:, 0] > x0 + inset) & (xy[:, 0] < x1 - inset) & (xy[:, 1] > y0 + inset) & \
            (xy[:, 1] < y1 - inset)
        obstacle = inner & (z > 0.1) & (z < 1.8) & (sem != SEM["ceiling"])
        cells = lambda p: {tuple(c) for c in np.floor(p / cell).astype(np.int64)}  # noqa: E731
        seen = cells(f[in_strip(f)])
        blocked = cells(xy[obstacle][in_strip(xy[obstacle])])
        free = len(seen - blocked) * cell * cell
        scores.append({"yaw_deg": yaw, "free_floor_m2": free, "wall_length_m": float(y1 - y0)})
        if best is None or free > best[2] + 1e-9:
            cut = wall_x - inset
            best = (yaw, -cut if keep == "positive" else cut, free)
    if best is None:
        raise InputError(f"transition.layout.placement=geometry: scene '{scene.name}' has no floor "
                         "faces to place the transition on; set layout.cut_a/cut_b or placement=extent")
    return best[0], best[1], scores


def _anchor(data: SceneData, which: str, layout: LayoutSettings, keep: str,
            x_target: float) -> tuple[Scene, dict]:
    """Turn, cut and place one anchor; returns the placed scene and how it was placed."""
    mode = layout.placement
    if mode not in ("auto", "extent", "geometry"):
        raise ConfigError(f"transition.layout.placement={mode!r}; use auto, extent or geometry")
    if mode == "auto":
        # geometry for captures that show a floor; a bare object or a generated room: extent
        mode = "geometry" if "capture" in (data.meta or {}) and \
            _floor_faces(data.scene).sum() >= 20 else "extent"
    cut, yaw = (layout.cut_a, layout.yaw_a) if which == "a" else (layout.cut_b, layout.yaw_b)
    scene = _yaw(data.scene, yaw)
    info = {"placement": mode if cut is None else "config", "yaw_deg": yaw}
    if cut is None and mode == "geometry":
        g_yaw, cut, scores = free_floor_side(scene, keep, layout.free_strip, layout.cut_inset)
        scene = _yaw(scene, g_yaw)
        info.update(yaw_deg=yaw + g_yaw, cut=float(cut), sides=scores)
    robust = mode == "geometry"
    placed = _place(scene, cut, keep, x_target, f"{data.name}'", layout.keep_fraction, robust)
    info["robust_extent"] = robust
    return placed, info


def structure_boxes(structure: str, depth: float, y_lo: float, y_hi: float, height: float,
                    opening: tuple[float, float], st: StructureSettings) -> list[RegionSpec]:
    """BASE, LEFT, RIGHT placeholder boxes of a structure preset (dimensions in metres)."""
    if structure not in STRUCTURES:
        raise ConfigError(f"transition.structure.kind={structure!r} is not a structure; use one of "
                          f"{', '.join(STRUCTURES)}")
    o_lo, o_hi = opening
    if not (y_lo < o_lo < o_hi < y_hi):
        raise ConfigError(f"transition.structure: the opening y range [{o_lo:.2f}, {o_hi:.2f}] must "
                          f"lie inside the transition width [{y_lo:.2f}, {y_hi:.2f}]; reduce "
                          "opening_width or opening_offset")
    x0, x1 = -depth / 2, depth / 2
    base_t = st.base_thickness
    regions = [RegionSpec("BASE", [np.array([[x0, y_lo, -base_t], [x1, y_hi, 0.0]])], "floor", 0.0)]
    if structure == "wing_wall":
        zs = [(0.0, height)]
    elif structure == "pony_wall":
        h = st.wall_height
        if not 0 < h < height:
            raise ConfigError(f"transition.structure.wall_height={h} must be in (0, {height:.2f})")
        zs = [(0.0, h)]
    else:  # internal window: wall below the sill and above the head
        sill, head = st.sill_height, st.head_height
        if not 0 < sill < head < height:
            raise ConfigError(f"transition.structure: need 0 < sill_height ({sill}) < head_height "
                              f"({head}) < height ({height:.2f})")
        zs = [(0.0, sill), (head, height)]
    for name, side, (a, b) in (("LEFT", 1.0, (o_hi, y_hi)), ("RIGHT", -1.0, (y_lo, o_lo))):
        regions.append(RegionSpec(name, [np.array([[x0, a, z0], [x1, b, z1]]) for z0, z1 in zs],
                                  "wall", side))
    return regions


def compose_scene(scene_a: SceneData, scene_b: SceneData, params) -> Composite:
    """Step: prune and place both anchors, add the transition placeholder boxes, check the layout
    (`params`: {structure: the `structure` section, layout: the `layout` section})."""
    st = as_settings(params["structure"], STRUCTURE_SCHEMAS)
    layout = as_settings(params.get("layout") or {}, LayoutSettings)
    depth = st.depth
    if depth <= 0:
        raise ConfigError(f"transition.structure.depth={depth} must be > 0 (metres along the passage)")
    a, place_a = _anchor(scene_a, "a", layout, "negative", -depth / 2 + layout.offset_a)
    b, place_b = _anchor(scene_b, "b", layout, "positive", depth / 2 + layout.offset_b)
    alo, ahi = room_extent(a) if place_a["robust_extent"] else scene_ops.bounds(a)
    blo, bhi = room_extent(b) if place_b["robust_extent"] else scene_ops.bounds(b)
    width = st.width or max(ahi[1] - alo[1], bhi[1] - blo[1])
    height = st.height or max(ahi[2], bhi[2])
    y_lo, y_hi = -float(width) / 2, float(width) / 2
    centre = st.opening_offset
    ow = st.opening_width
    regions = structure_boxes(st.kind, depth, y_lo, y_hi, float(height),
                              (centre - ow / 2, centre + ow / 2), st)
    offset = np.asarray(layout.offset, np.float64)
    for r in regions:
        r.boxes = [b_ + offset for b_ in r.boxes]
    check_layout(regions, a, b)
    parts: list[tuple[Scene, int | None]] = [(a, SPACE_A), (b, SPACE_B)]
    for i, r in enumerate(regions):
        for box in r.boxes:
            mat = Material("plain", [0.55, 0.55, 0.55], params={PLACEHOLDER: float(i)})
            parts.append((scene_ops.box_scene(box[0], box[1], SEM["transition"], SPACE_T, mat,
                                              name=r.name), SPACE_T))
    scene = scene_ops.compose(parts, name=f"{scene_a.name}+{scene_b.name}")
    prompt = st.prompt or f"a {st.kind.replace('_', ' ')} connecting two rooms"
    return Composite(scene, regions, st.kind, prompt, [centre - ow / 2, centre + ow / 2], depth,
                     float(height), {"A": place_a, "B": place_b})


def check_layout(regions: list[RegionSpec], a: Scene, b: Scene, tol: float = 1e-3) -> None:
    """Bad layouts end here with one line: a box that cuts into kept anchor geometry, or a
    transition that touches neither anchor."""
    for scene in (a, b):
        v = np.asarray(scene.mesh.vertices)
        used = v[np.unique(scene.mesh.faces.reshape(-1))]
        for r in regions:
            for box in r.boxes:
                inside = np.all((used > box[0] + tol) & (used < box[1] - tol), axis=1)
                if inside.any():
                    p = used[np.argmax(inside)]
                    raise InputError(
                        f"transition box {r.name} [{_fmt(box[0])} .. {_fmt(box[1])}] intersects the "
                        f"kept geometry of anchor '{scene.name}' (e.g. at {_fmt(p)}); move the cut "
                        "(transition.layout.cut_a/cut_b, offset_a/offset_b) or shrink the structure")
    tlo = np.min([bx[0] for r in regions for bx in r.boxes], axis=0)
    thi = np.max([bx[1] for r in regions for bx in r.boxes], axis=0)
    touches = []
    for scene in (a, b):
        lo, hi = scene_ops.bounds(scene)
        touches.append(bool(np.all(tlo <= hi + 0.05) and np.all(thi >= lo - 0.05)))
    if not any(touches):
        raise InputError(f"the transition region [{_fmt(tlo)} .. {_fmt(thi)}] lies outside both "
                         "anchor scenes; it must sit between them (check transition.layout.offset)")


def _fmt(p) -> str:
    return "(" + ", ".join(f"{x:.2f}" for x in np.asarray(p).reshape(-1)) + ")"


def record_composite(recorder, topic: str, composite: Composite) -> None:
    """MCAP: the transition boxes (colour per sub-region) as a scene update."""
    colours = {"BASE": (0.9, 0.8, 0.2, 0.4), "LEFT": (0.2, 0.6, 1.0, 0.4), "RIGHT": (1.0, 0.4, 0.3, 0.4)}
    ents = []
    for r in composite.regions:
        cubes = [(0.5 * (bx[0] + bx[1]), bx[1] - bx[0], colours.get(r.name, (1, 1, 1, 0.4))) for bx in r.boxes]
        ents.append({"id": r.name, "cubes": cubes, "texts": [(r.hi, r.name)]})
    recorder.log_scene(f"{topic}/transition", ents)
    recorder.log_json(f"{topic}/layout", {"structure": composite.structure, "prompt": composite.prompt,
                                          "opening": composite.opening, "depth": composite.depth,
                                          "height": composite.height,
                                          "placement": composite.placement})
