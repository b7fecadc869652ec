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
horizon (latitude < 0), and counts per pixel the occupied 100 mm height bins rather than points,
leaving out the floor band (the most populated bin and `floor_band` metres above it, so depth noise
on the floor does not stack up): the walkable floor is zero occurrences whatever the pixel size,
walls and furniture several, which is what the seed's 10 % occurrence threshold separates (see
docs/panofloor.md). Both maps are normalised by their maximum.

Speed (issue 6, same output bit for bit: tests/panofloor/test_density_equivalence.py): cached ray
tables, rotation terms with a zero coefficient skipped, panoramas back-projected two at a time on
two threads, int32 voxel keys, per-column voxel counts by row-wise uint8 additions (not
np.count_nonzero along an axis), and the below-horizon (pixel, height bin) flags bin-major so they
are counted the same way.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from engine import geometry
from engine.artifacts import DensityMap
from engine.errors import InputError


def _voxel_indices(range_map: np.ndarray, pose: np.ndarray, min_range: float,
                   steps: tuple[float, float, float]) -> tuple[list[np.ndarray], int]:
    """Per-axis int32 voxel indices of a panorama's valid pixels (flat 1D arrays, no Nx3 copies:
    this is the hot loop of the density map) and how many of them lie above the horizon.
    Rotation terms with an exactly zero coefficient (gravity-aligned poses: the z row and column)
    are skipped; adding a zero product changes no float, so the voxels are the same."""
    h, w = range_map.shape
    rng = range_map.reshape(-1)
    valid = rng > min_range
    n_valid = int(np.count_nonzero(valid))
    n_above = int(np.count_nonzero(valid[: (h // 2) * w]))
    rays = geometry.equirect_ray_components(h, w)
    if n_valid == len(rng):
        r = rng
    else:
        r, rays = rng[valid], [a[valid] for a in rays]
    R, t = pose[:3, :3].astype(np.float32), pose[:3, 3].astype(np.float32)
    out = []
    tmp = np.empty(n_valid, np.float32)
    for i, step in enumerate(steps):
        terms = [(c, comp) for c, comp in zip(R[i], rays) if c != 0] or [(R[i, 0], rays[0])]
        coord = np.multiply(terms[0][0], terms[0][1])
        for c, comp in terms[1:]:
            np.multiply(c, comp, out=tmp)
            coord += tmp
        coord *= r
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
    return np.rint(coord, out=np.empty(coord.shape, np.int32), casting="unsafe")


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
                 pad: float = 0.1, floor_band: float = 0.1,
                 name: str = "") -> tuple[DensityMap, DensityMap]:
    """(full density map, below-horizon height-occupancy map) on one shared pixel grid."""
    steps = (xy_step, xy_step, z_step)
    # panoramas are independent and numpy releases the GIL in its loops: two at a time (a pool
    # per call: a cached one would not survive a fork into a worker process)
    with ThreadPoolExecutor(max_workers=max(1, min(2, os.cpu_count() or 1))) as pool:
        per_pano = list(pool.map(lambda rp: _voxel_indices(rp[0], rp[1], min_range, steps),
                                 zip(ranges, poses)))
    per_pano = [(cols, n_above) for cols, n_above in per_pano if len(cols[0])]
    n = sum(len(cols[0]) for cols, _ in per_pano)
    if n < 3:
        raise InputError(f"home '{name}': empty density map ({n} points with range > "
                         f"{min_range} m from {len(ranges)} panoramas); check the depth maps")
    lo = [min(int(cols[i].min()) for cols, _ in per_pano) for i in range(3)]
    span = [max(int(cols[i].max()) for cols, _ in per_pano) - lo[i] + 1 for i in range(3)]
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
    # one pass over the points: each one's voxel column (x-major, int32 below 2**31) and height bin
    columns = span[0] * span[1]
    itype = np.int32 if columns * span[2] < 2**31 else np.int64
    xy_z = [_column_keys(cols, lo, span[1], itype) for cols, _ in per_pano]
    if columns * span[2] <= MAX_BITMAP_CELLS:
        # one flag per voxel (z-major), voxels per (x, y) column, summed over each pixel's columns
        seen = np.zeros(span[2] * columns, bool)
        for xy, iz in xy_z:
            key = np.multiply(iz, columns, dtype=itype)
            key += xy
            seen[key] = True
        per_column = _count_along_first(seen.reshape(span[2], columns)).reshape(span[0], span[1])
        summed = np.add.reduceat(np.add.reduceat(per_column, sx, axis=0, dtype=np.int64), sy, axis=1)
        counts = np.zeros((size, size), np.float64)
        counts[np.ix_(rows_px, cols_px)] = summed.T
    else:
        keys = [iz.astype(np.int64) * columns + xy for xy, iz in xy_z]
        uniq = unique_keys(np.concatenate(keys), 0)
        rest = uniq % columns
        col_of = np.repeat(cols_px, np.diff(np.r_[sx, span[0]]))
        row_of = np.repeat(rows_px, np.diff(np.r_[sy, span[1]]))
        flat = row_of[rest % span[1]] * size + col_of[rest // span[1]]
        counts = np.bincount(flat, minlength=size * size).astype(np.float64).reshape(size, size)
    below_bins = [(xy[n:], iz[n:]) for (xy, iz), (_, n) in zip(xy_z, per_pano)]
    occupancy = _height_bins(below_bins, span, sx, sy, cols_px, rows_px, size, band)
    full = DensityMap((counts / counts.max()).astype(np.float32), origin=blo.tolist(),
                      scale=scale, name=name)
    occupancy = (occupancy / max(float(occupancy.max()), 1.0)).astype(np.float32)
    below = DensityMap(occupancy, origin=blo.tolist(), scale=scale,
                       name=f"{name}/below")
    return full, below


def _column_keys(cols: list[np.ndarray], lo: list[int], span_y: int, itype) -> tuple[np.ndarray, np.ndarray]:
    """(voxel column (x - lo_x) * span_y + (y - lo_y), height bin z - lo_z) per point."""
    xy = np.subtract(cols[0], lo[0], dtype=itype)
    xy *= span_y
    y = np.subtract(cols[1], lo[1], dtype=itype)
    xy += y
    return xy, np.subtract(cols[2], lo[2], dtype=itype)


def _count_along_first(flags: np.ndarray) -> np.ndarray:
    """Per column, how many rows of a 2D bool array are set: row-wise uint8/uint16 additions
    (np.count_nonzero along an axis is a slow generic reduction)."""
    dtype = np.uint8 if flags.shape[0] < 256 else np.uint16 if flags.shape[0] < 65536 else np.int64
    return np.add.reduce(flags.view(np.uint8), axis=0, dtype=dtype)


def _axis_groups(first: int, count: int, step: float, lo: float, hi: float, size: int):
    """Pixel index of each voxel column along one axis (monotone), the start of each run of equal
    pixel indices, and the pixel index of each run."""
    coords = (first + np.arange(count)) * step
    px = pixel_indices(coords[:, None], np.array([lo]), np.array([hi]), size)[:, 0]
    starts = np.r_[0, np.flatnonzero(np.diff(px)) + 1]
    return starts, px[starts]


def _height_bins(below, span, sx, sy, cols_px, rows_px, size, band) -> np.ndarray:
    """Per pixel, the distinct height bins of the below-horizon points above the floor band. A
    (pixel, bin) pair is the same whether taken over points or voxels, so no voxel pass is needed.
    `below`: per panorama the (voxel column, height bin) of its below-horizon points."""
    if sum(len(iz) for _, iz in below) == 0:
        return np.zeros((size, size), np.float64)
    floor = int(np.argmax(sum(np.bincount(iz, minlength=span[2]) for _, iz in below)))
    top = span[2] - (floor + band + 1)  # height bins above the floor band
    if top <= 0:
        return np.zeros((size, size), np.float64)
    col_of = np.repeat(cols_px, np.diff(np.r_[sx, span[0]]))  # pixel column of each voxel x
    row_of = np.repeat(rows_px, np.diff(np.r_[sy, span[1]]))
    pixel_of_column = (row_of[None, :] * size + col_of[:, None]).astype(np.int64).reshape(-1)
    pairs = np.zeros(top * size * size, bool)  # bin-major: counted with row-wise additions
    for xy, iz in below:
        keep = np.flatnonzero(iz > floor + band)
        pix = pixel_of_column[xy[keep]]
        pix += (iz[keep].astype(np.int64) - (floor + band + 1)) * (size * size)
        pairs[pix] = True
    return _count_along_first(pairs.reshape(top, size * size)).astype(np.float64).reshape(size, size)


# -- flow steps ----------------------------------------------------------------------------------


def build_density(home, params: dict):
    """Step: the full and below-horizon maps of one home (HomeDepth -> HomeDensity)."""
    from flows.panofloor.artifacts import HomeDensity

    if home.error:
        return HomeDensity(home.name, error=home.error)
    try:
        full, below = density_maps(home.ranges, home.poses, name=home.name,
                                   size=int(params.get("size", 256)),
                                   min_range=float(params.get("min_range", 0.5)),
                                   xy_step=float(params.get("xy_step", 0.01)),
                                   z_step=float(params.get("z_step", 0.1)),
                                   pad=float(params.get("pad", 0.1)),
                                   floor_band=float(params.get("floor_band", 0.1)))
    except InputError as err:
        return HomeDensity(home.name, error=str(err))
    cams = np.array([T[:2, 3] for T in home.poses]) if home.poses else np.zeros((0, 2))
    return HomeDensity(home.name, full, below, full.to_pixels(cams), reference=home.gt_floorplan)


def density_image(density: np.ndarray) -> np.ndarray:
    """uint8 image of a normalised map (value x 255, as RoomFormer stores density.png)."""
    return np.clip(np.rint(np.asarray(density) * 255.0), 0, 255).astype(np.uint8)


def record_densities(recorder, topic: str, homes) -> None:
    for h in homes:
        if h.density is not None:
            recorder.log_image(f"{topic}/{h.name}/density", density_image(h.density.density))
            recorder.log_image(f"{topic}/{h.name}/below", density_image(h.below.density))


def denoise_home(home, denoiser):
    """Step: the denoiser plugin on one home's full map (HomeDensity -> HomeMap)."""
    from engine.errors import DoorwayError
    from flows.panofloor.artifacts import HomeMap

    if home.error:
        return HomeMap(home.name, error=home.error)
    try:
        return HomeMap(home.name, denoiser.denoise(home.density))
    except DoorwayError as err:
        return HomeMap(home.name, error=str(err))


def record_maps(recorder, topic: str, homes) -> None:
    for h in homes:
        if h.density is not None:
            recorder.log_image(f"{topic}/{h.name}", density_image(h.density.density))
