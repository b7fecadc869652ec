"""The `layout` labeller: doors and windows read off a photograph along the walls of its room
layout (pano_depth `layout`), no learned weights.

The flow hands the labeller the panorama's predicted range (`labels_with_range`; `labels`
alone solves the panorama's layout itself); from its rows
at the horizon each column's wall distance D is read, from the pose the camera height h. The
image gives the boundary evidence of plugins/panodepth/layout_evidence.py (the same settings as
the depth plugin: `evidence`). Per column of the wall chain:

- **Door** (or a passage): the floor does not end at the wall. Farther along the floor than
  the wall (beyond `beyond_factor` x D) a floor-wall boundary is clear (its evidence, weighted
  by how floor-like the pixels before it are, over `beyond_strong`): the next room's wall foot,
  seen through the opening. (The evidence at the wall's own foot says little: the floor
  often changes material under a door.) Runs of such columns
  (gaps of `gap_columns` closed) spanning `min_door` to `max_door` metres along the wall are
  labelled door from the floor up to `door_top` metres.
- **Window**: on the wall between `window_bottom` and `window_top` metres above the floor,
  at least `window_fraction` of the pixels are brighter than the panorama's wall (the median
  lightness of its wall pixels) by `window_contrast` (Lab L): daylight. Runs spanning at least
  `min_window` metres are labelled window over that band.

Everything else is `none`. The flow places the labelled pixels through the predicted range on
the floorplan's walls (the `openings` stage, plugins/openings/labelled.py).
"""

from __future__ import annotations

import numpy as np

from engine import geometry
from engine.artifacts import SEM, Panorama
from engine.stages import PanoramaSemantics
from plugins.panosemantics import PhotoOpeningsConfig


def close_gaps(flags: np.ndarray, gap: int) -> np.ndarray:
    """Cyclic bool runs with holes of at most `gap` False entries filled."""
    if gap <= 0 or flags.all() or not flags.any():
        return flags
    out = flags.copy()
    n = len(flags)
    idx = np.flatnonzero(flags)
    nxt = np.roll(idx, -1)
    for a, b in zip(idx, nxt, strict=True):
        hole = (b - a - 1) % n
        if 0 < hole <= gap:
            out[(a + 1 + np.arange(hole)) % n] = True
    return out


def ring_runs(flags: np.ndarray) -> list[np.ndarray]:
    """Column indices of each cyclic run of True."""
    n = len(flags)
    if flags.all():
        return [np.arange(n)]
    if not flags.any():
        return []
    start = int(np.flatnonzero(~flags)[0])
    rolled = np.roll(flags, -start)
    runs, cur = [], []
    for i, f in enumerate(rolled):
        if f:
            cur.append((i + start) % n)
        elif cur:
            runs.append(np.array(cur))
            cur = []
    if cur:
        runs.append(np.array(cur))
    return runs


def span_length(cols: np.ndarray, dist: np.ndarray, columns: int) -> float:
    """Metres between the wall points at a run's first and last column edges."""
    lon = (np.array([cols[0], cols[-1] + 1]) / columns) * 2 * np.pi - np.pi
    d = dist[[cols[0], cols[-1]]]
    p = np.stack([d * np.cos(lon), d * np.sin(lon)], axis=1)
    return float(np.linalg.norm(p[1] - p[0]))


def image_columns(run: np.ndarray, col_of: np.ndarray, columns: int) -> np.ndarray:
    """The image columns (ascending) that fall in the layout columns `run`."""
    inside = np.zeros(columns, bool)
    inside[run] = True
    return np.flatnonzero(inside[col_of])


class PhotoOpenings(PanoramaSemantics):
    Config = PhotoOpeningsConfig

    def __init__(self, config=None, **fields):
        super().__init__(config, **fields)
        from engine.registry import registry

        self.layout = registry().build("pano_depth", "layout", dict(self.config.evidence))

    def places_doors_for(self, panorama: Panorama) -> bool:
        return True  # its door labels span the opening: they are the doors

    def labels(self, panorama: Panorama) -> np.ndarray:
        """Without the flow's range: the panorama's own layout (no other views) gives it."""
        return self.labels_with_range(panorama, self.layout.estimate(panorama))

    def labels_with_range(self, panorama: Panorama, range_map: np.ndarray) -> np.ndarray:
        from plugins.panodepth import layout_evidence as le

        c = self.config
        e = self.layout.evidence(panorama)
        ev, h, pole = e["ev"], e["camera_height"], e["pole"]
        rng = np.asarray(range_map, np.float64)
        h_img, w_img = rng.shape
        columns = ev.shape[1]
        col_of = np.arange(w_img) * columns // w_img  # the layout column of each image column
        horizon = rng[h_img // 2 - 1: h_img // 2 + 1].mean(axis=0)  # wall distance at lat ~ 0
        # each layout column's wall distance: the median over the image columns it covers
        dist = np.array([np.median(part) for part in
                         np.split(horizon, np.flatnonzero(np.diff(col_of)) + 1)])
        has = dist > 0
        d = np.where(has, dist, 1.0)
        grid = self.layout.grid()
        floor_d = le.distance_evidence(ev, ev, grid, h, None, pole)  # M x C
        beyond = np.where(grid[:, None] > c.beyond_factor * d[None, :], floor_d, 0.0).max(axis=0)
        door = has & (beyond > c.beyond_strong)
        door = close_gaps(door, c.gap_columns)

        lat = geometry.equirect_to_lonlat(0, np.arange(h_img), 1, h_img)[1][:, None]
        d_img = d[col_of][None, :]
        out = np.zeros((h_img, w_img), np.uint8)
        for run in ring_runs(door):
            if c.min_door <= span_length(run, d, columns) <= c.max_door:
                cols = image_columns(run, col_of, columns)
                rows = (lat > -np.arctan(h / d_img[:, cols])) & \
                       (lat < np.arctan((c.door_top - h) / d_img[:, cols]))
                sub = out[:, cols]
                sub[rows] = SEM["door"]
                out[:, cols] = sub
        # windows: daylight on the wall between the sill and the head heights
        lab = le.lab_image(np.asarray(panorama.image), w_img)
        light = lab[..., 0]
        wall = (lat > -np.arctan(h / d_img)) & (lat < np.arctan(0.3 * h / d_img))
        ref = float(np.median(light[wall & has[col_of][None, :]])) if wall.any() else 50.0
        band = (lat > np.arctan((c.window_bottom - h) / d_img)) & \
               (lat < np.arctan((c.window_top - h) / d_img))
        bright = band & (light > ref + c.window_contrast)
        frac = bright.sum(axis=0) / np.maximum(band.sum(axis=0), 1)
        frac_c = np.bincount(col_of, frac, columns) / np.bincount(col_of, minlength=columns)
        window = close_gaps(has & (frac_c >= c.window_fraction) & ~door, c.gap_columns)
        for run in ring_runs(window):
            if span_length(run, d, columns) >= c.min_window:
                cols = image_columns(run, col_of, columns)
                sub = out[:, cols]
                sub[band[:, cols] & (sub == 0)] = SEM["window"]
                out[:, cols] = sub
        return out
