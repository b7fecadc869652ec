"""Panorama pixels to world voxels: the back-projection and deduplication shared by the
density maps and the maps counted on a given grid (plugins/densitymap/roomformer.py).
Points are snapped to `xy_step` in x/y and `z_step` in z and kept once per voxel (the
RoomFormer/HEAT preprocessing); the loops run in float32 in a fixed order because the voxels
depend on its rounding."""

from __future__ import annotations

import numpy as np

from engine import geometry

CHUNK = 1 << 16  # points per block: a block's float32 temporaries stay in the L2 cache


def blocks(start: int, stop: int):
    for a in range(start, stop, CHUNK):
        yield a, min(a + CHUNK, stop)


def voxel_indices(range_map: np.ndarray, pose: np.ndarray, min_range: float,
                   steps: tuple[float, float, float]) -> tuple[list[np.ndarray], int]:
    """Per-axis int32 voxel indices of a panorama's valid pixels (flat 1D arrays, no Nx3 copies:
    this is the hot loop of the density map) and how many of them lie above the horizon.

    Per axis i: round(((sum_j R[i, j] * ray_j) * range + t[i]) * (1 / step)), every operation in
    float32 and in that order (the voxels depend on its rounding). Rotation terms with an exactly
    zero coefficient (gravity-aligned poses: the z row and column) are skipped and a coefficient
    of exactly 1 is not multiplied: neither changes a float. The pixels go through in blocks of
    CHUNK so that the temporaries stay in cache."""
    h, w = range_map.shape
    rays = geometry.equirect_ray_components(h, w)
    rng = range_map.reshape(-1)
    valid = rng > min_range
    half = (h // 2) * w
    n_valid = int(np.count_nonzero(valid))
    n_above = int(np.count_nonzero(valid[:half]))
    R, t = pose[:3, :3].astype(np.float32), pose[:3, 3].astype(np.float32)
    axes = [[(c, j) for j, c in enumerate(R[i]) if c != 0] or [(R[i, 0], 0)] for i in range(3)]
    inv_steps = [np.float32(1.0 / step) for step in steps]
    out = [np.empty(n_valid, np.int32) for _ in range(3)]
    coord, tmp = np.empty(CHUNK, np.float32), np.empty(CHUNK, np.float32)
    done = 0
    for a, b in blocks(0, h * w):
        keep = valid[a:b]
        if keep.all():
            r, comps = rng[a:b], [comp[a:b] for comp in rays]
        else:
            r, comps = rng[a:b][keep], [comp[a:b][keep] for comp in rays]
        m = len(r)
        x, y = coord[:m], tmp[:m]
        for i, terms in enumerate(axes):
            (c, j), rest = terms[0], terms[1:]
            if c == 1 and not rest:  # 1 * ray is the ray itself
                np.multiply(comps[j], r, out=x)
            else:
                np.multiply(c, comps[j], out=x)
                for c, j in rest:
                    x += np.multiply(c, comps[j], out=y)
                x *= r
            x += t[i]
            x *= inv_steps[i]
            np.rint(x, out=out[i][done:done + m], casting="unsafe")
        done += m
    return out, n_above


MAX_BITMAP_CELLS = 1 << 27  # 128 MB of bools; larger extents fall back to sorting


def unique_keys(key: np.ndarray, cells: int) -> np.ndarray:
    """Sorted distinct values of non-negative int keys below `cells` (0: unknown bound, sort)."""
    if 0 < cells <= MAX_BITMAP_CELLS:
        seen = np.zeros(cells, bool)
        seen[key] = True
        return np.flatnonzero(seen)
    key = np.sort(key)
    return key[np.r_[True, key[1:] != key[:-1]]]


def snap(coord: np.ndarray, step: float) -> np.ndarray:
    """Voxel index along one axis: round(coord / step) (int32; coord may be overwritten)."""
    coord = np.multiply(coord, np.float32(1.0 / step), out=coord if coord.dtype == np.float32 else None)
    return np.rint(coord, out=np.empty(coord.shape, np.int32), casting="unsafe")


def voxelize(points: np.ndarray, xy_step: float = 0.01, z_step: float = 0.1) -> np.ndarray:
    """Snap Nx3 points to the (xy_step, xy_step, z_step) grid and keep one per voxel: Mx3 int64
    voxel indices (multiply by the steps for metres)."""
    if len(points) == 0:
        return np.zeros((0, 3), np.int64)
    cols = [snap(np.array(points[:, i], np.float32), s).astype(np.int64)
            for i, s in enumerate((xy_step, xy_step, z_step))]
    return unique_voxels(cols)


def unique_voxels(cols: list[np.ndarray]) -> np.ndarray:
    lo = [int(c.min()) for c in cols]
    span = [int(c.max()) - first + 1 for c, first in zip(cols, lo, strict=True)]
    key = ((cols[0] - lo[0]).astype(np.int64) * span[1] + (cols[1] - lo[1])) * span[2] \
        + (cols[2] - lo[2])
    key = unique_keys(key, span[0] * span[1] * span[2])
    iz = key % span[2]
    rest = key // span[2]
    return np.stack([rest // span[1] + lo[0], rest % span[1] + lo[1], iz + lo[2]], axis=1)
