"""The `roomformer` density map: posed panoramas to the map exactly as the RoomFormer/HEAT
preprocessing builds it.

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

Speed (the output is the same bit for bit as the plain algorithm's:
tests/panofloor/test_density_equivalence.py, tests/panofloor/test_density_exact.py): cached ray
tables; the pixels and then the points go through in blocks of CHUNK so that every temporary stays
in cache; rotation terms with a zero coefficient skipped; the panoramas back-projected two at a
time on two threads, then the full and the below-horizon map built side by side on the two
threads; int32 voxel keys; the voxel flags counted per column by row-wise uint8 additions (not
np.count_nonzero along an axis) and summed per pixel from a summed-area table (not
np.add.reduceat); the below-horizon (height bin, pixel) flags bin-major so they are counted the
same way, their pixels looked up with `take`; the floor bin from per-panorama height histograms
taken on the two threads with the back-projection.
"""

from __future__ import annotations

import dataclasses
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import cv2
import numpy as np

from engine.artifacts import DensityMap
from engine.errors import InputError
from engine.stages import DensityMapper
from plugins.densitymap import RoomformerDensityConfig
from plugins.densitymap.voxels import MAX_BITMAP_CELLS, blocks, unique_keys, unique_voxels, voxel_indices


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

    def pano_voxels(range_pose):
        cols, n_above = voxel_indices(*range_pose, min_range, steps)
        if len(cols[0]) == 0:
            return None
        extent = [(int(c.min()), int(c.max())) for c in cols]
        # below-horizon points per height bin, from the panorama's lowest bin (the floor)
        return _PanoPoints(cols, n_above, extent, np.bincount(cols[2][n_above:] - extent[2][0]))

    # numpy releases the GIL in its loops: the panoramas two at a time, then the two maps side by
    # side (a pool per call: a cached one would not survive a fork into a worker process)
    with ThreadPoolExecutor(max_workers=max(1, min(2, os.cpu_count() or 1))) as pool:
        panos = [p for p in pool.map(pano_voxels, zip(ranges, poses, strict=True)) if p is not None]
        n = sum(len(p.cols[0]) for p in panos)
        if n < 3:
            raise InputError(f"home '{name}': empty density map ({n} points with range > "
                             f"{min_range} m from {len(ranges)} panoramas); check the depth maps")
        lo = [min(p.extent[i][0] for p in panos) for i in range(3)]
        span = [max(p.extent[i][1] for p in panos) - lo[i] + 1 for i in range(3)]
        # the extreme voxels exist, so the padded bounds follow from lo/span directly
        vlo = np.array(lo[:2], float) * xy_step
        vhi = (np.array(lo[:2]) + np.array(span[:2]) - 1) * xy_step
        blo, bhi = vlo - pad * (vhi - vlo), vhi + pad * (vhi - vlo)
        if np.any(bhi - blo <= 0):
            raise InputError(f"home '{name}': degenerate density map (all points on a line); "
                             "check the depth maps and poses")
        grid = _PixelGrid(size, *_axis_groups(lo[0], span[0], xy_step, blo[0], bhi[0], size),
                          *_axis_groups(lo[1], span[1], xy_step, blo[1], bhi[1], size))
        points = [(p.cols, p.n_above) for p in panos]
        counts = pool.submit(_voxel_counts, points, lo, span, grid)
        # the floor: the height bin holding most below-horizon points; `floor_band` above it too
        # is left out of the below-horizon map
        points_per_bin = np.zeros(span[2], np.int64)
        for p in panos:
            start = p.extent[2][0] - lo[2]
            points_per_bin[start:start + len(p.below_bins)] += p.below_bins
        first_bin = max(int(np.argmax(points_per_bin)) + int(round(floor_band / z_step)) + 1, 0)
        occupancy = _height_bin_counts(points, lo, span, grid, first_bin)
        counts = counts.result()
    scale = ((bhi - blo) / size).tolist()
    full = DensityMap((counts / counts.max()).astype(np.float32), origin=blo.tolist(),
                      scale=scale, name=name)
    occupancy = (occupancy / max(float(occupancy.max()), 1.0)).astype(np.float32)
    below = DensityMap(occupancy, origin=blo.tolist(), scale=scale,
                       name=f"{name}/below")
    return full, below


@dataclass
class _PanoPoints:
    cols: list
    """Per-axis int32 voxel indices of the panorama's points, those above the horizon first."""
    n_above: int
    extent: list
    """(min, max) voxel index per axis."""
    below_bins: np.ndarray
    """Below-horizon points per height bin, from the lowest bin extent[2][0]."""


@dataclass
class _PixelGrid:
    """Which map pixel each voxel column falls in: along x (and y), the voxel columns form runs
    of equal pixel index; `x_starts` are the runs' first voxel offsets, `x_pixels` their pixels."""

    size: int
    x_starts: np.ndarray
    x_pixels: np.ndarray
    y_starts: np.ndarray
    y_pixels: np.ndarray

    def pixel_of_x(self, span_x: int) -> np.ndarray:
        """Pixel column of each voxel x offset (0 .. span_x - 1)."""
        return np.repeat(self.x_pixels, np.diff(np.r_[self.x_starts, span_x]))

    def pixel_of_y(self, span_y: int) -> np.ndarray:
        return np.repeat(self.y_pixels, np.diff(np.r_[self.y_starts, span_y]))


def _point_blocks(points, below_only: bool = False):
    """(panorama's int32 voxel indices, block start, block end) in blocks of CHUNK points, those
    above the horizon first (unless `below_only`): the blocks' temporaries stay in cache."""
    for cols, n_above in points:
        if not below_only:
            yield from ((cols, a, b) for a, b in blocks(0, n_above))
        yield from ((cols, a, b) for a, b in blocks(n_above, len(cols[0])))


def _voxel_counts(points, lo, span, grid: _PixelGrid) -> np.ndarray:
    """Full map: per pixel, the distinct voxels of all points (float64 size x size). Voxel key
    ((z - lo_z) * span_x + x - lo_x) * span_y + y - lo_y (z-major), in int32 where it fits; one
    flag per voxel, else (extent over MAX_BITMAP_CELLS) the sorted distinct keys."""
    size, columns = grid.size, span[0] * span[1]
    itype = np.int32 if span[2] * columns < 2**31 else np.int64
    bitmap = span[2] * columns <= MAX_BITMAP_CELLS
    seen = np.zeros(span[2] * columns, bool) if bitmap else None
    keys = []
    for (ix, iy, iz), a, b in _point_blocks(points):
        key = np.subtract(iz[a:b], lo[2], dtype=itype)
        key *= span[0]
        key += np.subtract(ix[a:b], lo[0], dtype=itype)
        key *= span[1]
        key += np.subtract(iy[a:b], lo[1], dtype=itype)
        if bitmap:
            seen[key.astype(np.intp)] = True
        else:
            keys.append(key.astype(np.int64))
    if bitmap:
        # voxels per (x, y) column, summed over each pixel's columns
        per_column = _count_along_first(seen.reshape(span[2], -1)).reshape(span[0], span[1])
        counts = np.zeros((size, size), np.float64)
        counts[np.ix_(grid.y_pixels, grid.x_pixels)] = \
            _box_sums(per_column, grid.x_starts, grid.y_starts).T
        return counts
    column = unique_keys(np.concatenate(keys), 0) % columns
    flat = grid.pixel_of_y(span[1])[column % span[1]] * size \
        + grid.pixel_of_x(span[0])[column // span[1]]
    return np.bincount(flat, minlength=size * size).astype(np.float64).reshape(size, size)


def _height_bin_counts(points, lo, span, grid: _PixelGrid, first_bin: int) -> np.ndarray:
    """Below-horizon map: per pixel, the distinct height bins from `first_bin` (z - lo_z) up of the
    points below the horizon. One flag per (height bin, pixel), bin-major so that they are
    counted by row-wise additions, the lower bins all in one spare row 0. A (pixel, bin) pair is the
    same whether taken over points or voxels, so no voxel pass is needed."""
    size = grid.size
    bins = span[2] - first_bin
    if bins <= 0:
        return np.zeros((size, size), np.float64)
    fits = (bins + 1) * size * size < 2**31 and max(span[0], span[1]) < 2**31
    itype = np.int32 if fits else np.int64
    # flag rows: 0 for the bins below first_bin, then one per bin (the + 1 rides on row_start)
    col_of = grid.pixel_of_x(span[0]).astype(itype)
    row_start = (grid.pixel_of_y(span[1]) * size + size * size).astype(itype)
    pairs = np.zeros((bins + 1) * size * size, bool)
    for (ix, iy, iz), a, b in _point_blocks(points, below_only=True):
        key = np.subtract(iz[a:b], lo[2] + first_bin, dtype=itype)
        np.maximum(key, -1, out=key)
        key *= size * size
        key += col_of.take(np.subtract(ix[a:b], lo[0], dtype=itype))  # take: twice as fast as []
        key += row_start.take(np.subtract(iy[a:b], lo[1], dtype=itype))
        pairs[key.astype(np.intp)] = True
    counted = pairs.reshape(bins + 1, size * size)[1:]
    return _count_along_first(counted).astype(np.float64).reshape(size, size)


def _box_sums(values: np.ndarray, starts_0: np.ndarray, starts_1: np.ndarray) -> np.ndarray:
    """int64 sums of a 2D array over the blocks between consecutive run starts along each axis,
    from its summed-area table (np.add.reduceat is slow on small integers)."""
    exact = values.dtype == np.uint8 and values.size < 2**23  # int32 sums cannot overflow
    table = cv2.integral(values if exact else values.astype(np.float64),
                         sdepth=cv2.CV_32S if exact else cv2.CV_64F)
    corners = table[np.r_[starts_0, values.shape[0]]][:, np.r_[starts_1, values.shape[1]]]
    corners = corners.astype(np.int64)
    return corners[1:, 1:] - corners[:-1, 1:] - corners[1:, :-1] + corners[:-1, :-1]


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


class RoomformerDensity(DensityMapper):
    """See this module's docstring and plugins.densitymap.RoomformerDensityConfig."""

    Config = RoomformerDensityConfig

    def maps(self, ranges, poses, name: str = "") -> tuple[DensityMap, DensityMap]:
        return density_maps(ranges, poses, name=name, **dataclasses.asdict(self.config))

    def on_grid(self, ranges, poses, grid: DensityMap) -> np.ndarray:
        return gt_on_grid(ranges, poses, grid, dataclasses.asdict(self.config))


def gt_on_grid(ranges, poses, grid: DensityMap, params: dict) -> np.ndarray:
    """Density of the exact range counted on another map's grid (same preprocessing: 10 mm / 100
    mm voxels, one count per voxel, pixel = round((p - min)/(max - min) * size)); points outside
    the grid are dropped rather than piled on its border."""
    size = grid.density.shape[0]
    steps = (params["xy_step"], params["xy_step"], params["z_step"])
    per = [voxel_indices(r, p, params["min_range"], steps)[0] for r, p in zip(ranges, poses, strict=True)]
    cols = [np.concatenate([c[i] for c in per]).astype(np.int64) for i in range(3)]
    out = np.zeros((size, size), np.float32)
    if len(cols[0]) == 0:
        return out
    vox = unique_voxels(cols)
    xy = vox[:, :2] * params["xy_step"]
    lo = np.asarray(grid.origin, float)
    span = np.asarray(grid.scale, float) * size
    px = np.rint((xy - lo) / span * size).astype(np.int64)
    keep = ((px >= 0) & (px < size)).all(1)
    counts = np.bincount(px[keep, 1] * size + px[keep, 0], minlength=size * size)
    counts = counts.reshape(size, size).astype(np.float32)
    return counts / max(float(counts.max()), 1.0)
