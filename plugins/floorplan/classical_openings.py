"""Windows from the shape of the outer wall's density ridge.

A window closed by a pane leaves no gap in a density map: the wall below the sill and above the
lintel still stands at the wall's inner face, and the pane fills the opening's height a few
centimetres behind it (at the wall's centre line), joined to the face by the sill and the lintel
soffit. Across the wall the ridge's mass therefore moves outward and the ridge gets wider there,
while its height (the point count) hardly changes. Along each outer edge of a room we compare
the ridge's centre of mass and its width (where its cross-section stays above half its peak)
with their medians along that edge (sampling, distance to the cameras and depth noise vary
across a home but little along one wall), and report runs of a window's length that lie behind
the face and are wider. Candidates on the training homes (oracle depth): the centre of mass of
true windows lies a median 0.44 px behind, of other widened runs 0.06 px; pieces of furniture
against a wall widen the ridge in front of the face instead.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import map_coordinates, uniform_filter1d


def inward_normal(poly: np.ndarray, i: int) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    """(start, unit direction, length) of edge i and the unit normal pointing into `poly`."""
    a, b = poly[i], poly[(i + 1) % len(poly)]
    length = float(np.linalg.norm(b - a))
    u = (b - a) / max(length, 1e-9)
    area2 = float(np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1]))
    left = np.array([-u[1], u[0]])
    return a, u, length, (left if area2 > 0 else -left)


def ridge_width(profiles: np.ndarray, step: float) -> np.ndarray:
    """Per profile (row, samples `step` pixels apart), the width (pixels) over which it stays at
    or above half its peak."""
    return (profiles >= 0.5 * profiles.max(1, keepdims=True)).sum(1) * step


def behind(labels: np.ndarray, a, u, n, length: float, reach_px: float) -> np.ndarray:
    """Room label (0: none) at `reach_px` outside 9 points along the middle of an edge."""
    ts = np.linspace(0.2 * length, 0.8 * length, 9)
    pts = a[None] + ts[:, None] * u[None] - reach_px * n[None]
    cols, rows = np.rint(pts[:, 0]).astype(int), np.rint(pts[:, 1]).astype(int)
    ok = (cols >= 0) & (rows >= 0) & (cols < labels.shape[1]) & (rows < labels.shape[0])
    out = np.zeros(len(ts), labels.dtype)
    out[ok] = labels[rows[ok], cols[ok]]
    return out


def edge_profiles(density: np.ndarray, a, u, n, ts: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Bilinear density samples across an edge: rows along it (`ts`), columns across (`offsets`,
    positive into the room)."""
    grid = a[None, None] + ts[:, None, None] * u + offsets[None, :, None] * n
    return map_coordinates(density, [grid[..., 1].ravel(), grid[..., 0].ravel()], order=1,
                           mode="constant").reshape(len(ts), len(offsets))


def runs(flags: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) index pairs of the runs of True in a 1D bool array."""
    padded = np.r_[False, flags, False]
    starts = np.flatnonzero(~padded[:-1] & padded[1:])
    stops = np.flatnonzero(padded[:-1] & ~padded[1:])
    return list(zip(starts.tolist(), stops.tolist(), strict=True))


def window_segments(polygons: list[np.ndarray], labels: np.ndarray, density: np.ndarray,
                    px_size: float, *, shift_px: float, widening_px: float, min_len: float,
                    max_len: float, grow: float = 0.5, end_margin: float = 0.3, smooth: float = 0.3,
                    outward_px: float = 5.0, inward_px: float = 3.0,
                    reach_px: float = 6.0) -> list[tuple[np.ndarray, int]]:
    """Window candidates as (2x2 pixel segment on the wall line, room index) along the outer
    edges of `polygons` (pixels): runs where the ridge's centre of mass lies `shift_px` or more
    behind its median along the edge (grown while it stays `grow` times that far behind), whose
    ridge is on average `widening_px` wider than its median, `min_len` to `max_len` metres long
    (`px_size` metres per pixel). Edges with another room behind them are interior walls."""
    out = []
    offsets = np.arange(-outward_px, inward_px + 1e-9, 0.25)
    span = max(1, int(round(smooth / px_size / 0.5)))  # samples are 0.5 px apart
    for k, poly in enumerate(polygons):
        poly = np.asarray(poly, float)
        for i in range(len(poly)):
            a, u, length, n = inward_normal(poly, i)
            margin = end_margin / px_size
            if (length - 2 * margin) * px_size < min_len:
                continue
            if np.mean(behind(labels, a, u, n, length, reach_px) == 0) < 0.8:
                continue  # an interior wall: another room lies behind it
            ts = np.arange(margin, length - margin + 1e-9, 0.5)
            prof = edge_profiles(density, a, u, n, ts, offsets)
            width = ridge_width(prof, 0.25)
            wider = uniform_filter1d(width - np.median(width), span, mode="nearest")
            centre = (prof * offsets[None]).sum(1) / np.maximum(prof.sum(1), 1e-12)
            behind_face = -uniform_filter1d(centre - np.median(centre), span, mode="nearest")
            seeds = behind_face > shift_px
            for s, e in runs(behind_face > grow * shift_px):
                if not seeds[s:e].any() or wider[s:e].mean() < widening_px:
                    continue
                t0, t1 = ts[s], ts[e - 1]
                if not min_len <= (t1 - t0) * px_size <= max_len:
                    continue
                peak = offsets[np.argmax(prof[s:e].mean(0))]
                out.append((np.stack([a + t0 * u + peak * n, a + t1 * u + peak * n]), k))
    return out
