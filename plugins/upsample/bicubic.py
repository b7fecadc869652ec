"""Bicubic upsampling with cv2.resize (clipped to [0, 1])."""

from __future__ import annotations

import cv2
import numpy as np

from engine.errors import InputError
from engine.stages import Upsampler
from plugins.upsample import BicubicConfig

PAD = 4


class Bicubic(Upsampler):
    """See plugins.upsample.BicubicConfig."""

    Config = BicubicConfig

    def upsample(self, image: np.ndarray, factor: int) -> np.ndarray:
        factor = int(factor)
        if factor < 1:
            raise InputError(f"upsampler/bicubic: factor must be an integer >= 1, got {factor}")
        img = np.asarray(image, np.float32)
        if factor == 1:
            return img.copy()
        h, w = img.shape[:2]
        pad = PAD if self.config.wrap and w > 2 * PAD else 0
        if pad:
            img = np.concatenate([img[:, -pad:], img, img[:, :pad]], axis=1)
        out = cv2.resize(img, (img.shape[1] * factor, h * factor), interpolation=cv2.INTER_CUBIC)
        if pad:
            out = out[:, pad * factor: pad * factor + w * factor]
        return np.clip(out, 0.0, 1.0).astype(np.float32)
