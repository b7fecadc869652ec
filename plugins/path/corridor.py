"""Free space of a floorplan on a grid: where a path sample may lie, the shortest corridor through
it and how wide the narrowest corridor is when there is none.

A cell is free when it is inside a room (or a door gap), at least `wall_safety` from every wall
and outside the clutter grown by `clutter_margin`: exactly the samples Eq. 9's wall and clutter
terms do not count. Its slack is by how much it clears both margins (metres, negative inside
one). The planner starts its search from the shortest free corridor (Dijkstra on the 8-connected
grid, scikit-image's MCP), repairs a path that still touches an obstacle by following the
corridor with more Hermite segments, and when no corridor exists it reports the best one's slack
(the widest corridor misses the margins by that much) instead of hiding it.
"""

from __future__ import annotations

import numpy as np
import shapely
from scipy import ndimage
from shapely.geometry import LineString, Polygon
from shapely.ops import unary_union
from skimage.graph import MCP_Geometric

from engine.artifacts import Floorplan

BLOCKED_COST = 200.0  # a blocked cell costs this many free ones: crossed only where unavoidable


class FreeSpace:
    """Free cells of a floorplan: the bounding box of its rooms and of `points_xy`, plus `pad`."""

    def __init__(self, scorer, floorplan: Floorplan, points_xy: np.ndarray, cell: float = 0.05,
                 pad: float = 0.3):
        c = scorer.config
        corners = [np.asarray(points_xy, float).reshape(-1, 2)] + \
            [np.asarray(r.polygon, float) for r in floorplan.rooms if len(r.polygon) >= 3]
        allxy = np.concatenate(corners)
        lo = allxy.min(0) - pad
        hi = allxy.max(0) + pad
        self.cell, self.origin = float(cell), lo
        self.shape = (int(np.ceil((hi[1] - lo[1]) / cell)) + 1, int(np.ceil((hi[0] - lo[0]) / cell)) + 1)
        self.far = lo + (np.array(self.shape[::-1]) - 1) * cell
        rows, cols = np.indices(self.shape)
        xy = np.column_stack([lo[0] + cols.ravel() * cell, lo[1] + rows.ravel() * cell])
        self._xy, self._grow = xy, max(float(floorplan.wall_thickness), 0.1) + 0.05
        self._room_polygons = {r.room_id: np.asarray(r.polygon, float) for r in floorplan.rooms
                               if len(r.polygon) >= 3}
        self._room_masks: dict[int, np.ndarray] = {}
        rooms = [Polygon(np.asarray(r.polygon, float)) for r in floorplan.rooms if len(r.polygon) >= 3]
        rooms = [p if p.is_valid else p.buffer(0) for p in rooms]
        # rooms grown by the wall thickness so that door gaps between two rooms are inside
        inside_geom = unary_union(rooms).buffer(self._grow) if rooms else None
        inside = np.ones(len(xy), bool) if inside_geom is None else \
            shapely.contains_xy(inside_geom, xy[:, 0], xy[:, 1])
        # distances by a Euclidean distance transform of the rasterised obstacles (fast, within
        # a cell), made exact (shapely) in the band around each margin where freedom is decided
        band = 1.5 * cell
        d_wall = self._edt(self._line_cells(scorer.walls))
        near = np.flatnonzero(np.abs(d_wall - c.wall_safety) <= band)
        if len(near):
            d_wall[near] = scorer.wall_distances(xy[near])
        raw = [Polygon(np.asarray(p, float)) for p in floorplan.clutter if len(p) >= 3]
        raw = [p if p.is_valid else p.buffer(0) for p in raw]
        in_grown = np.zeros(len(xy), bool)
        if raw:
            clutter = unary_union(raw)
            shapely.prepare(clutter)
            solid = shapely.contains_xy(clutter, xy[:, 0], xy[:, 1])
            d_clutter = self._edt(solid | self._line_cells(clutter.boundary))
            d_clutter[solid] = 0.0
            near = np.flatnonzero(np.abs(d_clutter - c.clutter_margin) <= band)
            if len(near):
                d_clutter[near] = shapely.distance(clutter, shapely.points(xy[near]))
                d_clutter[near[solid[near]]] = 0.0
            # the scorer's own predicate decides freedom near the margin, the distance elsewhere
            in_grown = d_clutter < c.clutter_margin
            if scorer.clutter is not None and len(near):
                in_grown[near] = shapely.contains_xy(scorer.clutter, xy[near, 0], xy[near, 1])
        else:
            d_clutter = np.full(len(xy), np.inf)
        slack = np.minimum(d_wall - c.wall_safety, d_clutter - c.clutter_margin)
        slack[~inside] = -np.inf
        self.slack = slack.reshape(self.shape)
        # the same predicates as the cost's counts
        self.free = (inside & (d_wall >= c.wall_safety) & ~in_grown).reshape(self.shape)
        self.clearance = np.minimum(d_wall, d_clutter).reshape(self.shape)

    def _line_cells(self, geom) -> np.ndarray:
        """Flat mask of the cells a line geometry passes through (densified to quarter cells)."""
        mask = np.zeros(self.shape, bool)
        if geom is None or geom.is_empty:
            return mask.reshape(-1)
        pts = shapely.get_coordinates(shapely.segmentize(geom, self.cell / 4))
        col = np.rint((pts[:, 0] - self.origin[0]) / self.cell).astype(int)
        row = np.rint((pts[:, 1] - self.origin[1]) / self.cell).astype(int)
        ok = (row >= 0) & (row < self.shape[0]) & (col >= 0) & (col < self.shape[1])
        mask[row[ok], col[ok]] = True
        return mask.reshape(-1)

    def _edt(self, obstacle: np.ndarray) -> np.ndarray:
        """Flat distances (metres) from each cell centre to the nearest obstacle cell."""
        if not obstacle.any():
            return np.full(obstacle.shape, np.inf)
        return ndimage.distance_transform_edt(~obstacle.reshape(self.shape)).reshape(-1) * self.cell

    def room(self, room_id: int | None) -> np.ndarray | None:
        """Cells of one room grown by the wall thickness (its door gaps included); None: any room.
        A half of a transition stays in its room: a detour through other rooms is no corridor."""
        if room_id is None or room_id not in self._room_polygons:
            return None
        if room_id not in self._room_masks:
            poly = Polygon(self._room_polygons[room_id])
            poly = (poly if poly.is_valid else poly.buffer(0)).buffer(self._grow)
            self._room_masks[room_id] = shapely.contains_xy(poly, self._xy[:, 0], self._xy[:, 1]).reshape(self.shape)
        return self._room_masks[room_id]

    def to_cell(self, p: np.ndarray) -> tuple[int, int]:
        col = int(np.clip(np.rint((p[0] - self.origin[0]) / self.cell), 0, self.shape[1] - 1))
        row = int(np.clip(np.rint((p[1] - self.origin[1]) / self.cell), 0, self.shape[0] - 1))
        return row, col

    def to_xy(self, cells: np.ndarray) -> np.ndarray:
        cells = np.asarray(cells, float).reshape(-1, 2)
        return np.column_stack([self.origin[0] + cells[:, 1] * self.cell, self.origin[1] + cells[:, 0] * self.cell])

    def shortest(self, a: np.ndarray, b: np.ndarray, within: np.ndarray | None = None) -> tuple[np.ndarray, int]:
        """Polyline (Nx2, metres) of the cheapest 8-connected route from a to b, preferring room
        to spare (cells with little slack cost a little more), and how many blocked cells it
        crosses outside the end cells' own blocked neighbourhoods."""
        spare = np.clip(self.slack, 0.0, 0.3)
        cost = np.where(self.free, 1.0 + (0.3 - spare) * 3.0, BLOCKED_COST)
        cost[~np.isfinite(self.slack)] = np.inf  # outside every room: never
        if within is not None:
            cost[~within] = np.inf
        start, end = self.to_cell(a), self.to_cell(b)
        cost[start] = cost[end] = 1.0
        mcp = MCP_Geometric(cost)
        mcp.find_costs([start], [end])
        try:
            route = np.array(mcp.traceback(end))
        except ValueError:  # not connected at all (an end outside its room): the chord, blocked
            return np.stack([a, b]), self.shape[0] * self.shape[1]
        blocked = ~self.free[route[:, 0], route[:, 1]]
        # blocked cells next to an end are the node's or the door's own surroundings
        ends = self._reach(start) | self._reach(end)
        crossing = int(np.count_nonzero(blocked & ~ends[route[:, 0], route[:, 1]]))
        xy = self.to_xy(route)
        xy[0], xy[-1] = a, b
        return xy, crossing

    def _reach(self, cell: tuple[int, int]) -> np.ndarray:
        """The blocked cells connected to `cell` through blocked cells (empty if it is free)."""
        if self.free[cell]:
            return np.zeros(self.shape, bool)
        lab, _ = ndimage.label(~self.free, structure=np.ones((3, 3)))
        return lab == lab[cell]

    def best_slack(self, a: np.ndarray, b: np.ndarray, within: np.ndarray | None = None) -> float:
        """The largest s such that a and b are joined by cells of slack >= s (a maximin corridor,
        to a few millimetres); negative: no corridor clears both margins."""
        return self._maximin(self.slack, a, b, within, -1.0, 1.0)

    def narrowest_width(self, a: np.ndarray, b: np.ndarray, within: np.ndarray | None = None) -> float:
        """Free-space width (metres, between obstacles: walls and raw clutter) at the narrowest
        point of the widest corridor from a to b: twice its maximin clearance (to the grid's 5 cm)."""
        clear = np.where(np.isfinite(self.slack), self.clearance, -np.inf)
        return 2.0 * self._maximin(clear, a, b, within, 0.0, 2.0)

    def _maximin(self, field: np.ndarray, a, b, within, lo: float, hi: float) -> float:
        """Bisection on the threshold that still connects a and b (8-connected components),
        on the bounding box of `within` when given."""
        ca, cb = self.to_cell(a), self.to_cell(b)
        if within is not None:
            field = np.where(within, field, -np.inf)
            rows, cols = np.nonzero(within)
            if len(rows):
                r0, r1 = min(rows.min(), ca[0], cb[0]), max(rows.max(), ca[0], cb[0]) + 1
                c0, c1 = min(cols.min(), ca[1], cb[1]), max(cols.max(), ca[1], cb[1]) + 1
                field = field[r0:r1, c0:c1]
                ca, cb = (ca[0] - r0, ca[1] - c0), (cb[0] - r0, cb[1] - c0)
        eight = np.ones((3, 3))
        for _ in range(9):
            mid = 0.5 * (lo + hi)
            ok = field >= mid
            ok[ca] = ok[cb] = True
            lab, _ = ndimage.label(ok, structure=eight)
            if lab[ca] == lab[cb]:
                lo = mid
            else:
                hi = mid
        return lo


def waypoints(route: np.ndarray, tolerance: float = 0.08, least: int = 2) -> np.ndarray:
    """The route's corners (Douglas-Peucker, shapely), ends kept."""
    if len(route) < 3:
        return route
    simple = np.asarray(LineString(route).simplify(tolerance).coords)
    return simple if len(simple) >= least else route[[0, -1]]
