"""The density map's speed work (issue 6) keeps its output: the optimised `density_maps` against a
frozen copy of the implementation before it, bit for bit, on panoramas with closed-form range."""

import numpy as np
import pytest

from engine import geometry
from engine.artifacts import DensityMap
from engine.errors import InputError
from plugins.densitymap import roomformer as D
from synthhome import cast, grid_home

# ---- frozen copy of plugins/densitymap/roomformer.py (density_maps and helpers) before the speed work ----
# (the oracle of the test below; not used anywhere else)

def _voxel_indices(range_map: np.ndarray, pose: np.ndarray, min_range: float,
                   steps: tuple[float, float, float]) -> tuple[list[np.ndarray], int]:
    """Per-axis int32 voxel indices of a panorama's valid pixels (flat 1D arrays, no Nx3 copies:
    this is the hot loop of the density map) and how many of them lie above the horizon."""
    h, w = range_map.shape
    rng = range_map.reshape(-1)
    valid = rng > min_range
    n_above = int(np.count_nonzero(valid[: (h // 2) * w]))
    r = rng[valid]
    rx, ry, rz = (a[valid] for a in geometry.equirect_ray_components(h, w))
    R, t = pose[:3, :3].astype(np.float32), pose[:3, 3].astype(np.float32)
    out = []
    for i, step in enumerate(steps):
        coord = (R[i, 0] * rx + R[i, 1] * ry + R[i, 2] * rz) * r
        coord += t[i]
        out.append(snap(coord, step))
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
    return np.rint(coord).astype(np.int32)


def voxelize(points: np.ndarray, xy_step: float = 0.01, z_step: float = 0.1) -> np.ndarray:
    """Snap Nx3 points to the (xy_step, xy_step, z_step) grid and keep one per voxel: Mx3 int64
    voxel indices (multiply by the steps for metres)."""
    if len(points) == 0:
        return np.zeros((0, 3), np.int64)
    cols = [snap(np.array(points[:, i], np.float32), s).astype(np.int64)
            for i, s in enumerate((xy_step, xy_step, z_step))]
    return _unique_voxels(cols)


def _unique_voxels(cols: list[np.ndarray]) -> np.ndarray:
    lo = [int(c.min()) for c in cols]
    span = [int(c.max()) - first + 1 for c, first in zip(cols, lo, strict=True)]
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


def legacy_density_maps(ranges: list[np.ndarray], poses: list[np.ndarray], *, size: int = 256,
                 min_range: float = 0.5, xy_step: float = 0.01, z_step: float = 0.1,
                 pad: float = 0.1, floor_band: float = 0.1,
                 name: str = "") -> tuple[DensityMap, DensityMap]:
    """(full density map, below-horizon height-occupancy map) on one shared pixel grid."""
    steps = (xy_step, xy_step, z_step)
    per_pano = [_voxel_indices(rng, pose, min_range, steps) for rng, pose in zip(ranges, poses, strict=True)]
    per_pano = [(cols, n_above) for cols, n_above in per_pano if len(cols[0])]
    n = sum(len(cols[0]) for cols, _ in per_pano)
    if n < 3:
        raise InputError(f"home '{name}': empty density map ({n} points with range > "
                         f"{min_range} m from {len(ranges)} panoramas); check the depth maps")
    lo = [min(int(cols[i].min()) for cols, _ in per_pano) for i in range(3)]
    span = [max(int(cols[i].max()) for cols, _ in per_pano) - lo[i] + 1 for i in range(3)]
    # z-major voxel keys: ((z * X) + x) * Y + y
    keys = [((cols[2] - lo[2]).astype(np.int64) * span[0] + (cols[0] - lo[0])) * span[1]
            + (cols[1] - lo[1]) for cols, _ in per_pano]
    # the extreme voxels exist, so the padded bounds follow from lo/span directly
    vlo = np.array(lo[:2], float) * xy_step
    vhi = (np.array(lo[:2]) + np.array(span[:2]) - 1) * xy_step
    blo, bhi = vlo - pad * (vhi - vlo), vhi + pad * (vhi - vlo)
    if np.any(bhi - blo <= 0):
        raise InputError(f"home '{name}': degenerate density map (all points on a line); "
                         "check the depth maps and poses")
    scale = ((bhi - blo) / size).tolist()
    band = int(round(floor_band / z_step))
    sx, cols_px = _axis_groups(lo[0], span[0], xy_step, blo[0], bhi[0], size)
    sy, rows_px = _axis_groups(lo[1], span[1], xy_step, blo[1], bhi[1], size)
    if span[0] * span[1] * span[2] <= MAX_BITMAP_CELLS:
        # one flag per voxel (z-major), voxels per (x, y) column, summed over each pixel's columns
        seen = np.zeros(span[2] * span[0] * span[1], bool)
        for key in keys:
            seen[key] = True
        per_column = np.count_nonzero(seen.reshape(span[2], -1), axis=0).reshape(span[0], span[1])
        summed = np.add.reduceat(np.add.reduceat(per_column, sx, axis=0), sy, axis=1)
        counts = np.zeros((size, size), np.float64)
        counts[np.ix_(rows_px, cols_px)] = summed.T
    else:
        uniq = unique_keys(np.concatenate(keys), 0)
        rest = uniq % (span[0] * span[1])
        col_of = np.repeat(cols_px, np.diff(np.r_[sx, span[0]]))
        row_of = np.repeat(rows_px, np.diff(np.r_[sy, span[1]]))
        flat = row_of[rest % span[1]] * size + col_of[rest // span[1]]
        counts = np.bincount(flat, minlength=size * size).astype(np.float64).reshape(size, size)
    occupancy = _height_bins(per_pano, lo, span, sx, sy, cols_px, rows_px, size, band)
    full = DensityMap((counts / counts.max()).astype(np.float32), origin=blo.tolist(),
                      scale=scale, name=name)
    occupancy = (occupancy / max(float(occupancy.max()), 1.0)).astype(np.float32)
    below = DensityMap(occupancy, origin=blo.tolist(), scale=scale,
                       name=f"{name}/below")
    return full, below


def _axis_groups(first: int, count: int, step: float, lo: float, hi: float, size: int):
    """Pixel index of each voxel column along one axis (monotone), the start of each run of equal
    pixel indices, and the pixel index of each run."""
    coords = (first + np.arange(count)) * step
    px = pixel_indices(coords[:, None], np.array([lo]), np.array([hi]), size)[:, 0]
    starts = np.r_[0, np.flatnonzero(np.diff(px)) + 1]
    return starts, px[starts]


def _height_bins(per_pano, lo, span, sx, sy, cols_px, rows_px, size, band) -> np.ndarray:
    """Per pixel, the distinct height bins of the below-horizon points above the floor band. A
    (pixel, bin) pair is the same whether taken over points or voxels, so no voxel pass is needed."""
    col_of = np.repeat(cols_px, np.diff(np.r_[sx, span[0]]))  # pixel column of each voxel x
    row_of = np.repeat(rows_px, np.diff(np.r_[sy, span[1]]))
    below = [(c[0][n:] - lo[0], c[1][n:] - lo[1], c[2][n:] - lo[2]) for c, n in per_pano]
    iz_all = np.concatenate([z for _, _, z in below])
    if len(iz_all) == 0:
        return np.zeros((size, size), np.float64)
    floor = int(np.argmax(np.bincount(iz_all)))
    pairs = np.zeros(size * size * span[2], bool)
    for ix, iy, iz in below:
        keep = iz > floor + band
        pix = row_of[iy[keep]] * size + col_of[ix[keep]]
        pairs[pix.astype(np.int64) * span[2] + iz[keep]] = True
    return np.count_nonzero(pairs.reshape(size * size, span[2]), axis=1).astype(np.float64).reshape(size, size)


# ---- the comparison ----


def _maps_equal(a, b):
    for x, y in zip(a, b, strict=True):
        assert x.density.dtype == y.density.dtype
        np.testing.assert_array_equal(x.density, y.density)
        assert x.origin == y.origin and x.scale == y.scale and x.name == y.name


@pytest.fixture(scope="module")
def home_panos():
    home = grid_home(2, 2)
    out = []
    for k, room in enumerate(home.rooms):
        pos = np.r_[room.mean(0), 1.5 + 0.05 * k]
        yaw = 0.3 + 1.7 * k
        out.append((cast(home, pos, 128, yaw=yaw), geometry.yaw_pose(pos, yaw)))
    return out


def test_density_maps_match_the_original_on_exact_range(home_panos):
    ranges, poses = [r for r, _ in home_panos], [p for _, p in home_panos]
    _maps_equal(D.density_maps(ranges, poses, name="h"), legacy_density_maps(ranges, poses, name="h"))


def test_density_maps_match_the_original_with_noise_holes_and_other_settings(home_panos):
    rng = np.random.default_rng(3)
    ranges = [np.where(rng.random(r.shape) < 0.1, 0.0, r * (1 + 0.02 * rng.standard_normal(r.shape)))
              .astype(np.float32) for r, _ in home_panos]
    poses = [p for _, p in home_panos]
    c, s = np.cos(0.03), np.sin(0.03)  # a slightly tilted camera: no zero rotation terms
    poses[1] = poses[1].copy()
    poses[1][:3, :3] = poses[1][:3, :3] @ np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    for kw in ({}, {"size": 128, "floor_band": 0.3, "pad": 0.05}, {"xy_step": 0.02, "z_step": 0.05}):
        _maps_equal(D.density_maps(ranges, poses, **kw), legacy_density_maps(ranges, poses, **kw))


def test_the_huge_extent_fallback_matches_too(home_panos, monkeypatch):
    ranges, poses = [r for r, _ in home_panos[:2]], [p for _, p in home_panos[:2]]
    monkeypatch.setattr(D, "MAX_BITMAP_CELLS", 1000)  # force the sort-based branch
    _maps_equal(D.density_maps(ranges, poses), legacy_density_maps(ranges, poses))
