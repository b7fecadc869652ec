"""Stage contracts: one abstract base class per stage role.

A plugin subclasses the contract of its stage and declares `Config`, a dataclass whose fields are
its settings (a docstring under each field becomes help text). Contracts are ABCs rather than
Protocols because (1) a plugin that forgets a method fails at instantiation with Python naming the
method, (2) the contract suite and the DAG's build-time checks can ask `issubclass(plugin, Stage)`
without instantiating anything, and (3) the base class carries shared behaviour (config handling,
seeding). See docs/architecture.md.
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np

from engine.artifacts import (
    AnchoringProgress,
    CameraPath,
    DensityMap,
    FileSet,
    Floorplan,
    Frame,
    FrameSequence,
    GraphNode,
    InpaintRequest,
    Localization,
    Metrics,
    NavGraph,
    Opening,
    Panorama,
    PinholeCamera,
    PoseTrack,
    Scene,
    SceneData,
    VideoRequest,
)


@dataclasses.dataclass
class NoConfig:
    """This plugin has no settings."""


class Plugin(ABC):  # noqa: B024 - abstract by role: each stage subclass declares its methods
    """Base of every plugin. Built from its config: `Plugin(config)` or `Plugin(**fields)` (which
    is what `hydra.utils.instantiate` calls)."""

    stage: ClassVar[str] = ""
    Config: ClassVar[type] = NoConfig

    def __init__(self, config=None, **fields):
        if config is None:
            config = self.Config(**fields)
        elif fields:
            config = dataclasses.replace(config, **fields)
        self.config = config

    def rng(self, seed: int | None = None) -> np.random.Generator:
        base = getattr(self.config, "seed", 0) if seed is None else seed
        return np.random.default_rng(base)


class SceneSource(Plugin):
    """Loads or generates a scene with whatever captures come with it."""

    stage = "scene_source"

    @abstractmethod
    def load(self) -> SceneData: ...

    def parts(self) -> list[tuple[str, dict]]:
        """The separate homes this configured source holds, as (name, settings overrides) for
        each: the floors of a multi-floor tour, the tours of a dataset folder. [] (the default):
        the source is one home as configured. Parts with the same `path` override (or none) are
        parts of one capture, such as the floors of one tour. The tour's media limit
        (`panofloor.tour.max_homes`) counts each capture once. Cheap (no images read) and never
        raises: what `load` would refuse is left to it."""
        return []


class CaptureBuilder(Plugin):
    """Turns what a scene source gave (RGB-D frames, images with dense depth, a mesh) into a
    renderable indoor scene in Doorway's world: metres, z up, the floor at z = 0. Returns the
    SceneData with `scene` (a mesh) set and its frames, panoramas and points moved into that
    world; meta['capture'] records how (T_world_capture as a 4x4 similarity, the up estimate,
    the floor, the scale and where each came from)."""

    stage = "capture"

    @abstractmethod
    def build(self, data: SceneData) -> SceneData: ...


class Renderer(Plugin):
    """Renders a scene (mesh or TSDF). Pinhole depth is z-depth; panorama depth is range."""

    stage = "renderer"

    @abstractmethod
    def render(self, scene: Scene, camera: PinholeCamera, pose: np.ndarray) -> Frame: ...

    @abstractmethod
    def render_panorama(self, scene: Scene, width: int, pose: np.ndarray) -> Panorama: ...


class Inpainter(Plugin):
    """Fills the masked region of a view; returns `request.candidates` candidates (seeded)."""

    stage = "inpainter"

    @abstractmethod
    def inpaint(self, request: InpaintRequest) -> list[Frame]: ...


class DepthEstimator(Plugin):
    """Monocular metric depth for a pinhole frame (z-depth, metres, HxW float32)."""

    stage = "depth"

    @abstractmethod
    def estimate(self, frame: Frame) -> np.ndarray: ...


class PanoramaDepthEstimator(Plugin):
    """Monocular metric range for an equirectangular panorama (metres, HxW float32)."""

    stage = "pano_depth"

    @abstractmethod
    def estimate(self, panorama: Panorama) -> np.ndarray: ...

    def estimate_for_map(self, panorama: Panorama) -> tuple[np.ndarray, np.ndarray | None]:
        """(the range of `estimate`, HxW bool of the pixels the floor-plane density map should
        leave out, or None). A plugin that knows a pixel shows another room through an opening,
        at a range it guessed, can say so; the depth metrics still score every pixel. Default:
        nothing left out."""
        return self.estimate(panorama), None

    def estimate_with_outline(self, panorama: Panorama) -> tuple[np.ndarray, np.ndarray | None,
                                                                  np.ndarray | None]:
        """`estimate_for_map` plus the outline of the room the panorama stands in (Kx2 metres,
        top-down x, y in the panorama's frame), from a plugin that estimates a room layout; None
        (the default) when it has none."""
        return (*self.estimate_for_map(panorama), None)

    def estimate_home(self, panoramas: list[Panorama]) -> list[tuple]:
        """`estimate_with_outline` of each of one home's co-registered panoramas; a plugin that
        reasons across the views (their evidence meets in the world frame) overrides this.
        Default: one panorama at a time."""
        return [self.estimate_with_outline(p) for p in panoramas]


class PanoramaSemantics(Plugin):
    """Per-pixel semantic labels of an equirectangular panorama: HxW uint8 codes of
    engine.artifacts.SEM (a plugin labels the classes it knows, the rest `none`), or None when
    the plugin gives no labels (then the flow keeps what the density map alone shows)."""

    stage = "pano_semantics"

    @abstractmethod
    def labels(self, panorama: Panorama) -> np.ndarray | None: ...

    def places_doors_for(self, panorama: Panorama) -> bool:
        """Whether this labeller's door labels place doors (not only confirm the segmenter's):
        the flow then places doors from them as with `openings.doors_from_labels`.
        Default: no."""
        return False

    def labels_with_range(self, panorama: Panorama, range_map: np.ndarray) -> np.ndarray | None:
        """`labels`, for a labeller that also reads the panorama's predicted range (HxW metres,
        0 where the depth stage left a pixel out of the map): openings along the predicted
        walls. Default: the image alone."""
        return self.labels(panorama)


class VideoGenerator(Plugin):
    """Generates the frames between two keyframes (both ends included)."""

    stage = "video"

    @abstractmethod
    def generate(self, request: VideoRequest) -> FrameSequence: ...


class FrameLocalizer(Plugin):
    """Estimates the pose of `query` (image only) against `anchor` (image, depth, pose, labels)."""

    stage = "localizer"

    @abstractmethod
    def localize(self, query: Frame, anchor: Frame) -> Localization: ...

    def derived_anchor(self, source: Frame, anchor: Frame) -> None:
        """Told that `anchor` was made from `source` (a frame it localized, blended at the
        estimated pose) and may serve as an anchor next: a localizer may carry what it computed
        on `source` over to `anchor` instead of computing it again. Default: nothing."""


class AnchoringPolicy(Plugin):
    """The decisions of Progressive Anchoring (TranSpace Sec. 5.2): the passes over each
    generated video and the step after them. The flow generates, localizes and blends; a pass
    stops at its first frame that fails the localizer's gates."""

    stage = "anchoring_policy"

    @abstractmethod
    def passes(self, frames: int) -> list[tuple[list[int], str]]:
        """The passes over one video of `frames` frames (0 and frames - 1 are the keyframes'
        own images): (frame indices in the order they are localized, "forward" from the front
        anchor | "backward" from the rear one). Each index in at most one pass; the passes of
        one video run concurrently."""

    @abstractmethod
    def next_step(self, progress: AnchoringProgress) -> str:
        """After a video's passes: "done"; "close" (localize the middle frame against both
        anchors, then the two last segments); or "densify" (a new video between the last
        anchors, until the flow's `anchoring.max_iterations`)."""


class SequencePoseEstimator(Plugin):
    """Estimates poses for a whole sequence whose first and last frames are known keyframes."""

    stage = "pose_estimator"

    @abstractmethod
    def estimate(self, sequence: FrameSequence, start: Frame, end: Frame) -> PoseTrack: ...


class Reconstructor(Plugin):
    """Fuses posed RGB-D frames into a renderable scene."""

    stage = "reconstructor"

    @abstractmethod
    def reconstruct(self, frames: list[Frame], base: Scene | None = None) -> Scene: ...


class DensityMapper(Plugin):
    """Top-down point-density maps of one home from its panoramas' range and poses (PanoFloor
    Sec. 4.2): what the floorplan is read from."""

    stage = "density_map"

    @abstractmethod
    def maps(self, ranges: list[np.ndarray], poses: list[np.ndarray],
             name: str = "") -> tuple[DensityMap, DensityMap]:
        """(full map, below-horizon clutter map) on one shared grid, both in [0, 1]; `ranges`
        are HxW metres per panorama (0 invalid), `poses` their 4x4 T_world_pano. An empty or
        degenerate map raises InputError naming the home (`name`)."""

    @abstractmethod
    def on_grid(self, ranges: list[np.ndarray], poses: list[np.ndarray], grid: DensityMap) -> np.ndarray:
        """The full map of other ranges (the exact ones: a denoiser's target) counted on
        `grid`'s pixels (its origin and metres per pixel), same shape, in [0, 1]."""


class DensityDenoiser(Plugin):
    stage = "denoiser"

    @abstractmethod
    def denoise(self, density: DensityMap) -> DensityMap: ...


class FloorplanSegmenter(Plugin):
    """Rooms (polygons) and openings (two-point segments typed door/window), in metres."""

    stage = "segmenter"

    @abstractmethod
    def segment(self, density: DensityMap) -> Floorplan: ...

    def segment_outlines(self, density: DensityMap, outlines: list, cameras: np.ndarray) -> Floorplan:
        """Rooms and openings when the depth stage also outlined each panorama's room: `outlines`
        per panorama a Kx2 polygon in world metres (None where it gave none), `cameras` Nx2 world
        xy of the panoramas. Default: the map alone."""
        return self.segment(density)


class OpeningsPlacer(Plugin):
    """Doors and windows of a home's floorplan from its labelled panoramas: `labels` per panorama
    (HxW SEM codes), each panorama's range as the density map placed it and its pose; returns the
    floorplan with its openings replaced (rooms unchanged). `place_doors`: the labeller's door
    labels place doors (PanoramaSemantics.places_doors_for)."""

    stage = "openings"

    @abstractmethod
    def place(self, floorplan: Floorplan, labels: list[np.ndarray], ranges: list[np.ndarray],
              poses: list[np.ndarray], place_doors: bool = False) -> Floorplan: ...


class GraphBuilder(Plugin):
    """The navigation graph of a home (PanoFloor Sec. 5.1): a node per capture position (in that
    order, ids 0..N-1) on the floorplan, arcs both ways between the nodes a visitor walks between
    (GraphArc.door: the floorplan opening passed, -1 for none), and in `unreachable` one line per
    thing left out or linked without the floorplan's support."""

    stage = "graph_builder"

    @abstractmethod
    def build(self, floorplan: Floorplan, positions: list[np.ndarray], names: list[str]) -> NavGraph: ...


class PathPlanner(Plugin):
    """Camera path from one capture node through a door to another. For an arc through no
    door (inside one room, or a bridge between parts of the tour) the flow hands a waypoint
    instead: an Opening of kind "waypoint" across the way, which cuts no gap in any wall."""

    stage = "path_planner"

    @abstractmethod
    def plan(
        self, source: GraphNode, target: GraphNode, door: Opening, floorplan: Floorplan,
        context: dict[str, np.ndarray],
    ) -> CameraPath: ...


class ViewSynthesizer(Plugin):
    """Synthesises a panorama at `pose` from a source panorama with range depth; `mask` of the
    result is True at disoccluded (never written) pixels."""

    stage = "view_synth"

    @abstractmethod
    def synthesize(self, source: Panorama, pose: np.ndarray) -> Panorama: ...

    def synthesize_blend(self, sources: list[Panorama], weights: list[float], pose: np.ndarray) -> np.ndarray:
        """HxWx3 image at `pose` from several sources: per pixel the weighted mean of the sources
        that see it (a source's hole keeps 1/1000 of its weight, so a pixel none sees takes
        their filled values). Default: `synthesize` each and blend; a plugin that fills holes
        may fill only what no source sees, once."""
        views = [self.synthesize(s, pose) for s in sources]
        acc, total = 0.0, 0.0
        for v, w in zip(views, weights, strict=True):
            wv = float(w) * (1.0 - 0.999 * (v.mask if v.mask is not None else 0))
            wv = np.asarray(wv, np.float32)[..., None]
            acc, total = acc + wv * v.image, total + wv
        return (acc / np.maximum(total, 1e-6)).astype(np.float32)


class Upsampler(Plugin):
    stage = "upsampler"

    @abstractmethod
    def upsample(self, image: np.ndarray, factor: int) -> np.ndarray: ...


class Exporter(Plugin):
    """Writes a navigation graph with its media into a folder; returns the files written."""

    stage = "exporter"

    @abstractmethod
    def export(self, graph: NavGraph, media: dict[str, str], out_dir: str) -> FileSet: ...


class Metric(Plugin):
    """Compares a prediction with a reference; unavailable metrics say why instead of a number."""

    stage = "metric"

    @abstractmethod
    def compute(self, prediction, reference, mask: np.ndarray | None = None) -> Metrics: ...

    def example_inputs(self) -> tuple:
        """(prediction, reference, mask) that `compute` accepts: the contract suite feeds them."""
        raise NotImplementedError(f"{type(self).__name__} must define example_inputs()")


STAGES: dict[str, type[Plugin]] = {
    cls.stage: cls
    for cls in (
        SceneSource, CaptureBuilder, Renderer, Inpainter, DepthEstimator, PanoramaDepthEstimator, PanoramaSemantics,
        VideoGenerator,
        FrameLocalizer, AnchoringPolicy, SequencePoseEstimator, Reconstructor, DensityMapper, DensityDenoiser,
        FloorplanSegmenter,
        OpeningsPlacer, GraphBuilder, PathPlanner, ViewSynthesizer, Upsampler, Exporter, Metric,
    )
}


# -- training --------------------------------------------------------------------------------------
# A plugin that trains its own model is also `Trainable`: its PluginSpec declares each trainer
# (engine.registry.TrainerSpec: name, settings dataclass, the kind of data it needs) and
# `doorway train NAME` (flows/train) composes those settings from conf/train/NAME.yaml and the
# command line, loads the data and calls `train`. The plugin owns its model, losses and weights
# format; the flow owns the data (a plugin never imports a flow).


@dataclasses.dataclass
class TrainReport:
    """What one training run wrote and measured."""

    files: dict[str, str]
    """Role -> path of each file written, e.g. {"weights": ".../net.pt", "card": ".../net.json"}."""
    metrics: dict[str, float] = dataclasses.field(default_factory=dict)
    """Validation figures (flat name -> number); a sweep's objective is one of them."""


class TrainData(ABC):  # noqa: B024 - abstract by role: each data kind subclasses it
    """What a training flow hands `Trainable.train`: the data, loaded by the flow, and how the run
    was asked for. Each subclass is one kind of data (`kind`), which a TrainerSpec names."""

    kind: ClassVar[str] = ""

    def __init__(self, trainer: str = "", command: str = "", overrides: list[str] | None = None,
                 log=None):
        self.trainer = trainer
        """The trainer's name (`doorway train NAME`)."""
        self.command = command
        """The command line of this run, for the weights card."""
        self.overrides = list(overrides or [])
        """This run's `key=value` overrides of conf/train/NAME.yaml: with the same code they
        reproduce its weights."""
        self._log = log

    def log(self, msg: str) -> None:
        """One progress line (the flow decides where it goes)."""
        if self._log is not None:
            self._log(msg)

    def describe(self) -> dict:
        """The data's part of a weights card's `data` section (which homes...), plain values."""
        return {}

    def settings(self) -> dict:
        """The data's own settings (its part of the composed config), plain values."""
        return {}

    def command_with(self, **settings) -> str:
        """This run's command with `settings` set instead (None: left out), e.g. the command that
        repeats a time-limited run by the step counts it reached."""
        import shlex

        keep = [o for o in self.overrides if o.split("=", 1)[0].lstrip("+~") not in settings]
        set_ = [f"{k}={v}" for k, v in settings.items() if v is not None]
        return shlex.join(["doorway", "train", self.trainer, *keep, *set_])


class HomesTrainData(TrainData):
    """Homes of panoramas with ground truth (range, per-pixel labels, the floorplan), e.g. the
    synthetic homes of a scene suite (flows/train/data.py)."""

    kind = "homes"

    @abstractmethod
    def homes(self, split: str) -> list[SceneData]:
        """The homes to train on (`split` "train") or to validate on ("val"; [] for none)."""

    @abstractmethod
    def random_panoramas(self, home: SceneData, per_room: int, width: int,
                         rng: np.random.Generator) -> list[Panorama]:
        """`per_room` panoramas (with range and labels) rendered at random free poses in every
        ground-truth room of `home`, `width` pixels wide, drawn from `rng`."""

    @abstractmethod
    def metric(self, name: str) -> Metric:
        """The metric plugin `name` (e.g. "depth"), as the flows score with it."""

    @abstractmethod
    def room_distances(self, home: SceneData, pose: np.ndarray, width: int) -> np.ndarray | None:
        """Metres from a camera at `pose` to the outline of the ground-truth room it stands in,
        along the horizontal ray of each of `width` columns (None when it stands in no room)."""

    def home_name(self, home: SceneData) -> str:
        """The home's name as its scene suite gives it."""
        return str(home.meta.get("home", home.name))


@dataclasses.dataclass
class DensityPairs:
    """Pixel-aligned (noisy, ground-truth) density maps: N x S x S float32 each, and per pair a
    dict saying where it came from ({"home", "depth", ...})."""

    noisy: np.ndarray
    gt: np.ndarray
    info: list[dict]
    val_noisy: np.ndarray
    val_gt: np.ndarray
    val_info: list[dict]
    params: dict
    """The density-map settings the maps were made with."""


class DensityPairsTrainData(TrainData):
    """(noisy, GT) density-map pairs for a density denoiser (flows/train/density.py)."""

    kind = "density_pairs"

    @abstractmethod
    def pairs(self, rng: np.random.Generator) -> DensityPairs:
        """The training and validation pairs; random choices (error models, poses) from `rng`."""


class Trainable(ABC):
    """Mixin of a plugin class that trains its own model(s): `train(cfg, data)` for each trainer
    its PluginSpec declares, `cfg` an instance of that TrainerSpec's settings dataclass and `data`
    the kind of TrainData it names."""

    @classmethod
    @abstractmethod
    def train(cls, cfg, data: TrainData) -> TrainReport: ...
