"""Room outlines of the `classical` segmenter on constructed maps: corners from fitted wall lines,
slanted walls kept slanted, contour bumps dropped, any density scale."""

import numpy as np
import pytest

from plugins.floorplan import ClassicalSegmenterConfig
from plugins.floorplan.classical import ClassicalSegmenter
from plugins.floorplan.classical_lines import drop_small_turns, fit_line, intersect
from seg_maps import MapBuilder, interior_angles, match_corners

# a room with one slanted wall (about 11 degrees off the vertical), corners off the pixel grid
SLANTED = np.array([[40.3, 50.2], [200.6, 50.2], [170.4, 210.7], [40.3, 210.7]])
L_SHAPE = np.array([[30.4, 30.4], [220.6, 30.4], [220.6, 120.5], [130.5, 120.5], [130.5, 225.3],
                    [30.4, 225.3]])
RECT = np.array([[40.4, 40.4], [210.6, 40.4], [210.6, 200.5], [40.4, 200.5]])


def segment(dm, **overrides):
    fp = ClassicalSegmenter(ClassicalSegmenterConfig(**overrides)).segment(dm)
    return [dm.to_pixels(r.polygon) for r in fp.rooms], fp


def test_fit_line_and_intersect_recover_known_lines():
    t = np.linspace(-5, 5, 21)
    pts = np.stack([2.0 + 3.0 * t, 1.0 + 1.0 * t], axis=1)
    centre, direction = fit_line(pts, np.ones(len(pts)))
    np.testing.assert_allclose(centre, [2.0, 1.0], atol=1e-9)
    np.testing.assert_allclose(abs(direction @ np.array([3.0, 1.0]) / np.sqrt(10)), 1.0, atol=1e-9)
    p = intersect(np.array([0.0, 0.0]), np.array([1.0, 0.0]), np.array([5.0, 3.0]), np.array([0.0, 1.0]))
    np.testing.assert_allclose(p, [5.0, 0.0])
    assert intersect(np.zeros(2), np.array([1.0, 0.0]), np.ones(2), np.array([1.0, 0.0])) is None


@pytest.mark.parametrize("room", [SLANTED, L_SHAPE], ids=["slanted", "L"])
def test_corners_sit_on_fitted_wall_lines(room):
    dm = MapBuilder(1).floor(room).outline(room).density()
    (poly,), _ = segment(dm)
    assert len(poly) == len(room)
    dist, idx = match_corners(poly, room)
    # fitted walls: within a pixel of the true corners; the slanted wall keeps its angle
    assert dist.max() < 1.3
    np.testing.assert_allclose(interior_angles(poly)[idx], interior_angles(room), atol=1.0)
    # the contour's own vertices sit on the mask's staircase, 2-5 pixels off
    (raw,), _ = segment(dm, line_fit=False)
    assert match_corners(raw, room)[0].max() > 2.0


def test_bumps_along_a_straight_wall_are_not_corners():
    b = MapBuilder(3).floor(RECT).outline(RECT)
    b.floor(np.array([[60, 200.5], [125, 214], [190, 200.5]]), level=0.08)  # seen beyond the wall
    dm = b.density()
    (poly,), _ = segment(dm)
    assert len(poly) == 4 and match_corners(poly, RECT)[0].max() < 1.3
    (bumpy,), _ = segment(dm, corner_min_turn_deg=0.0)
    assert len(bumpy) > 4  # the bump's apex and feet turn by 10-20 degrees: kept without the rule


def test_drop_small_turns_keeps_four_corners():
    square_with_bump = np.array([[0, 0], [10, 0], [10, 10], [5, 10.5], [0, 10]], float)
    np.testing.assert_array_equal(drop_small_turns(square_with_bump, 30.0),
                                  square_with_bump[[0, 1, 2, 4]])
    tilted = np.array([[0, 0], [10, 0.5], [10.2, 10], [0.3, 10.4]], float)  # all near 90 deg
    assert len(drop_small_turns(tilted, 100.0)) == 4  # the evaluator drops rooms under 4 corners


def test_outline_does_not_depend_on_the_density_scale():
    b = MapBuilder(5).floor(SLANTED).outline(SLANTED)
    dm = b.density()
    scaled = type(dm)(dm.density * 0.37, dm.origin, dm.scale, dm.name)
    (a,), fa = segment(dm)
    (b_,), fb = segment(scaled)
    np.testing.assert_allclose(a, b_, atol=1e-3)  # float32 rounding only
    assert len(fa.openings) == len(fb.openings)


def test_a_corner_cut_off_by_furniture_is_no_room():
    room = np.array([[30.4, 30.4], [220.6, 30.4], [220.6, 200.5], [30.4, 200.5]])  # 7.6 x 5.1 m
    b = MapBuilder(7).floor(room).outline(room)
    b.ridge([31.0, 150.0], [70.0, 150.0]).ridge([70.0, 150.0], [70.0, 200.0])  # a cupboard's sides
    dm = b.density()
    polys, _ = segment(dm)
    assert len(polys) == 1  # its 2.3 m^2 corner is merged back (min_room_area 3 m^2)
    assert len(segment(dm, min_room_area=1.5)[0]) == 2


def test_a_fitted_outline_that_crosses_itself_is_untangled_or_dropped():
    from plugins.floorplan.classical import repair_outline
    from shapely.geometry import Polygon

    contour = np.array([[0, 0], [100, 0], [100, 100], [0, 100]], float)
    # a vertex pulled past its neighbour's wall: a sliver loop at one corner
    tangled = np.array([[0, 0], [100, 0], [100, 100], [98, 103], [103, 98], [0, 100]], float)
    assert not Polygon(tangled).is_valid
    fixed = repair_outline(tangled, contour)
    assert Polygon(fixed).is_valid and Polygon(fixed).area > 0.9 * 100 * 100
    bowtie = np.array([[0, 0], [100, 100], [100, 0], [0, 100]], float)  # half the room lost
    np.testing.assert_array_equal(repair_outline(bowtie, contour), contour)
    np.testing.assert_array_equal(repair_outline(contour, contour), contour)
