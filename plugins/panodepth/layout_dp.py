"""The room seen from one panorama as a chain of walls along a few directions, found by dynamic
programming over the columns (the `layout` plugin, plugins/panodepth/layout.py).

As in Flint et al.'s indoor Manhattan models and the column-wise layouts of HorizonNet, every
column of the panorama sees exactly one wall. A wall is a vertical plane whose normal points
along one of `K` directions beta_k = yaw + k 2 pi / K (K = 4: the room's Manhattan axes; 8 adds
the diagonals) at an offset s from the camera (log-spaced grid); at column c with longitude
theta the ray meets it at horizontal distance D = s / cos(theta - beta_k). The state of a column
is its wall (k, s); the score of a state is the image's boundary evidence at that D
(layout_evidence.distance_evidence). Going from one column to the next the wall either stays,
turns at a corner (to a neighbouring direction, the two walls meeting on the ray between the
columns: `corner_cost`), or jumps to any other wall (an occlusion, a wall hidden behind
another: `jump_cost`). The path of least cost around the panorama (two laps, the second one
read back, so the start is forgotten) is the layout.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GRAZING = np.cos(np.deg2rad(84.0))  # a ray nearer than this to parallel sees no wall


@dataclass
class Layout:
    """Per DP column: direction index and offset (metres) of its wall; the wall normals."""

    direction: np.ndarray  # C ints
    offset: np.ndarray  # C floats, metres
    normals: np.ndarray  # K angles, radians
    score: float

    def outline(self) -> np.ndarray:
        """The chain as a polygon (Kx2 metres, panorama frame): each run of columns on one wall
        from the ray at its first column's left edge to the ray at its last column's right edge;
        runs meet at corners or are joined along the ray of an occlusion jump."""
        c = len(self.direction)
        change = np.flatnonzero((self.direction != np.roll(self.direction, 1))
                                | (self.offset != np.roll(self.offset, 1)))
        if len(change) == 0:
            change = np.array([0])
        edges = np.arange(c + 1) / c * 2 * np.pi - np.pi  # column edges' longitudes
        pts = []
        for i, a in enumerate(change):
            b = change[(i + 1) % len(change)]  # next run's first column
            last = (b - 1) % c
            beta = self.normals[self.direction[a]]
            for lon in (edges[a], edges[last + 1]):
                d = self.offset[a] / max(np.cos(lon - beta), GRAZING)
                pts.append([d * np.cos(lon), d * np.sin(lon)])
        return np.asarray(pts, np.float64)

    def distances(self, lon: np.ndarray) -> np.ndarray:
        """Horizontal distance to the wall at longitudes `lon` (one per column of any width; each
        takes the wall of the DP column it falls in)."""
        c = len(self.direction)
        idx = np.clip(np.floor((np.asarray(lon) + np.pi) / (2 * np.pi) * c).astype(int), 0, c - 1)
        beta = self.normals[self.direction[idx]]
        cos = np.cos(np.asarray(lon) - beta)
        return self.offset[idx] / np.maximum(cos, GRAZING)


def column_longitudes(columns: int) -> np.ndarray:
    return (np.arange(columns) + 0.5) / columns * 2 * np.pi - np.pi


def solve(evidence: np.ndarray, distances: np.ndarray, yaw: float, *, directions: int = 4,
          corner_cost: float = 1.0, jump_cost: float = 3.0) -> Layout:
    """The least-cost wall chain. `evidence` is M x C (layout_evidence.distance_evidence on the
    log-spaced `distances`, M of them); the offsets share that grid."""
    m, c = evidence.shape
    step = np.log(distances[1] / distances[0])
    lon = column_longitudes(c)
    normals = yaw + np.arange(directions) * 2 * np.pi / directions
    cos = np.cos(lon[None, :] - normals[:, None])  # K x C
    ok = cos > GRAZING
    # the distance index of offset j at column c, direction k: j - log(cos) / step
    shift = np.where(ok, -np.log(np.where(ok, cos, 1.0)) / step, 0.0)  # K x C, >= 0
    j = np.arange(m)
    big = 1e6
    unary = np.empty((c, directions, m))
    for k in range(directions):
        pos = j[None, :] + shift[k][:, None]  # C x M fractional distance indices
        i0 = np.clip(np.floor(pos).astype(int), 0, m - 1)
        i1 = np.clip(i0 + 1, 0, m - 1)
        t = np.clip(pos - np.floor(pos), 0, 1)
        ev = evidence.T
        val = ev[np.arange(c)[:, None], i0] * (1 - t) + ev[np.arange(c)[:, None], i1] * t
        val = np.where(pos <= m - 1, val, 0.0)
        unary[:, k, :] = np.where(ok[k][:, None], -val, big)
    # corner transitions k -> k +- 1: at the boundary between columns the two walls meet on the
    # ray, log s' - log cos' = log s - log cos, so j' = j + (shift' - shift) at that longitude
    lon_b = lon - np.pi / c  # boundary before each column
    cos_b = np.cos(lon_b[None, :] - normals[:, None])
    ok_b = cos_b > GRAZING
    shift_b = np.where(ok_b, -np.log(np.where(ok_b, cos_b, 1.0)) / step, np.nan)
    n_states = directions * m
    laps = 2
    back = np.empty((laps * c, n_states), np.int32)
    cost = unary[0].reshape(-1).copy()
    back[0] = np.arange(n_states)
    idx = np.arange(n_states).reshape(directions, m)
    for t_ in range(1, laps * c):
        col = t_ % c
        prev = cost.reshape(directions, m)
        best = prev.copy()
        src = idx.copy()
        # jump: from the best state anywhere
        jmin = int(np.argmin(cost))
        jump = cost[jmin] + jump_cost
        take = jump < best
        best = np.where(take, jump, best)
        src = np.where(take, jmin, src)
        for k in range(directions):
            for dk in (-1, 1):
                k0 = (k + dk) % directions
                if not (ok_b[k, col] and ok_b[k0, col]):
                    continue
                d = shift_b[k, col] - shift_b[k0, col]  # j_new = j_old + d
                di = int(np.rint(d))
                lo_new, hi_new = max(0, di), min(m, m + di)
                if lo_new >= hi_new:
                    continue
                cand = prev[k0, lo_new - di:hi_new - di] + corner_cost
                cur = best[k, lo_new:hi_new]
                better = cand < cur
                best[k, lo_new:hi_new] = np.where(better, cand, cur)
                src[k, lo_new:hi_new] = np.where(better, idx[k0, lo_new - di:hi_new - di],
                                                 src[k, lo_new:hi_new])
        cost = (best + unary[col]).reshape(-1)
        back[t_] = src.reshape(-1)
    # read the second lap back
    state = int(np.argmin(cost))
    score = -float(cost[state])
    path = np.empty(laps * c, np.int64)
    for t_ in range(laps * c - 1, -1, -1):
        path[t_] = state
        state = int(back[t_][state])
    last = path[(laps - 1) * c:]
    direction, jidx = np.divmod(last, m)
    return Layout(direction.astype(int), distances[jidx], normals, score)
