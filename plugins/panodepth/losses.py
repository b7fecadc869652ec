"""Loss terms of the `net` depth network's training (the seed's Sec. 4.1, Eq. 1): L = BerHu -
0.5 SSIM + density term (torch; imported by train_depth.py only).

- `berhu`: the adaptive reverse Huber loss (Laina et al. 2016): |e| below c, (e^2 + c^2) / 2c
  above, with c = 0.2 max|e| over the batch's valid pixels (detached: c is a threshold, not a
  path for gradients).
- `ssim`: mean structural similarity of two maps (Gaussian 7x7 window, sigma 1.5, C1 = 0.01^2,
  C2 = 0.03^2 for maps scaled to [0, 1]), wrapping in longitude for panoramas.
- `floor_density`: a differentiable version of the density map of flows.panofloor.density for
  one panorama: every valid pixel is back-projected with its range, dropped onto the floor plane
  (camera frame; gravity aligned, so the panorama's yaw does not matter for a per-panorama loss)
  and splatted bilinearly into a `size` x `size` grid over the ground truth's padded bounds
  (RoomFormer's rule: per-axis min/max plus 10 % of the extent). Each point weighs cos(latitude),
  its pixel's solid angle, standing in for the voxel deduplication (which is not differentiable).
  Both maps are divided by the ground truth map's maximum, as the preprocessing normalises by the
  maximum, so the term compares them on one scale: a scale error moves mass and is penalised.
  The BerHu between the maps is averaged over the cells either map occupies.
"""

from __future__ import annotations

import functools
import math

import torch
import torch.nn.functional as F


def berhu(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor | None = None,
          threshold: float = 0.2) -> torch.Tensor:
    """Adaptive reverse Huber loss, mean over `mask` (all pixels when None)."""
    err = (pred - target).abs()
    if mask is not None:
        err = err[mask]
    if err.numel() == 0:
        return pred.sum() * 0.0
    c = (threshold * err.max()).detach().clamp_min(1e-6)
    return torch.where(err <= c, err, (err * err + c * c) / (2 * c)).mean()


@functools.lru_cache(maxsize=8)
def _gaussian_window(size: int, sigma: float) -> torch.Tensor:
    x = torch.arange(size, dtype=torch.float32) - (size - 1) / 2
    g = torch.exp(-x * x / (2 * sigma * sigma))
    g = g / g.sum()
    return (g[:, None] * g[None, :])[None, None]


def ssim(a: torch.Tensor, b: torch.Tensor, mask: torch.Tensor | None = None, window: int = 7,
         sigma: float = 1.5, wrap_lon: bool = True) -> torch.Tensor:
    """Mean SSIM of B x H x W maps with values in about [0, 1] (1 = identical); the mean is over
    `mask` when given. Longitude (the last axis) wraps when `wrap_lon`."""
    x, y = a[:, None], b[:, None]
    k = _gaussian_window(window, sigma).to(a.device, a.dtype)
    p = window // 2

    def blur(t):
        t = F.pad(t, (p, p, 0, 0), mode="circular" if wrap_lon else "replicate")
        return F.conv2d(F.pad(t, (0, 0, p, p), mode="replicate"), k)

    mx, my = blur(x), blur(y)
    vx, vy, cxy = blur(x * x) - mx * mx, blur(y * y) - my * my, blur(x * y) - mx * my
    c1, c2 = 0.01 ** 2, 0.03 ** 2
    s = ((2 * mx * my + c1) * (2 * cxy + c2)) / ((mx * mx + my * my + c1) * (vx + vy + c2))
    s = s[:, 0]
    return s[mask].mean() if mask is not None else s.mean()


@functools.lru_cache(maxsize=8)
def _floor_rays(h: int, w: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Per-pixel horizontal ray components (x, y) and cos(latitude), engine.geometry's layout."""
    lon = (torch.arange(w, dtype=torch.float64) + 0.5) / w * 2 * math.pi - math.pi
    lat = math.pi / 2 - (torch.arange(h, dtype=torch.float64) + 0.5) / h * math.pi
    cl = torch.cos(lat)[:, None].expand(h, w)
    return ((cl * torch.cos(lon)[None]).float(), (cl * torch.sin(lon)[None]).float(),
            cl.float().contiguous())


def splat(x: torch.Tensor, y: torch.Tensor, weight: torch.Tensor, lo: torch.Tensor,
          hi: torch.Tensor, size: int) -> torch.Tensor:
    """Bilinear splat of B x N points into B x size x size maps (x = column, y = row; pixel
    centres at round((p - lo) / (hi - lo) * size), the density map's rule). Differentiable in
    x, y and weight; points outside the grid are dropped."""
    b = x.shape[0]
    span = (hi - lo).clamp_min(1e-6)
    u = (x - lo[:, 0:1]) / span[:, 0:1] * size
    v = (y - lo[:, 1:2]) / span[:, 1:2] * size
    u0, v0 = torch.floor(u), torch.floor(v)
    fu, fv = u - u0, v - v0
    out = torch.zeros(b, size * size, dtype=x.dtype, device=x.device)
    for du, dv, wgt in ((0, 0, (1 - fu) * (1 - fv)), (1, 0, fu * (1 - fv)),
                        (0, 1, (1 - fu) * fv), (1, 1, fu * fv)):
        cu, cv = u0.long() + du, v0.long() + dv
        inside = (cu >= 0) & (cu < size) & (cv >= 0) & (cv < size)
        idx = (cv.clamp(0, size - 1) * size + cu.clamp(0, size - 1))
        out.scatter_add_(1, idx, torch.where(inside, wgt * weight, torch.zeros_like(wgt)))
    return out.view(b, size, size)


def floor_density(pred: torch.Tensor, gt: torch.Tensor, size: int = 64, min_range: float = 0.5,
                  pad: float = 0.1) -> tuple[torch.Tensor, torch.Tensor]:
    """(predicted, GT) floor-plane density maps, B x size x size, of B x H x W range maps, on the
    GT's padded bounds and scaled by the GT map's maximum (see the module docstring)."""
    b, h, w = gt.shape
    rx, ry, cl = (t.to(gt.device) for t in _floor_rays(h, w))
    valid = (gt > min_range).float() * cl
    gx, gy = gt * rx, gt * ry
    big = torch.finfo(gt.dtype).max
    has = valid > 0
    lo = torch.stack([torch.where(has, gx, big).flatten(1).min(1).values,
                      torch.where(has, gy, big).flatten(1).min(1).values], 1)
    hi = torch.stack([torch.where(has, gx, -big).flatten(1).max(1).values,
                      torch.where(has, gy, -big).flatten(1).max(1).values], 1)
    ext = (hi - lo).clamp_min(1e-3)
    lo, hi = (lo - pad * ext).detach(), (hi + pad * ext).detach()
    weight = valid.flatten(1)
    d_gt = splat(gx.flatten(1), gy.flatten(1), weight, lo, hi, size)
    d_pred = splat((pred * rx).flatten(1), (pred * ry).flatten(1), weight, lo, hi, size)
    norm = d_gt.flatten(1).max(1).values.clamp_min(1e-6)[:, None, None].detach()
    return d_pred / norm, d_gt / norm


def density_term(pred: torch.Tensor, gt: torch.Tensor, size: int = 64,
                 min_range: float = 0.5) -> torch.Tensor:
    """BerHu between the predicted and GT floor density maps (the seed's L_om), averaged over the
    cells either map occupies (most of a floor map is empty; a mean over all cells would make the
    term vanish next to the range term)."""
    d_pred, d_gt = floor_density(pred, gt, size=size, min_range=min_range)
    return berhu(d_pred, d_gt, (d_gt > 0) | (d_pred.detach() > 0))


def depth_loss(pred: torch.Tensor, gt: torch.Tensor, *, ssim_weight: float = 0.5,
               density_weight: float = 1.0, max_range: float = 10.0,
               density_size: int = 64) -> tuple[torch.Tensor, dict[str, float]]:
    """The seed's Eq. 1, L = BerHu - 0.5 SSIM + L_om, on B x H x W range maps (GT 0 = invalid);
    SSIM compares range / max_range inside the valid pixels. Returns (loss, terms)."""
    mask = gt > 0
    e = berhu(pred, gt, mask)
    s = ssim((pred * mask) / max_range, gt / max_range, mask)
    om = density_term(pred, gt, size=density_size) if density_weight else pred.sum() * 0.0
    loss = e - ssim_weight * s + density_weight * om
    terms = {"berhu": e, "ssim": s, "density": om, "loss": loss}
    return loss, {k: float(v.detach()) for k, v in terms.items()}
