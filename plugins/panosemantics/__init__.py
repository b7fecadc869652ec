"""Panorama semantics (doors, windows): specs here (light imports only), implementations in
submodules. The panofloor flow places the windows they label on the floorplan's walls
(the `openings` stage, plugins/openings/labelled.py)."""

from dataclasses import dataclass, field
from typing import Any, Optional

from engine.models import ModelLoadConfig, torch_installed
from engine.ranges import plugin_settings, ranged
from engine.registry import PluginSpec, TrainerSpec
from plugins.panosemantics.train_settings import SemanticsTrainConfig


@dataclass
class NoSemanticsConfig:
    """No labels: the floorplan keeps the openings the segmenter found in the density map."""


@dataclass
class OracleSemanticsConfig:
    """The panorama's ground-truth labels (synthetic homes, Structured3D): the ceiling of what a
    learned labeller can give the floorplan."""


@dataclass
class NetSemanticsConfig:
    """The gravity-aware U-Net of the `net` depth plugin with a door / window / other head,
    trained by `doorway train semantics` on the synthetic homes' rendered labels."""

    weights: Optional[str] = None
    """Weights file written by `doorway train semantics` (DIR/semantics.pt); None = the file
    shipped in the package (plugins/panosemantics/weights/net.pt, with its card net.json)."""
    device: str = "auto"
    """auto (cuda when available, else cpu) | cpu | cuda."""
    width: int = ranged(0, "[0, inf)")
    """Working width the panorama is resized to (height = width / 2); 0 = the width the weights
    were trained at. The class scores are upsampled back to the panorama's size."""
    threads: int = ranged(1, "[0, inf)")
    """CPU threads torch uses while this plugin infers (0: torch's setting as it is)."""


@dataclass
class HFSegmentationConfig(ModelLoadConfig):
    """transformers semantic-segmentation models (AutoModelForSemanticSegmentation +
    AutoImageProcessor: SegFormer, UperNet, DPT, BEiT, ... trained on ADE20K, whose classes
    include door, windowpane and floor) run on the panorama's six 90-degree cube faces and
    stitched back. Needs `pip install 'doorway[transformers]'`."""

    model: str = "nvidia/segformer-b0-finetuned-ade-512-512"
    """Local folder (save_pretrained layout: config.json, weights, preprocessor_config.json) or a
    hub id (from the local hub cache unless local_files_only=false)."""
    classes: dict[str, list[str]] = field(default_factory=lambda: {
        "door": ["door"], "window": ["window"], "floor": ["floor"]})
    """Which of the model's labels (config.id2label, matched by these words, case-insensitive,
    within `;`-separated names) become which engine SEM class; the rest is `none`."""
    face_size: int = ranged(0, "[0, inf)")
    """Cube face size in pixels; 0 = panorama height / 2."""


@dataclass
class LayoutJsonSemanticsConfig:
    """Doors and windows predicted by another model (HorizonNet's JSON `wall_features` spans, one
    file per panorama) as labels on the predicted wall (plugins/panosemantics/layout_json.py)."""

    path: str = ""
    """Folder of the prediction files, `<panorama name>.json` each (as pano_depth/layout_json)."""
    floor_z: float = ranged(0.0, "any")
    """World z of the floor plane (metres): camera height = pose z - floor_z."""
    boundary: str = "auto"
    """Wall distance from `floor_boundary`, `corners` or `auto` (as pano_depth/layout_json)."""
    door_top: float = ranged(2.0, "(0, inf)")
    """Metres above the floor a door's labels reach (a typical door; the files give no height)."""
    window_bottom: float = ranged(0.9, "[0, inf)")
    """Metres above the floor a window's labels start (a typical sill)."""
    window_top: float = ranged(2.0, "(0, inf)")
    """Metres above the floor a window's labels end."""
    openings_as: str = "door"
    """`opening` spans (passages without a door leaf) are labelled as doors, or `skip`ped."""


@dataclass
class PhotoOpeningsConfig:
    """Doors and windows read off the photograph along the walls of its predicted room layout
    (plugins/panosemantics/photo_openings.py; pair with pano_depth `layout`)."""

    evidence: dict[str, Any] = field(default_factory=dict)
    """Settings of the `layout` depth plugin whose boundary evidence is read (its defaults)."""
    beyond_strong: float = ranged(0.5, "[0, 1]")
    """A door column has a floor boundary farther than its wall with evidence above this (the
    next room's wall foot, seen through the door)."""
    beyond_factor: float = ranged(1.2, "(1, inf)")
    """'Farther': beyond this multiple of the wall distance."""
    gap_columns: int = ranged(2, "[0, inf)")
    """Holes of up to this many columns (of the layout's columns) in a run are closed."""
    min_door: float = ranged(0.6, "(0, inf)")
    """Metres: narrowest door or passage labelled."""
    max_door: float = ranged(2.5, "(0, inf)")
    """Metres: widest."""
    door_top: float = ranged(2.0, "(0, inf)")
    """Metres above the floor a door's labels reach (a typical door height)."""
    window_bottom: float = ranged(0.9, "[0, inf)")
    """Metres above the floor of the band a window is looked for in (a typical sill)."""
    window_top: float = ranged(2.0, "(0, inf)")
    """Metres above the floor the band ends (a typical window head)."""
    window_contrast: float = ranged(10.0, "[0, inf)")
    """Lab lightness a window pixel is above the panorama's median wall lightness (daylight)."""
    window_fraction: float = ranged(0.5, "[0, 1]")
    """Fraction of the band's pixels in a column that must be that bright."""
    min_window: float = ranged(0.4, "(0, inf)")
    """Metres: narrowest window labelled."""


def photos_labeller() -> str:
    """The photographs' default labeller: `net` when torch is installed, else `layout` (decided
    when the config is composed, so the composed config, and with it the cache key, shows it)."""
    return "net" if torch_installed() else "layout"


def generated_labeller() -> str:
    """The generated homes' default labeller: `net` when torch is installed, else `none`
    (openings from the density map alone; decided as photos_labeller is)."""
    return "net" if torch_installed() else "none"


@dataclass
class BySourceSemanticsConfig:
    """The labeller chosen by what the scene source provides (plugins/panosemantics/
    by_source.py): the panofloor flow's default."""

    generated: str = field(default_factory=generated_labeller)
    """For the panoramas of a generated home (they carry a ground-truth range and the
    renderer's labels: the synthetic homes): the labeller trained on such homes (needs torch;
    without it the default is `none`: openings from the density map alone). Chosen on homes_dev,
    openings F1 0.56 -> 0.84 there (docs/results.md)."""
    generated_settings: dict[str, Any] = plugin_settings("pano_semantics", "generated")
    """Its settings."""
    with_depth: str = "none"
    """For other panoramas that carry a ground-truth range (Structured3D)."""
    with_depth_settings: dict[str, Any] = plugin_settings("pano_semantics", "with_depth")
    """Its settings."""
    photos: str = field(default_factory=photos_labeller)
    """For photographs alone (ZInD, captures): the `net` labeller, its door labels placing doors
    (needs torch; without it the default is `layout`, doors and windows read off the photograph
    along the predicted walls). Chosen on homes_dev (seeds 3100-3107, `layout` depth): window / door F1 0.081 /
    0.303 with `layout`, 0.650 / 0.303 with `net`'s windows and `layout`'s doors (`by_class`),
    0.650 / 0.482 with `net`'s both (docs/panofloor.md)."""
    photos_settings: dict[str, Any] = plugin_settings("pano_semantics", "photos")
    """Its settings."""
    photos_doors: bool = True
    """The photographs' labelled doors place doors (as `openings.doors_from_labels`), whatever
    the labeller itself says (false: as it says; `layout` places its doors either way)."""


@dataclass
class ByClassSemanticsConfig:
    """Door labels from one labeller, window labels from another (by_class.py here)."""

    doors: str = "layout"
    """The labeller whose door labels are kept (and whose doors are placed, if it places them)."""
    doors_settings: dict[str, Any] = plugin_settings("pano_semantics", "doors")
    """Its settings."""
    windows: str = "net"
    """The labeller whose window labels are kept (`net` needs torch)."""
    windows_settings: dict[str, Any] = plugin_settings("pano_semantics", "windows")
    """Its settings."""


SPECS = [
    PluginSpec(
        name="none", stage="pano_semantics", config=NoSemanticsConfig,
        target="plugins.panosemantics.labels.NoSemantics",
        description="no labels: openings come from the density map alone",
    ),
    PluginSpec(
        name="oracle", stage="pano_semantics", config=OracleSemanticsConfig,
        target="plugins.panosemantics.labels.OracleSemantics",
        description="the panorama's ground-truth labels (an upper bound for learned labellers)",
    ),
    PluginSpec(
        name="layout_json", stage="pano_semantics", config=LayoutJsonSemanticsConfig,
        target="plugins.panosemantics.layout_json.LayoutJsonSemantics",
        description="doors and windows from another model's spans (HorizonNet JSON per panorama)",
        fixture="plugins.panodepth.testing.layout_fixtures.horizonnet_fixture", path_settings=("path",),
    ),
    PluginSpec(
        name="by_source", stage="pano_semantics", config=BySourceSemanticsConfig,
        target="plugins.panosemantics.by_source.BySourceSemantics",
        description="picks the labeller by what the source gives: net for generated homes and "
                    "photographs, none with another ground-truth range",
        test_overrides={"photos_settings": {"device": "cpu"}},
    ),
    PluginSpec(
        name="by_class", stage="pano_semantics", config=ByClassSemanticsConfig,
        target="plugins.panosemantics.by_class.ByClassSemantics",
        description="door labels from one labeller, window labels from another (default: doors "
                    "from layout, windows from net)",
        test_overrides={"doors_settings": {"evidence": {"width": 256, "columns": 128}},
                        "windows_settings": {"device": "cpu"}},
    ),
    PluginSpec(
        name="layout", stage="pano_semantics", config=PhotoOpeningsConfig,
        target="plugins.panosemantics.photo_openings.PhotoOpenings",
        description="doors and windows read off the photo along the predicted layout's walls "
                    "(pano_depth=layout), no weights",
        test_overrides={"evidence": {"width": 256, "columns": 128}},
    ),
    PluginSpec(
        name="net", stage="pano_semantics", config=NetSemanticsConfig,
        target="plugins.panosemantics.net.NetSemantics",
        description="gravity-aware U-Net labelling doors and windows, trained by `doorway train semantics`",
        data_files=("weights/net.pt",), path_settings=("weights",),
        test_overrides={"device": "cpu"},
        trainers=(TrainerSpec("semantics", SemanticsTrainConfig, "the door / window labeller on "
                              "the homes' rendered labels", data="homes"),),
    ),
    PluginSpec(
        name="hf_segmentation", stage="pano_semantics", config=HFSegmentationConfig,
        target="plugins.panosemantics.hf_segmentation.HFSegmentationSemantics",
        description="transformers semantic segmentation (SegFormer ADE20K, ...) on cube faces: "
                    "doors, windows, floor",
        test_overrides={"device": "cpu"},
        fixture="plugins.panosemantics.hf_segmentation.write_tiny_model",
        path_settings=("model",),
    ),
]
