"""Outline regularisation of the `classical` segmenter (classical_regular): walls a few degrees
off a map axis (as predicted depth bends them) become axis-aligned; true slants stay slanted."""

import numpy as np

from engine.artifacts import DensityMap
from plugins.floorplan import ClassicalSegmenterConfig
from plugins.floorplan.classical import (ClassicalSegmenter, clashes, resolve_clashes,
                                         simplify_closed)
from plugins.floorplan.classical_regular import (cut_corner_cuts, home_off_axes_deg, line_support,
                                                 pair_snap_flags, snap_axes, snap_supported)
from seg_maps import SIZE, MapBuilder, interior_angles, match_corners


def segment(dm, **overrides):
    fp = ClassicalSegmenter(ClassicalSegmenterConfig(**overrides)).segment(dm)
    return [dm.to_pixels(r.polygon) for r in fp.rooms]


def edge_axis_offsets(poly):
    """Per edge, degrees off the nearest map axis."""
    e = np.roll(poly, -1, axis=0) - poly
    a = np.degrees(np.arctan2(e[:, 1], e[:, 0])) % 90.0
    return np.minimum(a, 90.0 - a)


def test_snap_axes_moves_near_axis_edges_only():
    poly = np.array([[0.0, 0.0], [100.0, 3.0], [100.0, 80.0], [0.0, 80.0]])
    empty = np.zeros((SIZE, SIZE), np.float32)  # no ridge: a snapped edge runs through its midpoint
    snapped = snap_axes(poly, empty, 5.0)
    np.testing.assert_allclose(snapped, [[0, 1.5], [100, 1.5], [100, 80], [0, 80]], atol=1e-9)
    np.testing.assert_allclose(snap_axes(poly, empty, 1.0), poly, atol=1e-9)  # 1.7 deg: beyond 1
    np.testing.assert_allclose(snap_axes(poly, empty, 0.0), poly, atol=1e-9)


def test_a_tilted_and_bent_wall_is_straightened_onto_the_axis():
    # a rectangle whose north wall the depth bent: 3 deg off the axis with a 1.5 px bow
    room = np.array([[40.4, 40.4], [210.6, 40.4], [210.6, 200.5], [40.4, 200.5]])
    ne = np.array([210.6, 40.4 + 170.2 * np.tan(np.radians(3.0))])
    mid = 0.5 * (room[0] + ne) + [0.0, 1.5]
    b = MapBuilder(5).floor(np.array([room[0], ne, room[2], room[3]]))
    b.ridge(room[0], mid).ridge(mid, ne).ridge(ne, room[2]).ridge(room[2], room[3]).ridge(room[3], room[0])
    dm = b.density()
    (poly,) = segment(dm)
    assert len(poly) == 4
    assert edge_axis_offsets(poly).max() < 0.3
    np.testing.assert_allclose(interior_angles(poly), 90.0, atol=0.5)
    # the north wall runs through the middle of its ridge (the bent ridge spans rows 40-49)
    dist, _ = match_corners(poly, np.array([room[0] + [0, 5.4], ne - [0, 3.5], room[2], room[3]]))
    assert dist.max() < 2.0
    # without the snap the fitted wall keeps the tilt, and the angles at its ends miss 5 deg tolerance
    (raw,) = segment(dm, snap_deg=0.0)
    assert edge_axis_offsets(raw).max() > 2.0


def test_a_20_degree_slanted_wall_stays_slanted():
    dx = 160.0 * np.tan(np.radians(20.0))
    room = np.array([[40.3, 50.2], [200.6, 50.2], [200.6 - dx, 210.2], [40.3, 210.2]])
    dm = MapBuilder(6).floor(room).outline(room).density()
    (poly,) = segment(dm)
    assert len(poly) == 4
    dist, idx = match_corners(poly, room)
    assert dist.max() < 1.5
    np.testing.assert_allclose(interior_angles(poly)[idx], interior_angles(room), atol=1.0)


def test_snapping_is_the_same_on_any_pixel_aspect():
    # RoomFormer maps keep no aspect ratio: an axis-aligned wall stays axis-aligned in pixels,
    # and the snap works in pixels, so the outline does not depend on metres per pixel
    room = np.array([[40.4, 40.4], [210.6, 46.0], [210.6, 200.5], [40.4, 200.5]])
    d = MapBuilder(7).floor(room).outline(room).density().density
    a = segment(DensityMap(d, [0.0, 0.0], [0.04, 0.03], "a"))[0]
    b = segment(DensityMap(d, [1.0, -2.0], [0.02, 0.05], "b"))[0]
    np.testing.assert_allclose(np.sort(a, axis=0), np.sort(b, axis=0), atol=1e-6)


def test_a_slant_that_follows_no_ridge_is_turned_onto_the_faint_wall_beside_it():
    # a room whose west wall the map shows faintly (0.3 of the other walls): the outline leaked
    # past it and closed with a 10 deg slant through the floor; the ridge is at column 60
    room = np.array([[60.0, 40.0], [200.0, 40.0], [200.0, 190.0], [60.0, 190.0]])
    b = MapBuilder(3).floor(room)
    b.ridge(room[0], room[1]).ridge(room[1], room[2]).ridge(room[2], room[3])
    d = b.ridge(room[3], room[0], level=0.3).density().density
    leak = np.array([[66.0, 40.0], [200.0, 40.0], [200.0, 190.0],
                     [66.0 - 150.0 * np.tan(np.radians(10.0)), 190.0]])
    assert line_support(d, leak[3], leak[0]) < line_support(d, room[3], room[0])
    snapped = snap_supported(leak, d, 8.0, 1.0)
    np.testing.assert_allclose(edge_axis_offsets(snapped), 0.0, atol=1e-9)
    dist, _ = match_corners(snapped, room)
    assert dist.max() <= 1.0
    # a ratio above what the faint wall gives, or 0, leaves the slant
    np.testing.assert_allclose(snap_supported(leak, d, 8.0, 0.0), leak)
    ratio = line_support(d, room[3], room[0]) / line_support(d, leak[3], leak[0])
    np.testing.assert_allclose(snap_supported(leak, d, 8.0, 1.1 * ratio), leak)


def test_a_slanted_wall_with_its_ridge_stays_slanted():
    # a 15 deg wall the map shows along its whole length: no axis-aligned line across its span
    # runs along as much ridge
    room = np.array([[60.0, 40.0], [200.0, 40.0], [200.0, 190.0],
                     [60.0 + 150.0 * np.tan(np.radians(15.0)), 190.0]])
    d = MapBuilder(4).floor(room).outline(room).density().density
    np.testing.assert_allclose(snap_supported(room, d, 8.0, 1.0), room)


def test_a_short_cut_across_a_right_angle_corner_is_closed_and_longer_or_odd_ones_stay():
    # the outline of a 100 x 80 rectangle whose north-east corner was cut by a 45 deg edge
    cut = np.array([[0.0, 0.0], [88.0, 0.0], [100.0, 12.0], [100.0, 80.0], [0.0, 80.0]])
    np.testing.assert_allclose(cut_corner_cuts(cut, 40.0, 8.0),
                               [[0, 0], [100, 0], [100, 80], [0, 80]], atol=1e-9)
    np.testing.assert_allclose(cut_corner_cuts(cut, 15.0, 8.0), cut)  # the cut is 17 px long
    np.testing.assert_allclose(cut_corner_cuts(cut, 0.0, 8.0), cut)  # off
    # a cut between walls that do not meet at a right angle is a wall of its own
    slanted = np.array([[0.0, 0.0], [88.0, 0.0], [100.0, 12.0], [130.0, 80.0], [0.0, 80.0]])
    np.testing.assert_allclose(cut_corner_cuts(slanted, 40.0, 8.0), slanted)
    # a quadrilateral keeps its four corners
    square_cut = np.array([[0.0, 0.0], [88.0, 0.0], [100.0, 12.0], [0.0, 80.0]])
    np.testing.assert_allclose(cut_corner_cuts(square_cut, 40.0, 8.0), square_cut)


def test_a_corner_rounded_by_two_slanted_edges_is_closed_when_chains_are_allowed():
    # the north-east corner of a 100 x 80 rectangle rounded by two edges (30 and 60 deg)
    rounded = np.array([[0.0, 0.0], [86.0, 0.0], [96.0, 6.0], [100.0, 14.0], [100.0, 80.0],
                        [0.0, 80.0]])
    np.testing.assert_allclose(cut_corner_cuts(rounded, 40.0, 8.0), rounded)  # one edge at a time
    np.testing.assert_allclose(cut_corner_cuts(rounded, 40.0, 8.0, max_edges=2),
                               [[0, 0], [100, 0], [100, 80], [0, 80]], atol=1e-9)
    np.testing.assert_allclose(cut_corner_cuts(rounded, 20.0, 8.0, max_edges=2), rounded)  # 20.6 px
    # a chain between walls that do not meet at a right angle stays
    slanted = rounded.copy()
    slanted[4] = [130.0, 80.0]
    np.testing.assert_allclose(cut_corner_cuts(slanted, 40.0, 8.0, max_edges=2), slanted)


def test_a_notch_along_a_wall_is_no_corner_but_a_jog_is():
    # the fitted outline of a rectangle with a 3 px deep, 12 px wide notch in its south wall
    # (furniture, a door's jambs): its four vertices turn by ~90 deg, so only the distance to the
    # wall tells them from corners; a 30 px jog (an L-shaped room) stays
    notch = np.array([[40, 40], [200, 40], [200, 200], [126, 200], [126, 197], [114, 197],
                      [114, 200], [40, 200]], float)
    assert len(simplify_closed(notch, 5.0)) == 4
    jog = np.array([[40, 40], [200, 40], [200, 170], [120, 170], [120, 200], [40, 200]], float)
    assert len(simplify_closed(jog, 5.0)) == 6
    assert len(simplify_closed(np.array([[0, 0], [10, 0], [10, 10], [0, 10]], float), 50.0)) == 4


def test_clashes_follow_the_evaluators_overlap_rule():
    # the evaluator erodes both rasterised rooms by 5x5 and rejects both if a pixel is shared:
    # rooms sharing a wall line, or overlapping by 3 px, do not clash; 6 px into it does
    left = np.array([[10, 10], [100, 10], [100, 100], [10, 100]], float)
    right = np.array([[100, 10], [200, 10], [200, 100], [100, 100]], float)
    assert clashes([left, right], (SIZE, SIZE)) == set()
    assert clashes([left, right - [3.0, 0.0]], (SIZE, SIZE)) == set()
    into = right - [6.0, 0.0]
    assert clashes([left, into, right + [150.0, 0.0]], (SIZE, SIZE)) == {0, 1}


def _two_rooms_split_by_a_slant(deg: float = 10.0, east_deg: float = 10.0):
    """Two rooms split by a wall `deg` off the vertical; the east (outer) wall `east_deg` off."""
    t = np.tan(np.radians(deg))
    left = np.array([[40.0, 40.0], [120 + 80 * t, 40.0], [120 - 80 * t, 200.0], [40.0, 200.0]])
    right = np.array([[120 + 80 * t, 40.0], [216.0, 40.0],
                      [216.0 - 160 * np.tan(np.radians(east_deg)), 200.0], [120 - 80 * t, 200.0]])
    return left, right


def test_pair_flags_keep_a_slant_both_rooms_show_and_snap_a_lone_one():
    left, right = _two_rooms_split_by_a_slant()
    flags = pair_snap_flags([left, right], 14.0, 6.0, 8.0, 3.0)
    assert flags[0] == [None, False, None, None]  # the shared wall: both faces agree
    assert flags[1] == [None, True, None, False]  # the east wall has no other face: snapped
    # the other face must lean the same way, by about as much
    other_way = right.copy()
    other_way[[0, 3], 0] = [120 - 80 * np.tan(np.radians(10.0)), 120 + 80 * np.tan(np.radians(10.0))]
    assert pair_snap_flags([left, other_way], 14.0, 6.0, 8.0, 3.0)[0][1] is True
    steeper = _two_rooms_split_by_a_slant(14.0)[1]
    assert pair_snap_flags([left, steeper], 16.0, 6.0, 8.0, 3.0)[0][1] is True  # 10 vs 14 deg
    # a wall about the other axis does not pair, however its signed slant compares
    across = np.array([[90.0, 120.0], [150.0, 120.0 + 60.0 * np.tan(np.radians(10.0))],
                       [150.0, 160.0], [90.0, 160.0]])  # +10 deg off the x axis, across the split
    assert pair_snap_flags([left, across], 14.0, 6.0, 20.0, 30.0)[0][1] is True
    # edges beyond the band, or too close to an axis to be kept, are left to `snap_deg`
    assert pair_snap_flags([left, right], 8.0, 6.0, 8.0, 3.0) == [[None] * 4, [None] * 4]
    assert pair_snap_flags([left, right], 14.0, 11.0, 8.0, 3.0)[0][1] is None


def test_a_slant_two_rooms_share_stays_and_a_lone_bent_wall_is_snapped():
    # with predicted depth an outer wall bent by 10 deg looks like the real 10 deg wall between
    # the rooms; only the shared one has two faces that agree
    left, right = _two_rooms_split_by_a_slant()
    dm = MapBuilder(11).floor(left).floor(right).outline(left).outline(right).density()
    plain = segment(dm)
    paired = segment(dm, pair_snap_deg=14.0)
    assert len(plain) == len(paired) == 2
    east = [p for p in paired if p[:, 0].max() > 180][0]
    west = [p for p in paired if p[:, 0].max() < 180][0]
    assert sorted(np.round(edge_axis_offsets(west))) == [0, 0, 0, 10]
    assert sorted(np.round(edge_axis_offsets(east))) == [0, 0, 0, 10]  # the shared face only
    # the east wall runs along the middle of its ridge (x from 216 to 188)
    assert abs(east[:, 0].max() - 202.0) < 1.5
    plain_east = [p for p in plain if p[:, 0].max() > 180][0]
    assert sorted(np.round(edge_axis_offsets(plain_east))) == [0, 0, 10, 10]  # beyond snap_deg


def test_snap_axes_leaves_a_pair_decided_edge_that_cannot_move_both_vertices():
    poly = np.array([[0.0, 0.0], [100.0, 10.0], [100.0, 80.0], [0.0, 80.0]])  # 5.7 deg
    empty = np.zeros((SIZE, SIZE), np.float32)
    decide = [True, None, None, None]
    np.testing.assert_allclose(snap_axes(poly, empty, 0.0, decide=decide, pair_shift_px=6.0),
                               [[0, 5], [100, 5], [100, 80], [0, 80]], atol=1e-9)
    np.testing.assert_allclose(snap_axes(poly, empty, 0.0, decide=decide, pair_shift_px=4.0), poly,
                               atol=1e-9)
    np.testing.assert_allclose(snap_axes(poly, empty, 8.0, decide=[False] + [None] * 3), poly,
                               atol=1e-9)
    # putting one edge back changes the next one's vertex move: that edge is checked again
    chain = np.array([[100.0, 100.0], [382.64, 149.84], [384.38, 159.69], [384.38, 300.0],
                      [100.0, 300.0]])
    out = snap_axes(chain, empty, 0.0, decide=[True, True, None, None, None], pair_shift_px=25.0)
    assert edge_axis_offsets(out)[0] < 1e-6 or abs(edge_axis_offsets(out)[0] - 10.0) < 0.1


def test_one_room_of_a_clash_steps_down_when_that_is_enough():
    left = np.array([[10, 10], [100, 10], [100, 100], [10, 100]], float)
    right = np.array([[100, 10], [200, 10], [200, 100], [100, 100]], float)
    into = right - [6.0, 0.0]
    # the right room's snapped outline reaches into the left one; its fallback does not
    chosen = resolve_clashes([[left, into], [left - [9.0, 0.0], right]], (SIZE, SIZE))
    np.testing.assert_allclose(chosen[0], left)
    np.testing.assert_allclose(chosen[1], right)
    # when neither room's fallback alone ends the clash, both step down
    chosen = resolve_clashes([[left + [6.0, 0.0], into], [left + [6.0, 0.0], into],
                              [left, right]], (SIZE, SIZE))
    np.testing.assert_allclose(chosen[0], left)
    np.testing.assert_allclose(chosen[1], right)
    # a clash left at the last level stays (nothing else to fall back to) ...
    chosen = resolve_clashes([[left, into]], (SIZE, SIZE))
    np.testing.assert_allclose(chosen[1], into)
    # ... and the home's other clashes are still resolved
    far = [left + [0.0, 120.0], into + [0.0, 120.0]]
    chosen = resolve_clashes([[left, into, *far], [left, into, far[0], right + [0.0, 120.0]]],
                             (SIZE, SIZE))
    np.testing.assert_allclose(chosen[3], right + [0.0, 120.0])
    np.testing.assert_allclose(chosen[1], into)


def _rotated(corners: np.ndarray, deg: float) -> np.ndarray:
    c = corners.mean(0)
    t = np.radians(deg)
    R = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    return (corners - c) @ R.T + c


def test_home_off_axes_is_the_mean_tilt_of_near_axis_walls():
    box = np.array([[40.0, 40.0], [200.0, 40.0], [200.0, 180.0], [40.0, 180.0]])
    assert abs(home_off_axes_deg([box], 8.0)) < 1e-9
    assert abs(home_off_axes_deg([_rotated(box, 5.0)], 8.0) - 5.0) < 1e-6
    # a 20-degree slant is no near-axis wall and does not pull the estimate
    dx = 140.0 * np.tan(np.radians(20.0))
    slanted = np.array([[40.0, 40.0], [200.0, 40.0], [200.0 - dx, 180.0], [40.0, 180.0]])
    assert abs(home_off_axes_deg([slanted], 8.0)) < 1e-9
    assert home_off_axes_deg([], 8.0) == 0.0


def test_a_home_rotated_in_its_map_is_not_snapped_onto_the_axes():
    # a rectangle turned 3.5 deg in its map (a dataset whose maps are not aligned to the walls):
    # snapping would turn all four walls by 3.5 deg; the home is left as fitted
    room = _rotated(np.array([[70.4, 70.4], [170.6, 70.4], [170.6, 160.5], [70.4, 160.5]]), 3.5)
    dm = MapBuilder(8).floor(room).outline(room).density()
    (poly,) = segment(dm)
    assert len(poly) == 4
    np.testing.assert_allclose(edge_axis_offsets(poly), 3.5, atol=0.7)
    dist, _ = match_corners(poly, room)
    assert dist.max() < 2.0
    (forced,) = segment(dm, snap_align_deg=90.0)  # the guard off: every wall turned onto an axis
    assert edge_axis_offsets(forced).max() < 0.5
