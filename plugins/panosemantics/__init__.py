"""Panorama semantics (doors, windows): specs here (light imports only), implementations in
submodules. The panofloor flow places the windows they label on the floorplan's walls
(flows/panofloor/openings.py)."""

from dataclasses import dataclass
from typing import Optional

from engine.registry import PluginSpec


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
    width: int = 0
    """Working width the panorama is resized to (height = width / 2); 0 = the width the weights
    were trained at. The class scores are upsampled back to the panorama's size."""
    threads: int = 1
    """CPU threads torch uses while this plugin infers (0: torch's setting as it is)."""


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
        name="net", stage="pano_semantics", config=NetSemanticsConfig,
        target="plugins.panosemantics.net.NetSemantics",
        description="gravity-aware U-Net labelling doors and windows, trained by `doorway train semantics`",
        data_files=("weights/net.pt",), path_settings=("weights",),
        test_overrides={"device": "cpu"},
    ),
]
