"""Typed artifacts: the only things that flow between steps.

Every artifact is a dataclass decorated with `@artifact`, made of numpy arrays, plain scalars and
strings, lists/dicts of those, and other artifacts. That restriction is what lets the cache store
them as npz + JSON (never pickles) and lets the DAG check its edges by type. Conventions (units,
frames, pose and panorama formats) are those of `engine.geometry`.

Plugins may define their own artifacts with `@artifact`; the registry key is the class name, so
keep names unique (prefix them with your package when in doubt).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

ARTIFACT_TYPES: dict[str, type] = {}

# Semantic classes (per face, per pixel).
SEMANTIC_CLASSES = ("none", "wall", "floor", "ceiling", "door", "window", "clutter", "transition")
SEM = {name: i for i, name in enumerate(SEMANTIC_CLASSES)}
# Space labels (per face, pixel, voxel).
SPACE_NONE, SPACE_A, SPACE_B, SPACE_T = 0, 1, 2, 3


def artifact(cls):
    """Register a dataclass as an artifact type (serialisable, usable on DAG edges)."""
    cls = dataclass(cls)
    ARTIFACT_TYPES[cls.__name__] = cls
    return cls


@artifact
class ItemFailure:
    """A batch item that failed: what a flow built with `item_failures=True` (engine.dag.Flow)
    carries in its place. The map step where it failed records it; every later per-item step of
    the same batch passes it on without running, so the other items go on and a reduce step (an
    evaluation, an export) lists it as unavailable. Never served from the cache: a rerun retries
    the item."""

    name: str  # the item's name (a home, a file), as the batch's own items are named
    step: str  # the step it failed at
    error: str  # one line: what is wrong and how to fix it


def failure_of(value: Any) -> str:
    """The one-line reason when `value` is a failed item (`ItemFailure`), else ""."""
    return value.error if isinstance(value, ItemFailure) else ""


def succeeded(values: list) -> list:
    """The items of a batch that did not fail."""
    return [v for v in values if not isinstance(v, ItemFailure)]


def contains_failure(value: Any) -> bool:
    """Whether `value` or, for a list, any element of it is a failed item (`failure_of`)."""
    if isinstance(value, (list, tuple)):
        return any(failure_of(v) for v in value)
    return bool(failure_of(value))


# -- cameras and frames ------------------------------------------------------------------------


@artifact
class PinholeCamera:
    """OpenCV pinhole intrinsics; `K` in pixels."""

    K: np.ndarray
    width: int
    height: int

    def scaled(self, factor: float) -> PinholeCamera:
        K = self.K.copy()
        K[:2] *= factor
        return PinholeCamera(K, int(round(self.width * factor)), int(round(self.height * factor)))


@artifact
class Frame:
    """One pinhole view. `image` HxWx3 float32 in [0, 1]; `depth` z-depth metres (0 invalid);
    `semantic` and `space` uint8 labels; `mask` bool, True where the frame must be generated or is
    unknown; `pose` is T_world_cam. Optional fields are None when a producer has nothing for them."""

    image: np.ndarray
    camera: PinholeCamera
    pose: np.ndarray
    depth: np.ndarray | None = None
    normals: np.ndarray | None = None
    semantic: np.ndarray | None = None
    space: np.ndarray | None = None
    mask: np.ndarray | None = None
    name: str = ""
    timestamp: float = 0.0


@artifact
class FrameSequence:
    """An ordered video or capture; poses of generated frames may be unknown (identity + flag)."""

    frames: list[Frame]
    fps: float = 30.0
    poses_known: bool = True
    name: str = ""


@artifact
class Panorama:
    """Gravity-aligned equirectangular view. `image` Hx2Hx3 float32; `depth` is range in metres;
    `pose` is T_world_pano (z up, x at longitude 0)."""

    image: np.ndarray
    pose: np.ndarray
    depth: np.ndarray | None = None
    semantic: np.ndarray | None = None
    space: np.ndarray | None = None
    mask: np.ndarray | None = None
    name: str = ""
    room_id: int = -1


# -- geometry ----------------------------------------------------------------------------------


@artifact
class Mesh:
    """Triangle mesh in world metres with optional per-vertex colour and per-face labels."""

    vertices: np.ndarray  # Nx3 float64
    faces: np.ndarray  # Mx3 int32
    vertex_colors: np.ndarray | None = None  # Nx3 float32 in [0, 1]
    face_semantic: np.ndarray | None = None  # M uint8, SEM codes
    face_room: np.ndarray | None = None  # M int16, -1 outside rooms
    face_space: np.ndarray | None = None  # M uint8, SPACE_* codes
    face_material: np.ndarray | None = None  # M int16 index into Scene.materials


@artifact
class PointCloud:
    points: np.ndarray  # Nx3 float64, world metres
    colors: np.ndarray | None = None  # Nx3 float32 in [0, 1]
    labels: np.ndarray | None = None  # N uint8 (semantic or space, as the producer documents)


@artifact
class TsdfVolume:
    """A truncated signed distance volume (open3d VoxelBlockGrid contents) in world metres."""

    voxel_size: float
    block_resolution: int
    block_keys: np.ndarray  # Bx3 int32 block coordinates
    tsdf: np.ndarray  # B x r x r x r float32
    weight: np.ndarray  # B x r x r x r float32
    color: np.ndarray | None = None  # B x r x r x r x 3 float32
    space: np.ndarray | None = None  # B x r x r x r uint8 space labels


@artifact
class Material:
    """A procedural solid texture: `kind` names the pattern (plaster, wood, tiles, wallpaper,
    poster, ...), evaluated from world coordinates so any geometry can use it."""

    kind: str
    base_color: list[float]
    accent_color: list[float] = field(default_factory=lambda: [0.5, 0.5, 0.5])
    scale: float = 1.0
    seed: int = 0
    params: dict[str, float] = field(default_factory=dict)


@artifact
class Lighting:
    ambient: float = 0.35
    direction: list[float] = field(default_factory=lambda: [0.3, 0.2, -0.9])  # light travel direction
    intensity: float = 0.75
    color: list[float] = field(default_factory=lambda: [1.0, 1.0, 1.0])  # from colour temperature
    point_lights: list[list[float]] = field(default_factory=list)  # [x, y, z, intensity] each


# -- floorplans --------------------------------------------------------------------------------


@artifact
class Room:
    polygon: np.ndarray  # Kx2 float64 metres, counter-clockwise, not closed
    room_id: int = 0
    label: str = "room"


@artifact
class Opening:
    """A door or a window as a two-point segment (metres) on a wall."""

    segment: np.ndarray  # 2x2 float64
    kind: str = "door"  # "door" | "window"
    rooms: list[int] = field(default_factory=list)  # room ids it connects (doors: two)
    height_range: list[float] = field(default_factory=lambda: [0.0, 2.1])  # z bottom, z top


@artifact
class Floorplan:
    rooms: list[Room]
    openings: list[Opening] = field(default_factory=list)
    clutter: list[np.ndarray] = field(default_factory=list)  # Kx2 polygons (metres)
    wall_thickness: float = 0.1


@artifact
class Scene:
    """A renderable scene: a labelled mesh with procedural materials and lighting, or a TSDF."""

    name: str
    mesh: Mesh | None = None
    tsdf: TsdfVolume | None = None
    materials: list[Material] = field(default_factory=list)
    lighting: Lighting = field(default_factory=Lighting)
    floorplan: Floorplan | None = None
    style: str = ""
    seed: int = 0
    views: list[Frame] = field(default_factory=list)
    """Photographs of a captured scene (posed colour with z-depth, in the scene's world) that an
    image-based renderer projects onto the mesh (renderer=captured_views); each view's `space`
    names the part of a composite it shows. Empty for generated scenes."""


@artifact
class SceneData:
    """What a scene source returns: any of a scene, captured frames, panoramas, points, floorplan."""

    name: str
    scene: Scene | None = None
    sequences: list[FrameSequence] = field(default_factory=list)
    panoramas: list[Panorama] = field(default_factory=list)
    points: PointCloud | None = None
    floorplan: Floorplan | None = None
    meta: dict[str, Any] = field(default_factory=dict)


# -- maps, graphs, paths -----------------------------------------------------------------------


@artifact
class DensityMap:
    """Floor-plane point density, normalised to [0, 1]. Pixel (col, row) maps to world
    x = origin[0] + col * scale[0], y = origin[1] + row * scale[1] (metres per pixel per axis:
    the RoomFormer preprocessing normalises each axis independently)."""

    density: np.ndarray  # HxW float32
    origin: list[float]
    scale: list[float]
    name: str = ""

    def to_world(self, cols_rows: np.ndarray) -> np.ndarray:
        p = np.asarray(cols_rows, dtype=np.float64)
        return np.asarray(self.origin) + p * np.asarray(self.scale)

    def to_pixels(self, xy: np.ndarray) -> np.ndarray:
        return (np.asarray(xy, dtype=np.float64) - np.asarray(self.origin)) / np.asarray(self.scale)


@artifact
class GraphNode:
    node_id: int
    position: np.ndarray  # 3, world metres
    room_id: int
    panorama: str = ""


@artifact
class GraphArc:
    source: int
    target: int
    door: int  # index into Floorplan.openings
    path: np.ndarray | None = None  # Kx3 positions along the transition (metres)


@artifact
class NavGraph:
    nodes: list[GraphNode]
    arcs: list[GraphArc]
    floorplan: Floorplan | None = None
    unreachable: list[str] = field(default_factory=list)


@artifact
class CameraPath:
    """Camera poses along a transition (T_world_cam or T_world_pano, as the producer says)."""

    poses: list[np.ndarray]
    cost: dict[str, float] = field(default_factory=dict)


# -- estimation results ------------------------------------------------------------------------


@artifact
class AnchoringProgress:
    """Where one region's Progressive Anchoring stands after a video's passes: what an
    anchoring policy decides the next step from (engine.stages.AnchoringPolicy)."""

    iteration: int  # videos' passes run so far, this one included
    frames: int  # frames of this video, both anchors' own images included
    last_forward: int  # index of the forward passes' last localized frame (0: none)
    last_backward: int  # index of the backward passes' last localized frame (frames - 1: none)
    remaining: int  # frames left between them without a pose
    gap_m: float  # metres between the two passes' last anchors


@artifact
class Localization:
    """A frame localized against an anchor, with the evidence the quality gates judge."""

    pose: np.ndarray | None
    success: bool
    reason: str = ""
    matches: int = 0
    inliers: int = 0
    reprojection_error: float = float("nan")  # mean, pixels
    balance: float = float("nan")  # minority/majority space ratio of inlier matches
    space_counts: dict[str, int] = field(default_factory=dict)


@artifact
class PoseTrack:
    """Poses estimated for a sequence; `registered[i]` False where frame i got none."""

    poses: list[np.ndarray]
    registered: list[bool]
    stats: list[Localization] = field(default_factory=list)
    method: str = ""
    frame: str = "world"  # "world" (aligned to the anchors) or "own" (needs alignment)


@artifact
class Metrics:
    """Named scalar results; a metric that could not be computed is listed in `unavailable`
    with its reason instead of a number."""

    values: dict[str, float] = field(default_factory=dict)
    unavailable: dict[str, str] = field(default_factory=dict)

    def merged(self, other: Metrics, prefix: str = "") -> Metrics:
        values = {**self.values, **{prefix + k: v for k, v in other.values.items()}}
        unavailable = {**self.unavailable, **{prefix + k: v for k, v in other.unavailable.items()}}
        return Metrics(values, unavailable)


@artifact
class FileSet:
    """Files a step wrote into its own output folder (paths relative to it)."""

    files: list[str] = field(default_factory=list)
    root: str = ""


@artifact
class Blob:
    """Escape hatch for small structured values (JSON-able) and named arrays."""

    data: dict[str, Any] = field(default_factory=dict)
    arrays: dict[str, np.ndarray] = field(default_factory=dict)


# -- requests to generative stages -------------------------------------------------------------


@artifact
class InpaintRequest:
    """Fill `view.mask` (True = generate) of `view` (rendered I, D, M with pose and intrinsics).
    `context` is the scene the view was rendered from (composite scene with the transition
    blueprint), for model-free inpainters that build geometry; learned ones ignore it."""

    view: Frame
    prompt: str = ""
    negative_prompt: str = ""
    candidates: int = 1
    seed: int = 0
    context: Scene | None = None
    region: str = ""


@artifact
class VideoRequest:
    """Generate `frames` frames from `start` to `end` (both included). `trajectory` is the prompt's
    camera path (T_world_cam per frame) for generators that follow one; `context` as above."""

    start: Frame
    end: Frame
    frames: int = 25
    prompt: str = ""
    seed: int = 0
    trajectory: list[np.ndarray] = field(default_factory=list)
    context: Scene | None = None
