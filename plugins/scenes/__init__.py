"""scenes plugins: specs here (light imports only), implementations in submodules.

Built-in suites of `synthetic` configs live in conf/suite/ and are read by flows.scenes.
"""

from dataclasses import dataclass, field
from typing import Optional

from engine.ranges import ranged
from engine.registry import PluginSpec


@dataclass
class SequenceCaptureConfig:
    """Hand-held RGB-D sequences rendered with ground truth."""

    count: int = ranged(1, "[0, inf)")
    """Number of sequences (room i % rooms for sequence i)."""
    frames: int = ranged(24, "[1, inf)")
    """Frames per sequence."""
    width: int = ranged(320, "[1, inf)")
    """Image width in pixels."""
    height: int = ranged(240, "[1, inf)")
    """Image height in pixels."""
    hfov: float = ranged(60.0, "(0, 180)")
    """Horizontal field of view in DEGREES."""
    fps: float = ranged(30.0, "(0, inf)")
    """Frame rate (timestamps)."""
    path_length: list[float] = ranged([1.0, 2.5], "[0, inf)")
    """Range of the walked distance per sequence, metres."""


@dataclass
class PanoramaCaptureConfig:
    """Gravity-aligned equirectangular panoramas with range depth and labels."""

    per_room: int = ranged(1, "[0, inf)")
    """Panoramas per room (at least one per room unless 0 = none)."""
    width: int = ranged(1024, "[2, inf)")
    """Panorama width (height = width / 2)."""
    camera_height: list[float] = ranged([1.5, 1.7], "(0, inf)")
    """Range of the camera height above the floor, metres."""
    random_yaw: bool = True
    """Turn each panorama by a random yaw (as real captures are); False keeps x at longitude 0."""
    positions: Optional[list[list[float]]] = ranged(None, "any")
    """Explicit positions [[x, y] or [x, y, z], ...] (metres) instead of sampled ones."""


@dataclass
class SyntheticConfig:
    """Procedural indoor scene (single room or multi-room home) with ground truth and captures."""

    seed: int = ranged(0, "[0, inf)")
    """Everything (layout, materials, light, captures) follows from this seed."""
    kind: str = "room"
    """room: one room; home: several rooms sharing walls, connected by doors."""
    style: str = "apartment"
    """apartment | office | gallery: materials, furniture and light colour."""
    rooms: int = ranged(4, "[1, inf)")
    """Number of rooms of a home (kind=room always has one)."""
    room_size: list[float] = ranged([3.0, 5.5], "(0, inf)")
    """Side length range of a room as (min, max), metres."""
    height: list[float] = ranged([2.6, 3.0], "(0, inf)")
    """Ceiling height range as (min, max), metres."""
    wall_thickness: float = ranged(0.12, "(0, inf)")
    """Wall thickness, metres."""
    slanted_walls: float = ranged(0.3, "[0, 1]")
    """Probability of a slanted (non-Manhattan) wall per split / per room outline."""
    clutter: int = ranged(6, "[0, inf)")
    """Furniture-like objects tried per room (fewer when the room is full)."""
    windows: int = ranged(1, "[0, inf)")
    """Windows per room on outer walls (where a wall is long enough)."""
    posters: int = ranged(3, "[0, inf)")
    """Posters / paintings per room."""
    door_width: list[float] = ranged([0.8, 1.0], "(0, inf)")
    """Door width range as (min, max), metres."""
    extra_doors: float = ranged(0.25, "[0, 1]")
    """Probability of a door on each remaining shared wall beyond a spanning tree."""
    sequences: SequenceCaptureConfig = field(default_factory=SequenceCaptureConfig)
    """Hand-held sequence capture (count 0: none)."""
    panoramas: PanoramaCaptureConfig = field(default_factory=PanoramaCaptureConfig)
    """Panorama capture (per_room 0: none)."""
    renderer: str = "raycast"
    """Renderer plugin used for the captures."""
    name: str = ""
    """Scene name (default synthetic-KIND-STYLE-SEED)."""

    def __post_init__(self):
        # built from a plain dict (Hydra instantiate, YAML suites): nested sections too
        if isinstance(self.sequences, dict):
            self.sequences = SequenceCaptureConfig(**self.sequences)
        if isinstance(self.panoramas, dict):
            self.panoramas = PanoramaCaptureConfig(**self.panoramas)


SPECS: list = [
    PluginSpec(
        name="synthetic",
        stage="scene_source",
        config=SyntheticConfig,
        target="plugins.scenes.synthetic.SyntheticScene",
        description="procedural rooms/homes with textures, light, clutter, GT and captures",
        test_overrides={"clutter": 2, "posters": 1,
                        "sequences": {"count": 1, "frames": 3, "width": 64, "height": 48},
                        "panoramas": {"per_room": 1, "width": 64}},
    ),
]
