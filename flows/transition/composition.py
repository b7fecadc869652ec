"""Scene composition S = S'_A (+) S'_B (+) T (TranSpace section 4.1).

Each anchor scene is turned (yaw) and cut by a plane at its own `cut` coordinate, keeping the
side away from the transition, then moved so that the passage axis is world +x: A ends at
x = -depth/2, B starts at x = +depth/2, both centred on y = 0. The transition region T between
them is a set of labelled placeholder boxes (space label 3, semantic "transition"), subdivided
into BASE (the floor slab) and LEFT / RIGHT (the two sides of the opening). The structure presets
(wing wall, pony wall, internal window) only differ in the LEFT / RIGHT boxes."""

from __future__ import annotations

import dataclasses
from dataclasses import field

import numpy as np

from engine import scene_ops
from engine.artifacts import SEM, SPACE_A, SPACE_B, SPACE_T, Material, Scene, SceneData, artifact
from engine.errors import ConfigError, InputError
from engine.geometry import make_pose
from engine.stages import SceneSource
from scipy.spatial.transform import Rotation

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
           keep_fraction: float = 0.75) -> Scene:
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
    klo, khi = scene_ops.bounds(kept)
    T = make_pose(np.eye(3), [x_target - x_cut, -0.5 * (klo[1] + khi[1]), -klo[2]])
    return dataclasses.replace(scene_ops.transform_scene(kept, T), name=name)


def structure_boxes(structure: str, depth: float, y_lo: float, y_hi: float, height: float,
                    opening: tuple[float, float], params: dict) -> list[RegionSpec]:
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
    base_t = float(params.get("base_thickness", 0.1))
    regions = [RegionSpec("BASE", [np.array([[x0, y_lo, -base_t], [x1, y_hi, 0.0]])], "floor", 0.0)]
    if structure == "wing_wall":
        zs = [(0.0, height)]
    elif structure == "pony_wall":
        h = float(params.get("wall_height", 1.1))
        if not 0 < h < height:
            raise ConfigError(f"transition.structure.wall_height={h} must be in (0, {height:.2f})")
        zs = [(0.0, h)]
    else:  # internal window: wall below the sill and above the head
        sill, head = float(params.get("sill_height", 0.9)), float(params.get("head_height", 2.0))
        if not 0 < sill < head < height:
            raise ConfigError(f"transition.structure: need 0 < sill_height ({sill}) < head_height "
                              f"({head}) < height ({height:.2f})")
        zs = [(0.0, sill), (head, height)]
    for name, side, (a, b) in (("LEFT", 1.0, (o_hi, y_hi)), ("RIGHT", -1.0, (y_lo, o_lo))):
        regions.append(RegionSpec(name, [np.array([[x0, a, z0], [x1, b, z1]]) for z0, z1 in zs],
                                  "wall", side))
    return regions


def compose_scene(scene_a: SceneData, scene_b: SceneData, params: dict) -> Composite:
    """Step: prune and place both anchors, add the transition placeholder boxes, check the layout."""
    st = params["structure"]
    layout = params.get("layout", {}) or {}
    depth = float(st["depth"])
    if depth <= 0:
        raise ConfigError(f"transition.structure.depth={depth} must be > 0 (metres along the passage)")
    frac = float(layout.get("keep_fraction", 0.75))
    a = _place(_yaw(scene_a.scene, float(layout.get("yaw_a", 0.0))), layout.get("cut_a"), "negative",
               -depth / 2 + float(layout.get("offset_a", 0.0)), f"{scene_a.name}'", frac)
    b = _place(_yaw(scene_b.scene, float(layout.get("yaw_b", 0.0))), layout.get("cut_b"), "positive",
               depth / 2 + float(layout.get("offset_b", 0.0)), f"{scene_b.name}'", frac)
    alo, ahi = scene_ops.bounds(a)
    blo, bhi = scene_ops.bounds(b)
    width = st.get("width") or max(ahi[1] - alo[1], bhi[1] - blo[1])
    height = st.get("height") or max(ahi[2], bhi[2])
    y_lo, y_hi = -float(width) / 2, float(width) / 2
    centre = float(st.get("opening_offset", 0.0))
    ow = float(st["opening_width"])
    regions = structure_boxes(st["kind"], depth, y_lo, y_hi, float(height),
                              (centre - ow / 2, centre + ow / 2), st)
    offset = np.asarray(layout.get("offset", [0.0, 0.0, 0.0]), np.float64)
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
    prompt = str(st.get("prompt") or f"a {st['kind'].replace('_', ' ')} connecting two rooms")
    return Composite(scene, regions, st["kind"], prompt, [centre - ow / 2, centre + ow / 2], depth,
                     float(height))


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
                                          "height": composite.height})
