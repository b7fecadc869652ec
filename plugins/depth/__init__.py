"""Pinhole monocular depth estimators. Specs here (light imports only), implementations in
submodules. The real monocular adapter (Depth Anything V2 metric indoor) arrives with the
model-adapter work; `oracle` is the offline default."""

from dataclasses import dataclass

from engine.models import ModelLoadConfig
from engine.ranges import ranged
from engine.registry import PluginSpec


@dataclass
class OracleDepthConfig:
    """The depth of what an offline generator rendered (`Frame.depth` of a generated frame),
    passed through an error model that mimics a monocular metric estimator, so that the global
    scale/shift alignment and the MAE rejection have something real to correct and judge."""

    scale_bias: float = ranged(1.08, "(0, inf)")
    """Multiplicative scale error (monocular metric depth is rarely at the right scale)."""
    shift_bias: float = ranged(0.05, "any")
    """Additive error in metres."""
    edge_blur_px: float = ranged(1.5, "[0, inf)")
    """Gaussian blur (sigma, pixels) that smears depth across occlusion edges (0: off)."""
    noise: float = ranged(0.01, "[0, inf)")
    """Smooth multiplicative noise: standard deviation relative to depth."""
    noise_scale_px: float = ranged(8.0, "(0, inf)")
    """Correlation length of the noise in pixels (estimators err in low frequencies)."""
    seed: int = ranged(0, "[0, inf)")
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


@dataclass
class DepthAnythingConfig(ModelLoadConfig):
    """transformers depth-estimation models (AutoModelForDepthEstimation + AutoImageProcessor:
    Depth Anything V1/V2, DPT, ZoeDepth, ...); Depth Anything V2 metric indoor is the seed's
    choice. Returns z-depth in metres at the frame's resolution. Needs `pip install
    'doorway[transformers]'`."""

    model: str = "depth-anything/Depth-Anything-V2-Metric-Indoor-Small-hf"
    """Local folder (save_pretrained layout: config.json, weights, preprocessor_config.json) or a
    hub id (from the local hub cache unless local_files_only=false)."""
    kind: str = "auto"
    """What the model predicts: metric (metres) | relative (affine-invariant disparity, inverted
    and scaled to relative_median_m: the flows' scale/shift alignment must follow) | auto (the
    model config's depth_estimation_type)."""
    max_depth: float = ranged(0.0, "[0, inf)")
    """Metric models: the range their head spans (Depth Anything: 20 indoor, 80 outdoor); a value
    other than the model's own rescales the prediction. Relative models: depth beyond it is set
    invalid (0). 0 keeps the model's own."""
    relative_median_m: float = ranged(2.5, "(0, inf)")
    """Relative models only: median depth (metres) given to each frame."""


SPECS.append(PluginSpec(
    name="depth_anything",
    stage="depth",
    config=DepthAnythingConfig,
    target="plugins.depth.depth_anything.DepthAnythingDepth",
    description="transformers depth estimation (Depth Anything V2 metric indoor, DPT, ZoeDepth): "
                "metric z-depth",
    test_overrides={"device": "cpu"},
    fixture="plugins.depth.depth_anything.write_tiny_model",
    path_settings=("model",),
))
