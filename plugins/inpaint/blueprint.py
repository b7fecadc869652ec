"""Blueprint inpainter: turns the transition placeholder boxes into a dressed structure and
renders it into the masked pixels (model-free, 3D consistent, measurable)."""

from __future__ import annotations

import functools
import zlib

import numpy as np

from engine import scene_ops
from engine.artifacts import SEM, SPACE_A, SPACE_B, SPACE_T, Frame, InpaintRequest, Material, Scene
from engine.errors import InputError
from engine.registry import registry
from engine.stages import Inpainter
from plugins.inpaint import BlueprintInpaintConfig

PLACEHOLDER = "placeholder"  # the composite marks T placeholder materials with this params key


def anchor_palette(scene: Scene, semantic: int) -> list[Material]:
    """Materials the anchors use on faces of one semantic class (their 'appearance')."""
    mesh = scene.mesh
    sem = scene_ops.face_labels(mesh, "face_semantic")
    space = scene_ops.face_labels(mesh, "face_space")
    mat = scene_ops.face_labels(mesh, "face_material")
    ids = np.unique(mat[(sem == semantic) & np.isin(space, [SPACE_A, SPACE_B]) & (mat >= 0)])
    return [scene.materials[i] for i in ids if i < len(scene.materials)
            and scene.materials[i].params.get("repeat", 1.0) != 0]


def placeholder_boxes(scene: Scene) -> list[tuple[int, np.ndarray, np.ndarray, bool]]:
    """(material index, lo, hi, is_floor) of every placeholder box in the context scene."""
    mesh = scene.mesh
    mat = scene_ops.face_labels(mesh, "face_material")
    out = []
    for i, m in enumerate(scene.materials):
        if PLACEHOLDER not in m.params:
            continue
        faces = mesh.faces[mat == i]
        if not len(faces):
            continue
        v = np.asarray(mesh.vertices)[np.unique(faces.reshape(-1))]
        lo, hi = v.min(0), v.max(0)
        out.append((i, lo, hi, bool(hi[2] <= 0.01 and hi[2] - lo[2] < 0.3)))
    return out


def pick_material(rng: np.random.Generator, palette: list[Material], kinds: list[str],
                  jitter: float) -> Material:
    """A material in the anchors' style: a kind from theirs or the configured ones, their colours
    jittered, a fresh pattern seed."""
    src = palette[int(rng.integers(len(palette)))] if palette else None
    choices = list(kinds) + ([src.kind] if src is not None else [])
    kind = str(choices[int(rng.integers(len(choices)))])
    base = np.asarray(src.base_color if src is not None else rng.uniform(0.3, 0.8, 3), np.float64)
    accent = np.asarray(src.accent_color if src is not None else rng.uniform(0.2, 0.7, 3), np.float64)
    base = np.clip(base + rng.normal(0, jitter, 3), 0.05, 0.95)
    accent = np.clip(accent + rng.normal(0, jitter, 3), 0.05, 0.95)
    return Material(kind, base.tolist(), accent.tolist(), float(rng.uniform(0.7, 1.4)),
                    int(rng.integers(1 << 30)), {"period": 1.5, "texel": 0.006})


def view_box(view: Frame) -> list[tuple[int, np.ndarray, np.ndarray, bool]]:
    """Without a blueprint in the context, the layout is the masked pixels' own surface: one box
    around their back-projected points (at least 2 cm thick)."""
    from engine.geometry import backproject_depth

    if view.depth is None or view.mask is None or not (view.mask & (view.depth > 0)).any():
        raise InputError("inpainter/blueprint: the context has no transition placeholder boxes and "
                         "the view no depth inside the mask; compose the scene with the transition "
                         "flow's composition step")
    pts, _ = backproject_depth(view.camera.K, np.where(view.mask, view.depth, 0).astype(np.float32),
                               view.pose)
    lo, hi = pts.min(0), pts.max(0)
    grow = np.maximum(0.0, 0.02 - (hi - lo)) / 2
    return [(-1, lo - grow, hi + grow, False)]


def dress_blueprint(context: Scene, rng: np.random.Generator, *, wall_kinds, floor_kinds,
                    jitter: float, trims: bool, offset: np.ndarray | None = None,
                    view: Frame | None = None) -> Scene:
    """A scene of the transition structure alone: each placeholder box becomes a wall or floor
    with a material in the anchors' style (plus baseboards); `offset` moves the walls off the
    blueprint (implausible candidates)."""
    boxes = placeholder_boxes(context) or view_box(view)
    walls = anchor_palette(context, SEM["wall"])
    floors = anchor_palette(context, SEM["floor"])
    wall_mat = pick_material(rng, walls, wall_kinds, jitter)
    floor_mat = pick_material(rng, floors, floor_kinds, jitter)
    trim_mat = Material("painted", [0.85, 0.85, 0.82], seed=7, params={"period": 1.0, "texel": 0.01})
    parts = []
    for _, lo, hi, is_floor in boxes:
        lo, hi = lo.copy(), hi.copy()
        if offset is not None and (not is_floor or offset[2] != 0):
            lo, hi = lo + offset, hi + offset
        mat, sem = (floor_mat, SEM["floor"]) if is_floor else (wall_mat, SEM["wall"])
        parts.append((scene_ops.box_scene(lo, hi, sem, SPACE_T, mat), SPACE_T))
        if trims and not is_floor and lo[2] < 0.01:
            for x_face, sign in ((lo[0], -1.0), (hi[0], 1.0)):
                a = np.array([min(x_face, x_face + sign * 0.015), lo[1], lo[2]])
                b = np.array([max(x_face, x_face + sign * 0.015), hi[1], lo[2] + 0.1])
                parts.append((scene_ops.box_scene(a, b, SEM["wall"], SPACE_T, trim_mat), SPACE_T))
    scene = scene_ops.compose(parts, name="blueprint")
    scene.lighting = context.lighting
    return scene


class BlueprintInpainter(Inpainter):
    """See plugins.inpaint.BlueprintInpaintConfig."""

    Config = BlueprintInpaintConfig

    @functools.cached_property
    def renderer(self):
        """The renderer plugin named in the config, built on first use."""
        return registry().build("renderer", self.config.renderer)

    def is_implausible(self, k: int) -> bool:
        every = int(self.config.implausible_every)
        return every > 0 and (k + 1) % every == 0

    def inpaint(self, request: InpaintRequest) -> list[Frame]:
        c = self.config
        view = request.view
        if request.context is None or request.context.mesh is None:
            raise InputError("inpainter/blueprint needs the composite scene as request.context")
        if view.mask is None:
            raise InputError("inpainter/blueprint: the view has no mask (True = pixels to generate)")
        region_seed = zlib.crc32((request.region or view.name).encode())
        forward = view.pose[:3, 2]
        out = []
        for k in range(max(1, int(request.candidates))):
            rng = np.random.default_rng([int(request.seed), int(c.seed), region_seed, k])
            offset = None
            if self.is_implausible(k):
                # the structure bulges towards the camera (walls) or rises (floor): off-blueprint
                horiz = np.array([-forward[0], -forward[1], 0.0])
                horiz /= max(np.linalg.norm(horiz), 1e-9)
                offset = horiz * c.implausible_offset
                if abs(forward[2]) > 0.9:  # a downward view: the floor rises instead
                    offset = np.array([0.0, 0.0, c.implausible_offset])
            scene = dress_blueprint(request.context, rng, wall_kinds=c.wall_kinds,
                                    floor_kinds=c.floor_kinds, jitter=c.colour_jitter, trims=c.trims,
                                    offset=offset, view=view)
            r = self.renderer.render(scene, view.camera, view.pose)
            M = view.mask
            hit = r.depth > 0
            fill = np.where(hit[..., None], r.image, 0.1).astype(np.float32)
            image = np.where(M[..., None], fill, view.image).astype(np.float32)
            base_depth = view.depth if view.depth is not None else np.zeros(M.shape, np.float32)
            depth = np.where(M, np.where(hit, r.depth, 0.0), base_depth).astype(np.float32)
            tag = "implausible" if offset is not None else "plausible"
            out.append(Frame(image, view.camera, view.pose.copy(), depth=depth, mask=M.copy(),
                             name=f"{request.region or view.name}/blueprint{k}-{tag}"))
        return out
