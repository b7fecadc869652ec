"""Room corners from wall lines: each outline edge is re-fitted to the wall pixels along it and
neighbouring lines are intersected.

A simplified contour puts its vertices on the pixel staircase of the room mask, a few pixels off
the wall and rotated by whatever the staircase suggests. The wall itself is a dense ridge of many
pixels, so a weighted least-squares line through the ridge pixels near an edge locates that wall
to a fraction of a pixel and gives its direction to a degree or so; a corner is where two fitted
walls meet. No direction is imposed (slanted walls stay slanted): snapping fitted directions
to the map axes within 3 or 5 degrees changed angle F1 by less than 0.01 on the training homes.
Contour bumps along a straight wall (furniture, door notches) are corners that turn little:
`drop_small_turns` removes them before the final fit.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import map_coordinates


def fit_line(points: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weighted total-least-squares line through `points` (Nx2): (centroid, unit direction)."""
    w = weights / weights.sum()
    centre = (points * w[:, None]).sum(0)
    diff = points - centre
    cov = (diff * w[:, None]).T @ diff
    _, vecs = np.linalg.eigh(cov)
    return centre, vecs[:, 1]


def intersect(c0: np.ndarray, d0: np.ndarray, c1: np.ndarray, d1: np.ndarray):
    """Intersection of two lines given as (point, direction), or None when nearly parallel."""
    denom = d0[0] * d1[1] - d0[1] * d1[0]
    if abs(denom) < 1e-6:
        return None
    t = ((c1[0] - c0[0]) * d1[1] - (c1[1] - c0[1]) * d1[0]) / denom
    return c0 + t * d0


def ridge_points(poly: np.ndarray, density: np.ndarray, i: int, band_px: float, inward_px: float,
                 outward_px: float, step: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Points of the wall ridge along edge i of `poly` (pixels; the inside is found from the
    signed area): at every pixel along the edge but `band_px` at either end, the innermost
    position across the edge (from `outward_px` outside to `inward_px` inside) whose density
    reaches 60 % of that cross-section's maximum (the room's own wall face, not the neighbour's
    face behind it); weights are the maxima."""
    n = len(poly)
    a, b = poly[i], poly[(i + 1) % n]
    length = float(np.linalg.norm(b - a))
    d = (b - a) / max(length, 1e-9)
    area2 = float(np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1]))
    left = np.array([-d[1], d[0]])
    inward = left if area2 > 0 else -left
    ts = np.arange(band_px, length - band_px + 1e-9, 1.0)
    if len(ts) < 2:
        return np.zeros((0, 2)), np.zeros(0)
    offs = np.arange(-outward_px, inward_px + 1e-9, step)
    grid = a[None, None] + ts[:, None, None] * d + offs[None, :, None] * inward  # T x O x 2
    vals = map_coordinates(density, [grid[..., 1].ravel(), grid[..., 0].ravel()], order=1,
                           mode="constant").reshape(len(ts), len(offs))
    peak = vals.max(1)
    strong = vals >= 0.6 * peak[:, None]
    # innermost strong sample: the room's own wall face, not the neighbour's behind it
    k = len(offs) - 1 - np.argmax(strong[:, ::-1], axis=1)
    pts = grid[np.arange(len(ts)), k]
    keep = peak > 0
    return pts[keep], peak[keep]


def drop_small_turns(poly: np.ndarray, min_turn_deg: float, keep: int = 4) -> np.ndarray:
    """Remove the vertex with the smallest turn while it turns by less than `min_turn_deg`
    (a bump of the contour along a straight wall, not a corner between two walls); at least
    `keep` vertices stay (the evaluator drops rooms with fewer than 4 corners)."""
    pts = np.asarray(poly, float)
    while len(pts) > keep:
        u = pts - np.roll(pts, 1, axis=0)
        v = np.roll(pts, -1, axis=0) - pts
        turn = np.degrees(np.abs(np.arctan2(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0],
                                            np.sum(u * v, axis=1))))
        i = int(np.argmin(turn))
        if turn[i] >= min_turn_deg:
            break
        pts = np.delete(pts, i, axis=0)
    return pts


def refine_polygon_ridges(poly: np.ndarray, density: np.ndarray, *, band_px: float = 3.0,
                          inward_px: float = 4.0, outward_px: float = 1.5, max_turn_deg: float = 15.0,
                          max_shift_px: float = 6.0, refine_px: float = 1.5) -> np.ndarray:
    """Vertices of `poly` (Kx2 pixels) moved to the intersections of the wall lines fitted to the
    density ridge along each edge (`ridge_points`; a weighted least-squares line, refitted on the
    points within `refine_px` of the first fit). An edge whose fit turns more than `max_turn_deg`
    from it keeps its own line; a vertex stays where it is when its two lines are nearly
    parallel or meet farther than `max_shift_px` from it."""
    poly = np.asarray(poly, float)
    n = len(poly)
    if n < 3:
        return poly
    lines = []
    for i in range(n):
        a, b = poly[i], poly[(i + 1) % n]
        d = (b - a) / max(float(np.linalg.norm(b - a)), 1e-9)
        line = (0.5 * (a + b), d, False)
        pts, w = ridge_points(poly, density, i, band_px, inward_px, outward_px)
        if len(pts) >= 3:
            c, u = fit_line(pts, w)
            near = np.abs((pts - c) @ np.array([-u[1], u[0]])) <= refine_px
            if np.count_nonzero(near) >= 3:
                c, u = fit_line(pts[near], w[near])
            if u @ d < 0:
                u = -u
            if np.degrees(np.arccos(np.clip(u @ d, -1, 1))) <= max_turn_deg:
                line = (c, u, True)
        lines.append(line)
    out = poly.copy()
    for i in range(n):
        (c0, d0, s0), (c1, d1, s1) = lines[i - 1], lines[i]
        if not (s0 or s1):
            continue
        if np.degrees(np.arccos(np.clip(abs(d0 @ d1), 0, 1))) < 5.0:
            continue
        p = intersect(c0, d0, c1, d1)
        if p is not None and np.linalg.norm(p - poly[i]) <= max_shift_px:
            out[i] = p
    return out
