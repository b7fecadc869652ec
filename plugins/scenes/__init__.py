"""scenes plugins: specs here (light imports only), implementations in submodules.

Built-in suites of `synthetic` configs live in conf/suite/ and are read by flows.scenes.
"""

from dataclasses import dataclass, field
from typing import List, Optional

from engine.registry import PluginSpec


@dataclass
class SequenceCaptureConfig:
    """Hand-held RGB-D sequences rendered with ground truth."""

    count: int = 1
    """Number of sequences (room i % rooms for sequence i)."""
    frames: int = 24
    """Frames per sequence."""
    width: int = 320
    """Image width in pixels."""
    height: int = 240
    """Image height in pixels."""
    hfov: float = 60.0
    """Horizontal field of view in DEGREES."""
    fps: float = 30.0
    """Frame rate (timestamps)."""
    path_length: List[float] = field(default_factory=lambda: [1.0, 2.5])
    """Range of the walked distance per sequence, metres."""


@dataclass
class PanoramaCaptureConfig:
    """Gravity-aligned equirectangular panoramas with range depth and labels."""

    per_room: int = 1
    """Panoramas per room (at least one per room unless 0 = none)."""
    width: int = 1024
    """Panorama width (height = width / 2)."""
    camera_height: List[float] = field(default_factory=lambda: [1.5, 1.7])
    """Range of the camera height above the floor, metres."""
    random_yaw: bool = True
    """Turn each panorama by a random yaw (as real captures are); False keeps x at longitude 0."""
    positions: Optional[List[List[float]]] = None
    """Explicit positions [[x, y] or [x, y, z], ...] (metres) instead of sampled ones."""


@dataclass
class SyntheticConfig:
    """Procedural indoor scene (single room or multi-room home) with ground truth and captures."""

    seed: int = 0
    """Everything (layout, materials, light, captures) follows from this seed."""
    kind: str = "room"
    """room: one room; home: several rooms sharing walls, connected by doors."""
    style: str = "apartment"
    """apartment | office | gallery: materials, furniture and light colour."""
    rooms: int = 4
    """Number of rooms of a home (kind=room always has one)."""
    room_size: List[float] = field(default_factory=lambda: [3.0, 5.5])
    """Side length range of a room as (min, max), metres."""
    height: List[float] = field(default_factory=lambda: [2.6, 3.0])
    """Ceiling height range as (min, max), metres."""
    wall_thickness: float = 0.12
    """Wall thickness, metres."""
    slanted_walls: float = 0.3
    """Probability of a slanted (non-Manhattan) wall per split / per room outline."""
    clutter: int = 6
    """Furniture-like objects tried per room (fewer when the room is full)."""
    windows: int = 1
    """Windows per room on outer walls (where a wall is long enough)."""
    posters: int = 3
    """Posters / paintings per room."""
    door_width: List[float] = field(default_factory=lambda: [0.8, 1.0])
    """Door width range as (min, max), metres."""
    extra_doors: float = 0.25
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
