"""Panoramic (equirectangular) depth estimators: specs here (light imports only), implementations
in submodules."""

from dataclasses import dataclass, field
from typing import Any, Dict, Optional

from engine.registry import PluginSpec


@dataclass
class OracleConfig:
    """Ground-truth range through an error model that mimics monocular prediction."""

    seed: int = 0
    """Seed of the random parts (per panorama it is combined with the panorama's name)."""
    scale_bias: float = 0.03
    """Global relative scale error: predicted = (1 + scale_bias) * true (monocular scale drift)."""
    scale_jitter: float = 0.02
    """Standard deviation of an extra per-panorama relative scale error."""
    noise: float = 0.01
    """Standard deviation of a smooth relative noise field (low-frequency wobble of the surface)."""
    noise_cells: int = 16
    """Number of noise cells along the panorama height (larger = finer wobble)."""
    edge_blur_px: float = 3.0
    """Gaussian sigma (pixels) of the smoothing applied across depth discontinuities; 0 disables."""
    edge_threshold: float = 0.1
    """Relative range jump between neighbours that counts as a depth edge."""
    max_range: float = 8.0
    """Range beyond which the prediction is missing (set to 0); 0 keeps everything."""


@dataclass
class CubemapConfig:
    """Any pinhole `depth` plugin on the six 90-degree cube faces, stitched back to equirect range."""

    depth: str = "oracle"
    """Name of the pinhole `depth` plugin run on each face (`doorway plugins` lists them)."""
    depth_settings: Dict[str, Any] = field(default_factory=dict)
    """Settings of that plugin (its config fields); on the command line add them with a plus:
    `+pano_depth.depth_settings.scale_bias=1.0`."""
    face_size: int = 0
    """Cube face size in pixels; 0 = panorama height / 2 (about the panorama's resolution)."""


@dataclass
class NetConfig:
    """The project's own gravity-aware depth network (asymmetric k x 1 / 1 x k convolutions,
    circular in longitude), trained by `doorway train depth` on the synthetic homes."""

    weights: Optional[str] = None
    """Weights file written by `doorway train depth` (DIR/net.pt); None = the file shipped in the
    package (plugins/panodepth/weights/net.pt, with its card net.json)."""
    device: str = "auto"
    """auto (cuda when available, else cpu) | cpu | cuda."""
    width: int = 0
    """Working width the panorama is resized to (height = width / 2); 0 = the width the weights
    were trained at. The range is upsampled back to the panorama's size."""
    threads: int = 1
    """CPU threads torch uses while this plugin infers (0: torch's setting as it is). One is the
    fastest for this small network: with two, OpenMP's thread hand-offs cost more than they save
    and, on busy cores, turn tens of milliseconds into seconds (docs/panofloor.md)."""


SPECS = [
    PluginSpec(
        name="oracle", stage="pano_depth", config=OracleConfig,
        target="plugins.panodepth.oracle.OraclePanoramaDepth",
        description="GT range with scale bias, edge blur and missing far regions (monocular-like)",
        test_overrides={"noise_cells": 4},
    ),
    PluginSpec(
        name="cubemap", stage="pano_depth", config=CubemapConfig,
        target="plugins.panodepth.cubemap.CubemapPanoramaDepth",
        description="runs a pinhole depth plugin on 6 cube faces and stitches range to equirect",
        test_overrides={"depth_settings": {"edge_blur_px": 0.0, "noise": 0.0}},
    ),
    PluginSpec(
        name="net", stage="pano_depth", config=NetConfig,
        target="plugins.panodepth.net.NetPanoramaDepth",
        description="small gravity-aware U-Net (asymmetric convs), trained by `doorway train depth`",
        data_files=("weights/net.pt",), path_settings=("weights",),
        test_overrides={"device": "cpu"},
    ),
]
