"""Windows from labelled panoramas placed on the floorplan's walls (the `labelled` openings
placer, plugins/openings/labelled.py, through the flow's step flows/panofloor/openings.py)."""


import numpy as np
import pytest

from engine import geometry
from engine.artifacts import SEM, Floorplan, Opening, Room
from engine.errors import InputError
from engine.testing import samples
from flows.panofloor.artifacts import HomeDepth, HomeFloorplan, HomeLabels
from flows.panofloor.openings import labelled_openings, place_openings
from plugins.openings import LabelledOpeningsConfig
from plugins.openings.labelled import LabelledOpenings, ring_runs, windows_from_panoramas

H = 128  # panorama height; width 256
SQUARE = np.array([[-2.0, -2.0], [2.0, -2.0], [2.0, 2.0], [-2.0, 2.0]])  # the sample room


def window_labels(lon_deg: tuple[float, float], lat_deg=(0.0, 20.0), height: int = H) -> np.ndarray:
    """SEM labels with a window over a longitude and latitude range (degrees)."""
    w = 2 * height
    lon, lat = geometry.equirect_to_lonlat(*geometry.pixel_grid(w, height), w, height)
    lon, lat = np.degrees(lon), np.degrees(lat)
    out = np.full((height, w), SEM["wall"], np.uint8)
    out[(lon >= lon_deg[0]) & (lon <= lon_deg[1]) & (lat >= lat_deg[0]) & (lat <= lat_deg[1])] = SEM["window"]
    return out


def test_ring_runs_joins_a_run_across_the_seam():
    flags = np.zeros(10, bool)
    flags[[8, 9, 0, 1]] = True
    flags[4] = True
    assert sorted(ring_runs(flags)) == [(4, 1), (8, 4)]
    assert ring_runs(np.ones(5, bool)) == [(0, 5)] and ring_runs(np.zeros(5, bool)) == []


def test_a_window_seen_on_the_x_wall_lands_on_that_edge_with_its_extent_and_height():
    pano = samples.panorama(H)  # exact range in the 4 x 4 m room, camera at z 1.6
    fp = Floorplan([Room(SQUARE, 7)])
    (win,) = windows_from_panoramas(fp, [window_labels((-10, 10))], [pano.depth], [pano.pose])
    assert win.kind == "window" and win.rooms == [7]
    ends = win.segment[np.argsort(win.segment[:, 1])]
    half = 2.0 * np.tan(np.radians(10))  # the wall x = 2 between longitudes -10 and +10 degrees
    assert np.allclose(ends[:, 0], 2.0, atol=1e-6)
    assert np.allclose(ends[:, 1], [-half, half], atol=0.04)
    z0, z1 = win.height_range
    assert 1.6 <= z0 < z1 <= 1.6 + 2.0 * np.tan(np.radians(20)) / np.cos(np.radians(10)) + 0.02


def test_a_window_far_from_every_edge_or_too_narrow_is_not_placed():
    pano = samples.panorama(H)
    fp = Floorplan([Room(SQUARE, 0)])
    far = pano.depth * 2.0  # the labelled surface lies 2 m beyond the wall
    assert windows_from_panoramas(fp, [window_labels((-10, 10))], [far], [pano.pose]) == []
    narrow = window_labels((-0.5, 0.5))  # about one column
    assert windows_from_panoramas(fp, [narrow], [pano.depth], [pano.pose]) == []
    nan = np.full_like(pano.depth, np.nan)  # no usable range: nothing, and no error
    assert windows_from_panoramas(fp, [window_labels((-10, 10))], [nan], [pano.pose]) == []


def test_two_panoramas_seeing_one_window_give_one_merged_window():
    pano = samples.panorama(H)
    fp = Floorplan([Room(SQUARE, 0)])
    labels = [window_labels((-10, 5)), window_labels((-5, 10))]
    wins = windows_from_panoramas(fp, labels, [pano.depth] * 2, [pano.pose] * 2)
    (whole,) = windows_from_panoramas(fp, [window_labels((-10, 10))], [pano.depth], [pano.pose])
    assert len(wins) == 1
    assert np.allclose(np.sort(wins[0].segment[:, 1]), np.sort(whole.segment[:, 1]))


class Ctx:
    index = 0


def _home(openings):
    return HomeFloorplan("h", Floorplan([Room(SQUARE, 0)], openings))


def test_the_step_places_windows_keeps_seen_doors_drops_unseen_ones_and_passes_through_without_labels():
    pano = samples.panorama(H)
    seen = Opening(np.array([[-0.4, -2.0], [0.4, -2.0]]), "door", [0, 1])  # wall y = -2, lon -90
    unseen = Opening(np.array([[-0.4, 2.0], [0.4, 2.0]]), "door", [0, 2])  # wall y = +2, lon +90
    old_window = Opening(np.array([[2.0, 1.0], [2.0, 1.5]]), "window", [0])
    home = _home([seen, unseen, old_window])
    labels = window_labels((-10, 10))
    door_px = window_labels((-100, -80), lat_deg=(-40, 10)) == SEM["window"]
    labels[door_px] = SEM["door"]
    depth = HomeDepth("h", ranges=[pano.depth], poses=[pano.pose])
    placer = LabelledOpenings(LabelledOpeningsConfig(door_keep_connected=True))
    out = place_openings(home, [HomeLabels("h", [labels])], [depth], placer, Ctx())
    kinds = [o.kind for o in out.floorplan.openings]
    assert kinds == ["door", "window"] and out.floorplan.openings[0] is seen
    window = out.floorplan.openings[1]
    assert np.allclose(window.segment[:, 0], 2.0) and np.ptp(window.segment[:, 1]) > 0.5
    assert place_openings(home, [HomeLabels("h")], [depth], placer, Ctx()) is home
    with pytest.raises(InputError, match="2 label maps for 1 depth maps"):  # that home fails
        place_openings(home, [HomeLabels("h", [labels] * 2)], [depth], placer, Ctx())
    assert [o.kind for o in home.floorplan.openings] == ["door", "door", "window"]  # not changed in place


def test_the_door_check_never_cuts_a_capture_room_off():
    from plugins.openings.labelled import checked_doors

    seg = np.array([[0.0, 0.0], [1.0, 0.0]])
    a, b, c, d = (Opening(seg, "door", rooms) for rooms in ([0, 1], [1, 2], [1, 3], [0, 1]))
    seen = [50.0, 0.0, 2.0, 5.0]  # only a is seen
    # captures in rooms 0 and 2: b is the only way to 2; c leads to a room without a capture; d
    # doubles a
    assert checked_doors([a, b, c, d], seen, 10, {0, 2}) == [a, b]
    assert checked_doors([a, b, c, d], seen, 10, set()) == [a]  # door_keep_connected: false
    # of two unseen ways into room 2, the better seen one stays
    e = Opening(seg, "door", [0, 2])
    assert checked_doors([a, b, e], [50.0, 1.0, 3.0], 10, {0, 2}) == [a, e]


def test_pixels_left_out_of_the_map_place_no_window():
    """The openings step (and `doorway train segmenter`, through the same `labelled_openings`)
    reads the range as the density map placed it: pixels the depth plugin left out of the map
    place nothing."""
    pano = samples.panorama(H)
    labels = window_labels((-10, 10))
    placer = LabelledOpenings(LabelledOpeningsConfig(door_keep_connected=False))
    floorplan = _home([]).floorplan
    seen = labelled_openings(floorplan, HomeLabels("h", [labels]),
                             HomeDepth("h", ranges=[pano.depth], poses=[pano.pose]), placer)
    hidden = labelled_openings(floorplan, HomeLabels("h", [labels]),
                               HomeDepth("h", ranges=[pano.depth], poses=[pano.pose],
                                         unmapped=[labels == SEM["window"]]), placer)
    assert [o.kind for o in seen.openings] == ["window"] and hidden.openings == []
