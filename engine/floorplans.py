"""Point queries on a Floorplan (rooms as polygons in world metres): which room holds a point,
how far a point lies from every room; and a valid area from an outline that may cross itself.
Shared by the flows and the graph-builder plugins."""

from __future__ import annotations

import numpy as np
from shapely.geometry import Point, Polygon

from engine.artifacts import Floorplan


def valid_area(points: np.ndarray):
    """The area an outline (Kx2, metres or pixels) encloses as a valid shapely geometry: the
    polygon itself, else its zero-width buffer (the usual repair), else, where that repair is
    still invalid (a traced outline that crosses itself can leave one), its polygonal parts by
    shapely.make_valid. Overlays (difference, union) on it do not raise TopologyException."""
    import shapely
    from shapely.geometry import MultiPolygon

    poly = Polygon(np.asarray(points, float))
    if poly.is_valid:
        return poly
    fixed = poly.buffer(0)
    if fixed.is_valid:
        return fixed
    # make_valid gives a collection of polygons, multipolygons and lines: keep the polygons
    parts = [g for g in shapely.get_parts(shapely.get_parts(shapely.make_valid(poly)))
             if g.geom_type == "Polygon" and not g.is_empty]
    return parts[0] if len(parts) == 1 else MultiPolygon(parts)


def room_of(floorplan: Floorplan, xy: np.ndarray, tolerance: float) -> int | None:
    """Id of the room containing `xy`, else of the nearest room within `tolerance` metres."""
    best, best_d = None, tolerance
    for room in floorplan.rooms:
        poly = Polygon(np.asarray(room.polygon, float))
        d = poly.distance(Point(xy))
        if d == 0.0:
            return int(room.room_id)
        if d <= best_d:
            best, best_d = int(room.room_id), d
    return best


def room_distance(floorplan: Floorplan, xy: np.ndarray) -> float:
    """Metres from `xy` to the nearest room (0 inside one; inf without rooms)."""
    return min((Polygon(np.asarray(r.polygon, float)).distance(Point(xy)) for r in floorplan.rooms
                if len(r.polygon) >= 3), default=float("inf"))
