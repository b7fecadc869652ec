"""Room splitting of the `classical` segmenter on constructed maps: furniture specks do not hide
a doorway, a dotted wall still counts, and a triangular room keeps the 4 corners the
evaluator asks for."""

import numpy as np

from engine.artifacts import Floorplan, Room
from plugins.floorplan import ClassicalSegmenterConfig, FloorplanMetricConfig
from plugins.floorplan.classical import ClassicalSegmenter, drop_specks, pad_corners
from plugins.floorplan.evaluate import FloorplanMetric
from seg_maps import MapBuilder, match_corners

A = np.array([[30.4, 40.4], [125.5, 40.4], [125.5, 200.5], [30.4, 200.5]])
B = np.array([[128.5, 40.4], [220.5, 40.4], [220.5, 200.5], [128.5, 200.5]])
TRIANGLE = np.array([[40.4, 40.4], [215.6, 40.4], [40.4, 215.6]])


def rooms(dm, **overrides):
    fp = ClassicalSegmenter(ClassicalSegmenterConfig(**overrides)).segment(dm)
    return [dm.to_pixels(r.polygon) for r in fp.rooms]


def cluttered_two_rooms() -> MapBuilder:
    """Rooms A and B joined by a 1.2 m doorway; B full of chair legs (2x2 px posts 9 px apart)."""
    b = MapBuilder(11).floor(A).floor(B)
    b.floor(np.array([[125.5, 95], [128.5, 95], [128.5, 135], [125.5, 135]]))
    b.ridge(A[1], A[2], gaps=[(0.34, 0.59, 0.0)]).ridge(B[3], B[0], gaps=[(0.41, 0.66, 0.0)])
    for p, q in ((A[0], A[1]), (A[2], A[3]), (A[3], A[0]), (B[0], B[1]), (B[1], B[2]), (B[2], B[3]),
                 (A[1], B[0]), (A[2], B[3])):  # outer walls, the shared wall's end caps
        b.ridge(p, q)
    for col in np.arange(140.0, 215.0, 9.0):
        for row in np.arange(52.0, 195.0, 9.0):
            b.d[int(row):int(row) + 2, int(col):int(col) + 2] = 0.8
    return b


def test_furniture_specks_do_not_merge_two_rooms():
    dm = cluttered_two_rooms().density()
    found = rooms(dm)
    assert len(found) == 2
    for truth in (A, B):
        dist, _ = match_corners(min(found, key=lambda p: np.abs(p.mean(0) - truth.mean(0)).sum()), truth)
        assert dist.max() < 3.0
    # every speck counted as wall: B's clearance peak sinks below its doorway and B floods into A
    assert len(rooms(dm, wall_speck_px=1)) == 1


def test_drop_specks_keeps_dotted_walls_and_long_walls():
    mask = np.zeros((60, 60), bool)
    mask[10, 5:55:2] = True           # a sparsely seen wall: one pixel in two, 25 pixels
    mask[30:33, 30:33] = True         # a chair: 9 pixels
    mask[45, 5:50] = True             # a solid wall
    kept = drop_specks(mask, 20)
    assert kept[10].sum() == 25 and kept[45].sum() == 45
    assert not kept[30:33, 30:33].any()
    np.testing.assert_array_equal(drop_specks(mask, 1), mask)


def test_a_triangular_room_keeps_four_corners_and_is_matched():
    dm = MapBuilder(12).floor(TRIANGLE).outline(TRIANGLE).density()
    (poly,) = rooms(dm)
    assert len(poly) == 4
    # three corners and one straight vertex: the midpoint of its neighbours
    mids = [np.linalg.norm(poly[i] - 0.5 * (poly[i - 1] + poly[(i + 1) % 4])) for i in range(4)]
    assert min(mids) < 1e-6 and sorted(mids)[1] > 10.0
    metric = FloorplanMetric(FloorplanMetricConfig())
    truth = Floorplan([Room(TRIANGLE, 0)])
    assert metric.scene_scores(Floorplan([Room(poly, 0)]), truth)["room_recall"] == 1.0
    (bare,) = rooms(dm, min_corners=3)
    assert len(bare) == 3  # the evaluator drops rooms with fewer than 4 corners
    assert metric.scene_scores(Floorplan([Room(bare, 0)]), truth)["room_recall"] == 0.0


def test_pad_corners_inserts_midpoints_of_the_longest_edges():
    tri = np.array([[0, 0], [10, 0], [0, 4]], float)
    four = pad_corners(tri, 4)
    np.testing.assert_allclose(four, [[0, 0], [10, 0], [5, 2], [0, 4]])  # the hypotenuse first
    five = pad_corners(tri, 5)
    np.testing.assert_allclose(five, [[0, 0], [5, 0], [10, 0], [5, 2], [0, 4]])  # then the 10 edge
    np.testing.assert_array_equal(pad_corners(five, 4), five)  # enough corners: unchanged


def test_a_sparsely_seen_diagonal_wall_still_separates_two_rooms():
    """A 45-degree wall seen as every other pixel, with a 1 m doorway: the watershed line runs
    through the gaps between the dots, each only diagonally next to a wall pixel."""
    box = np.array([[30.4, 40.4], [220.5, 40.4], [220.5, 200.5], [30.4, 200.5]])
    b = MapBuilder(6).floor(box).outline(box)
    for k in range(0, 160, 2):
        if not 70 <= k < 95:
            b.d[40 + k, 60 + k] = 1.0
    dm = b.density()
    assert len(rooms(dm)) == 2
    assert len(rooms(dm, merge_tolerance_px=0)) == 1  # only the dots themselves count as wall
