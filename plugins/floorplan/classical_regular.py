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
"""

from __future__ import annotations

import numpy as np

from plugins.floorplan.classical_lines import intersect, ridge_points


def axis_offsets(poly: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per edge: signed degrees off the nearest map axis (in [-45, 45)) and length (pixels)."""
    pts = np.asarray(poly, float)
    e = np.roll(pts, -1, axis=0) - pts
    angle = np.degrees(np.arctan2(e[:, 1], e[:, 0]))
    return (angle + 45.0) % 90.0 - 45.0, np.hypot(e[:, 0], e[:, 1])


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
              inward_px: float = 4.0, outward_px: float = 1.5, max_shift_px: float = 6.0) -> np.ndarray:
    """Edges within `snap_deg` of a map axis made axis-aligned: each runs along its axis through
    the density-weighted mean offset of the ridge points along it (`ridge_points`; the edge's
    midpoint when it has none), and vertices move to the intersections of neighbouring lines
    when those lie within `max_shift_px` (a vertex between two edges that are now parallel, or
    whose lines meet far away, stays)."""
    pts = np.asarray(poly, float)
    n = len(pts)
    if n < 3 or snap_deg <= 0:
        return pts
    lines, snapped = [], []
    for i in range(n):
        a, b = pts[i], pts[(i + 1) % n]
        d = (b - a) / max(float(np.linalg.norm(b - a)), 1e-9)
        angle = np.degrees(np.arctan2(d[1], d[0])) % 90.0
        off = min(angle, 90.0 - angle)
        if off > snap_deg:
            lines.append((0.5 * (a + b), d))
            snapped.append(False)
            continue
        axis = np.array([1.0, 0.0]) if abs(d[0]) >= abs(d[1]) else np.array([0.0, 1.0])
        axis = axis if axis @ d >= 0 else -axis
        ridge, w = ridge_points(pts, density, i, band_px, inward_px, outward_px)
        centre = (ridge * w[:, None]).sum(0) / w.sum() if len(ridge) >= 3 else 0.5 * (a + b)
        lines.append((centre, axis))
        snapped.append(True)
    out = pts.copy()
    for i in range(n):
        if not (snapped[i - 1] or snapped[i]):
            continue
        (c0, d0), (c1, d1) = lines[i - 1], lines[i]
        p = intersect(c0, d0, c1, d1) if abs(d0 @ d1) < np.cos(np.radians(5.0)) else None
        if p is not None and np.linalg.norm(p - pts[i]) <= max_shift_px:
            out[i] = p
    return out
