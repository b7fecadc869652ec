"""Oracle monocular depth: the generator's own depth through an estimator-like error model."""

from __future__ import annotations

import zlib

import cv2
import numpy as np

from engine.artifacts import Frame
from engine.errors import InputError
from engine.stages import DepthEstimator
from plugins.depth import OracleDepthConfig


class OracleDepth(DepthEstimator):
    """See plugins.depth.OracleDepthConfig."""

    Config = OracleDepthConfig

    def estimate(self, frame: Frame) -> np.ndarray:
        if frame.depth is None:
            raise InputError(f"depth/oracle: frame '{frame.name}' carries no depth; the oracle only "
                             "works on frames from offline generators (blueprint, warp, opencv) — "
                             "select a monocular depth plugin for other images")
        c = self.config
        depth = np.asarray(frame.depth, np.float32)
        valid = depth > 0
        if not valid.any():
            return np.zeros_like(depth)
        # a monocular estimator predicts something everywhere: fill invalid pixels from neighbours
        filled = np.where(valid, depth, np.float32(np.median(depth[valid])))
        if c.edge_blur_px > 0:
            filled = cv2.GaussianBlur(filled, (0, 0), float(c.edge_blur_px))
        seed = zlib.crc32(np.ascontiguousarray(frame.image[::8, ::8]).tobytes()) ^ int(c.seed)
        rng = np.random.default_rng(seed)
        h, w = depth.shape
        if c.noise > 0:
            s = max(1.0, float(c.noise_scale_px))
            small = rng.standard_normal((max(2, int(h / s)), max(2, int(w / s)))).astype(np.float32)
            field = cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC)
            field /= max(float(field.std()), 1e-6)
            filled = filled * (1.0 + float(c.noise) * field)
        out = float(c.scale_bias) * filled + float(c.shift_bias)
        return np.maximum(out, 1e-3).astype(np.float32)
