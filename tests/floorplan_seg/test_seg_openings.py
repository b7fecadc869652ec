"""Doors and windows of the `classical` segmenter on constructed maps: a door gap (lintel and
jambs) in the wall between two rooms, a window closed by a pane behind the face of an outer wall,
and furniture against a wall, which is no window."""

import numpy as np
import pytest

from plugins.floorplan import ClassicalSegmenterConfig
from plugins.floorplan.classical import ClassicalSegmenter
from plugins.floorplan.classical_openings import ridge_width, runs
from seg_maps import MapBuilder

A = np.array([[30.4, 40.4], [125.5, 40.4], [125.5, 200.5], [30.4, 200.5]])
B = np.array([[128.5, 40.4], [220.5, 40.4], [220.5, 200.5], [128.5, 200.5]])
DOOR = np.array([[127.0, 100.0], [127.0, 130.0]])  # on the wall's centre line, 0.9 m
WINDOW = np.array([[29.65, 80.0], [29.65, 120.0]])  # 1.2 m, centre line of A's west wall


def along(a, b, r0, r1):
    """(t0, t1) fractions of the vertical segment a-b covering rows r0..r1."""
    ts = sorted(((r0 - a[1]) / (b[1] - a[1]), (r1 - a[1]) / (b[1] - a[1])))
    return ts[0], ts[1]


@pytest.fixture(scope="module")
def two_rooms():
    b = MapBuilder(4).floor(A).floor(B)
    b.floor(np.array([[125.5, 100], [128.5, 100], [128.5, 130], [125.5, 130]]))  # threshold
    # the shared wall: two faces 3 px apart, only a lintel (a quarter of the wall) over the door
    b.ridge(A[1], A[2], gaps=[(*along(A[1], A[2], 100, 130), 0.25)])
    b.ridge(B[3], B[0], gaps=[(*along(B[3], B[0], 100, 130), 0.25)])
    b.ridge([125.5, 100], [128.5, 100]).ridge([125.5, 130], [128.5, 130])  # the jambs
    # A's west wall: below the sill and above the lintel at the face, the pane 1.5 px behind it
    b.ridge(A[3], A[0], gaps=[(*along(A[3], A[0], 80, 120), 0.55)])
    b.ridge([28.9, 80], [28.9, 120], level=0.5)
    for p, q in ((A[0], A[1]), (A[2], A[3]), (B[0], B[1]), (B[1], B[2]), (B[2], B[3])):
        b.ridge(p, q)
    dm = b.density()
    return dm, ClassicalSegmenter(ClassicalSegmenterConfig()).segment(dm)


def endpoint_error(seg_px: np.ndarray, truth: np.ndarray) -> float:
    direct = np.linalg.norm(seg_px - truth, axis=1).max()
    swapped = np.linalg.norm(seg_px[::-1] - truth, axis=1).max()
    return float(min(direct, swapped))


def test_door_gap_between_two_rooms_is_a_door(two_rooms):
    dm, fp = two_rooms
    assert len(fp.rooms) == 2
    doors = [o for o in fp.openings if o.kind == "door"]
    assert len(doors) == 1
    assert endpoint_error(dm.to_pixels(doors[0].segment), DOOR) < 3.0
    assert doors[0].rooms == [0, 1]


def test_pane_behind_the_wall_face_is_a_window(two_rooms):
    dm, fp = two_rooms
    windows = [o for o in fp.openings if o.kind == "window"]
    assert len(windows) == 1  # and none along the plain outer walls
    assert endpoint_error(dm.to_pixels(windows[0].segment), WINDOW) < 4.0
    assert len(windows[0].rooms) == 1
    # a stricter shift than the pane's (0.75 px on average here) finds nothing
    strict = ClassicalSegmenter(ClassicalSegmenterConfig(window_shift_px=2.0)).segment(dm)
    assert not [o for o in strict.openings if o.kind == "window"]


def test_furniture_in_front_of_a_wall_is_no_window():
    b = MapBuilder(6).floor(B).outline(B)
    b.ridge([219.0, 70], [219.0, 110], level=0.5)  # a cupboard's back, 1.5 px inside the face
    dm = b.density()
    prof_cols = np.arange(216.0, 224.01, 0.25)
    rows = np.array([90.0, 150.0])
    profiles = np.stack([np.interp(prof_cols, np.arange(256), dm.density[int(r)]) for r in rows])
    assert ridge_width(profiles, 0.25)[0] > ridge_width(profiles, 0.25)[1]  # it does widen the ridge
    fp = ClassicalSegmenter(ClassicalSegmenterConfig()).segment(dm)
    assert not [o for o in fp.openings if o.kind == "window"]


def test_runs_and_ridge_width():
    assert runs(np.array([0, 1, 1, 0, 1], bool)) == [(1, 3), (4, 5)]
    assert runs(np.zeros(3, bool)) == []
    prof = np.array([[0, 0.2, 1.0, 0.6, 0.4, 0], [0, 1.0, 1.0, 1.0, 0.5, 0]])
    np.testing.assert_allclose(ridge_width(prof, 0.5), [1.0, 2.0])
