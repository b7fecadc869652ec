"""The `classical` floorplan segmenter: rooms, doors and windows from a density map, model-free.

Walls are where points stack up (dense ridges); rooms are the free space between them. Rooms are
split where free space narrows (doors): a marker watershed on the distance-to-wall map whose markers
are the clearance peaks that rise `room_dynamic` metres above their neck (h-maxima); clearance is
measured to walls only, not to small clusters of wall pixels (furniture, speckle), which would
pit it and hide the doorways. Room masks become polygons by Douglas-Peucker simplification, so
any wall direction is allowed; their corners are then moved onto the intersections of wall lines
fitted to the density ridge along each edge, and vertices between walls that turn little are
dropped (classical_lines); walls within `snap_deg` of a map axis are then made axis-aligned
(classical_regular), which predicted depth's slightly bent walls need.

Doors are runs of weak wall evidence (maximum density across the boundary, relative to the
nearby wall level) on the boundary between two rooms (an empty gap or only a lintel above it).
Windows, closed by panes, leave no gap: they are stretches of an outer wall whose density ridge
lies behind the wall face and is wider there (classical_openings). See docs/panofloor.md for the
heuristics and their limits.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient
from skimage.morphology import h_maxima
from skimage.segmentation import watershed

from engine.artifacts import DensityMap, Floorplan, Opening, Room
from engine.errors import InputError
from engine.stages import FloorplanSegmenter
from plugins.floorplan import ClassicalSegmenterConfig
from plugins.floorplan.classical_openings import window_segments
from plugins.floorplan.classical_lines import drop_small_turns, refine_polygon_ridges
from plugins.floorplan.classical_regular import (cut_corner_cuts, home_off_axes_deg,
                                                 pair_snap_flags, snap_axes, snap_supported)

NEIGHBOURS = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]


class ClassicalSegmenter(FloorplanSegmenter):
    Config = ClassicalSegmenterConfig

    def segment_outlines(self, density: DensityMap, outlines: list, cameras) -> Floorplan:
        """With `outlines` (default on): the rooms from the depth stage's per-panorama room
        outlines, by the `layouts` segmenter with `outline_settings`; else the map alone."""
        if not self.config.outlines:
            return self.segment(density)
        from engine.registry import registry

        layouts = registry().build("segmenter", "layouts", dict(self.config.outline_settings))
        return layouts.segment_outlines(density, outlines, cameras)

    def segment(self, density: DensityMap) -> Floorplan:
        d = np.asarray(density.density, np.float32)
        if d.ndim != 2 or not np.isfinite(d).all():
            raise InputError(f"density map '{density.name}': expected a finite HxW array")
        if not (d > 0).any():
            raise InputError(f"density map '{density.name}' is empty; nothing to segment "
                             "(check the depth maps of that home)")
        labels = self.room_labels(d, density)
        rooms, wall_lines = self.rooms_and_wall_lines(labels, density, d)
        openings = self.doors(d, labels, density) + self.windows(d, labels, rooms, density, wall_lines) \
            if rooms else []
        # walls are found as density ridges, one pixel or so wide: that is all we know of them
        return Floorplan(rooms, openings, [], wall_thickness=float(np.mean(density.scale)))

    # walls and rooms -------------------------------------------------------------------------
    def wall_mask(self, d: np.ndarray) -> np.ndarray:
        cfg = self.config
        occupied = d[d > 0]
        strong = float(np.percentile(occupied, 99.5))
        # 8-bit median (cv2: fast for any window) relative to the strong level: floors sit far
        # below the walls, so 1/255 of the wall level is precision enough
        q = np.clip(np.rint(d / max(strong, 1e-9) * 255.0), 0, 255).astype(np.uint8)
        k = cfg.floor_window_px | 1
        floor = cv2.medianBlur(q, k).astype(np.float32) * (strong / 255.0)
        floor = np.maximum(floor, cfg.wall_min * strong / cfg.wall_contrast)
        return (d > cfg.wall_contrast * floor) & (d >= cfg.wall_min * strong)

    def room_labels(self, d: np.ndarray, density: DensityMap) -> np.ndarray:
        cfg = self.config
        sy, sx = float(density.scale[1]), float(density.scale[0])
        px_area = sx * sy
        wall = self.wall_mask(d)
        occupied = d > 0
        # the home's footprint: everything seen, small gaps closed, enclosed holes filled
        disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
        closed = cv2.morphologyEx(occupied.astype(np.uint8), cv2.MORPH_CLOSE, disk) > 0
        interior = ndimage.binary_fill_holes(closed | wall)
        # clearance is measured to walls, not to specks (furniture legs, floor-sampling noise):
        # specks pit the distance map, so a room's peak no longer stands above its doorway
        free = interior & ~drop_specks(wall, cfg.wall_speck_px)
        dist = ndimage.distance_transform_edt(free, sampling=(sy, sx))
        peaks = h_maxima(dist, cfg.room_dynamic) > 0 if dist.max() > cfg.room_dynamic else dist == dist.max()
        markers, n = ndimage.label(peaks & free)
        labels = watershed(-dist, markers, mask=interior)
        # merge rooms that are too small into their neighbours (re-flood without their markers)
        areas = np.bincount(labels.ravel(), minlength=n + 1) * px_area
        small = [i for i in range(1, n + 1) if areas[i] < cfg.min_room_area]
        if small and len(small) < n:
            markers[np.isin(markers, small)] = 0
            labels = watershed(-dist, markers, mask=interior)
        elif small:
            labels[:] = 0
        # the watershed line runs beside a thin wall as often as on it: a boundary pixel within
        # `merge_tolerance_px` of a wall pixel in any of the 8 directions is on that wall
        r = int(cfg.merge_tolerance_px)
        near_wall = ndimage.binary_dilation(wall, np.ones((2 * r + 1, 2 * r + 1), bool)) if r > 0 else wall
        labels = merge_weak_splits(labels, near_wall, cfg.merge_wall_fraction)
        # renumber 1..k
        ids = np.unique(labels[labels > 0])
        remap = np.zeros(labels.max() + 1, np.int32)
        remap[ids] = np.arange(1, len(ids) + 1)
        return remap[labels]

    def room_polygons(self, labels: np.ndarray, density: DensityMap,
                      d: np.ndarray | None = None) -> list[Room]:
        return self.rooms_and_wall_lines(labels, density, d)[0]

    def rooms_and_wall_lines(self, labels: np.ndarray, density: DensityMap,
                             d: np.ndarray | None = None) -> tuple[list[Room], list[np.ndarray]]:
        """Rooms (metres), and per room its outline (pixels) before regularisation: the fitted
        wall lines, which is where the window search looks for the ridge (snapping an edge to an
        axis moves it off a slightly slanted ridge)."""
        cfg = self.config
        outlines = []
        for rid in range(1, int(labels.max()) + 1):
            mask = (labels == rid).astype(np.uint8)
            contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
            if not contours:
                continue
            contour = max(contours, key=cv2.contourArea)
            approx = cv2.approxPolyDP(contour, cfg.simplify_px, True).reshape(-1, 2).astype(float)
            approx = drop_collinear(approx, np.radians(cfg.collinear_deg))
            approx = drop_short_edges(approx, cfg.min_edge_px)
            approx = drop_collinear(approx, np.radians(cfg.collinear_deg))
            if len(approx) >= 3:
                outlines.append(approx)
        walls = outlines
        if d is not None and cfg.line_fit:
            outlines, walls = self.fit_walls(outlines, d)
        if cfg.spike_turn_deg < 180:
            outlines = [drop_spikes(o, np.radians(cfg.spike_turn_deg), cfg.min_corners)
                        for o in outlines]
        outlines = [pad_corners(o, cfg.min_corners) for o in outlines]
        walls = [pad_corners(o, cfg.min_corners) for o in walls]
        rooms, wall_lines = [], []
        for approx, wall in zip(outlines, walls, strict=True):
            poly = world_polygon(approx, density)
            if poly is None:
                continue
            rooms.append(Room(poly, room_id=len(rooms)))
            # what the window search sees: the same conversion (validity, orientation)
            wall = world_polygon(wall, density)
            wall_lines.append(density.to_pixels(wall if wall is not None else poly))
        return rooms, wall_lines

    def fit_walls(self, outlines: list[np.ndarray], d: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Outline vertices moved onto the intersections of wall lines fitted to the density
        ridge along each edge (see classical_lines). A room whose fitted outline reaches into a
        neighbour's (more than the evaluator's 5x5 erosion tolerates) keeps its contour outline.
        Returns the regularised outlines and the fitted ones (classical_regular)."""
        cfg = self.config
        def fit(o):
            return refine_polygon_ridges(o, d, band_px=cfg.line_band_px,
                                         max_shift_px=cfg.line_max_shift_px,
                                         inward_px=cfg.ridge_inward_px,
                                         outward_px=cfg.ridge_outward_px)

        # fit, drop the vertices between walls that turn little, fit the remaining walls again
        fitted = [fit(drop_small_turns(fit(o), cfg.corner_min_turn_deg)) for o in outlines]
        fitted = [repair_outline(f, o) for f, o in zip(fitted, outlines, strict=True)]
        # a fit that reshapes a room (a jagged outline whose walls are not its edges) is not trusted
        fitted = [f if outline_iou(f, o) >= cfg.line_fit_min_iou else o for f, o in zip(fitted, outlines, strict=True)]
        # regularised outlines (classical_regular); a room whose regularised outline clashes with
        # a neighbour falls back to its outline before the support snap and corner cuts (which
        # move vertices furthest), then to its fitted one, then to its contour (both rooms of a
        # clash, or with `clash_fallback_single` one at a time)
        regular = fitted
        if cfg.fitted_tolerance_px > 0:
            regular = [f if len(f) <= 4 else fit(simplify_closed(f, cfg.fitted_tolerance_px))
                       for f in regular]
        axis_only = regular
        if abs(home_off_axes_deg(regular, cfg.snap_deg)) <= cfg.snap_align_deg:
            decide = pair_snap_flags(regular, cfg.pair_snap_deg, cfg.pair_keep_deg, cfg.pair_px,
                                     cfg.pair_agree_deg) if cfg.pair_snap_deg > 0 \
                else [None] * len(regular)
            regular = [snap_axes(f, d, cfg.snap_deg, band_px=cfg.line_band_px,
                                 inward_px=cfg.ridge_inward_px, outward_px=cfg.ridge_outward_px,
                                 max_shift_px=cfg.line_max_shift_px, decide=k,
                                 pair_shift_px=cfg.pair_shift_px)
                       for f, k in zip(regular, decide, strict=True)]
            axis_only = regular
            if cfg.support_snap_ratio > 0:
                regular = [snap_supported(f, d, cfg.snap_deg, cfg.support_snap_ratio, keep=k)
                           for f, k in zip(regular, decide, strict=True)]
            regular = [cut_corner_cuts(f, cfg.corner_cut_px, cfg.snap_deg, cfg.corner_cut_edges)
                       for f in regular]
            if cfg.support_snap_ratio > 0 or cfg.corner_cut_px > 0:
                # a slant turned onto an axis leaves its neighbours' vertices on a straight wall
                regular = [drop_collinear(f, np.radians(cfg.corner_min_turn_deg)) for f in regular]
        regular = [repair_outline(r, f) for r, f in zip(regular, fitted, strict=True)]
        axis_only = [repair_outline(r, f) for r, f in zip(axis_only, fitted, strict=True)]
        if cfg.clash_fallback_single:
            regular = resolve_clashes([regular, axis_only, fitted, outlines], d.shape)
        else:
            for fallback in (axis_only, fitted, outlines):
                clash = clashes(regular, d.shape)
                if not clash:
                    break
                regular = [fallback[i] if i in clash else regular[i] for i in range(len(regular))]
        clash = clashes(fitted, d.shape)
        fitted = [outlines[i] if i in clash else fitted[i] for i in range(len(fitted))]
        return regular, fitted

    # openings --------------------------------------------------------------------------------
    def windows(self, d: np.ndarray, labels: np.ndarray, rooms: list[Room],
                density: DensityMap, outlines: list[np.ndarray] | None = None) -> list[Opening]:
        """Windows as runs of a widened ridge along outer walls (see classical_openings), along
        `outlines` (pixels, one per room; default: the rooms' polygons)."""
        cfg = self.config
        polys = outlines if outlines is not None else [density.to_pixels(r.polygon) for r in rooms]
        found = window_segments(polys, labels, d, float(np.mean(density.scale)),
                                shift_px=cfg.window_shift_px, widening_px=cfg.window_widening_px,
                                min_len=cfg.window_min, max_len=cfg.window_max)
        return [Opening(density.to_world(seg), "window", [rooms[k].room_id]) for seg, k in found]

    def doors(self, d: np.ndarray, labels: np.ndarray, density: DensityMap) -> list[Opening]:
        """Doors: runs of weak wall evidence on the boundary between two rooms."""
        cfg = self.config
        w = 2 * cfg.wall_window_px + 1
        evidence = ndimage.maximum_filter(d, size=w)
        h, wd = labels.shape
        padded = np.pad(labels, 1, constant_values=0)
        shared = np.zeros_like(labels, bool)
        outer = np.zeros_like(labels, bool)
        other = np.zeros_like(labels)  # a neighbouring room id, for door room pairs
        for dy, dx in NEIGHBOURS:
            nb = padded[1 + dy:1 + dy + h, 1 + dx:1 + dx + wd]
            inside = labels > 0
            is_shared = inside & (nb > 0) & (nb != labels)
            other = np.where(is_shared & (other == 0), nb, other)
            shared |= is_shared
            outer |= inside & (nb == 0)
        boundary = shared | outer
        if not boundary.any():
            return []
        rows, cols = np.nonzero(boundary)
        ratio = np.ones_like(d)
        ratio[rows, cols] = evidence[rows, cols] / np.maximum(
            local_median(np.stack([cols * density.scale[0], rows * density.scale[1]], axis=1),
                         evidence[rows, cols], cfg.wall_reach), 1e-6)
        door_px = shared & (ratio < cfg.door_ratio)
        grow = cfg.wall_window_px * float(np.mean(density.scale))  # the evidence window eats the ends
        found = []
        comps, n = ndimage.label(door_px, structure=np.ones((3, 3)))
        for c in range(1, n + 1):
            rr, cc = np.nonzero(comps == c)
            pts = density.to_world(np.stack([cc, rr], axis=1).astype(float))
            seg, width = principal_segment(pts)
            if width > cfg.max_opening_width_px * float(np.mean(density.scale)):
                continue  # a blob (a corner, clutter), not a run along a wall
            axis = (seg[1] - seg[0]) / max(np.linalg.norm(seg[1] - seg[0]), 1e-9)
            seg = np.stack([seg[0] - grow * axis, seg[1] + grow * axis])
            if not cfg.door_min <= float(np.linalg.norm(seg[1] - seg[0])) <= cfg.door_max:
                continue
            ids = {int(labels[r, q]) - 1 for r, q in zip(rr, cc, strict=True)}
            ids |= {int(v) - 1 for v in other[rr, cc] if v > 0}
            found.append(Opening(seg, "door", sorted(ids)))
        return found


def simplify_closed(poly: np.ndarray, tolerance: float, keep: int = 4) -> np.ndarray:
    """Douglas-Peucker of a closed outline (vertices within `tolerance` of the line through
    their kept neighbours go), or `poly` when fewer than `keep` vertices would remain."""
    out = cv2.approxPolyDP(np.asarray(poly, np.float32).reshape(-1, 1, 2), tolerance, True)
    out = out.reshape(-1, 2).astype(float)
    return out if len(out) >= keep else np.asarray(poly, float)


def world_polygon(outline: np.ndarray, density: DensityMap) -> np.ndarray | None:
    """A pixel outline as a valid counter-clockwise polygon in metres (Kx2), or None."""
    poly = Polygon(density.to_world(outline))
    if not poly.is_valid or poly.area <= 0:
        poly = poly.buffer(0)
        if poly.geom_type != "Polygon" or poly.area <= 0:
            return None
    return np.asarray(orient(poly, 1.0).exterior.coords)[:-1]


def drop_spikes(poly: np.ndarray, max_turn: float, min_vertices: int) -> np.ndarray:
    """`poly` without its spikes: while it has more than `min_vertices` vertices, the vertex
    where the outline turns by more than `max_turn` radians (the sharpest first) is dropped."""
    pts = np.asarray(poly, float)
    while len(pts) > max(min_vertices, 3):
        into = pts - np.roll(pts, 1, axis=0)
        out = np.roll(pts, -1, axis=0) - pts
        norms = np.linalg.norm(into, axis=1) * np.linalg.norm(out, axis=1)
        cos = np.einsum("ij,ij->i", into, out) / np.maximum(norms, 1e-12)
        turn = np.arccos(np.clip(cos, -1.0, 1.0))
        i = int(np.argmax(turn))
        if turn[i] <= max_turn:
            break
        pts = np.delete(pts, i, axis=0)
    return pts


def pad_corners(poly: np.ndarray, count: int) -> np.ndarray:
    """`poly` with the midpoint of its longest edge inserted until it has `count` vertices (a
    triangular room stays a triangle, drawn with one straight vertex)."""
    pts = np.asarray(poly, float)
    while 3 <= len(pts) < count:
        lengths = np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1)
        i = int(np.argmax(lengths))
        pts = np.insert(pts, i + 1, 0.5 * (pts[i] + pts[(i + 1) % len(pts)]), axis=0)
    return pts


def drop_specks(mask: np.ndarray, min_pixels: int) -> np.ndarray:
    """`mask` without its small clusters: pixels one apart count as one cluster (a wall seen
    sparsely is a dotted line, one long cluster; a chair is a small one), and clusters of fewer
    than `min_pixels` pixels are removed."""
    if min_pixels <= 1:
        return mask
    bridged = ndimage.binary_dilation(mask, np.ones((3, 3), bool))
    clusters, n = ndimage.label(bridged, structure=np.ones((3, 3)))
    keep = np.bincount(clusters[mask], minlength=n + 1) >= min_pixels
    keep[0] = False
    return mask & keep[clusters]


def eroded_core(outline: np.ndarray, shape: tuple[int, int], kernel: int = 5) -> np.ndarray:
    """The mask the RoomFormer/HEAT evaluator's overlap test compares: the outline's vertices
    rounded to pixels, filled, eroded by a `kernel` square."""
    m = np.zeros(shape, np.uint8)
    cv2.fillPoly(m, [np.rint(np.asarray(outline, float)).astype(np.int32).reshape(-1, 1, 2)], 1)
    return cv2.erode(m, np.ones((kernel, kernel), np.uint8)) > 0


def clashes(outlines: list[np.ndarray], shape: tuple[int, int], kernel: int = 5) -> set[int]:
    """Indices of outlines that overlap another one as the RoomFormer/HEAT evaluator tests it
    (`eroded_core`): any shared pixel (both rooms are then rejected; a shapely test with a 2 px
    inset missed some of these)."""
    cores = [eroded_core(o, shape, kernel) for o in outlines]
    out = set()
    for i in range(len(cores)):
        for j in range(i + 1, len(cores)):
            if np.any(cores[i] & cores[j]):
                out |= {i, j}
    return out


def resolve_clashes(levels: list[list[np.ndarray]], shape: tuple[int, int],
                    kernel: int = 5) -> list[np.ndarray]:
    """Per room one of its outlines in `levels` (most regularised first), stepping rooms down
    until no two clash (the evaluator's overlap test, `eroded_core`) or the clashing rooms
    have no level left: of a clashing pair, the room whose next outline leaves fewer clashes in
    the home steps down alone (on a tie, the one whose outline that changes less); when neither
    step lowers the count, both rooms step down. A pair whose rooms are both at the last level
    stays as it is, and the other pairs are still resolved."""
    n, last = len(levels[0]), len(levels) - 1
    cores = {}

    def core(i: int, lv: int) -> np.ndarray:
        if (i, lv) not in cores:
            cores[(i, lv)] = eroded_core(levels[lv][i], shape, kernel)
        return cores[(i, lv)]

    def clashing(level: list[int]) -> list[tuple[int, int]]:
        return [(i, j) for i in range(n) for j in range(i + 1, n)
                if np.any(core(i, level[i]) & core(j, level[j]))]

    level = [0] * n
    clash = clashing(level)
    while clash:
        # the first clashing pair with a room left to step down (both at their last: it stays)
        pair = next(([r for r in p if level[r] < last] for p in clash
                     if any(level[r] < last for r in p)), None)
        if pair is None:
            break
        trials = []
        for r in pair:  # (clashes left, pixels the step changes, levels)
            trial = list(level)
            trial[r] += 1
            changed = int(np.count_nonzero(core(r, level[r]) ^ core(r, trial[r])))
            trials.append((len(clashing(trial)), changed, trial))
        count, _, trial = min(trials, key=lambda t: t[:2])
        if count >= len(clash):  # neither alone helps
            trial = [lv + 1 if r in pair else lv for r, lv in enumerate(level)]
        level = trial
        clash = clashing(level)
    return [levels[lv][i] for i, lv in enumerate(level)]


def outline_iou(a: np.ndarray, b: np.ndarray) -> float:
    pa, pb = Polygon(a).buffer(0), Polygon(b).buffer(0)
    union = pa.union(pb).area
    return float(pa.intersection(pb).area / union) if union > 0 else 0.0


def repair_outline(fitted: np.ndarray, contour: np.ndarray) -> np.ndarray:
    """A fitted outline that crosses itself, untangled (its largest piece) when that keeps 90 % of
    the contour outline's area, else the contour outline."""
    poly = Polygon(fitted) if len(fitted) >= 3 else Polygon()
    if poly.is_valid and not poly.is_empty:
        return fitted
    fixed = poly.buffer(0)
    if fixed.geom_type == "MultiPolygon":
        fixed = max(fixed.geoms, key=lambda g: g.area)
    if fixed.geom_type == "Polygon" and fixed.area >= 0.9 * Polygon(contour).buffer(0).area:
        return np.asarray(fixed.exterior.coords)[:-1]
    return contour


def local_median(points: np.ndarray, values: np.ndarray, radius: float, stride: int = 4) -> np.ndarray:
    """Median of `values` over the points within `radius` of each point (computed at every
    `stride`-th point and passed on to the others by nearest neighbour: it varies slowly)."""
    tree = cKDTree(points)
    anchors = points[::stride]
    medians = np.array([np.median(values[nb]) for nb in tree.query_ball_point(anchors, radius)])
    _, nearest = cKDTree(anchors).query(points)
    return medians[nearest]


def shared_boundaries(labels: np.ndarray) -> dict[tuple[int, int], np.ndarray]:
    """(a, b) with a < b -> bool mask of the pixels of either room that touch the other."""
    h, w = labels.shape
    padded = np.pad(labels, 1, constant_values=0)
    out: dict[tuple[int, int], np.ndarray] = {}
    for dy, dx in NEIGHBOURS:
        nb = padded[1 + dy:1 + dy + h, 1 + dx:1 + dx + w]
        touch = (labels > 0) & (nb > 0) & (nb != labels)
        for a, b in set(zip(labels[touch].tolist(), nb[touch].tolist(), strict=True)):
            key = (min(a, b), max(a, b))
            mask = touch & (((labels == a) & (nb == b)) | ((labels == b) & (nb == a)))
            out[key] = out[key] | mask if key in out else mask
    return out


def merge_weak_splits(labels: np.ndarray, wall: np.ndarray, min_fraction: float) -> np.ndarray:
    """Merge neighbouring regions whose shared boundary is mostly not wall: a real wall between
    two rooms is wall along most of its length (all but the doors); a split that runs through
    open floor or along furniture is not."""
    labels = labels.copy()
    while True:
        weakest, pair = min_fraction, None
        for (a, b), mask in shared_boundaries(labels).items():
            fraction = float(wall[mask].mean())
            if fraction < weakest:
                weakest, pair = fraction, (a, b)
        if pair is None:
            return labels
        labels[labels == pair[1]] = pair[0]


def drop_collinear(poly: np.ndarray, min_turn: float) -> np.ndarray:
    """Remove vertices where the outline turns by less than `min_turn` radians (repeatedly)."""
    pts = [p for p in poly]
    changed = True
    while changed and len(pts) > 3:
        changed = False
        for i in range(len(pts)):
            a, b, c = pts[i - 1], pts[i], pts[(i + 1) % len(pts)]
            u, v = b - a, c - b
            nu, nv = np.linalg.norm(u), np.linalg.norm(v)
            if nu < 1e-9 or nv < 1e-9:
                del pts[i]
                changed = True
                break
            turn = abs(np.arctan2(u[0] * v[1] - u[1] * v[0], u @ v))
            if turn < min_turn:
                del pts[i]
                changed = True
                break
    return np.asarray(pts)


def drop_short_edges(poly: np.ndarray, min_length: float) -> np.ndarray:
    """Remove edges shorter than `min_length` (door notches, jagged corners): the two vertices of
    the shortest edge become the intersection of the neighbouring edges' lines when that point is
    near, else their midpoint; repeated until every edge is long enough."""
    pts = [np.asarray(p, float) for p in poly]
    while len(pts) > 3:
        n = len(pts)
        lengths = [np.linalg.norm(pts[(i + 1) % n] - pts[i]) for i in range(n)]
        i = int(np.argmin(lengths))
        if lengths[i] >= min_length:
            break
        a0, a1 = pts[i - 1], pts[i]
        b0, b1 = pts[(i + 1) % n], pts[(i + 2) % n]
        merged = line_intersection(a0, a1, b0, b1)
        if merged is None or np.linalg.norm(merged - 0.5 * (a1 + b0)) > 2 * min_length:
            merged = 0.5 * (a1 + b0)
        pts[i] = merged
        del pts[(i + 1) % n]
    return np.asarray(pts)


def line_intersection(a0, a1, b0, b1):
    """Intersection of the lines a0-a1 and b0-b1, or None when (nearly) parallel."""
    da, db = a1 - a0, b1 - b0
    denom = da[0] * db[1] - da[1] * db[0]
    if abs(denom) < 1e-9 * max(np.linalg.norm(da) * np.linalg.norm(db), 1e-12):
        return None
    t = ((b0[0] - a0[0]) * db[1] - (b0[1] - a0[1]) * db[0]) / denom
    return a0 + t * da


def principal_segment(points: np.ndarray) -> tuple[np.ndarray, float]:
    """The 2x2 segment spanning `points` along their principal direction, and their spread
    across it (max minus min, same units)."""
    centre = points.mean(0)
    if len(points) < 2:
        return np.stack([centre, centre]), 0.0
    _, _, vt = np.linalg.svd(points - centre, full_matrices=False)
    t = (points - centre) @ vt[0]
    across = (points - centre) @ vt[1]
    return (np.stack([centre + t.min() * vt[0], centre + t.max() * vt[0]]),
            float(across.max() - across.min()))
