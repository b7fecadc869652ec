"""Density-map denoisers: specs here (light imports only), implementations in submodules."""

import math
from dataclasses import dataclass
from typing import Optional

from engine.errors import ConfigError
from engine.ranges import ranged
from engine.registry import PluginSpec, TrainerSpec
from plugins.density.train_settings import LdmTrainConfig


@dataclass
class IdentityConfig:
    """Passes the density map through unchanged (the "plain density" ablation)."""


@dataclass
class ClassicalConfig:
    """Speckle removal, grey closing and an edge-preserving bilateral filter."""

    speckle_support: int = ranged(1, "[0, 8]")
    """A non-empty pixel is kept only if at least this many of its 8 neighbours are non-empty."""
    closing_px: int = ranged(0, "[0, inf)")
    """Radius (pixels) of the grey closing that bridges small gaps along walls; 0 disables."""
    bilateral_d: int = ranged(5, "[0, inf)")
    """Diameter (pixels) of the bilateral filter neighbourhood; 0 disables the filter."""
    sigma_color: float = ranged(0.08, "(0, inf)")
    """Bilateral range sigma, in units of the normalised density."""
    sigma_space: float = ranged(1.0, "(0, inf)")
    """Bilateral spatial sigma, pixels."""



@dataclass
class LdmConfig:
    """Gated autoencoder + latent diffusion on delta = d_in - d_gt (seed 002, Sec. 4.2); needs torch."""

    steps: int = ranged(1, "[1, inf)")
    """Denoising (DDIM) steps of the latent diffusion; the shipped ldm_v3 weights are trained for
    1 (the seed samples 100)."""
    seed: int = ranged(0, "[0, inf)")
    """Seed of the initial Gaussian noise of the sampler (same seed, same map)."""
    device: str = "auto"
    """auto (CUDA when torch sees one, else CPU) | cpu | cuda."""
    threads: int = ranged(0, "[0, inf)")
    """torch CPU threads (process-wide) while denoising; 0 keeps torch's default."""
    weights: Optional[str] = None
    """Weights file from `doorway train density`; null = the committed
    plugins/density/weights/ldm_v3.pt (card: ldm_v3.json)."""
    output: str = "residual"
    """decoded: D(z_in - z_hat_d), the seed's map | residual: d_in + D(z_in - z_hat_d) - D(z_in), the
    decoded correction applied to the input (the autoencoder's own reconstruction error cancels)."""
    strength: float = ranged(1.0, "[0, 1]")
    """How much of the correction is applied: out = d_in + strength * c, where c is
    D(z_in - z_hat_d) - D(z_in) with `output: residual` and D(z_in - z_hat_d) - d_in with
    `decoded`; from 0 (the input, before `fill_above` and `zero_below`) to 1 (all of it)."""
    correction: str = "both"
    """Which part of the correction c reaches the map: both | remove (only c < 0: density taken
    away where the input holds points the GT map has not, such as floor spilled past a faint wall
    or a doubled ridge) | add (only c > 0: density put where the input saw too little, such as a
    broken wall, and also a door gap it fills)."""
    fill_above: float = ranged(0.1, "[0, 1]")
    """A pixel empty in the input stays empty unless its denoised value reaches this fraction of
    the maximum: the decoder's faint background would otherwise mark the whole map as seen (the
    segmenter's footprint); 0 lets every value through."""
    zero_below: float = ranged(0.004, "[0, 1]")
    """Denoised values below this fraction of the maximum become empty (the decoder's sigmoid is
    never exactly 0, and the segmenter reads non-zero pixels as seen)."""

    def __post_init__(self):  # checked when the flow is built, before any home is computed
        if self.output not in ("decoded", "residual"):
            raise ConfigError(f"denoiser.output={self.output!r}: use decoded or residual")
        if not (math.isfinite(self.strength) and 0.0 <= self.strength <= 1.0):
            raise ConfigError(f"denoiser.strength={self.strength}: use a value from 0 (the input) "
                              "to 1 (the whole correction)")
        if self.correction not in ("both", "remove", "add"):
            raise ConfigError(f"denoiser.correction={self.correction!r}: use both, remove or add")


SPECS = [
    PluginSpec(name="none", stage="denoiser", config=IdentityConfig,
               target="plugins.density.identity.IdentityDenoiser",
               description="no denoising (plain density)"),
    PluginSpec(name="classical", stage="denoiser", config=ClassicalConfig,
               target="plugins.density.classical.ClassicalDenoiser",
               description="speckle removal + grey closing + bilateral filter baseline"),
    PluginSpec(name="ldm", stage="denoiser", config=LdmConfig,
               target="plugins.density.ldm.LdmDenoiser",
               description="gated dilated autoencoder + latent diffusion on delta (seed 002; torch)",
               test_overrides={"steps": 2},
               data_files=("weights/ldm_v3.pt",), path_settings=("weights",),
               trainers=(TrainerSpec("density", LdmTrainConfig, "the gated autoencoder, then the "
                                     "latent diffusion, on (noisy, GT) density-map pairs",
                                     data="density_pairs"),)),
]
