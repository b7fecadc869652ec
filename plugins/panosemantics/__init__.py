"""Panorama semantics (doors, windows): specs here (light imports only), implementations in
submodules. The panofloor flow places the windows they label on the floorplan's walls
(flows/panofloor/openings.py)."""

from dataclasses import dataclass, field
from typing import Dict, List, Optional

from engine.models import ModelLoadConfig
from engine.ranges import ranged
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
        fixture="plugins.panodepth.layout_fixtures.horizonnet_fixture", path_settings=("path",),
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
