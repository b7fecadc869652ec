"""transformers depth-estimation models (Depth Anything V2 metric indoor is the seed's choice) as
a pinhole `depth` plugin: metric z-depth, float32 metres, at the frame's resolution.

Loading (device, dtype, local path or hub id, the optional package) is engine.models; this module
only turns a frame into model input and the prediction back into a depth map. The model is loaded
on the first `estimate` (a cache hit never pays for it)."""

from __future__ import annotations

import os

import numpy as np

from engine.artifacts import Frame
from engine.errors import ConfigError
from engine.models import LazyModel, load_pretrained, require, resolve_device, resolve_dtype, resolve_model
from engine.stages import DepthEstimator
from plugins.depth import DepthAnythingConfig

NAME = "depth/depth_anything"
METRIC_MODEL_TYPES = {"zoedepth", "glpn", "depth_pro"}  # families without depth_estimation_type


class DepthAnythingDepth(DepthEstimator):
    """See plugins.depth.DepthAnythingConfig."""

    Config = DepthAnythingConfig

    def __init__(self, config=None, **fields):
        super().__init__(config, **fields)
        c = self.config
        if c.kind not in ("auto", "metric", "relative"):
            raise ConfigError(f"{NAME}: kind={c.kind!r}; use auto, metric or relative")
        if c.max_depth < 0 or c.relative_median_m <= 0:
            raise ConfigError(f"{NAME}: max_depth must be >= 0 and relative_median_m > 0")
        # a missing local path fails here, at start, in one line; the weights load lazily
        self.source = resolve_model(c.model, NAME, "depth.model", c.local_files_only)
        self._model = LazyModel(self._load)

    def _load(self):
        require("transformers", NAME)
        from transformers import AutoImageProcessor, AutoModelForDepthEstimation

        device = resolve_device(self.config.device, NAME, "depth.device")
        dtype = resolve_dtype(self.config.dtype, device, NAME, "depth.dtype")
        model = load_pretrained(AutoModelForDepthEstimation.from_pretrained, self.source, NAME,
                                "depth.model")
        processor = load_pretrained(AutoImageProcessor.from_pretrained, self.source, NAME, "depth.model")
        model = model.to(device=device, dtype=dtype).eval()
        return model, processor, device, dtype, self._kind(model.config)

    def _kind(self, cfg) -> str:
        if self.config.kind != "auto":
            return self.config.kind
        declared = getattr(cfg, "depth_estimation_type", None)
        if declared in ("metric", "relative"):
            return declared
        return "metric" if getattr(cfg, "model_type", "") in METRIC_MODEL_TYPES else "relative"

    def estimate(self, frame: Frame) -> np.ndarray:
        import torch

        model, processor, device, dtype, kind = self._model.get()
        h, w = frame.image.shape[:2]
        rgb = (np.clip(frame.image, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
        inputs = processor(images=rgb, return_tensors="pt")
        pixels = inputs["pixel_values"].to(device=device, dtype=dtype)
        with torch.inference_mode():
            pred = model(pixel_values=pixels).predicted_depth  # (1, h', w')
            pred = torch.nn.functional.interpolate(pred[:, None].float(), size=(h, w),
                                                   mode="bilinear", align_corners=False)[0, 0]
        pred = pred.cpu().numpy().astype(np.float32)
        return self.to_depth(pred, kind, getattr(model.config, "max_depth", None))

    def to_depth(self, pred: np.ndarray, kind: str, model_max_depth) -> np.ndarray:
        """Model output -> z-depth in metres (0 = invalid)."""
        c = self.config
        pred = np.where(np.isfinite(pred), pred, 0.0).astype(np.float32)
        if kind == "metric":
            # a metric head predicts sigmoid x max_depth: a new max_depth rescales the range
            if c.max_depth > 0 and model_max_depth:
                pred = pred * np.float32(c.max_depth / float(model_max_depth))
            return np.maximum(pred, 0.0).astype(np.float32)
        # relative models predict affine-invariant disparity: invert, then fix the median
        valid = pred > 1e-6
        depth = np.zeros_like(pred)
        if valid.any():
            depth[valid] = 1.0 / pred[valid]
            depth *= np.float32(c.relative_median_m / float(np.median(depth[valid])))
        if c.max_depth > 0:
            depth = np.where(depth > c.max_depth, 0.0, depth)
        return depth.astype(np.float32)


def write_tiny_model(tmp_dir: str, kind: str = "metric", max_depth: int = 20) -> dict:
    """Contract/test fixture: a tiny RANDOMLY INITIALISED Depth Anything (DINOv2 backbone) with
    its image processor, saved with save_pretrained under tmp_dir. Its outputs mean nothing;
    it exercises loading, resizing and scaling only. Returns the overrides that load it."""
    import torch
    from transformers import (DepthAnythingConfig as HFConfig, DepthAnythingForDepthEstimation,
                              Dinov2Config, DPTImageProcessor)

    path = os.path.join(tmp_dir, f"tiny_depth_anything_{kind}")
    if not os.path.exists(os.path.join(path, "config.json")):
        torch.manual_seed(0)
        backbone = Dinov2Config(image_size=32, patch_size=8, num_channels=3, hidden_size=16,
                                num_hidden_layers=2, num_attention_heads=2, intermediate_size=32,
                                out_features=["stage1", "stage2"], reshape_hidden_states=False)
        cfg = HFConfig(backbone_config=backbone, reassemble_hidden_size=16, patch_size=8,
                       neck_hidden_sizes=[8, 16], fusion_hidden_size=8,
                       depth_estimation_type=kind, max_depth=int(max_depth))
        model = DepthAnythingForDepthEstimation(cfg)
        with torch.no_grad():  # default init predicts a constant; spread it so pixels differ
            for p in model.head.parameters():
                p.normal_(0.0, 0.5)
            if kind == "relative":  # its ReLU head would otherwise predict mostly zeros
                model.head.conv3.bias.fill_(3.0)
        model.save_pretrained(path)
        DPTImageProcessor(size={"height": 32, "width": 32}, keep_aspect_ratio=True,
                          ensure_multiple_of=8, do_pad=False).save_pretrained(path)
        with open(os.path.join(path, "README.txt"), "w") as f:
            f.write("Random weights for tests: outputs are meaningless.\n")
    return {"model": path, "device": "cpu"}
