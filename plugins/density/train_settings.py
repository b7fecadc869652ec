"""Settings of `doorway train density`, the `ldm` denoiser's trainer (ldm_train.py; light: no
torch). The data settings (which homes, which depth plugins make the noisy maps) are the training
flow's (flows/train/density.py), composed beside these by conf/train/density.yaml."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from engine.ranges import ranged


@dataclass
class LdmTrainConfig:
    """The `ldm` denoiser: its gated autoencoder (seed Eq. 3: BerHu + 0.05 (1 - SSIM)), frozen,
    then the latent diffusion UNet on its latents (seed Eq. 7); writes OUT/ldm.pt and its card
    OUT/ldm.json."""

    out: Optional[str] = None
    """Output folder (ldm.pt, ldm.json); null = outputs/train/density (in a sweep: each job's
    folder), never the shipped weights. Use it as `denoiser=ldm denoiser.weights=OUT/ldm.pt`."""
    seed: int = ranged(0, "[0, inf)")
    """Seed of everything random (the data's draws included)."""
    ae_steps: int = ranged(1000, "[0, inf)")
    """Autoencoder optimiser steps."""
    diffusion_steps: int = ranged(1000, "[0, inf)")
    """Diffusion optimiser steps."""
    batch: int = ranged(8, "[1, inf)")
    """Maps per optimiser step."""
    ae_crop: int = ranged(64, "[1, inf)")
    """Autoencoder training crop (pixels; the autoencoder is local)."""
    diffusion_crop: int = ranged(96, "[1, inf)")
    """Diffusion training crop (pixels, rounded down to a multiple of 32; the UNet is local)."""
    ae_lr: float = ranged(2e-3, "(0, inf)")
    """Autoencoder learning rate (cosine decay)."""
    diffusion_lr: float = ranged(1e-3, "(0, inf)")
    """UNet learning rate (cosine decay)."""
    ae_width: int = ranged(32, "[1, inf)")
    """GAE width: channels at 1/2 and 1/4 resolution (full resolution: half, decoder a quarter)."""
    ae_detail: bool = False
    """GAE detail path: 4x4 pixel blocks enter and leave the latent by space-to-depth
    (near-lossless thin walls)."""
    unet_width: int = ranged(32, "[1, inf)")
    """UNet channels at its first level."""
    unet_patch: int = ranged(2, "[1, 2]")
    """UNet input patch size: 2 (first level at 1/2 of the latent) or 1 (full)."""
    ae_from: str = ""
    """An ldm weights file whose autoencoder is reused, frozen (`ae_steps` is then ignored)."""
    timesteps: int = ranged(1000, "[1, inf)")
    """Diffusion schedule length T."""
    last_t_share: float = ranged(0.0, "[0, 1]")
    """Fraction of each diffusion batch trained at t = T-1, the only step a 1-step sampler
    queries (there the x0 prediction is the estimate of z_d from z_in alone); the rest uniform
    over 0..T-1."""
    unet_zero_out: bool = False
    """Zero-initialise the UNet's output layer: training starts from z_hat_d = 0 (the
    autoencoder's own map) and learns corrections."""
    balance_depth: bool = False
    """Diffusion batches draw each depth plugin of the data's `depth` equally often (oracle has
    `variants` maps per home, the others one)."""
    val_steps: int = ranged(100, "[1, inf)")
    """Sampler steps for the validation figures."""
    time_limit: float = ranged(0.0, "[0, inf)")
    """MINUTES for the whole run (0: none): after 10 timed steps each phase caps its step count to
    its share; the card records the steps actually run, and those step counts without
    `time_limit` reproduce the weights (its `reproduce` command)."""
    threads: int = ranged(1, "[0, inf)")
    """torch CPU threads (1: on a shared, loaded machine 2 threads ran 10x slower; 0 counts as 1)."""
    device: str = "cpu"
    """auto | cpu | cuda | cuda:N."""
