"""Gravity-aware wall snapping (plugins/panodepth/net_layout.py) on a box room rendered by the
project's raycast renderer, its exact range perturbed by a smooth error field as a network's."""

import numpy as np
import pytest

from engine.artifacts import Scene
from engine.geometry import yaw_pose
from engine.registry import registry
from engine.testing import samples
from plugins.panodepth.net_layout import row_latitudes, snap_walls

LO, HI, CEILING = np.array([-2.0, -1.5]), np.array([2.5, 2.0]), 2.8
CAMERA = np.array([0.3, 0.2, 1.55])
SHELF = ([1.6, -0.4, 1.2], [1.9, 0.4, 1.5])  # hangs in front of the wall x = 2.5, above floor
WIDTH = 512


def _scene(with_shelf: bool) -> Scene:
    return samples.plaster_room(LO, HI, CEILING, [(*SHELF, (0.2, 0.4, 0.7))] if with_shelf else ())


@pytest.fixture(scope="module")
def rendered():
    renderer = registry().build("renderer", "raycast")
    return {s: renderer.render_panorama(_scene(s), WIDTH, yaw_pose(CAMERA, 0.0)) for s in (False, True)}


def true_wall_distance(width: int) -> np.ndarray:
    """Horizontal distance from the camera to the box room's wall in each column's direction."""
    lon = (np.arange(width) + 0.5) / width * 2 * np.pi - np.pi
    d = np.stack([np.cos(lon), np.sin(lon)], 1)
    with np.errstate(divide="ignore"):
        t = np.where(d > 0, (HI - CAMERA[:2]) / d, (LO - CAMERA[:2]) / d)
    return t.min(1)


def perturbed(range_map: np.ndarray) -> np.ndarray:
    """The exact range times a smooth error field varying along the walls and with latitude
    (+-8 %), the kind of error a monocular network makes."""
    h, w = range_map.shape
    lon = (np.arange(w) + 0.5) / w * 2 * np.pi - np.pi
    lat = row_latitudes(h)[:, None]
    field = 1.0 + 0.05 * np.sin(2 * lon + 0.7)[None, :] + 0.03 * np.cos(3 * lat) * np.cos(lon)[None, :]
    return (range_map * field).astype(np.float32)


def wall_pixels(range_map: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Pixels whose exact point is on a wall (horizontal distance = the wall's) away from the
    ceiling (within the floor tolerance of it the plugin cannot tell wall from ceiling)."""
    lat = row_latitudes(range_map.shape[0])[:, None]
    horiz, z = range_map * np.cos(lat), CAMERA[2] + range_map * np.sin(lat)
    return (np.abs(horiz - truth[None, :]) < 0.01) & (z > 0.05) & (z < CEILING - 0.3)


def test_boundary_recovers_the_true_wall_distance(rendered):
    pano = rendered[False]
    exact = np.asarray(pano.depth)
    pred = perturbed(exact)
    truth = true_wall_distance(WIDTH)
    lat = row_latitudes(exact.shape[0])[:, None]
    walls = wall_pixels(exact, truth)
    raw_err = np.median(np.abs(pred * np.cos(lat) - truth[None, :])[walls])
    assert raw_err > 0.05
    # depth only: the floor's own (smaller) error remains; with the image's floor-wall edge the
    # boundary is read at full resolution
    for kwargs, tol in [({}, 0.1), ({"image": pano.image, "edge_window": np.radians(3.0)}, 0.02)]:
        out, wall = snap_walls(pred, CAMERA[2], tolerance=0.2, **kwargs)
        assert np.isfinite(wall).mean() > 0.95  # every column sees floor and a wall
        assert np.median(np.abs(wall - truth)[np.isfinite(wall)]) < tol
        # the snapped wall pixels form a vertical wall at the boundary's distance
        horiz = np.where(walls, out * np.cos(lat), np.nan)
        spread = np.nanmax(horiz, axis=0) - np.nanmin(horiz, axis=0)
        raw = np.where(walls, pred * np.cos(lat), np.nan)
        raw_spread = np.nanmax(raw, axis=0) - np.nanmin(raw, axis=0)
        assert np.mean(spread < 1e-3) > 0.8 and np.median(raw_spread) > 0.05
    out, wall = snap_walls(pred, CAMERA[2], tolerance=0.2, image=pano.image,
                           edge_window=np.radians(3.0))
    assert np.median(np.abs(out * np.cos(lat) - truth[None, :])[walls]) < raw_err / 3
    assert np.mean(np.abs(out - exact)[exact > 0]) < np.mean(np.abs(pred - exact)[exact > 0])


def test_clutter_in_front_of_the_wall_keeps_its_prediction(rendered):
    pano = rendered[True]
    exact = np.asarray(pano.depth)
    pred = perturbed(exact)
    truth = true_wall_distance(WIDTH)
    out, wall = snap_walls(pred, CAMERA[2], tolerance=0.2)
    lat = row_latitudes(exact.shape[0])[:, None]
    horiz = exact * np.cos(lat)
    shelf = (horiz < truth[None, :] - 0.3) & (CAMERA[2] + exact * np.sin(lat) > 1.1)
    assert shelf.sum() > 200  # the shelf is in view
    np.testing.assert_array_equal(out[shelf], pred[shelf])
    # the wall around and below it is still snapped in those columns
    cols = np.flatnonzero(shelf.any(axis=0))
    assert np.isfinite(wall[cols]).all()
    walls = wall_pixels(exact, truth)[:, cols]
    assert (out[:, cols][walls] != pred[:, cols][walls]).mean() > 0.9


def test_column_without_visible_floor_is_left_as_predicted(rendered):
    exact = np.asarray(rendered[False].depth)
    pred = perturbed(exact)
    lat = row_latitudes(exact.shape[0])
    # columns 100-159 look down onto a table top 0.7 m high that hides the floor entirely
    blocked = slice(100, 160)
    below = lat < 0
    table = (CAMERA[2] - 0.7) / np.sin(-lat[below])
    pred[below, blocked] = np.minimum(pred[below, blocked], table[:, None])
    out, wall = snap_walls(pred, CAMERA[2], tolerance=0.2)
    np.testing.assert_array_equal(out[:, blocked], pred[:, blocked])
    assert np.isnan(wall[blocked]).all()
    assert np.isfinite(np.delete(wall, np.arange(100, 160))).mean() > 0.95


def test_camera_height_from_the_prediction_when_no_floor_is_given(rendered):
    exact = np.asarray(rendered[False].depth)
    truth = true_wall_distance(WIDTH)
    _, wall_known = snap_walls(exact, CAMERA[2], tolerance=0.1)
    _, wall_own = snap_walls(exact, None, tolerance=0.1)
    np.testing.assert_allclose(wall_own, wall_known, rtol=1e-3)
    assert np.nanmedian(np.abs(wall_known - truth)) < 0.02


def test_plugin_snaps_with_the_pose_and_says_when_the_camera_is_below_the_floor():
    pytest.importorskip("torch")
    from engine.errors import InputError
    from plugins.panodepth.net import fit_settings

    pano = samples.panorama(64)
    plain = registry().build("pano_depth", "net", {"device": "cpu", "layout": False}).estimate(pano)
    est = registry().build("pano_depth", "net", {"device": "cpu"})
    assert est.config.layout  # on by default
    snapped = est.estimate(pano)
    assert snapped.shape == plain.shape and np.isfinite(snapped).all()
    expected, _ = snap_walls(plain, float(pano.pose[2, 3]), tolerance=est.config.floor_tolerance,
                             margin=est.config.wall_margin, image=pano.image,
                             edge_window=np.radians(est.config.edge_window_deg),
                             median_columns=est.config.median_columns,
                             fit=est.config.layout_fit, fit_settings=fit_settings(est.config))
    np.testing.assert_array_equal(snapped, expected)
    high = registry().build("pano_depth", "net", {"device": "cpu", "floor_z": 5.0})
    with pytest.raises(InputError, match="pano0: camera .* above the floor"):
        high.estimate(pano)


def test_flatten_floor_puts_the_floor_run_on_the_floor_plane(rendered):
    pano = rendered[False]
    exact = np.asarray(pano.depth)
    pred = perturbed(exact)
    lat = row_latitudes(exact.shape[0])[:, None]
    floor = (np.abs(CAMERA[2] + exact * np.sin(lat)) < 1e-3) & (lat < np.radians(-50))
    kwargs = dict(tolerance=0.2, image=pano.image, edge_window=np.radians(3.0))
    kept, _ = snap_walls(pred, CAMERA[2], **kwargs)
    flat, _ = snap_walls(pred, CAMERA[2], flatten_floor=True, **kwargs)
    np.testing.assert_array_equal(kept[floor], pred[floor])  # off: the floor keeps its prediction
    np.testing.assert_allclose(flat[floor], exact[floor], rtol=1e-4)
    assert np.abs(pred[floor] - exact[floor]).max() > 0.05
