"""The `none` denoiser: the plain density map, for the denoising ablation."""

from __future__ import annotations

import dataclasses

from engine.artifacts import DensityMap
from engine.stages import DensityDenoiser
from plugins.density import IdentityConfig


class IdentityDenoiser(DensityDenoiser):
    Config = IdentityConfig

    def denoise(self, density: DensityMap) -> DensityMap:
        return dataclasses.replace(density, density=density.density.copy())
