"""Density maps from posed panoramas, exactly as the RoomFormer/HEAT preprocessing builds them.

1. Every panorama pixel with range > `min_range` (0.5 m) is back-projected and moved into the world
   frame by its pose (the reference only adds the camera position: its panoramas are unrotated).
2. Points are snapped to 10 mm in x/y and 100 mm in z and deduplicated (one point per voxel).
3. Bounds: per-axis min/max of the points, each padded by 10 % of its extent. The axes are
   normalised independently (aspect is not preserved), so x and y have their own metres/pixel.
4. Pixel = round((p - min) / (max - min) * 256), clipped to [0, 255]; x is the column, y the row.
   Each pixel counts its points; the map is divided by its maximum.

The `DensityMap` keeps `origin = min` and `scale = (max - min) / 256` per axis, so a pixel (col,
row) is world x = origin_x + col * scale_x, y = origin_y + row * scale_y (its centre).

The below-horizon map (clutter) uses the same grid but only points seen below each panorama's
horizon (latitude < 0), and counts per pixel the occupied 100 mm height bins rather than points:
the floor is exactly one occurrence whatever the pixel size, walls and furniture are several, which
is what the seed's 10 % occurrence threshold separates (see docs/panofloor.md).
"""

from __future__ import annotations

import functools

import numpy as np

from engine import geometry
from engine.artifacts import DensityMap
from engine.errors import InputError


@functools.lru_cache(maxsize=8)
def _rays(height: int, width: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit ray components per pixel (three flat float32 arrays), cached per resolution."""
    rays = geometry.equirect_rays(width, height).astype(np.float32).reshape(-1, 3)
    out = tuple(np.ascontiguousarray(rays[:, i]) for i in range(3))
    for a in out:
        a.setflags(write=False)
    return out


def panorama_points(range_map: np.ndarray, pose: np.ndarray, min_range: float = 0.5,
                    below_horizon: bool = False) -> np.ndarray:
    """World points (Nx3 float32) of the pixels with range > `min_range`; with `below_horizon`
    only the lower half of the panorama (rays pointing below the horizon)."""
    h, w = range_map.shape
    geometry.check_equirect_shape(h, w, "panorama depth")
    first = (h // 2) * w if below_horizon else 0
    rng = range_map.reshape(-1)[first:]
    valid = rng > min_range
    rays = [r[first:][valid] for r in _rays(h, w)]
    R, t = pose[:3, :3].astype(np.float32), pose[:3, 3].astype(np.float32)
    return np.stack([(R[i, 0] * rays[0] + R[i, 1] * rays[1] + R[i, 2] * rays[2]) * rng[valid] + t[i]
                     for i in range(3)], axis=1)


def _voxel_indices(range_map: np.ndarray, pose: np.ndarray, min_range: float,
                   steps: tuple[float, float, float]) -> tuple[list[np.ndarray], int]:
    """Per-axis int32 voxel indices of a panorama's valid pixels (flat 1D arrays, no Nx3 copies:
    this is the hot loop of the density map) and how many of them lie above the horizon."""
    h, w = range_map.shape
    rng = range_map.reshape(-1)
    valid = rng > min_range
    n_above = int(np.count_nonzero(valid[: (h // 2) * w]))
    r = rng[valid]
    rx, ry, rz = (a[valid] for a in _rays(h, w))
    R, t = pose[:3, :3].astype(np.float32), pose[:3, 3].astype(np.float32)
    out = []
    for i, step in enumerate(steps):
        coord = (R[i, 0] * rx + R[i, 1] * ry + R[i, 2] * rz) * r
        coord += t[i]
        coord *= np.float32(1.0 / step)
        out.append(np.rint(coord).astype(np.int32))
    return out, n_above


MAX_BITMAP_CELLS = 1 << 27  # 128 MB of bools; larger extents fall back to sorting


def unique_keys(key: np.ndarray, cells: int) -> np.ndarray:
    """Sorted distinct values of non-negative int keys below `cells`."""
    if cells <= MAX_BITMAP_CELLS:
        seen = np.zeros(cells, bool)
        seen[key] = True
        return np.flatnonzero(seen)
    key = np.sort(key)
    return key[np.r_[True, key[1:] != key[:-1]]]


def voxelize(points: np.ndarray, xy_step: float = 0.01, z_step: float = 0.1) -> np.ndarray:
    """Snap Nx3 points to the (xy_step, xy_step, z_step) grid and keep one per voxel: Mx3 int64
    voxel indices (multiply by the steps for metres)."""
    if len(points) == 0:
        return np.zeros((0, 3), np.int64)
    cols = [np.rint(points[:, i] / s).astype(np.int64)
            for i, s in enumerate((xy_step, xy_step, z_step))]
    return _unique_voxels(cols)


def _unique_voxels(cols: list[np.ndarray]) -> np.ndarray:
    lo = [int(c.min()) for c in cols]
    span = [int(c.max()) - l + 1 for c, l in zip(cols, lo)]
    key = ((cols[0] - lo[0]).astype(np.int64) * span[1] + (cols[1] - lo[1])) * span[2] \
        + (cols[2] - lo[2])
    key = unique_keys(key, span[0] * span[1] * span[2])
    iz = key % span[2]
    rest = key // span[2]
    return np.stack([rest // span[1] + lo[0], rest % span[1] + lo[1], iz + lo[2]], axis=1)


def padded_bounds(xy: np.ndarray, pad: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Per-axis (min, max) of Nx2 points, each padded by `pad` of the axis' extent."""
    lo, hi = xy.min(0), xy.max(0)
    extent = hi - lo
    return lo - pad * extent, hi + pad * extent


def pixel_indices(xy: np.ndarray, lo: np.ndarray, hi: np.ndarray, size: int) -> np.ndarray:
    """(col, row) int per point: round((p - min)/(max - min) * size) clipped to [0, size-1]."""
    span = np.where(hi - lo > 0, hi - lo, 1.0)
    px = np.rint((xy - lo) / span * size)
    return np.clip(px, 0, size - 1).astype(np.int64)


def density_maps(ranges: list[np.ndarray], poses: list[np.ndarray], *, size: int = 256,
                 min_range: float = 0.5, xy_step: float = 0.01, z_step: float = 0.1,
                 pad: float = 0.1, name: str = "") -> tuple[DensityMap, DensityMap]:
    """(full density map, below-horizon height-occupancy map) on one shared pixel grid."""
    steps = (xy_step, xy_step, z_step)
    full_cols: list[list[np.ndarray]] = [[], [], []]
    below_cols: list[list[np.ndarray]] = [[], [], []]
    for rng, pose in zip(ranges, poses):
        cols, n_above = _voxel_indices(rng, pose, min_range, steps)
        for i in range(3):
            full_cols[i].append(cols[i])
            below_cols[i].append(cols[i][n_above:])
    n = sum(len(c) for c in full_cols[0])
    if n < 3:
        raise InputError(f"home '{name}': empty density map ({n} points with range > "
                         f"{min_range} m from {len(ranges)} panoramas); check the depth maps")
    vox = _unique_voxels([np.concatenate(c) for c in full_cols])
    xy = vox[:, :2] * xy_step
    lo, hi = padded_bounds(xy, pad)
    if np.any(hi - lo <= 0):
        raise InputError(f"home '{name}': degenerate density map (all points on a line); "
                         "check the depth maps and poses")
    px = pixel_indices(xy, lo, hi, size)
    counts = np.bincount(px[:, 1] * size + px[:, 0], minlength=size * size).astype(np.float32)
    density = (counts / counts.max()).reshape(size, size)
    scale = ((hi - lo) / size).tolist()
    full = DensityMap(density, origin=lo.tolist(), scale=scale, name=name)

    occupancy = np.zeros(size * size, np.float32)
    below = [np.concatenate(c) for c in below_cols]
    if len(below[0]):
        bvox = _unique_voxels(below)
        bpx = pixel_indices(bvox[:, :2] * xy_step, lo, hi, size)
        z0 = int(bvox[:, 2].min())
        zspan = int(bvox[:, 2].max()) - z0 + 1
        pairs = unique_keys((bpx[:, 1] * size + bpx[:, 0]) * zspan + (bvox[:, 2] - z0),
                            size * size * zspan)
        occupancy = np.bincount(pairs // zspan, minlength=size * size).astype(np.float32)
        occupancy /= max(float(occupancy.max()), 1.0)
    below_map = DensityMap(occupancy.reshape(size, size), origin=lo.tolist(), scale=scale,
                           name=f"{name}/below")
    return full, below_map
