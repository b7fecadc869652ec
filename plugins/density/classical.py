"""The `classical` denoiser: a model-free baseline for the learned ones.

Predicted depth scatters isolated points (speckle) and leaves gaps along walls; walls themselves are
the dense ridges the segmenter looks for. So: drop pixels with too little non-empty support, close
small gaps with a grey closing, then smooth with a bilateral filter that keeps the wall/floor step.
The result is renormalised to max 1 like any density map.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from engine.artifacts import DensityMap
from engine.errors import InputError
from engine.stages import DensityDenoiser
from plugins.density import ClassicalConfig


class ClassicalDenoiser(DensityDenoiser):
    Config = ClassicalConfig

    def denoise(self, density: DensityMap) -> DensityMap:
        cfg = self.config
        d = np.asarray(density.density, np.float32)
        if d.ndim != 2 or not np.isfinite(d).all():
            raise InputError(f"density map '{density.name}': expected a finite HxW array")
        occupied = (d > 0).astype(np.float32)
        support = cv2.filter2D(occupied, -1, np.ones((3, 3), np.float32),
                               borderType=cv2.BORDER_CONSTANT) - occupied
        out = np.where(support >= cfg.speckle_support, d, 0.0).astype(np.float32)
        if cfg.closing_px > 0:
            k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * cfg.closing_px + 1,) * 2)
            out = cv2.morphologyEx(out, cv2.MORPH_CLOSE, k)
        if cfg.bilateral_d > 0:
            out = cv2.bilateralFilter(out, cfg.bilateral_d, cfg.sigma_color, cfg.sigma_space)
        out = np.clip(out, 0.0, None)
        peak = float(out.max())
        if peak > 0:
            out /= peak
        return dataclasses.replace(density, density=out.astype(np.float32))
