"""The `layouts` segmenter: rooms from the room outlines a layout estimator gave per panorama
(pano_depth `layout`, or another model's layouts), fused across the co-registered panoramas.

A density map loses small rooms (a closet is a few pixels across, and the map's segmenters merge
rooms under a few square metres away as furniture pieces) and needs door gaps to split rooms;
a panorama's own layout outlines the room it stands in, closet or hall. So:

1. **Same room**: two panoramas belong to one room when each camera lies inside the other's
   outline (shrunk by `inside_margin`): they see each other across open floor. A camera seen
   through a door lies beyond the door's wall in the layout, so rooms joined by a door stay
   apart. Rooms are the connected groups.
2. **Outline**: the union of the group's outlines (each panorama sees part of an L-shaped or
   open-plan room), rasterised at `cell` metres; where two rooms' unions overlap, each cell
   goes to the room with the nearest camera. Outlines smaller than `min_area` are dropped.
3. **Polygon**: the largest contour of each room's cells, Douglas-Peucker at `simplify`
   metres, edges within `snap_deg` of the home's axes (the length-weighted mode of all outline
   edges' directions, modulo 90 degrees) made parallel to them through their midpoints, and the
   vertices moved to the intersections of neighbouring edges' lines (near-parallel neighbours
   merged).
4. **Doors** (`doors`): where two rooms' outlines run side by side (parallel edges within
   `door_gap` metres, overlapping along the wall) and a camera of one room sees into the other
   through that stretch (the layouts then leave a gap: that room's floor continues beyond the
   wall), see `door_candidates`.

Without outlines (a depth plugin that estimates none) the map is segmented by the `classical`
segmenter with its default settings.
"""

from __future__ import annotations

import cv2
import numpy as np
from shapely.geometry import Point, Polygon
from shapely.ops import unary_union

from engine.artifacts import DensityMap, Floorplan, Room
from engine.stages import FloorplanSegmenter
from plugins.floorplan import LayoutSegmenterConfig


def valid_polygon(outline) -> Polygon | None:
    if outline is None or len(outline) < 3:
        return None
    poly = Polygon(np.asarray(outline, np.float64)).buffer(0)
    if poly.is_empty:
        return None
    if poly.geom_type != "Polygon":
        poly = max(poly.geoms, key=lambda g: g.area)
    return poly


def room_part(poly: Polygon | None, camera: np.ndarray, neck: float) -> Polygon | None:
    """The part of an outline around its camera once necks narrower than 2 `neck` are cut (a
    morphological opening): what a layout saw through a door or a window (a wedge beyond it,
    joined to the room only across the opening) is not that room."""
    if poly is None or neck <= 0:
        return poly
    # mitred joins: a wall corner stays a corner (round joins would chamfer it)
    opened = poly.buffer(-neck, join_style="mitre").buffer(neck, join_style="mitre")
    parts = [g for g in getattr(opened, "geoms", [opened]) if not g.is_empty]
    if not parts:
        return poly
    cam = Point(camera)
    return min(parts, key=lambda g: g.distance(cam))


def group_rooms(polys: list[Polygon | None], cams: np.ndarray, margin: float,
                min_iou: float = 0.0) -> list[list[int]]:
    """Connected groups of panoramas whose cameras lie inside each other's shrunk outlines and
    whose outlines overlap by at least `min_iou` (two views of one room see mostly the same
    floor; a closet's camera seen through its door from the bedroom does not)."""
    import networkx as nx

    g = nx.Graph()
    ok = [i for i, p in enumerate(polys) if p is not None]
    g.add_nodes_from(ok)
    shrunk = {i: polys[i].buffer(-margin) for i in ok}
    for a in ok:
        for b in ok:
            if a < b and shrunk[a].contains(Point(cams[b])) and shrunk[b].contains(Point(cams[a])):
                inter = polys[a].intersection(polys[b]).area
                if inter >= min_iou * polys[a].union(polys[b]).area:
                    g.add_edge(a, b)
    return [sorted(c) for c in nx.connected_components(g)]


def home_axes(polys: list[Polygon]) -> float:
    """The home's wall direction modulo 90 degrees (radians in [0, pi/2)): the mode of the
    outlines' edge directions, length-weighted, refined by the circular mean near it."""
    ang, wgt = [], []
    for p in polys:
        xy = np.asarray(p.exterior.coords)
        e = np.diff(xy, axis=0)
        ang.append(np.arctan2(e[:, 1], e[:, 0]) % (np.pi / 2))
        wgt.append(np.linalg.norm(e, axis=1))
    if not ang:
        return 0.0
    a, w = np.concatenate(ang), np.concatenate(wgt)
    bins = np.deg2rad(np.arange(90) + 0.5)
    diff = np.angle(np.exp(4j * (a[None, :] - bins[:, None]))) / 4
    score = (w[None, :] * (np.abs(diff) < np.deg2rad(2.0))).sum(axis=1)
    peak = bins[int(np.argmax(score))]
    near = np.abs(np.angle(np.exp(4j * (a - peak))) / 4) < np.deg2rad(3.0)
    z = np.sum(w[near] * np.exp(4j * a[near]))
    return float((np.angle(z) / 4) % (np.pi / 2)) if abs(z) > 0 else float(peak)


def regularise(poly: np.ndarray, axis: float, snap_deg: float, min_edge: float,
               directions: int = 4) -> np.ndarray:
    """Edges within `snap_deg` of one of the home's `directions` (multiples of 360 / directions
    from `axis`) turned onto it about their midpoints; runs of edges along one direction whose
    lines lie within `min_edge` of each other merged into one line (length-weighted); two
    consecutive parallel lines further apart joined by a connector across the step; vertices at
    the intersections of consecutive lines; edges shorter than `min_edge` dropped first."""
    pts = np.asarray(poly, np.float64)
    unit = 2 * np.pi / directions
    for _ in range(3):
        if len(pts) < 3:
            return pts
        d = np.roll(pts, -1, axis=0) - pts
        length = np.linalg.norm(d, axis=1)
        keep = length >= min_edge
        if keep.sum() < 3:
            return pts
        a, d, length = pts[keep], d[keep], length[keep]
        b = a + d
        ang = np.arctan2(d[:, 1], d[:, 0])
        rel = (ang - axis + unit / 2) % unit - unit / 2  # off the nearest direction
        ang = np.where(np.abs(rel) <= np.deg2rad(snap_deg), ang - rel, ang)
        dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        lines = [[(a[i] + b[i]) / 2, dirs[i], length[i]] for i in range(len(a))]
        merged = True
        while merged and len(lines) > 3:
            merged = False
            for i in range(len(lines)):
                p0, v0, l0 = lines[i]
                p1, v1, l1 = lines[(i + 1) % len(lines)]
                if v0 @ v1 > np.cos(np.deg2rad(1.0)):
                    off = abs(v0[0] * (p1 - p0)[1] - v0[1] * (p1 - p0)[0])
                    if off < min_edge:
                        lines[i] = [(p0 * l0 + p1 * l1) / (l0 + l1), v0, l0 + l1]
                        del lines[(i + 1) % len(lines)]
                        merged = True
                        break
        out = []
        n = len(lines)
        for i in range(n):
            p0, v0, l0 = lines[i - 1]
            p1, v1, l1 = lines[i]
            m = np.array([v0, -v1]).T
            if abs(np.linalg.det(m)) < np.sin(np.deg2rad(1.0)):
                # parallel and apart: a step, its connector across where the two edges met
                meet = (p0 + v0 * l0 / 2 + p1 - v1 * l1 / 2) / 2
                out.extend([p0 + v0 * ((meet - p0) @ v0), p1 + v1 * ((meet - p1) @ v1)])
                continue
            t = np.linalg.solve(m, p1 - p0)
            out.append(p0 + t[0] * v0)
        new = np.asarray(out)
        if len(new) < 3:
            return pts
        if new.shape == pts.shape and np.allclose(new, pts):
            return new
        pts = new
    return pts


class LayoutSegmenter(FloorplanSegmenter):
    Config = LayoutSegmenterConfig

    def segment(self, density: DensityMap) -> Floorplan:
        from engine.registry import registry

        return registry().build("segmenter", "classical").segment(density)

    def segment_outlines(self, density: DensityMap, outlines: list, cameras: np.ndarray) -> Floorplan:
        c = self.config
        cams = np.asarray(cameras, np.float64).reshape(-1, 2)
        polys = [room_part(valid_polygon(o), cams[i], c.neck) for i, o in enumerate(outlines)]
        polys = [p if p is not None and p.area >= c.min_area else None for p in polys]
        groups = group_rooms(polys, cams, c.inside_margin, c.min_iou)
        if not groups:
            return self.segment(density)
        unions = [unary_union([polys[i] for i in g]) for g in groups]
        axis = home_axes([p for p in polys if p is not None])
        masks, origin = self.assign(unions, groups, cams)
        rooms = []
        for mask in masks:
            poly = self.polygon(mask, origin, axis)
            if poly is not None:
                rooms.append(Room(poly, room_id=len(rooms)))
        return Floorplan(rooms=rooms)

    def assign(self, unions, groups, cams):
        """Per room a bool raster (cell metres) of its union; overlaps go to the nearest camera."""
        c = self.config
        bounds = np.array([u.bounds for u in unions])
        lo = bounds[:, :2].min(axis=0) - 2 * c.cell
        hi = bounds[:, 2:].max(axis=0) + 2 * c.cell
        shape = tuple(np.ceil((hi - lo) / c.cell).astype(int)[::-1])  # rows (y), cols (x)
        ys, xs = np.mgrid[0:shape[0], 0:shape[1]]
        centre = np.stack([lo[0] + (xs + 0.5) * c.cell, lo[1] + (ys + 0.5) * c.cell], axis=-1)
        best = np.full(shape, np.inf)
        label = np.full(shape, -1)
        for k, (u, g) in enumerate(zip(unions, groups, strict=True)):
            m = np.zeros(shape, np.uint8)
            for part in getattr(u, "geoms", [u]):
                ext = ((np.asarray(part.exterior.coords) - lo) / c.cell).astype(np.int32)
                cv2.fillPoly(m, [ext.reshape(-1, 1, 2)], 1)
            dist = np.min([np.linalg.norm(centre - cams[i], axis=-1) for i in g], axis=0)
            take = (m > 0) & (dist < best)
            best[take], label[take] = dist[take], k
        return [label == k for k in range(len(unions))], lo

    def polygon(self, mask: np.ndarray, origin: np.ndarray, axis: float) -> np.ndarray | None:
        c = self.config
        contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL,
                                       cv2.CHAIN_APPROX_NONE)
        if not contours:
            return None
        big = max(contours, key=cv2.contourArea)
        if cv2.contourArea(big) * c.cell ** 2 < c.min_area:
            return None
        approx = cv2.approxPolyDP(big, c.simplify / c.cell, True).reshape(-1, 2)
        if len(approx) < 3:
            return None
        pts = origin + (approx.astype(np.float64) + 0.5) * c.cell
        pts = regularise(pts, axis, c.snap_deg, c.min_edge, c.directions)
        if len(pts) < 3:
            return None
        area = 0.5 * np.sum(pts[:, 0] * np.roll(pts[:, 1], -1) - np.roll(pts[:, 0], -1) * pts[:, 1])
        return pts if area > 0 else pts[::-1].copy()
