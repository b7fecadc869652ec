"""Polygonal room layout per panorama (the `net` plugin's `layout_fit: polygon`).

The per-column wall distances of net_layout.py (D = h / tan(-lat) at each column's floor
boundary) are independent: a wall foot hidden by furniture or seen through a door, or a
boundary read a fraction of a row off, bends the wall, and the density map's outline gets extra
vertices and crooked angles. As in HorizonNet / LED2-Net post-processing, but without the
Manhattan assumption, the room is instead modelled as a chain of straight walls seen from the
camera:

1. Each column's wall foot is a top-down point q = D (cos lon, sin lon) in the panorama frame.
   It votes only if the predicted points 1.2-2.2 m above the floor in that column lie at D
   too (`vertical_votes`): a foot hidden by furniture reads the furniture's front, and the
   wall above the furniture is farther.
2. Walls are found one after another, RANSAC-style, on the points not yet explained: the line
   hypotheses are drawn through pairs of voting columns a few columns apart (neighbouring
   columns mostly see the same wall) and all scored at once by their points within
   `tolerance` (deterministic and vectorised; skimage.measure.ransac with LineModelND, 200
   random trials per wall, cost ~5x the time). A candidate line's support is cut into runs
   along longitude: a run ends where `break_columns` voting columns lie off the line (another
   surface is visible there); columns without a vote (foot hidden) do not break it. The run
   with the most new support becomes a wall if it has `min_columns` points spanning
   `min_length` metres; its line is refitted to the run by total least squares.
3. Neighbouring walls (in longitude) that are nearly collinear are merged, and a wall lying
   between two collinear neighbours (furniture in front of the wall, or the next room seen
   through a door) is dropped and the two merged.
4. Consecutive walls meet at the intersection of their lines when they turn by at least
   `min_turn` and the intersection lies in the longitude gap between them (with some slack);
   columns up to the corner's longitude belong to the first wall, the rest to the second.
   Where two walls do not meet that way (a wall hidden behind another, an occlusion step) the
   gap's columns keep their own distance.
5. Every column owned by a wall gets the ray's intersection with that wall's line as its wall
   distance; that includes columns whose foot was hidden (their wall above the clutter can then
   be snapped) and columns seen through a door (where only the points near the wall, the
   lintel and jambs, are snapped).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.geometry import equirect_to_lonlat


REFERENCE_WIDTH = 512  # panorama width the column counts below are given for
SPACINGS = (4, 8, 16)  # columns between the two points of a line hypothesis
MAX_ANCHORS = 160  # first points of the line hypotheses (x 3 spacings), and points scoring them
MAX_FAILURES = 4  # searches in a row that find no wall end the search


@dataclass
class Wall:
    """A fitted wall line n . q = c (unit normal n, panorama frame, top-down metres) and the
    cyclic column range [first, last] of its support."""

    normal: np.ndarray
    offset: float
    first: int
    last: int
    support: np.ndarray  # column indices of the points it was fitted to


def vertical_votes(horiz: np.ndarray, lat: np.ndarray, valid: np.ndarray, dist: np.ndarray,
                   camera_height: float, *, band: float = 0.15,
                   heights: tuple[float, float] = (1.2, 2.2),
                   min_fraction: float = 0.7) -> np.ndarray:
    """Columns whose floor boundary is a wall's foot: the predicted points that would be that
    wall between `heights` (metres above the floor: above most furniture, below the ceiling)
    lie within `band` x D of D in at least `min_fraction` of those rows. A foot hidden by
    furniture reads the furniture's front, and above the furniture the wall behind it is
    farther; such columns get no vote."""
    ok = np.isfinite(dist)
    d = np.where(ok, dist, 1.0)
    lo = np.arctan((heights[0] - camera_height) / d)
    hi = np.arctan((heights[1] - camera_height) / d)
    rows = (lat >= lo[None, :]) & (lat <= hi[None, :])
    near = rows & valid & (np.abs(horiz - d[None, :]) <= band * d[None, :])
    count = rows.sum(axis=0)
    return ok & (count > 0) & (near.sum(axis=0) >= min_fraction * np.maximum(count, 1))


def column_directions(width: int) -> np.ndarray:
    """Wx2 top-down unit directions of the columns (engine.geometry: column 0 at lon -pi)."""
    lon = equirect_to_lonlat(np.arange(width), 0, width, 1)[0]
    return np.stack([np.cos(lon), np.sin(lon)], axis=1)


def fit_line(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Total least squares line of Nx2 points: (unit normal, offset) with normal . q = offset,
    the normal pointing away from the origin (the camera)."""
    centre = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centre, full_matrices=False)
    normal = vt[-1]
    offset = float(normal @ centre)
    if offset < 0:
        normal, offset = -normal, -offset
    return normal, offset


def ray_distances(normal: np.ndarray, offset: float, dirs: np.ndarray) -> np.ndarray:
    """Distance along each unit direction to the line (inf where the ray misses it)."""
    denom = dirs @ normal
    with np.errstate(divide="ignore", invalid="ignore"):
        t = offset / denom
    return np.where((denom > 1e-6) & (t > 0), t, np.inf)


def _runs(on: np.ndarray, breaker: np.ndarray, break_columns: int) -> list[np.ndarray]:
    """Cyclic runs of `on` columns: consecutive on-columns stay in one run unless at least
    `break_columns` breaker columns lie between them."""
    cols = np.flatnonzero(on)
    if len(cols) == 0:
        return []
    w = len(on)
    csum = np.concatenate([[0], np.cumsum(np.concatenate([breaker, breaker]))])
    nxt = np.roll(cols, -1) + np.where(np.arange(len(cols)) == len(cols) - 1, w, 0)
    cut = (csum[nxt] - csum[cols + 1]) >= break_columns  # breakers strictly between
    if not cut.any():
        return [cols]  # the support goes all the way round
    start = (np.flatnonzero(cut)[0] + 1) % len(cols)  # a run starts after the first cut
    walk = np.roll(cols, -start)
    ends = np.flatnonzero(np.roll(cut, -start)[:-1]) + 1
    return np.split(walk, ends)


def _cyclic_len(first: int, last: int, width: int) -> int:
    return (last - first) % width + 1


def best_hypothesis(pts: np.ndarray, remaining: np.ndarray, tolerance: float,
                    spacings: tuple[int, ...]) -> np.ndarray | None:
    """Inlier mask (over the remaining points) of the best line through two remaining points
    `spacing` columns apart (a RANSAC whose hypotheses are drawn from neighbouring columns,
    which mostly see the same wall, all scored at once: deterministic and vectorised)."""
    idx = np.flatnonzero(remaining)
    width = len(remaining)
    anchors = idx[:: max(1, len(idx) // MAX_ANCHORS)]  # bounds the cost at wide panoramas
    a_list, b_list = [], []
    for s in spacings:
        b = (anchors + s) % width
        ok = remaining[b]
        a_list.append(anchors[ok])
        b_list.append(b[ok])
    a, b = np.concatenate(a_list), np.concatenate(b_list)
    if len(a) == 0:
        return None
    d = pts[b] - pts[a]
    norm = np.linalg.norm(d, axis=1)
    keep = norm > 1e-6
    a, d, norm = a[keep], d[keep], norm[keep]
    if len(a) == 0:
        return None
    normals = np.stack([-d[:, 1], d[:, 0]], axis=1) / norm[:, None]
    offsets = np.einsum("ij,ij->i", normals, pts[a])
    scored = idx[:: max(1, len(idx) // MAX_ANCHORS)]  # a sample of the points scores them
    score = (np.abs(pts[scored] @ normals.T - offsets[None, :]) <= tolerance).sum(axis=0)
    best = int(np.argmax(score))
    return np.abs(pts[idx] @ normals[best] - offsets[best]) <= tolerance


def find_walls(dist: np.ndarray, vote: np.ndarray, *, tolerance: float = 0.06,
               min_columns: int = 8, min_length: float = 0.3, break_columns: int = 3,
               max_walls: int = 24, spacings: tuple[int, ...] = SPACINGS) -> list[Wall]:
    """Walls (in no particular order) fitted to the voting columns' wall-foot points."""
    width = len(dist)
    dirs = column_directions(width)
    vote = vote & np.isfinite(dist) & (dist > 0)
    pts = np.where(vote[:, None], np.nan_to_num(dist)[:, None] * dirs, 0.0)
    remaining = vote.copy()
    walls: list[Wall] = []
    failures = 0
    while remaining.sum() >= min_columns and len(walls) < max_walls and failures < MAX_FAILURES:
        idx = np.flatnonzero(remaining)
        inl = best_hypothesis(pts, remaining, tolerance, spacings)
        if inl is None or inl.sum() < 2:
            break
        normal, offset = fit_line(pts[idx[inl]])
        best = None
        for _ in range(2):  # support from the refitted line, then refit on the chosen run
            on = vote & (np.abs(pts @ normal - offset) <= tolerance)
            runs = _runs(on, vote & ~on, break_columns)
            if not runs:
                break
            best = max(runs, key=lambda r: int(remaining[r].sum()))
            if len(best) >= 2:
                # plain least squares over the whole run: a network's walls bend smoothly, and
                # trimming to the best-fitting core tilts the line towards one part of the bend
                # (tried: room / corner F1 on the training homes 0.943 / 0.551 -> 0.906 / 0.531)
                normal, offset = fit_line(pts[best])
        if best is None:
            break
        new = best[remaining[best]]
        length = np.ptp(pts[best] @ np.array([-normal[1], normal[0]])) if len(best) else 0.0
        if len(new) >= min_columns and length >= min_length:
            walls.append(Wall(normal, offset, int(best[0]), int(best[-1]), best))  # walking order
            remaining[best] = False
            failures = 0
        else:
            remaining[idx[inl]] = False  # no wall among these: do not draw them again
            failures += 1
    return walls


def _centre(w: Wall, width: int) -> float:
    return (w.first + (_cyclic_len(w.first, w.last, width) - 1) / 2.0) % width


def _angle(a: Wall, b: Wall) -> float:
    return float(np.arccos(np.clip(abs(a.normal @ b.normal), 0.0, 1.0)))


def _collinear(a: Wall, b: Wall, pts: np.ndarray, tolerance: float, max_angle: float) -> bool:
    """Within `max_angle` of each other, and one line holds 90 % of both supports."""
    if _angle(a, b) > max_angle:
        return False
    both = np.concatenate([a.support, b.support])
    normal, offset = fit_line(pts[both])
    return np.percentile(np.abs(pts[both] @ normal - offset), 90) <= tolerance


def _merged(a: Wall, b: Wall, pts: np.ndarray) -> Wall:
    support = np.concatenate([a.support, b.support])
    normal, offset = fit_line(pts[support])
    return Wall(normal, offset, a.first, b.last, support)


def order_and_merge(walls: list[Wall], dist: np.ndarray, *, tolerance: float = 0.06,
                    collinear: float = np.radians(5.0)) -> list[Wall]:
    """Walls in longitude order, nearly collinear neighbours merged, a wall between two
    collinear neighbours (clutter in front, or a room seen through a door) dropped."""
    width = len(dist)
    pts = np.nan_to_num(dist)[:, None] * column_directions(width)
    walls = sorted(walls, key=lambda w: _centre(w, width))
    changed = True
    while changed and len(walls) > 1:
        changed = False
        n = len(walls)
        for i in range(n):
            a, b = walls[i], walls[(i + 1) % n]
            if n >= 2 and a is not b and _collinear(a, b, pts, tolerance, collinear):
                walls[i] = _merged(a, b, pts)
                del walls[(i + 1) % n]
                changed = True
                break
            if n >= 3:
                c = walls[(i + 2) % n]
                if a is not c and _collinear(a, c, pts, tolerance, collinear):
                    walls[i] = _merged(a, c, pts)
                    for j in sorted({(i + 1) % n, (i + 2) % n}, reverse=True):
                        del walls[j]
                    changed = True
                    break
        if changed:
            walls = sorted(walls, key=lambda w: _centre(w, width))
    return walls


def corner_column(a: Wall, b: Wall, width: int, min_turn: float) -> float | None:
    """Fractional column of the intersection of walls a and b, or None when they turn by less
    than `min_turn`."""
    if _angle(a, b) < min_turn:
        return None
    m = np.array([a.normal, b.normal])
    det = np.linalg.det(m)
    if abs(det) < 1e-9:
        return None
    x = np.linalg.solve(m, [a.offset, b.offset])
    lon = np.arctan2(x[1], x[0])
    return ((lon + np.pi) / (2 * np.pi) * width - 0.5) % width


def layout_distances(dist: np.ndarray, vote: np.ndarray, *, tolerance: float = 0.06,
                     min_columns: int = 8, min_length: float = 0.3, break_columns: int = 3,
                     min_turn: float = np.radians(20.0),
                     corner_slack: int = 6) -> tuple[np.ndarray, list[Wall]]:
    """(per-column wall distance from the fitted walls, NaN for columns no wall owns; the walls
    in longitude order). `dist` is the per-column distance (NaN: no floor boundary), `vote`
    the columns whose foot may vote. Settings counted in columns are for a panorama REFERENCE_WIDTH
    wide and scale with the width (the same angles at any resolution)."""
    width = len(dist)
    scale = width / REFERENCE_WIDTH

    def cols(n: int, least: int = 1) -> int:
        return max(least, int(round(n * scale)))

    min_columns, break_columns, corner_slack = cols(min_columns, 2), cols(break_columns), \
        cols(corner_slack, 0)
    walls = find_walls(dist, vote, tolerance=tolerance, min_columns=min_columns,
                       min_length=min_length, break_columns=break_columns,
                       spacings=tuple(cols(s) for s in SPACINGS))
    walls = order_and_merge(walls, dist, tolerance=tolerance)
    dirs = column_directions(width)
    owner = np.full(width, -1)
    for i, w in enumerate(walls):
        owner[(w.first + np.arange(_cyclic_len(w.first, w.last, width))) % width] = i
    n = len(walls)
    for i in range(n if n > 1 else 0):
        a, b = walls[i], walls[(i + 1) % n]
        d = (b.first - a.last) % width
        gap = (d - width if d > width / 2 else d) - 1  # columns strictly between; < 0: overlap
        corner = corner_column(a, b, width, min_turn)
        if corner is None:
            continue
        # the corner must lie between a's end and b's start, give or take the slack
        rel = (corner - a.last) % width
        if rel > width / 2:
            rel -= width
        if not (-corner_slack <= rel <= max(gap, 0) + 1 + corner_slack):
            continue
        lo = a.last - corner_slack
        for k in range(max(gap, 0) + 2 + 2 * corner_slack):
            col = (lo + k) % width
            if owner[col] not in (-1, i, (i + 1) % n):
                continue
            off = (k - corner_slack) - rel  # position relative to the corner
            owner[col] = i if off < 0 else (i + 1) % n
    out = np.full(width, np.nan)
    for i, w in enumerate(walls):
        mine = np.flatnonzero(owner == i)
        out[mine] = ray_distances(w.normal, w.offset, dirs[mine])
    out[~np.isfinite(out)] = np.nan
    return out, walls
