"""The gravity-aware panorama U-Net shared by the `net` depth plugin (plugins/panodepth: this
network with its range head) and the `net` semantics plugin (plugins/panosemantics: the same
trunk with a class head), built after the idea of the seed's ADM depth branch (Sec. 4.1).

Man-made interiors have different statistics along the vertical (walls, door frames, the floor
and ceiling split at the horizon) and the horizontal, so every block convolves with a k x 1 kernel
(along latitude) and then a 1 x k kernel (along longitude) instead of a k x k one. Longitude wraps,
so the horizontal convolutions pad circularly: the network has no seam and a yaw (a horizontal
roll of the input) rolls its output. Latitude does not wrap (zero padding) and enters as an extra
input channel (sin lat), so a pixel knows how far it is above or below the horizon. At the
bottleneck, a gravity-aligned context block adds each column's mean (one feature per longitude,
mixed along the ring) and each row's mean (the latitude profile) back to every pixel.

Input: RGB in [0, 1], B x 3 x H x W (W = 2H, H divisible by 2^levels); output of `GravityUNet`:
range in metres, B x H x W, positive (exp of the predicted log range). torch is imported at module
import: import this module only after engine.models.import_torch.
"""

from __future__ import annotations

import math

import torch
import torch.nn as nn
import torch.nn.functional as F

DEFAULT_ARCH = {"channels": [16, 24, 32, 48], "kernels": [3, 3, 5, 5], "init_range": 2.5}


def circular_pad_lon(x: torch.Tensor, pad: int) -> torch.Tensor:
    """Pad the last (longitude) axis by wrapping around the panorama."""
    return F.pad(x, (pad, pad, 0, 0), mode="circular") if pad else x


class AsymConv(nn.Module):
    """k x 1 conv (latitude, zero padded) then 1 x k conv (longitude, circular), BN + ReLU each."""

    def __init__(self, cin: int, cout: int, k: int):
        super().__init__()
        self.k = k
        self.vertical = nn.Conv2d(cin, cout, (k, 1), padding=(k // 2, 0), bias=False)
        self.bn_v = nn.BatchNorm2d(cout)
        self.horizontal = nn.Conv2d(cout, cout, (1, k), bias=False)
        self.bn_h = nn.BatchNorm2d(cout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = F.relu(self.bn_v(self.vertical(x)))
        return F.relu(self.bn_h(self.horizontal(circular_pad_lon(x, self.k // 2))))


class GafBlock(nn.Module):
    """Two asymmetric convolutions with a residual connection."""

    def __init__(self, cin: int, cout: int, k: int):
        super().__init__()
        self.a = AsymConv(cin, cout, k)
        self.b = AsymConv(cout, cout, k)
        self.skip = nn.Identity() if cin == cout else nn.Conv2d(cin, cout, 1, bias=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.b(self.a(x)) + self.skip(x)


class GravityContext(nn.Module):
    """Adds column features (mean over latitude, mixed around the longitude ring) and row
    features (mean over longitude) to every pixel: whole-room context at low cost."""

    def __init__(self, c: int, k: int):
        super().__init__()
        self.k = k
        self.column = nn.Conv1d(c, c, k)
        self.row = nn.Conv1d(c, c, 3, padding=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        col = x.mean(dim=2)  # B x C x W
        col = self.column(F.pad(col, (self.k // 2, self.k // 2), mode="circular"))
        row = self.row(x.mean(dim=3))  # B x C x H
        return x + F.relu(col[:, :, None, :] + row[:, :, :, None])


class GravityUNet(nn.Module):
    """A stride-2 stem, a U-Net of GAF blocks at half the input resolution (one halving per
    further level), the gravity context at the bottleneck, and a full-resolution head that
    refines the upsampled features with the input image (sharper depth edges for little cost)."""

    def __init__(self, channels=None, kernels=None, init_range: float = 2.5):
        super().__init__()
        channels = [int(c) for c in (channels or DEFAULT_ARCH["channels"])]
        kernels = [int(k) for k in (kernels or DEFAULT_ARCH["kernels"])]
        if len(kernels) != len(channels):
            raise ValueError(f"GravityUNet: {len(channels)} channels but {len(kernels)} kernels")
        self.arch = {"channels": channels, "kernels": kernels, "init_range": float(init_range)}
        self.levels = len(channels)
        self.stem = nn.Sequential(nn.Conv2d(4, channels[0], 3, stride=2, padding=(1, 0), bias=False),
                                  nn.BatchNorm2d(channels[0]), nn.ReLU(inplace=True))
        self.encoders = nn.ModuleList(
            GafBlock(channels[max(i - 1, 0)], c, k) for i, (c, k) in enumerate(zip(channels, kernels, strict=True)))
        self.context = GravityContext(channels[-1], kernels[-1])
        self.decoders = nn.ModuleList(
            GafBlock(channels[i + 1] + channels[i], channels[i], kernels[i])
            for i in reversed(range(self.levels - 1)))
        refine = max(8, channels[0] // 2)
        self.refine = AsymConv(channels[0] + 4, refine, 3)
        self.head = nn.Conv2d(refine, 1, (3, 3), padding=(1, 0))
        nn.init.zeros_(self.head.weight)
        nn.init.constant_(self.head.bias, math.log(init_range))

    @property
    def multiple(self) -> int:
        """Height must be a multiple of this (the stem and one halving per level below the first)."""
        return 2 ** self.levels

    def forward(self, rgb: torch.Tensor) -> torch.Tensor:
        log_range = self.head(circular_pad_lon(self.features(rgb), 1))[:, 0]
        return torch.exp(log_range.clamp(-4.0, 4.0))

    def features(self, rgb: torch.Tensor) -> torch.Tensor:
        """The refined full-resolution features the head reads (B x refine x H x W)."""
        b, _, h, w = rgb.shape
        # latitude of each row centre, as engine.geometry defines rows (row 0 at the zenith)
        lat = math.pi / 2 - (torch.arange(h, device=rgb.device, dtype=rgb.dtype) + 0.5) / h * math.pi
        inp = torch.cat([(rgb - 0.5) / 0.25, torch.sin(lat)[None, None, :, None].expand(b, 1, h, w)], 1)
        x = self.stem(circular_pad_lon(inp, 1))
        skips = []
        for i, enc in enumerate(self.encoders):
            if i:
                x = F.max_pool2d(x, 2)
            x = enc(x)
            skips.append(x)
        x = self.context(x)
        for dec, skip in zip(self.decoders, reversed(skips[:-1]), strict=True):
            x = dec(torch.cat([upsample2x(x), skip], 1))
        x = upsample2x(x)
        return self.refine(torch.cat([x, inp], 1))


def upsample2x(x: torch.Tensor) -> torch.Tensor:
    """Bilinear 2x upsampling of B x C x h x w that wraps in longitude (pad one wrapped column
    each side, upsample, crop: the seam blends with the opposite edge, not a replicated border)."""
    wide = F.interpolate(circular_pad_lon(x, 1), scale_factor=2, mode="bilinear", align_corners=False)
    return wide[..., 2:-2]


def upsample_range(range_lowres: torch.Tensor, height: int, width: int) -> torch.Tensor:
    """Bilinear upsampling of B x h x w range to B x height x width that wraps in longitude (the
    first and last columns blend with each other, not with a border)."""
    b, h, w = range_lowres.shape
    if (h, w) == (height, width):
        return range_lowres
    scale = width / w  # an integer in practice (256 -> 512, 1024); else the crop is approximate
    padded = circular_pad_lon(range_lowres[:, None], 1)
    wide = F.interpolate(padded, size=(height, int(round((w + 2) * scale))), mode="bilinear",
                         align_corners=False)
    off = int(round(scale))
    return wide[:, 0, :, off:off + width]
