"""Point queries on a Floorplan (rooms as polygons in world metres): which room holds a point,
how far a point lies from every room. Shared by the flows and the graph-builder plugins."""

from __future__ import annotations

import numpy as np
from shapely.geometry import Point, Polygon

from engine.artifacts import Floorplan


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
