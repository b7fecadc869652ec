"""Metric plugins: specs here (light imports only), implementations in submodules.

Exact definitions: docs/metrics.md."""

from dataclasses import dataclass
from typing import Optional

from engine.registry import PluginSpec


@dataclass
class PsnrConfig:
    data_range: float = 1.0
    """Peak value of the images (1.0 for float images in [0, 1])."""


@dataclass
class SsimConfig:
    data_range: float = 1.0
    """Peak value of the images (1.0 for float images in [0, 1])."""
    gaussian_weights: bool = True
    """Gaussian window (sigma 1.5, 11 px, as Wang et al. 2004); False: 7x7 uniform window."""


@dataclass
class LpipsConfig:
    backbone_path: Optional[str] = None
    """Local AlexNet weights file (torchvision layout, e.g. alexnet-owt-7be5be79.pth, or an LPIPS
    state dict). Unset: the metric is reported unavailable (it is never computed with random
    weights)."""
    heads_path: Optional[str] = None
    """Local LPIPS linear-head weights (the `lpips` wheel's weights/v0.1/alex.pth). Not needed
    when the backbone file also holds lin0..lin4."""


@dataclass
class DepthConfig:
    min_depth: float = 0.01
    """Lower clamp (metres) for prediction and ground truth."""
    max_depth: float = 10.0
    """Upper clamp (metres) for prediction and ground truth (dmax)."""


@dataclass
class PoseConfig:
    min_frames_sim3: int = 3
    """Fewest registered frames for the ATE alignments (Umeyama needs 3 non-collinear centres)."""


SPECS = [
    PluginSpec("psnr", "metric", PsnrConfig, "plugins.metrics.image.Psnr",
               "PSNR (dB) inside a mask; images float RGB, Frame or Panorama"),
    PluginSpec("ssim", "metric", SsimConfig, "plugins.metrics.image.Ssim",
               "SSIM inside a mask (mean of the SSIM map over masked pixels)"),
    PluginSpec("lpips", "metric", LpipsConfig, "plugins.metrics.lpips.Lpips",
               "LPIPS (AlexNet) from local weight files only; unavailable without them"),
    PluginSpec("depth", "metric", DepthConfig, "plugins.metrics.depth.DepthErrors",
               "Depth MAE, RMSE, delta1 over valid ground truth inside a mask (clamped)"),
    PluginSpec("pose", "metric", PoseConfig, "plugins.metrics.pose.PoseErrors",
               "Per-frame rotation (deg) / translation (m) errors, ATE after SE(3) and Sim(3) "
               "Umeyama alignment"),
    PluginSpec("end_gap", "metric", PoseConfig, "plugins.metrics.pose.EndGap",
               "End-Gap: pose error of the last frame against the known far keyframe"),
]
