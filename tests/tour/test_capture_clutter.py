"""A capture position is never clutter: the disc around every camera is cut out of the clutter
mask and outlines, and an outline around a cut-out disc becomes hole-free parts."""

import numpy as np
from shapely.geometry import Point, Polygon
from shapely.ops import unary_union

from engine.artifacts import DensityMap, Floorplan, Room
from flows.panofloor.artifacts import HomeDensity, HomeFloorplan
from flows.panofloor.clutter import clutter_home, without_captures


class Ctx:
    index = 0


def test_the_clutter_under_a_camera_is_cut_out_and_the_rest_kept():
    size, mpp = 100, 0.05  # a 5 x 5 m map
    below = np.zeros((size, size), np.float32)
    below[30:70, 30:70] = 1.0  # a 2 x 2 m blob from x, y = 1.5 to 3.5 m
    grid = DensityMap(below, origin=[0.0, 0.0], scale=[mpp, mpp])
    room = Room(np.array([[0.2, 0.2], [4.8, 0.2], [4.8, 4.8], [0.2, 4.8]]), 0, "r")
    camera = np.array([[2.5, 2.5]])  # in the middle of the blob
    home = HomeDensity("h", grid, grid, cameras_px=grid.to_pixels(camera))
    seg = HomeFloorplan("h", Floorplan([room]), grid)
    out = clutter_home(home, [seg], {"capture_radius": 0.3}, Ctx())
    polys = [Polygon(p) for p in out.polygons]
    assert polys and all(not p.interiors for p in polys)
    union = unary_union([p.buffer(0) for p in polys])
    assert not union.contains(Point(2.5, 2.5))
    assert union.distance(Point(2.5, 2.5)) >= 0.3 - 0.01
    assert union.area > 3.0  # the blob minus the disc (4 - 0.28 m^2), not dropped whole
    r, c = np.rint(grid.to_pixels(camera)[0][::-1]).astype(int)
    assert not out.mask[r, c] and out.mask[35, 35]
    kept = clutter_home(home, [seg], {"capture_radius": 0.0}, Ctx())
    assert unary_union([Polygon(p).buffer(0) for p in kept.polygons]).contains(Point(2.5, 2.5))


def test_a_disc_on_the_edge_of_an_outline_leaves_one_notched_polygon():
    square = [np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])]
    parts = without_captures(square, np.array([[2.0, 1.0]]), 0.5)
    assert len(parts) == 1 and Polygon(parts[0]).area < 4.0 - 0.3
    assert not Polygon(parts[0]).contains(Point(1.8, 1.0))


def test_an_outline_whose_usual_repair_stays_invalid_is_cut_without_raising():
    """A traced clutter outline that crosses itself so that its zero-width buffer is still
    invalid (seen on a home of the `homes` test split): GEOS raised TopologyException on the
    cut, which failed the whole run."""
    import json
    import os

    from engine.floorplans import valid_area

    with open(os.path.join(os.path.dirname(__file__), "data", "self_crossing_clutter.json")) as f:
        doc = json.load(f)
    outline, cameras = np.asarray(doc["outline"]), np.asarray(doc["cameras"])
    assert not Polygon(outline).buffer(0).is_valid  # the case itself
    area = valid_area(outline)
    assert area.is_valid and area.area > 0.5 * abs(Polygon(outline).buffer(0).area)
    parts = without_captures([outline], cameras, 0.3)
    assert parts and all(Polygon(p).is_valid for p in parts)
    cut = unary_union([Polygon(p) for p in parts])
    assert cut.area < area.area and not cut.contains(Point(cameras[0]))
