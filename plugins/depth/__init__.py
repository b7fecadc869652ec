"""Pinhole monocular depth estimators. Specs here (light imports only), implementations in
submodules. The real monocular adapter (Depth Anything V2 metric indoor) arrives with the
model-adapter work; `oracle` is the offline default."""

from dataclasses import dataclass

from engine.registry import PluginSpec


@dataclass
class OracleDepthConfig:
    """The depth of what an offline generator rendered (`Frame.depth` of a generated frame),
    passed through an error model that mimics a monocular metric estimator, so that the global
    scale/shift alignment and the MAE rejection have something real to correct and judge."""

    scale_bias: float = 1.08
    """Multiplicative scale error (monocular metric depth is rarely at the right scale)."""
    shift_bias: float = 0.05
    """Additive error in metres."""
    edge_blur_px: float = 1.5
    """Gaussian blur (sigma, pixels) that smears depth across occlusion edges (0: off)."""
    noise: float = 0.01
    """Smooth multiplicative noise: standard deviation relative to depth."""
    noise_scale_px: float = 8.0
    """Correlation length of the noise in pixels (estimators err in low frequencies)."""
    seed: int = 0
    """Seed of the noise (mixed with the frame's content so every frame differs)."""


SPECS: list = [
    PluginSpec(
        name="oracle",
        stage="depth",
        config=OracleDepthConfig,
        target="plugins.depth.oracle.OracleDepth",
        description="GT depth of generated frames through a monocular error model (scale, blur, noise)",
        test_overrides={},
    ),
]
