"""The `oracle` panoramic depth: the ground-truth range degraded the way monocular networks err.

Monocular 360 depth is mostly right in shape but (1) off in global scale, (2) smooth across depth
discontinuities (foreground and background are blended, which smears walls and furniture edges in
the density map) and (3) unreliable or missing far away. Each effect has its own knob, so a study
can sweep prediction quality without a trained network.
"""

from __future__ import annotations

import zlib

import cv2
import numpy as np
from scipy import ndimage

from engine import geometry
from engine.artifacts import Panorama
from engine.errors import InputError
from engine.stages import PanoramaDepthEstimator
from plugins.panodepth import OracleConfig


class OraclePanoramaDepth(PanoramaDepthEstimator):
    Config = OracleConfig

    def estimate(self, panorama: Panorama) -> np.ndarray:
        cfg = self.config
        name = panorama.name or "panorama"
        if panorama.depth is None:
            raise InputError(f"{name}: no ground-truth depth, which the oracle degrades; use a "
                             "learned pano_depth plugin for captures without depth")
        depth = np.asarray(panorama.depth, np.float32)
        h, w = depth.shape
        geometry.check_equirect_shape(h, w, name)
        geometry.check_depth(depth, f"{name} depth")
        valid = depth > 0
        rng = np.random.default_rng([cfg.seed, zlib.crc32(name.encode())])
        out = depth.copy()
        if cfg.edge_blur_px > 0:
            out = self._blur_edges(out, valid)
        scale = (1.0 + cfg.scale_bias) * (1.0 + cfg.scale_jitter * rng.standard_normal())
        out *= np.float32(scale)
        if cfg.noise > 0:
            cells = max(2, int(cfg.noise_cells))
            coarse = rng.standard_normal((cells, 2 * cells)).astype(np.float32)
            field = cv2.resize(coarse, (w, h), interpolation=cv2.INTER_CUBIC)
            out *= 1.0 + np.float32(cfg.noise) * field
        if cfg.max_range > 0:
            out[out > cfg.max_range] = 0.0
        out[~valid] = 0.0
        return np.clip(out, 0.0, None).astype(np.float32)

    def _blur_edges(self, depth: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """Replace a band around range discontinuities by a valid-weighted Gaussian average."""
        cfg = self.config
        safe = np.where(valid, depth, 1.0)
        rel_x = np.abs(np.diff(safe, axis=1, append=safe[:, :1])) / safe  # wraps in longitude
        rel_y = np.abs(np.diff(safe, axis=0, append=safe[-1:])) / safe
        jump = ((rel_x > cfg.edge_threshold) | (rel_y > cfg.edge_threshold)) & valid
        radius = max(1, int(round(2 * cfg.edge_blur_px)))
        band = ndimage.binary_dilation(jump, iterations=radius)
        mode = ("nearest", "wrap")
        num = ndimage.gaussian_filter(np.where(valid, depth, 0.0), cfg.edge_blur_px, mode=mode)
        den = ndimage.gaussian_filter(valid.astype(np.float32), cfg.edge_blur_px, mode=mode)
        blurred = num / np.maximum(den, 1e-6)
        return np.where(band & valid, blurred, depth).astype(np.float32)
