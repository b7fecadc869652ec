"""Doors placed from the labelled door pixels (plugins/openings/labelled.py, `doors_from_labels`)."""

import numpy as np

from engine import geometry
from engine.artifacts import SEM, Floorplan, Opening, Room
from engine.testing import samples
from flows.panofloor.artifacts import HomeDepth, HomeFloorplan, HomeLabels
from flows.panofloor.openings import place_openings
from plugins.openings import LabelledOpeningsConfig
from plugins.openings.labelled import (LabelledOpenings, _joined_sightings, doors_from_panoramas,
                                       replace_doors)

H = 128  # panorama height; width 256
ROOM = np.array([[-2.0, -2.0], [2.0, -2.0], [2.0, 2.0], [-2.0, 2.0]])  # the sample room, id 0
NEXT = np.array([[2.0, -2.0], [6.0, -2.0], [6.0, 2.0], [2.0, 2.0]])  # beyond its wall x = 2, id 1
SETTINGS = dict(radius=0.3, gap=0.9, min_pixels=10, min_length=0.6, max_length=2.2)
PARAMS = {"min_columns": 3, "snap_tolerance": 0.5, "min_length": 0.3, "merge_gap": 0.1,
          "door_radius": 0.3, "door_min_pixels": 10, "door_keep_connected": True,
          "doors_from_labels": True, "door_gap": 0.9, "door_min_length": 0.6,
          "door_max_length": 2.2, "door_merge": 0.6}


def jamb_labels(*lons_deg: float, height: int = H) -> np.ndarray:
    """SEM labels with a door jamb (a 2 degree wide strip, latitude -40 to 10) at each longitude."""
    w = 2 * height
    lon, lat = geometry.equirect_to_lonlat(*geometry.pixel_grid(w, height), w, height)
    lon, lat = np.degrees(lon), np.degrees(lat)
    out = np.full((height, w), SEM["wall"], np.uint8)
    for centre in lons_deg:
        out[(np.abs(lon - centre) <= 1.0) & (lat >= -40) & (lat <= 10)] = SEM["door"]
    return out


def test_the_two_jambs_of_a_door_give_one_door_joining_the_room_behind_its_wall():
    pano = samples.panorama(H)
    fp = Floorplan([Room(ROOM, 0), Room(NEXT, 1)])
    (door,) = doors_from_panoramas(fp, [jamb_labels(-12, 12)], [pano.depth], [pano.pose], **SETTINGS)
    assert door.kind == "door" and door.rooms == [0, 1]
    ends = door.segment[np.argsort(door.segment[:, 1])]
    half = 2.0 * np.tan(np.radians(13))  # the outer edges of the two strips on the wall x = 2
    assert np.allclose(ends[:, 0], 2.0, atol=1e-6)
    assert np.allclose(ends[:, 1], [-half, half], atol=0.05)
    # alone on an outer wall it stays a door of one room
    (outer,) = doors_from_panoramas(Floorplan([Room(ROOM, 0)]), [jamb_labels(-12, 12)],
                                    [pano.depth], [pano.pose], **SETTINGS)
    assert outer.rooms == [0]


def test_jambs_too_far_apart_one_jamb_or_too_few_pixels_are_no_door():
    pano = samples.panorama(H)
    fp = Floorplan([Room(ROOM, 0), Room(NEXT, 1)])
    def place(labels, **kw):
        return doors_from_panoramas(fp, [labels], [pano.depth], [pano.pose], **{**SETTINGS, **kw})
    assert place(jamb_labels(-30, 30)) == []  # 2.3 m apart: two narrow groups
    assert place(jamb_labels(12)) == []  # one jamb spans 7 cm
    assert place(jamb_labels(-12, 12), min_pixels=1e6) == []
    nan = np.full_like(pano.depth, np.nan)  # no usable range: nothing, and no error
    assert doors_from_panoramas(fp, [jamb_labels(-12, 12)], [nan], [pano.pose], **SETTINGS) == []


def test_the_two_rooms_sightings_of_one_door_are_one_door_on_the_wall_centre_line():
    fp = Floorplan([Room(ROOM, 0), Room(NEXT + [0.1, 0.0], 1)])  # a 10 cm wall
    a = (np.array([[1.95, -0.4], [1.95, 0.3]]), 0)
    b = (np.array([[2.15, -0.3], [2.15, 0.45]]), 1)
    far = (np.array([[2.15, 1.0], [2.15, 1.8]]), 1)  # along the same wall, not overlapping
    (door, other) = _joined_sightings([a, b, far], fp)
    assert door[1] == [0, 1] and np.allclose(door[0][:, 0], 2.05)
    assert np.allclose(np.sort(door[0][:, 1]), [-0.4, 0.45])
    assert other[1] == [0, 1] and np.allclose(other[0], far[0])  # the room across: 0


def test_a_labelled_door_replaces_the_segmenters_door_there_and_takes_its_rooms():
    def seg(y0, y1, x=2.0):
        return np.array([[x, y0], [x, y1]])
    labelled = [Opening(seg(-0.45, 0.45), "door", [0])]
    near = Opening(seg(-0.3, 0.5), "door", [0, 1])
    far = Opening(seg(1.0, 1.8), "door", [0, 2])
    (door,), kept = replace_doors(labelled, [near, far], 0.6)
    assert door.rooms == [0, 1] and kept == [far]


def test_the_step_with_doors_from_labels_places_the_door_and_keeps_the_windows():
    pano = samples.panorama(H)
    home = HomeFloorplan("h", Floorplan([Room(ROOM, 0), Room(NEXT, 1)], []))
    depth = HomeDepth("h", ranges=[pano.depth], poses=[pano.pose])
    out = place_openings(home, [HomeLabels("h", [jamb_labels(-12, 12)])], [depth],
                         LabelledOpenings(LabelledOpeningsConfig(**PARAMS)), _Ctx())
    assert [(o.kind, o.rooms) for o in out.floorplan.openings] == [("door", [0, 1])]
    off = place_openings(home, [HomeLabels("h", [jamb_labels(-12, 12)])], [depth],
                         LabelledOpenings(LabelledOpeningsConfig(**{**PARAMS, "doors_from_labels": False})),
                         _Ctx())
    assert off.floorplan.openings == []


class _Ctx:
    index = 0
