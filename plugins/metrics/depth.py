"""Depth errors: MAE, RMSE, delta1 with the clamp rule of REFERENCE.md."""

from __future__ import annotations

import numpy as np

from engine.artifacts import Metrics
from engine.stages import Metric
from plugins.metrics import DepthConfig
from plugins.metrics.inputs import depth_of, mask_of, same_shape


def depth_errors(prediction, reference, mask=None, min_depth: float = 0.01,
                 max_depth: float = 10.0) -> dict[str, float]:
    """Over pixels with valid ground truth (finite, > 0) inside the mask, both maps clamped to
    [min_depth, max_depth] (an invalid prediction, 0 or NaN, becomes min_depth):
    MAE = mean|p - g|, RMSE = sqrt(mean (p - g)^2), delta1 = mean(max(p/g, g/p) < 1.25)."""
    pred = depth_of(prediction, "depth prediction")
    gt = depth_of(reference, "depth reference")
    same_shape(pred, gt, "depth")
    valid = mask_of(mask, gt.shape, "depth") & np.isfinite(gt) & (gt > 0)
    n = int(valid.sum())
    if n == 0:
        return {"valid_pixels": 0.0}
    p = np.nan_to_num(pred[valid], nan=min_depth, posinf=max_depth, neginf=min_depth)
    p = np.clip(p, min_depth, max_depth)
    g = np.clip(gt[valid], min_depth, max_depth)
    ratio = np.maximum(p / g, g / p)
    return {
        "mae": float(np.mean(np.abs(p - g))),
        "rmse": float(np.sqrt(np.mean((p - g) ** 2))),
        "delta1": float(np.mean(ratio < 1.25)),
        "valid_pixels": float(n),
    }


class DepthErrors(Metric):
    """prediction/reference: HxW depth in metres (0 invalid) or Frame/Panorama (their depth:
    compare like with like, z-depth or range); mask: HxW bool, True = evaluated. Values `mae`,
    `rmse` (metres), `delta1` (fraction), `valid_pixels`."""

    Config = DepthConfig

    def compute(self, prediction, reference, mask=None) -> Metrics:
        values = depth_errors(prediction, reference, mask, self.config.min_depth,
                              self.config.max_depth)
        if values["valid_pixels"] == 0:
            reason = "no pixel with valid ground-truth depth inside the mask"
            return Metrics(values=values, unavailable={k: reason for k in ("mae", "rmse", "delta1")})
        return Metrics(values=values)

    def example_inputs(self) -> tuple:
        rng = np.random.default_rng(0)
        gt = rng.uniform(1.0, 5.0, (24, 32)).astype(np.float32)
        gt[0] = 0.0  # a row without ground truth
        pred = (gt * rng.uniform(0.9, 1.2, gt.shape)).astype(np.float32)
        return pred, gt, np.ones(gt.shape, bool)

    def errors(self, prediction, reference, mask=None) -> dict[str, float]:
        return depth_errors(prediction, reference, mask, self.config.min_depth,
                            self.config.max_depth)
