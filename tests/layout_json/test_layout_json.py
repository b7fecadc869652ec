"""Layouts from another model (HorizonNet JSON) as range and labels, on a hand-written file:
16x8 predictions whose floor boundary lies at latitude -45 degrees in every column (a round room
as far as the camera is high), four floor corners at -45 degrees on the diagonals (a square whose
corners are that far) with ceiling points at +22.5 degrees, a door span around longitude 0 and a
window span across the seam."""

import os

import numpy as np
import pytest

from engine import geometry
from engine.artifacts import SEM, Panorama
from engine.errors import InputError
from plugins.panodepth import LayoutJsonConfig
from plugins.panodepth.layout_json import LayoutJsonDepth, read_prediction
from plugins.panosemantics import LayoutJsonSemanticsConfig
from plugins.panosemantics.layout_json import LayoutJsonSemantics

DATA = os.path.join(os.path.dirname(__file__), "data")
NAME = "floor_01_complete_room_2_partial_room_1_pano_3"  # the zind loader's name for that file
H = 1.6  # camera height


def pano(height=32, name=NAME, yaw=0.7):
    return Panorama(np.zeros((height, 2 * height, 3), np.float32),
                    geometry.yaw_pose(np.array([3.0, -1.0, H]), yaw), name=name)


def lat_rows(height):
    return np.pi / 2 - (np.arange(height) + 0.5) / height * np.pi


def test_the_reader_reads_every_part_of_the_file():
    p = read_prediction(os.path.join(DATA, "floor_01_partial_room_1_pano_3.json"))
    assert (p.width, p.height) == (16, 8) and p.floor_boundary.shape == (16,)
    assert p.corners_uv.shape == (8, 2)
    assert p.spans == {"door": [(0.4375, 0.5625)], "window": [(0.9375, 0.0625)], "opening": []}


def test_the_floor_boundary_gives_walls_at_the_camera_height_floor_and_ceiling_planes():
    r = LayoutJsonDepth(LayoutJsonConfig(path=DATA, boundary="floor_boundary")).estimate(pano())
    lat = lat_rows(32)[:, None]
    above = H * np.tan(np.radians(22.5))  # from the ceiling corners at the corners' distance H
    expect = np.where(lat < -np.pi / 4, H / np.sin(np.maximum(-lat, 1e-9)),
                      np.where(lat > np.arctan2(above, H), above / np.sin(np.maximum(lat, 1e-9)), H / np.cos(lat)))
    np.testing.assert_allclose(r, np.broadcast_to(expect, r.shape), rtol=1e-5)


def test_the_corners_give_a_square_room():
    r = LayoutJsonDepth(LayoutJsonConfig(path=DATA, boundary="corners")).estimate(pano(yaw=0.0))
    row = 15  # just above the horizon: a wall everywhere
    lat = lat_rows(32)[row]
    horizontal = r[row] * np.cos(lat)
    lon = (np.arange(64) + 0.5) / 64 * 2 * np.pi - np.pi
    half = H / np.sqrt(2)  # the corners lie H from the camera on the diagonals
    expect = half / np.maximum(np.abs(np.cos(lon)), np.abs(np.sin(lon)))
    np.testing.assert_allclose(horizontal, expect, rtol=1e-6)


def test_door_and_window_spans_label_their_columns_between_their_heights():
    labels = LayoutJsonSemantics(LayoutJsonSemanticsConfig(path=DATA, boundary="floor_boundary")).labels(pano())
    assert labels.shape == (32, 64) and labels.dtype == np.uint8
    door_cols = np.flatnonzero((labels == SEM["door"]).any(0))
    window_cols = np.flatnonzero((labels == SEM["window"]).any(0))
    assert door_cols.tolist() == list(range(28, 36))  # u in [0.4375, 0.5625]
    assert window_cols.tolist() == [0, 1, 2, 3, 60, 61, 62, 63]  # across the seam
    lat = lat_rows(32)
    door_rows = np.flatnonzero(labels[:, 30] == SEM["door"])
    z = H + H * np.tan(lat[door_rows])  # heights on the wall H away
    assert z.min() >= 0.0 and z.max() <= 2.0 and z.min() < 0.3 and z.max() > 1.7
    win_rows = np.flatnonzero(labels[:, 0] == SEM["window"])
    z = H + H * np.tan(lat[win_rows])
    assert z.min() >= 0.9 and z.max() <= 2.0


def test_a_panorama_without_a_file_or_a_missing_folder_is_one_clear_error(tmp_path):
    with pytest.raises(InputError, match=r"no prediction for panorama 'other' in .*other\.json"):
        LayoutJsonDepth(LayoutJsonConfig(path=DATA)).estimate(pano(name="other"))
    with pytest.raises(InputError, match=r"prediction folder '.*nowhere' does not exist"):
        LayoutJsonDepth(LayoutJsonConfig(path=str(tmp_path / "nowhere"))).estimate(pano())
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / f"{NAME}.json").write_text('{"predictions": {"image_width": 16, "image_height": 8}}')
    with pytest.raises(InputError, match="has neither room_shape.raw_predictions.floor_boundary"):
        LayoutJsonDepth(LayoutJsonConfig(path=str(bad))).estimate(pano())
