"""Gravity-aware wall snapping for predicted panorama range (the `net` plugin's `layout` switch).

A monocular network's range errors are smooth and vary along a wall, so its walls lean and
bulge, and in a floor-plane density map they become bands with rounded corners. A gravity-
aligned panorama with a metric pose gives two things the network does not have to guess: which
way is down and how high the camera is above the floor. The HorizonNet / LED2-Net principle
follows: the latitude at which a column's floor ends is read more reliably than the range of
the wall above it, and with the camera height h it fixes the wall's horizontal distance,
D = h / tan(-lat_b).

1. Floor boundary from depth. Per column, from the bottom row (the nadir) upwards, the
   predicted points are floor while they stay within `tolerance` of the predicted floor level
   (the median height of the points seen steeply downwards, which absorbs a global scale error);
   the first point above it is the boundary, located to a fraction of a row by interpolating
   the height. That point lies `tolerance` above the floor, so D = (h - tolerance) / tan(-lat).
2. Floor boundary from the image (`edge_window` > 0): within that many radians of latitude
   around the depth boundary's wall foot, the strongest colour change between two rows of the
   full-resolution image (rows blurred along longitude so texture averages out, the peak
   interpolated to a fraction of a row) is the floor-wall edge, and D = h / tan(-lat_edge). The
   network works at 128x64, the image has four times the rows: at a wall 3 m away one working
   row is ~0.4 m of distance.
3. A median over `median_columns` neighbouring columns removes isolated misses. With
   `fit="polygon"` the columns' distances are then replaced by straight walls fitted to them
   (net_polygon.py: each column gets its ray's intersection with its wall; `fit_settings` are
   layout_distances' keywords plus `votes`, vertical_votes' keywords, None = every column
   with a floor boundary votes).
4. Snapping: every point of the column above the wall's foot and below the predicted ceiling
   whose predicted horizontal distance is within `margin` x D (at least MIN_MARGIN) of D is the
   wall and is moved onto the vertical wall at D (range D / cos(lat)); points nearer (clutter in
   front of the wall) or farther (seen through an opening) keep their prediction. Optionally
   (`flatten_floor`) the floor run below the foot is put on the floor plane (range
   h / sin(-lat)).

A column whose bottom row is not floor, whose floor reaches the horizon or whose wall would be
nearer than `min_distance` is left as predicted.
"""

from __future__ import annotations

import warnings

import numpy as np

from engine.geometry import equirect_to_lonlat

STEEP_DOWN = np.deg2rad(-60.0)  # points below this latitude give the predicted floor level
STEEP_UP = np.deg2rad(60.0)  # points above this latitude give the predicted ceiling level
MIN_MARGIN = 0.2  # metres: the wall band never gets narrower than this
EDGE_CONTRAST = 3.0  # a floor-wall edge is this many times the column's median row change


def row_latitudes(height: int) -> np.ndarray:
    """Latitude of each row centre (engine.geometry's convention: row 0 at the zenith)."""
    return equirect_to_lonlat(0, np.arange(height), 1, height)[1]


def snap_walls(range_map: np.ndarray, camera_height: float | None, *, tolerance: float = 0.2,
               margin: float = 0.08, min_distance: float = 0.2,
               max_distance: float = 20.0, image: np.ndarray | None = None,
               edge_window: float = 0.0, median_columns: int = 0,
               flatten_floor: bool = False, fit: str = "columns",
               fit_settings: dict | None = None, drop_beyond: float = 0.0,
               refine=None) -> tuple[np.ndarray, np.ndarray]:
    """(snapped range HxW float32, per-column wall distance W float64, NaN where a column was
    left as predicted). `camera_height` is metres above the floor; None = the predicted floor
    level's depth below the camera. Invalid (0) pixels stay 0. `refine(boundary, fitted)`, if
    given, maps the per-column boundary distances and the fitted walls' distances (W, NaN where
    unknown) to the wall distances used for snapping (the wall head, net_walls_model.py).
    `drop_beyond` > 0 drops (sets to 0) the points above a column's wall foot that lie more
    than (1 + drop_beyond) x D away: seen through an opening, with the range the network
    guessed for the next room."""
    r = np.asarray(range_map, np.float64)
    h_img, w_img = r.shape
    lat = row_latitudes(h_img)[:, None]
    valid = r > 0
    z = r * np.sin(lat)  # height relative to the camera
    horiz = r * np.cos(lat)
    steep = valid & (lat < STEEP_DOWN)
    if not steep.any():
        return range_map.astype(np.float32, copy=True), np.full(w_img, np.nan)
    floor_level = float(np.median(z[steep]))  # predicted floor, relative to the camera
    h = -floor_level if camera_height is None else float(camera_height)
    if h <= tolerance:
        return range_map.astype(np.float32, copy=True), np.full(w_img, np.nan)

    # the floor run of each column, from the nadir up to the first point above the floor level
    above = (z > floor_level + tolerance) | ~valid
    lower = lat[:, 0] < 0
    above[~lower] = True  # the floor never reaches the horizon
    k = h_img - 1 - np.argmax(above[::-1], axis=0)  # boundary row (lowest non-floor row)
    has_floor = ~above[-1] & (k < h_img - 1) & valid[np.clip(k, 0, h_img - 1), np.arange(w_img)]
    cols = np.arange(w_img)
    kb = np.clip(k + 1, 0, h_img - 1)  # last floor row
    # interpolate the latitude where the height crosses floor_level + tolerance
    z_top, z_bot = z[k, cols], z[kb, cols]
    thresh = floor_level + tolerance
    t = np.clip((thresh - z_bot) / np.maximum(z_top - z_bot, 1e-9), 0.0, 1.0)
    lat_x = lat[kb, 0] + t * (lat[k, 0] - lat[kb, 0])
    has_floor &= lat_x < -1e-3
    with np.errstate(divide="ignore", invalid="ignore"):
        wall = (h - tolerance) / np.tan(-lat_x)
    if image is not None and edge_window > 0 and np.shape(image)[:2] == r.shape:
        # the wall foot at the image's floor-wall edge near the depth boundary (z = 0 there)
        lat_e = edge_latitudes(image, -np.arctan(h / np.where(has_floor, wall, 1.0)), edge_window)
        ok = has_floor & np.isfinite(lat_e) & (lat_e < -1e-3)
        with np.errstate(divide="ignore", invalid="ignore"):
            wall = np.where(ok, h / np.tan(-np.where(ok, lat_e, -1.0)), wall)
    wall = np.where(has_floor, wall, np.nan)
    if median_columns > 0:
        wall = np.where(has_floor, nan_median_wrap(wall, median_columns), np.nan)
    has_floor &= (wall >= min_distance) & (wall <= max_distance)
    wall = np.where(has_floor, wall, np.nan)
    boundary = wall.copy()  # per-column distances before any fit
    if fit == "polygon":
        from plugins.panodepth.net_polygon import layout_distances, vertical_votes

        settings = dict(fit_settings or {})
        vote_settings = settings.pop("votes", None)
        vote = has_floor if vote_settings is None else \
            vertical_votes(horiz, lat, valid, wall, h, **vote_settings)
        fitted, _ = layout_distances(wall, vote, **settings)
        wall = np.where(np.isfinite(fitted), fitted, wall)
        has_floor = np.isfinite(wall) & (wall >= min_distance) & (wall <= max_distance)
        wall = np.where(has_floor, wall, np.nan)
    if refine is not None:
        wall = np.asarray(refine(boundary, wall), np.float64)
        has_floor = np.isfinite(wall) & (wall >= min_distance) & (wall <= max_distance)
        wall = np.where(has_floor, wall, np.nan)

    # the ceiling: points from the zenith down while they stay near the predicted ceiling level
    steep_up = valid & (lat > STEEP_UP)
    rows = np.arange(h_img)[:, None]
    first = np.zeros(w_img, int)
    if steep_up.any():
        ceiling_level = float(np.median(z[steep_up]))
        below_ceiling = ~((z > ceiling_level - tolerance) & valid)
        below_ceiling[lat[:, 0] < 0] = True
        first = np.argmax(below_ceiling, axis=0)  # first row from the zenith below the ceiling
    out = r.copy()
    band = np.maximum(MIN_MARGIN, margin * np.where(has_floor, wall, 0.0))[None, :]
    # wall rows: above the wall's foot (its latitude from D), below the ceiling
    foot = -np.arctan(h / np.where(has_floor, wall, np.inf))
    near = has_floor[None, :] & valid & (rows >= first[None, :]) & (lat > foot[None, :]) \
        & (np.abs(horiz - np.where(has_floor, wall, 0.0)[None, :]) <= band)
    fill = np.broadcast_to(np.where(has_floor, wall, 0.0)[None, :] / np.cos(lat), r.shape)
    out[near] = fill[near]
    if drop_beyond > 0:
        far = has_floor[None, :] & valid & (lat > foot[None, :]) \
            & (horiz > np.where(has_floor, wall, np.inf)[None, :] * (1.0 + drop_beyond))
        out[far] = 0.0
    if flatten_floor:
        # the floor run below the wall's foot lies on the floor plane: range h / sin(-lat)
        floor = has_floor[None, :] & valid & (rows > k[None, :]) & (lat < foot[None, :])
        plane = np.broadcast_to(h / np.sin(-np.minimum(lat, -1e-6)), r.shape)
        out[floor] = plane[floor]
    return out.astype(np.float32), wall


def edge_latitudes(image: np.ndarray, lat_guess: np.ndarray, window: float) -> np.ndarray:
    """Per column, the latitude of the strongest downward colour change (floor below, wall
    above) within `window` radians of `lat_guess`: the floor-wall edge at the image's full
    resolution; NaN where the column has no clear edge there."""
    img = np.asarray(image, np.float32)
    h_img, w_img = img.shape[:2]
    # smoothing along the row keeps horizontal edges and averages texture out
    smooth = _blur_rows(img, 2)
    grad = np.abs(np.diff(smooth, axis=0)).sum(axis=2)  # (H-1) x W: edge between rows v, v+1
    rows_guess = (np.pi / 2 - lat_guess) / np.pi * h_img - 0.5
    half = max(1, int(round(window / np.pi * h_img)))
    cols = np.arange(w_img)
    base = np.clip(np.rint(rows_guess).astype(int), 0, h_img - 2)
    offs = np.arange(-half, half + 1)
    cand = np.clip(base[None, :] + offs[:, None], 0, h_img - 2)
    g = grad[cand, cols[None, :]]
    best = np.argmax(g, axis=0)
    strength = g[best, cols]
    typical = np.median(grad, axis=0)
    # sub-row position: the vertex of the parabola through the peak and its two neighbours
    lo, hi = g[np.maximum(best - 1, 0), cols], g[np.minimum(best + 1, len(offs) - 1), cols]
    curv = lo - 2 * strength + hi
    shift = np.where((best > 0) & (best < len(offs) - 1) & (curv < 0),
                     0.5 * (lo - hi) / np.where(curv < 0, curv, -1.0), 0.0)
    edge_row = cand[best, cols] + 1.0 + np.clip(shift, -0.5, 0.5)  # edge between rows v, v + 1
    lat = np.pi / 2 - edge_row / h_img * np.pi
    # an edge must stand out of the column's typical row-to-row change (texture, shading)
    return np.where(strength > EDGE_CONTRAST * typical + 1e-3, lat, np.nan)


def _blur_rows(img: np.ndarray, radius: int) -> np.ndarray:
    """Box blur along longitude (wrapping at the seam)."""
    out = img.copy()
    for s in range(1, radius + 1):
        out += np.roll(img, s, axis=1) + np.roll(img, -s, axis=1)
    return out / (2 * radius + 1)


def nan_median_wrap(values: np.ndarray, radius: int) -> np.ndarray:
    """Median over each element's 2 * radius + 1 neighbours (wrapping), NaNs ignored (NaN where
    the whole window is)."""
    padded = np.concatenate([values[-radius:], values, values[:radius]])
    windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * radius + 1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN windows
        return np.nanmedian(windows, axis=1)

