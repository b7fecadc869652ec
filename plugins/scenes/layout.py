"""Floor layouts: a footprint split into room cells, doors between cells, windows on outer walls.

Everything here is 2D (metres, shapely). Cells tile the footprint along wall *centre lines*; a
room's interior polygon is its cell shrunk by half the wall thickness, so two neighbouring rooms
are exactly one wall thickness apart. Splits are straight cuts perpendicular to a cell's longer
side, tilted with probability `slanted_walls` (non-Manhattan walls); a single room may get a
slanted wall by a cut corner or a skewed side.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import networkx as nx
import numpy as np
from shapely import affinity
from shapely.geometry import LineString, MultiLineString, Polygon, box
from shapely.ops import linemerge, split, unary_union

from engine.errors import ConfigError

ROOM_LABELS = {
    "apartment": ["living room", "bedroom", "kitchen", "bedroom", "bathroom", "study", "hallway",
                  "bedroom", "dining room", "storage"],
    "office": ["open office", "meeting room", "office", "kitchenette", "office", "storage",
               "reception", "office", "copy room", "office"],
    "gallery": ["main hall", "gallery", "gallery", "cabinet room", "gallery", "foyer", "gallery",
                "gallery", "archive", "gallery"],
}


@dataclass
class Gap:
    """An opening through a wall: centre-line segment p0 -> p1, z range, rooms it joins."""

    kind: str  # "door" | "window"
    p0: np.ndarray
    p1: np.ndarray
    z0: float
    z1: float
    rooms: list[int]

    @property
    def direction(self) -> np.ndarray:
        d = self.p1 - self.p0
        return d / np.linalg.norm(d)

    @property
    def normal(self) -> np.ndarray:
        d = self.direction
        return np.array([-d[1], d[0]])

    def rect(self, half_depth: float) -> Polygon:
        """The opening's footprint across the wall (half_depth either side of the centre line)."""
        n = self.normal * half_depth
        return Polygon([self.p0 - n, self.p1 - n, self.p1 + n, self.p0 + n])


@dataclass
class Layout:
    footprint: Polygon
    cells: list[Polygon]
    rooms: list[Polygon]
    labels: list[str]
    height: float
    thickness: float
    doors: list[Gap] = field(default_factory=list)
    windows: list[Gap] = field(default_factory=list)

    @property
    def gaps(self) -> list[Gap]:
        return self.doors + self.windows

    def wall_region(self) -> Polygon:
        """Wall material in plan: the footprint grown by half a wall minus the room interiors."""
        outer = self.footprint.buffer(self.thickness / 2, join_style="mitre")
        return outer.difference(unary_union(self.rooms)).buffer(0)


def _uniform(rng, lo_hi) -> float:
    lo, hi = lo_hi
    return float(rng.uniform(lo, hi))


def _min_width(poly: Polygon) -> float:
    rect = np.asarray(poly.minimum_rotated_rectangle.exterior.coords)[:4]
    sides = np.linalg.norm(np.diff(np.vstack([rect, rect[:1]]), axis=0), axis=1)
    return float(sides.min())


def _single_footprint(rng, cfg) -> Polygon:
    w, d = _uniform(rng, cfg.room_size), _uniform(rng, cfg.room_size)
    poly = box(0.0, 0.0, w, d)
    if rng.uniform() < cfg.slanted_walls:
        if rng.uniform() < 0.5:  # cut a corner: one diagonal wall
            a, b = rng.uniform(0.25, 0.45) * w, rng.uniform(0.25, 0.45) * d
            corner = rng.integers(4)
            pts = [(0, 0), (w, 0), (w, d), (0, d)]
            cx, cy = pts[corner]
            sx, sy = (1 if cx == 0 else -1), (1 if cy == 0 else -1)
            cut = Polygon([(cx, cy), (cx + sx * a, cy), (cx, cy + sy * b)])
            poly = poly.difference(cut)
        else:  # skew one side: a trapezoid with one slanted wall
            shift = rng.uniform(0.15, 0.3) * w
            poly = Polygon([(0, 0), (w, 0), (w - shift, d), (0, d)])
    return poly


def _home_footprint(rng, cfg) -> Polygon:
    mean_side = 0.5 * (cfg.room_size[0] + cfg.room_size[1])
    area = cfg.rooms * mean_side**2 * rng.uniform(0.9, 1.1)
    aspect = rng.uniform(1.0, 1.6)
    W = np.sqrt(area * aspect)
    D = area / W
    poly = box(0.0, 0.0, W, D)
    if cfg.rooms >= 3 and rng.uniform() < 0.4:  # L shape
        cw, cd = rng.uniform(0.3, 0.45) * W, rng.uniform(0.3, 0.45) * D
        poly = poly.difference(box(W - cw, D - cd, W + 1, D + 1))
    if rng.uniform() < cfg.slanted_walls:  # one slanted outer wall
        a, b = rng.uniform(0.2, 0.35) * W, rng.uniform(0.2, 0.35) * D
        poly = poly.difference(Polygon([(-1e-3, -1e-3), (a, -1e-3), (-1e-3, b)]))
        poly = Polygon(np.asarray(poly.exterior.coords)).buffer(0)
    return poly


def _try_split(rng, cell: Polygon, cfg, min_side: float):
    minx, miny, maxx, maxy = cell.bounds
    along_x = (maxx - minx) >= (maxy - miny)
    f = rng.uniform(0.35, 0.65)
    px = minx + f * (maxx - minx) if along_x else 0.5 * (minx + maxx)
    py = miny + f * (maxy - miny) if not along_x else 0.5 * (miny + maxy)
    big = 4 * max(maxx - minx, maxy - miny)
    line = LineString([(px, py - big), (px, py + big)]) if along_x else \
        LineString([(px - big, py), (px + big, py)])
    if rng.uniform() < cfg.slanted_walls:
        line = affinity.rotate(line, rng.uniform(8, 25) * rng.choice([-1, 1]), origin=(px, py))
    parts = [g for g in split(cell, line).geoms if isinstance(g, Polygon)]
    if len(parts) != 2:
        return None
    for p in parts:
        if _min_width(p) < min_side or p.area < 0.8 * min_side**2 or \
                p.area / p.convex_hull.area < 0.85:
            return None
    return parts


def _split_cells(rng, footprint: Polygon, cfg) -> list[Polygon] | None:
    cells = [footprint]
    min_side = 0.75 * cfg.room_size[0]
    while len(cells) < cfg.rooms:
        order = np.argsort([-c.area for c in cells])
        for k in order:
            parts = next((p for p in (_try_split(rng, cells[k], cfg, min_side) for _ in range(12))
                          if p is not None), None)
            if parts is not None:
                cells = cells[:k] + cells[k + 1:] + parts
                break
        else:
            return None
    return cells


def _longest_edge(shared) -> tuple[np.ndarray, np.ndarray] | None:
    lines = []
    if isinstance(shared, LineString):
        lines = [shared]
    elif isinstance(shared, MultiLineString):
        lines = list(shared.geoms)
    elif hasattr(shared, "geoms"):
        lines = [g for g in shared.geoms if isinstance(g, LineString)]
    if not lines:
        return None
    merged = linemerge(lines) if len(lines) > 1 else lines[0]
    pieces = merged.geoms if hasattr(merged, "geoms") else [merged]
    best = None
    for piece in pieces:
        c = np.asarray(piece.coords)
        for a, b in zip(c[:-1], c[1:], strict=True):
            if best is None or np.linalg.norm(b - a) > np.linalg.norm(best[1] - best[0]):
                best = (a.copy(), b.copy())
    return best


def _place_on_edge(rng, a, b, width: float, margin: float):
    L = float(np.linalg.norm(b - a))
    if L < width + 2 * margin:
        return None
    d = (b - a) / L
    centre = rng.uniform(margin + width / 2, L - margin - width / 2)
    return a + d * (centre - width / 2), a + d * (centre + width / 2)


def generate_layout(rng, cfg) -> Layout:
    """Rooms, doors and windows for `cfg` (kind, rooms, room_size, slanted_walls, ...)."""
    t = cfg.wall_thickness
    height = _uniform(rng, cfg.height)
    for _attempt in range(40):
        if cfg.kind == "room":
            footprint = _single_footprint(rng, cfg)
            cells = [footprint]
        else:
            footprint = _home_footprint(rng, cfg)
            cells = _split_cells(rng, footprint, cfg)
            if cells is None:
                continue
        cells = [c.simplify(1e-6) for c in cells]
        rooms = [c.buffer(-t / 2, join_style="mitre").simplify(1e-6) for c in cells]
        if any(not isinstance(r, Polygon) or r.is_empty for r in rooms):
            continue
        # one door height and one window sill/top per scene (as built), which also keeps the
        # wall layers between opening levels from becoming slivers
        door_top = min(height - 0.3, rng.uniform(2.0, 2.15))
        sill = rng.uniform(0.75, 1.0)
        window_top = min(height - 0.25, sill + rng.uniform(1.1, 1.4))
        if abs(window_top - door_top) < 0.08:
            window_top = door_top
        doors = _doors(rng, cells, cfg, door_top)
        if doors is None:
            continue
        windows = _windows(rng, footprint, cells, cfg, sill, window_top)
        names = ROOM_LABELS.get(cfg.style, ROOM_LABELS["apartment"])
        order = np.argsort([-r.area for r in rooms])
        labels = [""] * len(rooms)
        for rank, k in enumerate(order):
            labels[k] = names[rank % len(names)]
        return Layout(footprint, cells, rooms, labels, height, t, doors, windows)
    raise ConfigError(
        f"synthetic: could not lay out {cfg.rooms} rooms of side {list(cfg.room_size)} m with "
        f"doors of width {list(cfg.door_width)} m; widen room_size or use fewer rooms")


def _doors(rng, cells, cfg, door_top: float) -> list[Gap] | None:
    n = len(cells)
    if n == 1:
        return []
    t = cfg.wall_thickness
    graph = nx.Graph()
    graph.add_nodes_from(range(n))
    edges = {}
    for i in range(n):
        for j in range(i + 1, n):
            if cells[i].distance(cells[j]) > 1e-6:
                continue
            edge = _longest_edge(cells[i].intersection(cells[j]))
            if edge is None:
                continue
            length = float(np.linalg.norm(edge[1] - edge[0]))
            if length >= cfg.door_width[1] + 2 * (0.25 + t):
                edges[(i, j)] = edge
                graph.add_edge(i, j, weight=float(rng.uniform()))
    if not nx.is_connected(graph):
        return None
    tree = nx.minimum_spanning_tree(graph)
    chosen = set(tree.edges())
    for e in graph.edges():
        if e not in chosen and (e[1], e[0]) not in chosen and rng.uniform() < cfg.extra_doors:
            chosen.add(e)
    doors = []
    for i, j in sorted(tuple(sorted(e)) for e in chosen):
        a, b = edges[(i, j)]
        width = _uniform(rng, cfg.door_width)
        placed = _place_on_edge(rng, a, b, width, 0.25 + t)
        doors.append(Gap("door", placed[0], placed[1], 0.0, door_top, [i, j]))
    return doors


def _windows(rng, footprint, cells, cfg, sill: float, top: float) -> list[Gap]:
    t = cfg.wall_thickness
    out = []
    boundary = footprint.boundary
    for k, cell in enumerate(cells):
        shared = cell.boundary.intersection(boundary)
        lines = [shared] if isinstance(shared, LineString) else \
            [g for g in getattr(shared, "geoms", []) if isinstance(g, LineString)]
        segs = []
        for line in lines:
            c = np.asarray(line.coords)
            segs += [(a, b) for a, b in zip(c[:-1], c[1:], strict=True) if np.linalg.norm(b - a) > 1.4 + 2 * t]
        rng.shuffle(segs)
        for a, b in segs[: cfg.windows]:
            width = float(min(rng.uniform(0.8, 1.8), np.linalg.norm(b - a) - 0.6 - 2 * t))
            placed = _place_on_edge(rng, a, b, width, 0.3 + t)
            if placed is None:
                continue
            # orient so the normal points into the room (p0 -> p1 with the room on the left)
            p0, p1 = placed
            mid = 0.5 * (p0 + p1)
            d = (p1 - p0) / np.linalg.norm(p1 - p0)
            if not cell.buffer(1e-9).contains(_point(mid + np.array([-d[1], d[0]]) * 0.05)):
                p0, p1 = p1, p0
            out.append(Gap("window", p0, p1, sill, top, [k]))
    return out


def _point(xy):
    from shapely.geometry import Point

    return Point(float(xy[0]), float(xy[1]))
