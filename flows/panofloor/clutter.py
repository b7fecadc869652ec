"""The clutter map: what stands on the floor, from the below-horizon map (seed, Sec. 4.3).

The below-horizon map counts, per pixel, the occupied 100 mm height bins seen below the observers'
horizons (ceilings and hangings removed). The walkable floor is one bin; a pixel is clutter when its
normalised count exceeds the seed's 10 % occurrence threshold, lies inside a room and is not on the
room's walls (a `wall_margin` band along the segmented outlines). Components smaller than
`min_area` are projection noise. Outlines are returned in metres.

A capture position is never clutter: the camera stood there. What the panorama sees straight
down (the tripod, the nadir patch real captures blur or stamp a logo on) lands around it on
the below-horizon map, so a disc of `capture_radius` metres around every camera is cut out of
the clutter, mask and outlines alike (an outline around a cut-out disc is split into hole-free
parts: Floorplan.clutter holds simple polygons).
"""

from __future__ import annotations

import cv2
import numpy as np
import shapely
from shapely.geometry import LineString, Point, Polygon
from shapely.ops import split, unary_union

from engine.artifacts import DensityMap, Floorplan
from engine.floorplans import valid_area
from engine.settings import as_settings
from flows.panofloor.artifacts import HomeClutter, HomeDensity, HomeFloorplan
from flows.panofloor.settings import ClutterSettings


def clutter_mask(below: DensityMap, floorplan: Floorplan, threshold: float = 0.1,
                 wall_margin: float = 0.15, min_area: float = 0.1) -> np.ndarray:
    size_y, size_x = below.density.shape
    rooms = np.zeros((size_y, size_x), np.uint8)
    walls = np.zeros_like(rooms)
    margin_px = max(1, int(round(wall_margin / float(np.mean(below.scale)))))
    for room in floorplan.rooms:
        px = np.rint(below.to_pixels(room.polygon)).astype(np.int32).reshape(-1, 1, 2)
        cv2.fillPoly(rooms, [px], 1)
        cv2.polylines(walls, [px], True, 1, thickness=2 * margin_px + 1)
    mask = (below.density > threshold) & (rooms > 0) & (walls == 0)
    # furniture seen from above: its top is one bin like the floor, so fill enclosed tops
    n, comps, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    keep = np.zeros_like(mask)
    px_area = float(below.scale[0] * below.scale[1])
    for c in range(1, n):
        if stats[c, cv2.CC_STAT_AREA] * px_area >= min_area / 4:
            keep |= comps == c
    filled = np.zeros_like(rooms)
    contours, _ = cv2.findContours(keep.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    for cnt in contours:
        if cv2.contourArea(cnt) * px_area >= min_area:
            cv2.drawContours(filled, [cnt], -1, 1, thickness=cv2.FILLED)
    return (filled > 0) & (rooms > 0)


def clutter_polygons(mask: np.ndarray, grid: DensityMap, tolerance_px: float = 1.0) -> list[np.ndarray]:
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    out = []
    for cnt in contours:
        approx = cv2.approxPolyDP(cnt, tolerance_px, True).reshape(-1, 2).astype(float)
        if len(approx) >= 3:
            out.append(grid.to_world(approx))
    return out


def carve_mask(mask: np.ndarray, grid: DensityMap, cameras_xy: np.ndarray, radius: float) -> np.ndarray:
    """`mask` without the pixels within `radius` metres of any camera."""
    if radius <= 0 or cameras_xy is None or not len(cameras_xy):
        return mask
    rows, cols = np.indices(mask.shape)
    x = grid.origin[0] + cols * grid.scale[0]
    y = grid.origin[1] + rows * grid.scale[1]
    near = np.zeros_like(mask)
    for cx, cy in np.asarray(cameras_xy, float).reshape(-1, 2):
        near |= (x - cx) ** 2 + (y - cy) ** 2 <= radius * radius
    return mask & ~near


def without_captures(polygons: list[np.ndarray], cameras_xy: np.ndarray, radius: float) -> list[np.ndarray]:
    """Clutter outlines minus a disc of `radius` around every camera, as hole-free polygons."""
    if radius <= 0 or cameras_xy is None or not len(cameras_xy) or not polygons:
        return polygons
    discs = unary_union([Point(c).buffer(radius, 16) for c in np.asarray(cameras_xy, float).reshape(-1, 2)])
    out = []
    for p in polygons:
        poly = valid_area(p)
        if not poly.intersects(discs):
            out.append(p)
            continue
        out += [np.asarray(q.exterior.coords, float)[:-1] for q in _simple_parts(poly.difference(discs))]
    return out


def _simple_parts(geom) -> list[Polygon]:
    """Hole-free polygons covering `geom`: a polygon with holes is split by a vertical line
    through its first hole, recursively."""
    parts = []
    for poly in getattr(geom, "geoms", [geom]):
        if poly.is_empty or poly.geom_type != "Polygon" or poly.area <= 0:
            continue
        if not poly.interiors:
            parts.append(poly)
            continue
        cx = shapely.centroid(Polygon(poly.interiors[0])).x
        y0, y1 = poly.bounds[1] - 1.0, poly.bounds[3] + 1.0
        parts += _simple_parts(split(poly, LineString([(cx, y0), (cx, y1)])))
    return parts


def clutter_home(home: HomeDensity, floorplans: list[HomeFloorplan], params, ctx) -> HomeClutter:
    """Step: the clutter of one home, given its segmented floorplan (same index in the batch;
    `params`: the `panofloor.clutter` section)."""
    s = as_settings(params, ClutterSettings)
    seg = floorplans[ctx.index]
    mask = clutter_mask(home.below, seg.floorplan, s.threshold, s.wall_margin, s.min_area)
    radius = s.capture_radius
    cams = None if home.cameras_px is None else home.below.to_world(home.cameras_px)
    polygons = without_captures(clutter_polygons(mask, home.below), cams, radius)
    return HomeClutter(home.name, carve_mask(mask, home.below, cams, radius), polygons)
