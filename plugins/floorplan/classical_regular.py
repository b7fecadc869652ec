"""Outline regularisation after the wall-line fit: walls within a few degrees of a map axis are
made axis-aligned (the segmenter first drops vertices that stay within `fitted_tolerance_px` of
their neighbours' line, `simplify_closed` in classical.py, and refits).

A density map from predicted depth bends a wall by a few degrees (the network's range errors are
smooth and vary along a wall), so the line fitted to its ridge is off by as much and the angles at
both its corners miss the evaluator's 5 deg tolerance. The map's axes are the home's main wall
directions (RoomFormer/HEAT maps are normalised per axis, which keeps axis-aligned walls
axis-aligned but changes every other angle): of the training homes' ground-truth edges 84 % are
axis-aligned, none of the others lies within 5 deg of an axis and 2 % lie 5-10 deg off, so an
edge within `snap_deg` (8 deg) of an axis becomes axis-aligned, through the density-weighted
mean of the ridge points along it, and slants further from the axes stay as fitted. Walls
whose ridge is bent more than that are not helped; slants under `snap_deg` are (wrongly)
snapped.

Snapping needs the home to be drawn along the map axes, as the RoomFormer/HEAT maps of the
synthetic homes (and Structured3D) are: a home rotated by a few degrees in its map would have
every wall turned onto the axes. So a home whose near-axis walls turn from the axes by more than
`snap_align_deg` on average (`home_off_axes_deg`) is not snapped.

Tried on the training homes and dropped (net depth gained < 0.01 corner F1, oracle depth lost up
to 0.01): replacing short corner-cutting edges (chamfers) by their neighbours' intersection, and
removing vertices whose edges follow no wall while the shortcut between their neighbours does.
On the cleaner maps of `net` depth with its wall head the first of these pays, and so does
turning slants that follow no ridge onto the axes: `cut_corner_cuts` and `snap_supported`
(off by default; the `classical_walls` preset sets them). There, too, the rooms on either side
of a wall decide the edges 6-14 deg off an axis (`pair_snap_flags`): a slant both faces show is
kept, any other is snapped.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import map_coordinates

from plugins.floorplan.classical_lines import intersect, ridge_points


def axis_offsets(poly: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per edge: signed degrees off the nearest map axis (in [-45, 45)) and length (pixels)."""
    pts = np.asarray(poly, float)
    e = np.roll(pts, -1, axis=0) - pts
    angle = np.degrees(np.arctan2(e[:, 1], e[:, 0]))
    return (angle + 45.0) % 90.0 - 45.0, np.hypot(e[:, 0], e[:, 1])


def off_axis_deg(edge: np.ndarray) -> float:
    """Degrees between a direction vector and the nearest map axis, in [0, 45]."""
    angle = float(np.degrees(np.arctan2(edge[1], edge[0]))) % 90.0
    return min(angle, 90.0 - angle)


def home_off_axes_deg(polys: list[np.ndarray], snap_deg: float) -> float:
    """How far the home's near-axis walls turn from the map axes on average (degrees; the
    length-weighted mean signed offset of the edges within `snap_deg` of an axis; 0 without
    any). Near 0 for a home drawn along the map axes, however noisy its walls; a home rotated by
    a few degrees in the map (a dataset whose maps are not aligned to the walls) shows its
    rotation here, and snapping it to the axes would turn every wall by that much."""
    offsets, lengths = [], []
    for poly in polys:
        if len(poly) >= 3:
            o, n = axis_offsets(poly)
            offsets.append(o)
            lengths.append(n)
    if not offsets:
        return 0.0
    o, n = np.concatenate(offsets), np.concatenate(lengths)
    near = np.abs(o) <= snap_deg
    return float(np.average(o[near], weights=n[near])) if near.any() and n[near].sum() > 0 else 0.0


def snap_axes(poly: np.ndarray, density: np.ndarray, snap_deg: float, *, band_px: float = 3.0,
              inward_px: float = 4.0, outward_px: float = 1.5, max_shift_px: float = 6.0,
              decide: list | None = None, pair_shift_px: float = np.inf) -> np.ndarray:
    """Edges within `snap_deg` of a map axis made axis-aligned: each runs along its axis through
    the density-weighted mean offset of the ridge points along it (`ridge_points`; the edge's
    midpoint when it has none), and vertices move to the intersections of neighbouring lines
    when those lie within `max_shift_px` (a vertex between two edges that are now parallel, or
    whose lines meet far away, stays). `decide` (per edge: True snap, False keep, None by
    `snap_deg`; `pair_snap_flags`) overrides the threshold."""
    pts = np.asarray(poly, float)
    n = len(pts)
    if n < 3 or (snap_deg <= 0 and decide is None):
        return pts
    lines, snapped, own = [], [], []  # own: each edge's line as fitted
    for i in range(n):
        a, b = pts[i], pts[(i + 1) % n]
        d = (b - a) / max(float(np.linalg.norm(b - a)), 1e-9)
        own.append((0.5 * (a + b), d))
        snap = 0 < snap_deg and off_axis_deg(d) <= snap_deg if decide is None or decide[i] is None \
            else decide[i]
        if not snap:
            lines.append(own[i])
            snapped.append(False)
            continue
        axis = np.eye(2)[nearest_axis(d)]
        axis = axis if axis @ d >= 0 else -axis
        ridge, w = ridge_points(pts, density, i, band_px, inward_px, outward_px)
        centre = (ridge * w[:, None]).sum(0) / w.sum() if len(ridge) >= 3 else 0.5 * (a + b)
        lines.append((centre, axis))
        snapped.append(True)
    # a pair-decided edge snaps only if both its vertices can move (within `pair_shift_px`): a
    # line that moves one of them leaves the edge half-way to the axis; putting one edge back
    # changes its neighbours' intersections, so the check repeats until none is put back
    changed = decide is not None
    while changed:
        changed = False
        for i in range(n):
            if decide[i] is True and snapped[i]:
                ends = [vertex_move(pts, lines, j % n) for j in (i, i + 1)]
                if any(m is None or m > pair_shift_px for m in ends):
                    lines[i], snapped[i], changed = own[i], False, True
    # vertices next to a pair-snapped edge may move up to `pair_shift_px`, whatever snapped the
    # edge on their other side
    forced = [decide is not None and decide[i] is True and snapped[i] for i in range(n)]
    limit = [pair_shift_px if forced[i - 1] or forced[i] else max_shift_px for i in range(n)]
    return to_intersections(pts, lines, snapped, np.array(limit))


def corner_point(lines: list, i: int) -> np.ndarray | None:
    """Where the lines (point, direction) of edges i - 1 and i meet; None when they are within
    5 deg of parallel."""
    (c0, d0), (c1, d1) = lines[i - 1], lines[i]
    return intersect(c0, d0, c1, d1) if abs(d0 @ d1) < np.cos(np.radians(5.0)) else None


def vertex_move(pts: np.ndarray, lines: list, i: int) -> float | None:
    """How far `to_intersections` would move vertex i (None: its lines are near parallel)."""
    p = corner_point(lines, i)
    return None if p is None else float(np.linalg.norm(p - pts[i]))


def pair_snap_flags(polys: list[np.ndarray], max_deg: float, keep_deg: float, pair_px: float,
                    agree_deg: float) -> list[list]:
    """Per room, per edge: whether the axis snap should make it axis-aligned, decided by the
    other rooms (None: leave it to `snap_deg`). An edge between `keep_deg` and `max_deg` off an
    axis keeps its slant (False) when another room's outline has an edge within `pair_px` of
    its midpoint, or whose midpoint lies that close to this edge, with the same signed slant
    (within `agree_deg`) about the same axis: the other face of the same wall. Otherwise it is
    snapped (True). Edges outside the band stay None.

    Why: with predicted depth a wall bends by up to 15 deg, which `snap_deg` alone cannot tell
    from a real slant of 6-15 deg. Each room's outline follows the face its own panorama saw, and
    a slant both faces show is real: on the 56 selection homes (a scratch count over the fitted
    outlines, agreement within 4 deg), of the edges 6-16 deg off an axis with an agreeing
    neighbour 54 lie on slanted true walls and 4 on axis-aligned ones; of those without one, 80
    on axis-aligned walls and 9 on slanted ones (docs/panofloor.md, "Paired slants")."""
    edges = []  # (room, start, end, signed offset)
    for r, poly in enumerate(polys):
        pts = np.asarray(poly, float)
        if len(pts) < 3:
            continue
        offsets, _ = axis_offsets(pts)
        for i in range(len(pts)):
            edges.append((r, i, pts[i], pts[(i + 1) % len(pts)], float(offsets[i])))
    paired = set()  # both edges of an agreeing pair keep their slant
    for r, i, a, b, off in edges:
        mid = 0.5 * (a + b)
        for r2, i2, a2, b2, off2 in edges:
            if r2 != r and off * off2 > 0 and abs(off2 - off) <= agree_deg \
                    and nearest_axis(b - a) == nearest_axis(b2 - a2) \
                    and point_segment_distance(mid, a2, b2) <= pair_px:
                paired |= {(r, i), (r2, i2)}
    out = [[None] * len(p) for p in polys]
    for r, i, _a, _b, off in edges:
        if keep_deg <= abs(off) <= max_deg:
            out[r][i] = (r, i) not in paired
    return out


def nearest_axis(edge: np.ndarray) -> int:
    """0 for an edge closer to the map's x axis, 1 for one closer to its y axis."""
    return 0 if abs(edge[0]) >= abs(edge[1]) else 1


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    u = b - a
    t = float(np.clip((p - a) @ u / max(float(u @ u), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * u)))


def to_intersections(pts: np.ndarray, lines: list, changed: list[bool],
                     max_shift_px: float | np.ndarray = np.inf) -> np.ndarray:
    """Each vertex next to a changed edge moved to the intersection of its two edges' lines
    (point, direction), when they are not within 5 deg of parallel and the move is at most
    `max_shift_px` (one value, or one per vertex); the other vertices stay."""
    out = pts.copy()
    limit = np.broadcast_to(np.asarray(max_shift_px, float), (len(pts),))
    for i in range(len(pts)):
        if not (changed[i - 1] or changed[i]):
            continue
        p = corner_point(lines, i)
        if p is not None and np.linalg.norm(p - pts[i]) <= limit[i]:
            out[i] = p
    return out


def line_support(density: np.ndarray, a: np.ndarray, b: np.ndarray, *, end_px: float = 5.0,
                 half_width_px: float = 1.0) -> float:
    """How much wall ridge a segment runs along: the mean, over samples one pixel apart (all
    but `end_px` at either end, where the neighbouring walls' ridges cross it), of the highest
    density within `half_width_px` across the segment."""
    length = float(np.linalg.norm(b - a))
    u = (b - a) / max(length, 1e-9)
    ts = np.arange(end_px, length - end_px + 1e-9, 1.0)
    if len(ts) < 2:
        return 0.0
    offs = np.arange(-half_width_px, half_width_px + 1e-9, 0.5)
    grid = a[None, None] + ts[:, None, None] * u + offs[None, :, None] * np.array([-u[1], u[0]])
    vals = map_coordinates(density, [grid[..., 1].ravel(), grid[..., 0].ravel()], order=1,
                           mode="constant").reshape(len(ts), len(offs))
    return float(vals.max(1).mean())


def snap_supported(poly: np.ndarray, density: np.ndarray, snap_deg: float, ratio: float,
                   keep: list | None = None) -> np.ndarray:
    """Slanted edges (further than `snap_deg` from a map axis) made axis-aligned where the map
    supports that: the best axis-aligned line across the edge's span (the offsets between its
    endpoints, half a pixel apart, over the same extent along the axis) has at least `ratio`
    times the edge's own `line_support`. Vertices next to a changed edge move to the
    intersections of the neighbouring lines, however far (the caller's clash check is the
    guard).

    Edges with `keep[i]` False (a slant two rooms agree on, `pair_snap_flags`) are left alone.

    Why: with predicted depth a wall the map shows faintly (a wall seen from one panorama, or
    behind furniture) lets the room region leak past it, and the outline closes with a slant
    that follows no ridge; a real slanted wall has its ridge along it and keeps it
    (docs/panofloor.md, "Support snap")."""
    pts = np.asarray(poly, float)
    n = len(pts)
    if n < 3 or ratio <= 0:
        return pts
    lines, changed = [], []
    for i in range(n):
        a, b = pts[i], pts[(i + 1) % n]
        u = (b - a) / max(float(np.linalg.norm(b - a)), 1e-9)
        line = axis_line(density, a, b, ratio) \
            if off_axis_deg(b - a) > snap_deg and (keep is None or keep[i] is not False) else None
        changed.append(line is not None)
        lines.append(line or (0.5 * (a + b), u))
    return to_intersections(pts, lines, changed)


def axis_line(density: np.ndarray, a: np.ndarray, b: np.ndarray, ratio: float):
    """The axis-aligned line (point, direction) across the span of segment a-b with the most
    `line_support`, if that is at least `ratio` times the segment's own; else None."""
    u = b - a
    along = nearest_axis(u)  # the axis the edge runs closest to
    lo, hi = sorted((a[1 - along], b[1 - along]))
    t0, t1 = sorted((a[along], b[along]))
    best, offset = -1.0, lo
    for o in np.arange(lo, hi + 1e-9, 0.5):
        p, q = np.empty(2), np.empty(2)
        p[along], q[along], p[1 - along], q[1 - along] = t0, t1, o, o
        support = line_support(density, p, q)
        if support > best:
            best, offset = support, o
    if best < ratio * line_support(density, a, b):
        return None
    centre, axis = np.empty(2), np.zeros(2)
    centre[along], centre[1 - along] = 0.5 * (t0 + t1), offset
    axis[along] = 1.0 if u[along] >= 0 else -1.0
    return centre, axis


def cut_corner_cuts(poly: np.ndarray, max_px: float, snap_deg: float, max_edges: int = 1) -> np.ndarray:
    """Short slanted cuts between two axis-aligned walls at right angles (a corner the outline
    cut: the map's ridge fades where two walls meet) replaced by those walls' intersection,
    one at a time, down to 4 vertices: a chain of 1 to `max_edges` edges, together shorter
    than `max_px`, each further than `snap_deg` from the axes, whose neighbours lie within 1 deg
    of perpendicular axes (a rounded corner often comes out as two or three such edges)."""
    pts = [p for p in np.asarray(poly, float)]
    changed = max_px > 0
    while changed and len(pts) > 4:
        changed = False
        n = len(pts)
        for i in range(n):
            for k in range(1, max(1, int(max_edges)) + 1):
                if n - k < 4:
                    break
                idx = [(i + j) % n for j in range(k + 1)]
                chain = [pts[idx[j + 1]] - pts[idx[j]] for j in range(k)]
                if sum(float(np.linalg.norm(e)) for e in chain) >= max_px:
                    break
                before, after = pts[i] - pts[i - 1], pts[(idx[-1] + 1) % n] - pts[idx[-1]]
                if any(off_axis_deg(e) <= snap_deg for e in chain) or \
                        off_axis_deg(before) > 1.0 or off_axis_deg(after) > 1.0:
                    continue
                u, v = before / np.linalg.norm(before), after / np.linalg.norm(after)
                corner = intersect(pts[i], u, pts[idx[-1]], v) if abs(u @ v) < 0.1 else None
                if corner is None:
                    continue
                pts[i] = corner
                for j in sorted(idx[1:], reverse=True):
                    del pts[j]
                changed = True
                break
            if changed:
                break
    return np.asarray(pts)
