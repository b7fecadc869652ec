"""Metric plugins: specs here (light imports only), implementations in submodules.

Exact definitions: docs/metrics.md."""

from dataclasses import dataclass
from typing import Optional

from engine.ranges import ranged
from engine.registry import PluginSpec


@dataclass
class PsnrConfig:
    data_range: float = ranged(1.0, "(0, inf)")
    """Peak value of the images (1.0 for float images in [0, 1])."""


@dataclass
class SsimConfig:
    data_range: float = ranged(1.0, "(0, inf)")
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
    min_depth: float = ranged(0.01, "(0, inf)")
    """Lower clamp (metres) for prediction and ground truth."""
    max_depth: float = ranged(10.0, "(0, inf)")
    """Upper clamp (metres) for prediction and ground truth (dmax)."""


@dataclass
class PoseConfig:
    min_frames_sim3: int = ranged(3, "[3, inf)")
    """Fewest registered frames for the ATE alignments (Umeyama needs 3 non-collinear centres)."""


@dataclass
class EpipolarConfig:
    epipolar_px: float = ranged(1.0, "(0, inf)")
    """Sampson-distance threshold (pixels) for a match to satisfy the epipolar constraint. 1 px:
    the seed's own reprojection gate, about 2-3 sigma of SIFT keypoint noise at 320x240, while a
    1 degree pose error already moves points by ~4 px there."""
    ratio: float = ranged(0.75, "(0, 1]")
    """Lowe's ratio test for the brute-force L2 kNN (k = 2) matches."""
    max_features: int = ranged(2000, "[0, inf)")
    """SIFT features kept per image (strongest first; 0 = all)."""
    contrast_threshold: float = ranged(0.01, "[0, inf)")
    """SIFT contrast threshold (lower than OpenCV's 0.04: generated content is smooth)."""
    depth_edge: float = ranged(0.05, "(0, inf)")
    """Relative depth spread among a keypoint's four neighbouring pixels above which it sits on a
    depth edge: such keyframe pixels are not scored (no reliable 3D point)."""
    min_baseline_m: float = ranged(0.001, "[0, inf)")
    """Below this keyframe-to-frame baseline (metres) F is undefined; the inlier test then uses the
    depth-transfer (reprojection) error instead of the Sampson distance."""
    feature_cache: int = ranged(256, "[0, inf)")
    """Images whose SIFT features are kept (by content); every method scores the same frames."""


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
    PluginSpec("epipolar", "metric", EpipolarConfig, "plugins.metrics.epipolar.EpipolarConsistency",
               "Seed Table 2 Inliers / Reproj: SIFT matches of frames (at estimated poses) to "
               "keyframe anchor pixels that satisfy the epipolar constraint, and their reprojection "
               "error"),
]
