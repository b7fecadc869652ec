"""Polygonal room layout (plugins/panodepth/net_polygon.py) on constructed per-column wall
distances: a box room and a room with one slanted wall, perturbed like a network's floor
boundary, with a run of columns whose foot is hidden by furniture and one seen through a door."""

import numpy as np
import pytest
from shapely.geometry import LineString, Point

from engine.errors import ConfigError
from engine.registry import registry
from plugins.panodepth.net_layout import row_latitudes
from plugins.panodepth.net_polygon import (column_directions, fit_line, layout_distances,
                                           vertical_votes)

WIDTH = 512
BOX = [(-2.0, -1.5), (2.5, -1.5), (2.5, 2.0), (-2.0, 2.0)]
SLANTED = [(-2.0, -1.5), (2.5, -1.5), (3.3, 2.0), (-2.0, 2.0)]  # the x = 2.5 wall leans 13 deg


def ray_distances_to(polygon, width: int = WIDTH) -> np.ndarray:
    """Exact horizontal distance from the camera (origin) to the room's wall per column."""
    ring = LineString(list(polygon) + [polygon[0]])
    out = np.empty(width)
    for i, d in enumerate(column_directions(width)):
        hit = LineString([(0, 0), tuple(20 * d)]).intersection(ring)
        out[i] = np.hypot(hit.x, hit.y)
    return out


def wall_errors(dist: np.ndarray, polygon) -> np.ndarray:
    """Top-down distance (metres) of each column's wall point to the room's outline."""
    ring = LineString(list(polygon) + [polygon[0]])
    pts = dist[:, None] * column_directions(WIDTH)
    return np.array([ring.distance(Point(p)) for p in pts])


def corner_columns(polygon) -> np.ndarray:
    lon = np.array([np.arctan2(y, x) for x, y in polygon])
    return (lon + np.pi) / (2 * np.pi) * WIDTH - 0.5


def perturbed(truth: np.ndarray, seed: int = 0) -> np.ndarray:
    """Truth plus a slow wobble (+-3 cm) and per-column noise (1.5 cm): a floor boundary read a
    fraction of a row off, column by column."""
    rng = np.random.default_rng(seed)
    lon = np.linspace(-np.pi, np.pi, WIDTH, endpoint=False)
    return truth + 0.03 * np.sin(3 * lon + 0.4) + rng.normal(0, 0.015, WIDTH)


def fitted_corners(walls) -> np.ndarray:
    pts = []
    for a, b in zip(walls, walls[1:] + walls[:1], strict=True):
        pts.append(np.linalg.solve(np.array([a.normal, b.normal]), [a.offset, b.offset]))
    return np.array(pts)


@pytest.mark.parametrize("polygon", [BOX, SLANTED], ids=["box", "slanted"])
def test_fitted_corners_and_walls_match_the_room(polygon):
    truth = ray_distances_to(polygon)
    dist = perturbed(truth)
    vote = np.ones(WIDTH, bool)
    occluded = slice(110, 175)  # a sofa 0.8 m in front of the wall hides its foot
    dist[occluded] = truth[occluded] - 0.8
    vote[occluded] = False
    door = slice(255, 285)  # the next room's floor seen through a door
    dist[door] = truth[door] + 1.5
    out, walls = layout_distances(dist, vote)
    assert len(walls) == len(polygon)
    corners = fitted_corners(walls)
    # every true corner has a fitted one within 5 cm (~2 px of a 256 px map of a 6 m home;
    # the evaluator allows 10 px)
    for c in polygon:
        assert np.min(np.linalg.norm(corners - np.array(c), axis=1)) < 0.05
    assert np.isfinite(out).all()
    # straight walls: between two true corners the fitted points lie on one line (the
    # columns' own points do not)...
    dirs = column_directions(WIDTH)
    cols = np.sort(corner_columns(polygon))
    for lo, hi in zip(cols, np.r_[cols[1:], cols[0] + WIDTH], strict=True):
        run = np.arange(int(np.ceil(lo)) + 3, int(np.floor(hi)) - 3) % WIDTH
        for values, bound in ((out, 1e-6), (dist, None)):
            pts = values[run, None] * dirs[run]
            normal, offset = fit_line(pts)
            spread = np.abs(pts @ normal - offset).max()
            assert spread < 1e-6 if bound else spread > 0.03
    # ...on the true walls within the slow wobble (top-down distance of each column's wall
    # point to the room's outline), and the occluded run and the door do not bend the wall: it
    # continues straight across them
    err = wall_errors(out, polygon)
    assert err.max() < 0.05 and np.median(err) < 0.03
    for run in (occluded, door):
        assert np.median(err[run]) < 0.03


def test_clutter_with_a_vote_does_not_bend_the_wall():
    """A run nearer than the wall that still votes (a long cabinet's front, 8 deg of columns)
    is dropped between its two collinear neighbours."""
    truth = ray_distances_to(BOX)
    dist = perturbed(truth, seed=1)
    cabinet = slice(70, 82)
    dist[cabinet] = truth[cabinet] - 0.5
    out, walls = layout_distances(dist, np.ones(WIDTH, bool))
    assert len(walls) == 4
    assert wall_errors(out, BOX)[cabinet].max() < 0.04


def test_corner_columns_switch_walls_at_the_intersection():
    truth = ray_distances_to(SLANTED)
    out, walls = layout_distances(truth, np.ones(WIDTH, bool))
    # exact feet: every column (those next to a corner included) on the right wall; a wall's
    # support band also takes in the first feet of the next wall (within `tolerance` of the
    # line), which tilts the least-squares line by a few millimetres (a density pixel is ~25)
    assert len(walls) == 4
    np.testing.assert_allclose(out, truth, atol=5e-3)


def test_wider_panorama_gives_the_same_walls():
    """Column counts scale with the width: a 1024-column panorama of the slanted room with a
    hidden run of the same angular size gives the same four walls."""
    walls = {}
    for width in (512, 1024):
        truth = ray_distances_to(SLANTED, width)
        vote = np.ones(width, bool)
        vote[width * 110 // 512: width * 175 // 512] = False
        out, walls[width] = layout_distances(truth, vote)
        np.testing.assert_allclose(out, truth, atol=5e-3)
    assert len(walls[512]) == len(walls[1024]) == 4
    np.testing.assert_allclose(fitted_corners(walls[1024]), fitted_corners(walls[512]), atol=5e-3)


def test_room_without_enough_votes_keeps_nan():
    truth = ray_distances_to(BOX)
    vote = np.zeros(WIDTH, bool)
    vote[:5] = True  # fewer than min_columns
    out, walls = layout_distances(truth, vote)
    assert walls == [] and np.isnan(out).all()


def test_feet_hidden_by_furniture_get_no_vote():
    """Columns whose points 1.2-2.2 m above the floor lie at the foot's distance vote; a foot
    read at a sofa's front (the wall above is 0.8 m farther) does not."""
    height, h = 256, 1.5
    lat = row_latitudes(height)[:, None]
    wall = np.full(WIDTH, 3.0)
    horiz = np.broadcast_to(wall[None, :], (height, WIDTH)).copy()
    dist = wall.copy()
    dist[100:150] = 2.2  # sofa front
    votes = vertical_votes(horiz, np.broadcast_to(lat, horiz.shape), np.ones_like(horiz, bool),
                           dist, h)
    assert votes[:100].all() and votes[150:].all() and not votes[100:150].any()


def test_layout_fit_is_a_config_switch():
    pytest.importorskip("torch")
    from engine.testing import samples

    pano = samples.panorama(64)
    poly = registry().build("pano_depth", "net", {"device": "cpu"})
    assert poly.config.layout_fit == "polygon"
    cols = registry().build("pano_depth", "net", {"device": "cpu", "layout_fit": "columns"})
    a, b = poly.estimate(pano), cols.estimate(pano)
    assert a.shape == b.shape and np.isfinite(a).all()
    with pytest.raises(ConfigError, match="layout_fit='lines'.*polygon, columns"):
        registry().build("pano_depth", "net", {"device": "cpu", "layout_fit": "lines"})
