"""The torch modules of the `ldm` denoiser (seed 002, Sec. 4.2): the gated autoencoder (GAE), the
latent-diffusion UNet and the noise schedule. Imported only when the plugin or the trainer runs
(torch is an optional extra).

GAE: 6 light-weight gated convolutions (LWGC: features times a one-channel sigmoid gate, the gate
acting as a learned self-attention mask) take 1x256x256 to the 32x64x64 latent, then 6 residual
dilated LWGCs widen the receptive field at 64x64; the decoder is 4 LWGCs back to 256x256 and a
sigmoid. The latent keeps the seed's 32x64x64; full-resolution layers are narrower than the
seed's 32 channels (encoder 16, decoder 8, upsampling by pixel shuffle) so that training and
100-step inference fit a shared 2-core CPU.

Diffusion: the UNet sees z_t (the noised latent difference) concatenated with z_in (the noisy
map's latent) and the timestep, and predicts x0 = z_d directly; the seed's eps form (Eq. 6) is the
closed-form conversion in `NoiseSchedule`, used by the sampler.
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F

LATENT_CHANNELS = 32


class LWGC(nn.Module):
    """Light-weight gated convolution: act(conv_f(x)) * sigmoid(conv_g(x)), the gate a single
    channel (LWGC-sc), so gating costs 1/C of a full gated convolution."""

    def __init__(self, cin: int, cout: int, k: int = 3, stride: int = 1, dilation: int = 1,
                 act: bool = True):
        super().__init__()
        pad = dilation * (k - 1) // 2
        self.features = nn.Conv2d(cin, cout, k, stride, pad, dilation)
        self.gate = nn.Conv2d(cin, 1, k, stride, pad, dilation)
        self.act = act
        # a stack of ~16 half-open gates and torch's default (gain 1/sqrt(3)) init would pass
        # almost no signal at the start (the AE then collapses to a constant): He init, gates
        # starting mostly open
        nn.init.kaiming_normal_(self.features.weight, nonlinearity="relu" if act else "linear")
        nn.init.zeros_(self.features.bias)
        nn.init.constant_(self.gate.bias, 1.5)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        f = self.features(x)
        if self.act:
            f = F.elu(f)
        return f * torch.sigmoid(self.gate(x))


class GatedAutoencoder(nn.Module):
    """1xHxW density map in [0, 1] -> 32x(H/4)x(W/4) latent -> 1xHxW map in (0, 1).

    Encoder: 6 LWGCs (two with stride 2), 6 residual dilated LWGCs at 1/4 resolution, a 1x1
    projection to the 32 latent channels. Decoder: 4 LWGCs, upsampling by pixel shuffle (no
    full-resolution convolution wider than `width // 2` channels), sigmoid. `detail`: the
    projection also reads the map's 4x4 pixel blocks (space-to-depth) and the last decoder layer
    a depth-to-space image of the latent, a near-lossless path for thin walls."""

    def __init__(self, width: int = 32, dilations: tuple[int, ...] = (2, 4, 8, 2, 4, 8),
                 detail: bool = False):
        super().__init__()
        w, c = width, LATENT_CHANNELS
        self.detail = bool(detail)
        self.encoder_convs = nn.Sequential(
            LWGC(1, w // 2, 5), LWGC(w // 2, w // 2, 3, stride=2), LWGC(w // 2, w),
            LWGC(w, w, 3, stride=2), LWGC(w, w), LWGC(w, w))
        self.dilated = nn.ModuleList(LWGC(w, w, 3, dilation=d) for d in dilations)
        # detail path (optional): the 16 pixels of each 4x4 block enter the latent linearly
        # (space-to-depth) and leave it by depth-to-space, so a 1-2 px wall ridge keeps its exact
        # position and height instead of being blurred through the strided convolutions
        self.to_latent = nn.Conv2d(w + (16 if detail else 0), c, 1)
        self.dec0 = LWGC(c, w)              # 1/4 resolution, then pixel shuffle: w/4 channels
        self.dec1 = LWGC(w // 4, w)         # 1/2, then pixel shuffle
        self.dec2 = LWGC(w // 4, w // 4)    # full resolution
        self.to_detail = nn.Conv2d(c, 16, 3, padding=1) if detail else None
        self.dec3 = LWGC(w // 4 + (1 if detail else 0), 1, act=False)
        if detail:
            # start at a typical density (sigmoid(-3) = 0.05) rather than 0.5: from 0.5 the first
            # steps drive every output towards 0, where the sigmoid's gradient vanishes (the
            # autoencoder then outputs an empty map for hundreds of steps)
            nn.init.constant_(self.dec3.features.bias, -3.0)

    def encode(self, d: torch.Tensor) -> torch.Tensor:
        x = self.encoder_convs(d)
        for layer in self.dilated:
            x = x + layer(x)  # residual: the dilations add context, never wash out the local code
        if self.detail:
            x = torch.cat([x, F.pixel_unshuffle(d, 4)], 1)
        return self.to_latent(x)

    def decode(self, z: torch.Tensor) -> torch.Tensor:
        x = F.pixel_shuffle(self.dec0(z), 2)
        x = self.dec2(F.pixel_shuffle(self.dec1(x), 2))
        if self.detail:
            x = torch.cat([x, F.pixel_shuffle(self.to_detail(z), 4)], 1)
        return torch.sigmoid(self.dec3(x))

    def forward(self, d: torch.Tensor) -> torch.Tensor:
        return self.decode(self.encode(d))


def timestep_embedding(t: torch.Tensor, dim: int) -> torch.Tensor:
    """Sinusoidal embedding of integer timesteps (B,) -> (B, dim)."""
    half = dim // 2
    freqs = torch.exp(-math.log(10000.0) * torch.arange(half, dtype=torch.float32) / half)
    args = t.float()[:, None] * freqs.to(t.device)[None]
    return torch.cat([torch.cos(args), torch.sin(args)], dim=1)


class ResBlock(nn.Module):
    """Residual block with a timestep bias. No normalisation layer: the UNet stays local and
    translation-equivariant, so it trains on latent crops and runs on whole maps alike."""

    def __init__(self, cin: int, cout: int, tdim: int):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, padding=1)
        self.time = nn.Linear(tdim, cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, padding=1)
        nn.init.zeros_(self.conv2.weight)  # each block starts as its skip path
        nn.init.zeros_(self.conv2.bias)
        self.skip = nn.Conv2d(cin, cout, 1) if cin != cout else nn.Identity()

    def forward(self, x: torch.Tensor, temb: torch.Tensor) -> torch.Tensor:
        h = self.conv1(F.silu(x))
        h = h + self.time(temb)[:, :, None, None]
        h = self.conv2(F.silu(h))
        return h + self.skip(x)


class LatentUNet(nn.Module):
    """(z_t, z_in, t) -> predicted x0 (the latent difference z_d). `patch` 2 patchifies the 32x64x64
    latent pair 2x2 first (levels 1/2, 1/4, 1/8 of the latent: cheap); 1 keeps the first level at
    full latent resolution (the committed weights)."""

    def __init__(self, width: int = 32, tdim: int = 64, patch: int = 2):
        super().__init__()
        c, w = LATENT_CHANNELS, width
        self.tdim = tdim
        self.patch = int(patch)  # 1: the first level at full latent resolution (4x the cost)
        self.temb = nn.Sequential(nn.Linear(tdim, tdim), nn.SiLU(), nn.Linear(tdim, tdim))
        self.inp = nn.Conv2d(2 * c, w, 3, padding=1) if patch == 1 else nn.Conv2d(2 * c, w, patch, stride=patch)
        self.down1 = ResBlock(w, w, tdim)
        self.down2 = ResBlock(w, 2 * w, tdim)
        self.mid = ResBlock(2 * w, 2 * w, tdim)
        self.up2 = ResBlock(4 * w, w, tdim)
        self.up1 = ResBlock(2 * w, w, tdim)
        self.out = nn.Conv2d(w, c, 3, padding=1) if patch == 1 else nn.ConvTranspose2d(w, c, patch, stride=patch)

    def forward(self, z_t: torch.Tensor, z_in: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        temb = self.temb(timestep_embedding(t, self.tdim))
        x = self.inp(torch.cat([z_t, z_in], dim=1))
        h1 = self.down1(x, temb)                           # 1/2 of the latent
        h2 = self.down2(F.avg_pool2d(h1, 2), temb)         # 1/4
        m = self.mid(F.avg_pool2d(h2, 2), temb)            # 1/8
        u2 = self.up2(torch.cat([F.interpolate(m, scale_factor=2), h2], 1), temb)
        u1 = self.up1(torch.cat([F.interpolate(u2, scale_factor=2), h1], 1), temb)
        return self.out(F.silu(u1))


class NoiseSchedule:
    """DDPM cumulative schedule alpha_bar_t (cosine, Nichol & Dhariwal), t = 0..T-1, and the
    seed's Eq. 5 (noising) and Eq. 6 (closed-form x0 from the noise)."""

    def __init__(self, timesteps: int = 1000):
        self.timesteps = int(timesteps)
        s = 0.008
        x = torch.arange(self.timesteps + 1, dtype=torch.float64) / self.timesteps
        f = torch.cos((x + s) / (1 + s) * math.pi / 2) ** 2
        alpha_bar = (f[1:] / f[0]).clamp(1e-5, 1.0)
        self.alpha_bar = alpha_bar.float()

    def _ab(self, t: torch.Tensor) -> torch.Tensor:
        return self.alpha_bar.to(t.device)[t].view(-1, 1, 1, 1)

    def add_noise(self, x0: torch.Tensor, noise: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        """Eq. 5: z_t = sqrt(ab_t) x0 + sqrt(1 - ab_t) eps."""
        ab = self._ab(t)
        return ab.sqrt() * x0 + (1 - ab).sqrt() * noise

    def x0_from_noise(self, z_t: torch.Tensor, noise: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        """Eq. 6: x0 = (z_t - sqrt(1 - ab_t) eps) / sqrt(ab_t)."""
        ab = self._ab(t)
        return (z_t - (1 - ab).sqrt() * noise) / ab.sqrt()

    def noise_from_x0(self, z_t: torch.Tensor, x0: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        """Eq. 6 solved for the noise (the sampler's form for an x0-predicting network)."""
        ab = self._ab(t)
        return (z_t - ab.sqrt() * x0) / (1 - ab).sqrt()

    def sampling_steps(self, steps: int) -> list[int]:
        """`steps` timesteps from T-1 down to 0, evenly spaced (DDIM sub-sequence)."""
        steps = max(1, min(int(steps), self.timesteps))
        return sorted({int(round(v)) for v in torch.linspace(0, self.timesteps - 1, steps).tolist()},
                      reverse=True)


@torch.no_grad()
def sample_difference(unet: LatentUNet, schedule: NoiseSchedule, z_in: torch.Tensor, steps: int,
                      generator: torch.Generator) -> torch.Tensor:
    """Deterministic DDIM (eta = 0) from seeded Gaussian noise to z_hat_d, conditioned on z_in."""
    z = torch.randn(z_in.shape, generator=generator, dtype=z_in.dtype).to(z_in.device)
    ts = schedule.sampling_steps(steps)
    x0 = torch.zeros_like(z)
    for i, t in enumerate(ts):
        tt = torch.full((z.shape[0],), t, dtype=torch.long, device=z.device)
        x0 = unet(z, z_in, tt)
        if i + 1 == len(ts):
            break
        eps = schedule.noise_from_x0(z, x0, tt)
        nxt = torch.full_like(tt, ts[i + 1])
        z = schedule.add_noise(x0, eps, nxt)
    return x0


def ssim(a: torch.Tensor, b: torch.Tensor, window: int = 11, sigma: float = 1.5) -> torch.Tensor:
    """Mean SSIM of two (B,1,H,W) maps in [0, 1] (Gaussian window, the usual constants)."""
    coords = torch.arange(window, dtype=a.dtype, device=a.device) - window // 2
    g = torch.exp(-(coords ** 2) / (2 * sigma ** 2))
    g = (g / g.sum())
    k = (g[:, None] * g[None, :])[None, None]
    blur = lambda x: F.conv2d(x, k, padding=window // 2)  # noqa: E731
    mu_a, mu_b = blur(a), blur(b)
    var_a = blur(a * a) - mu_a ** 2
    var_b = blur(b * b) - mu_b ** 2
    cov = blur(a * b) - mu_a * mu_b
    c1, c2 = 0.01 ** 2, 0.03 ** 2
    s = ((2 * mu_a * mu_b + c1) * (2 * cov + c2)) / ((mu_a ** 2 + mu_b ** 2 + c1) * (var_a + var_b + c2))
    return s.mean()


def berhu(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Adaptive reverse Huber: |e| below c, (e^2 + c^2) / 2c above, c = 0.2 max|e| of the batch."""
    err = (pred - target).abs()
    c = (0.2 * err.max()).clamp_min(1e-6).detach()
    return torch.where(err <= c, err, (err ** 2 + c ** 2) / (2 * c)).mean()


def gae_loss(pred: torch.Tensor, target: torch.Tensor, lam: float = 0.05) -> torch.Tensor:
    """Seed Eq. 3: BerHu + lambda * (1 - SSIM), lambda = 0.05."""
    return berhu(pred, target) + lam * (1.0 - ssim(pred, target))
