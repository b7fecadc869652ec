"""Schema of the panofloor flow's own settings (`panofloor.*` in conf/flow/panofloor.yaml).

These dataclasses give each key its type, valid range, default and meaning; engine.config_check
checks a run's config against them before any step runs (`flow.settings:
flows.panofloor.settings.SECTIONS`), and the steps read their sections through
engine.settings.as_settings (attributes, never a second default).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional

from engine.ranges import ranged


@dataclass
class HomesSettings:
    """`panofloor.homes`: which homes the batch holds."""

    suite: Optional[str] = None
    """A scene suite (conf/suite/NAME.yaml), e.g. homes."""
    split: str = "test"
    """The suite's split: train | val | test | all."""
    seeds: list[int] = ranged([], "any")
    """Extra homes, one per value: scene_source.<key>=<value> (the scene source checks it)."""
    key: str = "seed"
    """The scene-source setting each of `seeds` is given to."""
    overrides: list[Any] = field(default_factory=list)
    """Extra homes as explicit scene-source overrides."""
    limit: Optional[int] = ranged(None, "[1, inf)")
    """Keep the first N homes (null: all)."""
    set: Optional[dict[str, Any]] = field(default_factory=dict)
    """Merged into every home's scene-source config (null: nothing)."""


@dataclass
class HomesBatch(HomesSettings):
    """What the `homes` step reads: its section plus what flows.panofloor.homes_params derives
    from it (so the step's cache key covers the files they name)."""

    suite_doc: Optional[dict[str, Any]] = None
    """The suite's document (a key only: an edited suite file recomputes the batch)."""
    parts: list[Any] = field(default_factory=list)
    """[name, scene-source overrides] of each part the source holds (SceneSource.parts), used
    when no home is listed."""
    home_files: dict[str, Any] = field(default_factory=dict)
    """Fingerprint of the files each home's overrides point the source at (a key only)."""


@dataclass
class InputSettings:
    """`panofloor.input`: checks of each home's capture."""

    inside_tolerance: float = ranged(0.3, "[0, inf)")
    """Metres a camera may lie outside every ground-truth room before the home is an error."""
    per_room: Optional[int] = ranged(None, "[1, inf)")
    """Keep the first N panoramas of each room (primary first; null: all)."""


@dataclass
class DensitySettings:
    """`panofloor.density`: which range the full map counts (the map itself: the `density_map`
    stage, `density_map.size`, ...)."""

    source: str = "predicted"
    """predicted | exact (the full map from the ground-truth range, on the predicted map's grid)."""
    exact_drop_beyond: float = ranged(0.0, "[0, inf)")
    """With source=exact: drop what lies beyond the true walls, as a fraction (0: keep all)."""


@dataclass
class ClutterSettings:
    """`panofloor.clutter`: the clutter polygons the paths avoid."""

    threshold: float = ranged(0.1, "[0, 1]")
    """Occurrence threshold on the below-horizon map (the seed's 10 %)."""
    wall_margin: float = ranged(0.15, "[0, inf)")
    """Metres along room outlines that are wall, not clutter."""
    min_area: float = ranged(0.1, "[0, inf)")
    """Square metres, smallest clutter polygon."""
    capture_radius: float = ranged(0.3, "[0, inf)")
    """Metres around every capture position that are never clutter (the camera stood there)."""


@dataclass
class StereoSettings:
    """`panofloor.tour.stereo`: MCOP stereo panoramas."""

    head_radius: float = ranged(0.10, "[0, inf)")
    """Metres from the head's centre to the eyes' circle."""
    ipd: float = ranged(0.065, "(0, inf)")
    """Metres between the eyes."""
    slice_deg: float = ranged(56.0, "(0, 360]")
    """Degrees of longitude each eye view's slice covers."""
    blend_deg: float = ranged(6.0, "[0, 360]")
    """Degrees over which neighbouring slices are cross-faded (0: hard seams)."""
    width: Optional[int] = ranged(512, "[2, inf)")
    """Stereo pairs at most this wide (wider captures are downscaled; null: as captured)."""
    mono_width: Optional[int] = ranged(2048, "[2, inf)")
    """Mono panoramas (the photo turned world-aligned) at most this wide (null: as captured)."""
    quality: int = ranged(90, "[0, 100]")
    """JPEG quality."""
    max_homes: Optional[int] = ranged(1, "[0, inf)")
    """Stereo for the first N homes, the floors of one tour counting as one (null: all)."""


@dataclass
class VideoSettings:
    """`panofloor.tour.video`: the transition videos between nodes."""

    fps: float = ranged(30, "(0, inf)")
    """Frame rate."""
    speed: float = ranged(1.5, "(0, inf)")
    """Metres per second along the path (frames = length / speed * fps)."""
    width: int = ranged(1024, "[2, inf)")
    """Output width in pixels, a multiple of 4 (wider than the synthesis: the upsampler fills it)."""
    synth_width: Optional[int] = ranged(512, "[2, inf)")
    """Frames synthesised at most this wide (wider captures are downscaled first; null: as captured)."""
    crf: int = ranged(23, "[0, 51]")
    """libx264 quality (0 lossless, 51 worst)."""
    max_homes: Optional[int] = ranged(1, "[0, inf)")
    """Videos for the first N homes, the floors of one tour counting as one (null: all)."""


@dataclass
class TourEvalSettings:
    """`panofloor.tour.eval`: the view-synthesis scores."""

    views: int = ranged(3, "[1, inf)")
    """Target views per node and distance band."""
    margin: float = ranged(0.3, "[0, inf)")
    """Metres the targets keep from the room outline."""
    max_homes: Optional[int] = ranged(1, "[0, inf)")
    """Scores for the first N homes, the floors of one tour counting as one (null: all)."""


@dataclass
class TourSettings:
    """`panofloor.tour`: part 2, the explorable tour."""

    enabled: bool = True
    """False: part 1 only."""
    floorplan: str = "predicted"
    """Graph on the predicted floorplan | reference (ground truth)."""
    reverse: bool = True
    """Plan each node pair once; the way back is the same path reversed."""
    max_homes: Optional[int] = ranged(1, "[0, inf)")
    """Stereo, videos and view-synthesis scores for the first N homes (null: all). The floors of
    one tour count as one home, so a multi-floor tour gets media on every floor."""
    stereo: StereoSettings = field(default_factory=StereoSettings)
    """MCOP stereo panoramas."""
    video: VideoSettings = field(default_factory=VideoSettings)
    """Transition videos."""
    eval: TourEvalSettings = field(default_factory=TourEvalSettings)
    """View-synthesis scores."""


@dataclass
class PanofloorSettings:
    """`panofloor`: the flow's own settings."""

    homes: HomesSettings = field(default_factory=HomesSettings)
    """Which homes the batch holds."""
    input: InputSettings = field(default_factory=InputSettings)
    """Checks of each home's capture."""
    density: DensitySettings = field(default_factory=DensitySettings)
    """The density map."""
    clutter: ClutterSettings = field(default_factory=ClutterSettings)
    """Clutter polygons."""
    tour: TourSettings = field(default_factory=TourSettings)
    """The tour (part 2)."""


SECTIONS = {"panofloor": PanofloorSettings}
"""Top-level section -> its schema."""
