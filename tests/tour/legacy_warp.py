"""Frozen copy of `plugins.viewsynth.forward_warp.warp` as it was before the speed work (issue 7):
the oracle the optimised warp must reproduce (tests/tour/test_forward_warp.py). Not used elsewhere."""

from __future__ import annotations

import numpy as np

from engine import geometry


def project_points(range_map: np.ndarray, T_world_src: np.ndarray, T_world_tgt: np.ndarray,
                   width: int) -> dict[str, np.ndarray]:
    """Per valid source pixel: its flat index `idx`, continuous target pixel `u`, `v`, range from
    the target `dist` and footprint `mag_u`, `mag_v` (target pixels one source pixel spans:
    distance ratio, times the ratio of latitude cosines along rows, which is what blows up near
    the poles). Flat float32 arrays per axis: no Nx3 copies in the hot loop."""
    h, w = range_map.shape
    height = width // 2
    flat = range_map.reshape(-1)
    valid = flat > 0
    if valid.all():
        idx, r, rays = np.arange(len(flat)), flat, geometry.equirect_ray_components(h, w)
    else:
        idx = np.flatnonzero(valid)
        r, rays = flat[idx], [a[idx] for a in geometry.equirect_ray_components(h, w)]
    # source frame -> target frame: one rotation + translation
    R = (T_world_tgt[:3, :3].T @ T_world_src[:3, :3]).astype(np.float32)
    t = (T_world_tgt[:3, :3].T @ (T_world_src[:3, 3] - T_world_tgt[:3, 3])).astype(np.float32)
    x, y, z = ((R[i, 0] * rays[0] + R[i, 1] * rays[1] + R[i, 2] * rays[2]) * r + t[i] for i in range(3))
    dist = np.sqrt(x * x + y * y + z * z)
    sin_t = np.clip(z / np.maximum(dist, np.float32(1e-9)), -1.0, 1.0)
    u = (np.arctan2(y, x) + np.float32(np.pi)) * np.float32(width / (2 * np.pi)) - np.float32(0.5)
    v = (np.float32(np.pi / 2) - np.arcsin(sin_t)) * np.float32(height / np.pi) - np.float32(0.5)
    mag_v = r / np.maximum(dist, np.float32(1e-6)) * np.float32(width / w)
    cos_s = np.sqrt(np.maximum(1 - rays[2] * rays[2], 0))
    cos_t = np.sqrt(np.maximum(1 - sin_t * sin_t, np.float32(1e-4)))
    return {"idx": idx, "u": u, "v": v, "dist": dist, "mag_u": mag_v * cos_s / cos_t, "mag_v": mag_v}


def zbuffer(pix: list[np.ndarray], keys: list[np.ndarray], size: int) -> np.ndarray:
    """Per target pixel the index of the nearest point landing there, -1 if none. Keys pack
    millimetre range above the point index, so np.minimum.at keeps the nearest point (ties: the
    lower index) in one unbuffered pass per footprint offset, no sort."""
    empty = np.iinfo(np.int64).max
    buf = np.full(size, empty, np.int64)
    for p, k in zip(pix, keys, strict=True):
        np.minimum.at(buf, p, k)
    return np.where(buf == empty, -1, buf & 0xFFFFFFFF)


def warp(image: np.ndarray, range_map: np.ndarray, T_world_src: np.ndarray, T_world_tgt: np.ndarray,
         width: int | None = None, max_footprint: int = 12) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(image HxWx3, range HxW, written HxW bool) of the source seen from the target pose. Each
    point writes a footprint of up to `max_footprint` x 3 target pixels sized by its
    magnification (1 = nearest pixel only)."""
    width = int(width or range_map.shape[1])
    height = width // 2
    pts = project_points(range_map, T_world_src, T_world_tgt, width)
    dist = pts["dist"]
    mm = np.minimum(dist * np.float32(1000.0), np.float32(2**30)).astype(np.int64)
    key = (mm << 32) | np.arange(len(dist), dtype=np.int64)
    col = np.rint(pts["u"]).astype(np.int64)
    row = np.rint(pts["v"]).astype(np.int64)
    pix, keys = [np.clip(row, 0, height - 1) * width + col % width], [key]
    if max_footprint > 1:
        # magnified points (near the poles, close surfaces) also cover their neighbours
        su = np.clip(np.floor(pts["mag_u"] + 0.6), 1, max_footprint).astype(np.int64)
        sv = np.clip(np.floor(pts["mag_v"] + 0.6), 1, max_footprint).astype(np.int64)
        big = np.flatnonzero((su > 1) | (sv > 1))
        su, sv = su[big], sv[big]
        c0, r0 = col[big] - (su - 1) // 2, row[big] - (sv - 1) // 2
        for du in range(int(su.max(initial=1))):
            for dv in range(int(sv.max(initial=1))):
                sel = np.flatnonzero((su > du) & (sv > dv) & ((du > 0) | (dv > 0)))
                if len(sel):
                    pix.append(np.clip(r0[sel] + dv, 0, height - 1) * width + (c0[sel] + du) % width)
                    keys.append(key[big[sel]])
    winner = zbuffer(pix, keys, height * width)
    written = winner >= 0
    holes = ~written
    safe = np.maximum(winner, 0)  # full-size gathers, then blank the holes (faster than masking)
    out_img = np.take(image.reshape(-1, 3), pts["idx"][safe], axis=0)
    out_img[holes] = 0.0
    out_rng = dist[safe]
    out_rng[holes] = 0.0
    return out_img.reshape(height, width, 3), out_rng.reshape(height, width), written.reshape(height, width)
