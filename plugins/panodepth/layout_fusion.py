"""Multi-view evidence for the `layout` plugin: a home's co-registered panoramas vote on where
its walls stand (pano_depth `layout` with `fusion`, plugins/panodepth/layout.py).

A wall's foot is one place on the floor, seen by every panorama in the room (and, through a
door, by some in the next): its boundary evidence from each view lands on the same world cell,
while what fools one view (a sunlit patch's edge, a window's frame, a row of a texture) lands
elsewhere from the others, or nowhere. So:

1. **The home's ceiling** H: the height at which every panorama's ceiling boundary agrees best
   with its floor boundary (layout_evidence.agreement summed over the panoramas, each at its
   own camera height h_i, ratio (H - h_i) / h_i). One panorama's agreement peak is easily
   fooled (a window's top frame, a lamp); the sum over the home is not. Each panorama then
   refines its ratio near it (`ratio_refine`: a room with a higher ceiling).
2. **World maps** on a `fusion_cell` grid: for each panorama and each (column, distance) of the
   wall-chain search, the floor-boundary evidence of a wall foot at that place and the
   ceiling-boundary evidence above it, each panorama's maximum per cell (grown by one cell:
   far samples are sparse), summed over the panoramas.
3. **Per view**: at each of its (column, distance) places, what the *other* panoramas saw there
   (the sums less its own map), saturating at `fusion_saturation` and weighted by
   `fusion_weight`, is added to its own evidence before its wall chain is solved.
"""

from __future__ import annotations

import cv2
import numpy as np

from plugins.panodepth import layout_dp, layout_evidence as le

RATIO_COLUMNS = 128  # columns per panorama used to find the home's ceiling height (cost)


class HomeEvidence:
    def __init__(self, evs: list[dict], distances: np.ndarray, config):
        self.evs, self.dist, self.c = evs, distances, config
        self.height = self.ceiling_height() if config.ceiling else None
        self.rhos = [None if self.height is None else
                     float(np.clip((self.height - e["camera_height"]) / e["camera_height"],
                                   config.min_ratio, config.max_ratio)) for e in evs]
        reach = min(float(distances[-1]), 12.0)
        cams = np.array([e["pose"][:2, 3] for e in evs])
        self.lo = cams.min(axis=0) - reach
        hi = cams.max(axis=0) + reach
        self.shape = tuple(np.ceil((hi - self.lo) / config.fusion_cell).astype(int)[::-1] + 1)
        self.floor = np.zeros(self.shape, np.float32)
        self.ceil = np.zeros(self.shape, np.float32)
        self.own = []
        for i in range(len(evs)):
            f, c = self.view_maps(i)
            self.floor += f
            self.ceil += c

    def ceiling_height(self) -> float:
        """Metres above the floor where all panoramas' ceiling and floor boundaries agree."""
        c = self.c
        hs = np.array([e["camera_height"] for e in self.evs])
        step = 0.01 * float(hs.mean())
        heights = np.arange(hs.min() * (1 + c.min_ratio), hs.max() * (1 + c.max_ratio) + step, step)
        total = np.zeros(len(heights))
        for e in self.evs:
            ev = le.column_average(e["ev"], RATIO_COLUMNS) if e["ev"].shape[1] % RATIO_COLUMNS == 0 \
                else e["ev"]
            h = e["camera_height"]
            floor_d = le.distance_evidence(ev, ev, self.dist, h, None, e["pole"])
            ratios = (heights - h) / h
            ok = (ratios >= c.min_ratio) & (ratios <= c.max_ratio)
            score = np.zeros(len(heights))
            score[ok] = le.agreement(ev, floor_d, self.dist, h, ratios[ok], e["pole"])
            total += score / max(ev.shape[1], 1)
        return float(heights[int(np.argmax(total))])

    def places(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """World grid coordinates (fractional col, row), M x C each, of view i's search places."""
        e = self.evs[i]
        cols = e["ev"].shape[1]
        lon = layout_dp.column_longitudes(cols)
        d = self.dist[:, None]
        local = np.stack([d * np.cos(lon)[None, :], d * np.sin(lon)[None, :]], axis=-1)
        T = e["pose"]
        world = local @ T[:2, :2].T + T[:2, 3]
        g = (world - self.lo) / self.c.fusion_cell
        return g[..., 0], g[..., 1]

    def view_maps(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """View i's floor and ceiling evidence maps (its maximum per cell, grown by one cell)."""
        e = self.evs[i]
        ev, h = e["ev"], e["camera_height"]
        floor_d = le.distance_evidence(ev, ev, self.dist, h, None, e["pole"])
        ceil_d = np.zeros_like(floor_d) if self.rhos[i] is None else \
            le.distance_evidence(ev, ev, self.dist, h, self.rhos[i], e["pole"]) - floor_d
        gx, gy = self.places(i)
        ix, iy = np.rint(gx).astype(int), np.rint(gy).astype(int)
        ok = (ix >= 0) & (iy >= 0) & (ix < self.shape[1]) & (iy < self.shape[0])
        flat = iy[ok] * self.shape[1] + ix[ok]
        kernel = np.ones((3, 3), np.uint8)
        out = []
        for vals in (floor_d, ceil_d):
            m = np.zeros(self.shape[0] * self.shape[1], np.float32)
            np.maximum.at(m, flat, vals[ok].astype(np.float32))
            out.append(cv2.dilate(m.reshape(self.shape), kernel))
        return out[0], out[1]

    def for_view(self, i: int):
        """A callable rho -> M x C evidence the other panoramas add at view i's places (its
        `rho` attribute: the home's ceiling ratio for this view)."""
        c = self.c
        f_own, c_own = self.view_maps(i)
        gx, gy = self.places(i)
        mx, my = gx.astype(np.float32), gy.astype(np.float32)
        sat = float(c.fusion_saturation)
        parts = []
        for total, own in ((self.floor, f_own), (self.ceil, c_own)):
            others = np.maximum(total - own, 0.0)
            v = cv2.remap(others, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                          borderValue=0.0)
            parts.append(np.minimum(v / sat, 1.0))
        extra = (c.fusion_weight * (parts[0] + parts[1])).astype(np.float64)

        def view(rho):
            return extra

        view.rho = self.rhos[i]
        return view
