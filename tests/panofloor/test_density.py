"""Density maps: the RoomFormer/HEAT preprocessing rules on panoramas with closed-form range."""

import numpy as np
import pytest

from engine import geometry
from engine.errors import InputError
from flows.panofloor.density import build_density
from plugins.densitymap import RoomformerDensityConfig
from plugins.densitymap import roomformer as D
from plugins.densitymap.voxels import voxelize
from synthhome import Home, Wall, cast, grid_home

MAPPER = D.RoomformerDensity(RoomformerDensityConfig())
BOX = Home(rooms=[np.array([[0.0, 0.0], [6.0, 0.0], [6.0, 4.0], [0.0, 4.0]])],
           walls=[Wall(np.array(a, float), np.array(b, float)) for a, b in
                  [((0, 0), (6, 0)), ((6, 0), (6, 4)), ((6, 4), (0, 4)), ((0, 4), (0, 0))]],
           openings=[], height=2.5)


@pytest.fixture(scope="module")
def box_pano():
    pos = np.array([2.0, 1.5, 1.5])
    return cast(BOX, pos, 256, yaw=0.7), geometry.yaw_pose(pos, 0.7)


def test_bounds_are_the_point_extent_padded_ten_percent_per_axis(box_pano):
    rng, pose = box_pano
    full, below = D.density_maps([rng], [pose], name="box")
    # points span the walls: x in [0, 6], y in [0, 4] (snapped to 1 cm)
    np.testing.assert_allclose(full.origin, [-0.6, -0.4], atol=0.011)
    np.testing.assert_allclose(np.array(full.scale) * 256, [7.2, 4.8], atol=0.03)
    assert below.origin == full.origin and below.scale == full.scale
    assert full.density.shape == (256, 256) and full.density.max() == pytest.approx(1.0)


def test_walls_land_on_the_pixels_the_rounding_rule_gives(box_pano):
    rng, pose = box_pano
    full, _ = D.density_maps([rng], [pose], name="box")
    lo, hi = np.array(full.origin), np.array(full.origin) + np.array(full.scale) * 256
    col_x0 = int(np.rint((0.0 - lo[0]) / (hi[0] - lo[0]) * 256))
    col_x6 = int(np.rint((6.0 - lo[0]) / (hi[0] - lo[0]) * 256))
    row_y4 = int(np.rint((4.0 - lo[1]) / (hi[1] - lo[1]) * 256))
    profile = full.density[128]  # a row through the room: walls at x = 0 and x = 6
    assert profile.argmax() in (col_x0, col_x6)
    assert profile[col_x0] > 5 * np.median(profile[col_x0 + 5:col_x6 - 5])
    assert full.density[:, 100].argmax() in (row_y4, int(np.rint((0.0 - lo[1]) / (hi[1] - lo[1]) * 256)))
    # nothing outside the walls, pixel (col, row) maps back to world metres
    assert full.density[:, :col_x0 - 1].max() == 0 and full.density[:, col_x6 + 2:].max() == 0
    np.testing.assert_allclose(full.to_world(np.array([[col_x0, row_y4]])), [[0.0, 4.0]], atol=0.02)
    np.testing.assert_allclose(full.to_pixels(full.to_world(np.array([[17.0, 201.0]]))), [[17, 201]])


def test_duplicate_points_count_once(box_pano):
    rng, pose = box_pano
    one, _ = D.density_maps([rng], [pose])
    two, _ = D.density_maps([rng, rng], [pose, pose])
    np.testing.assert_array_equal(one.density, two.density)


def test_voxelize_snaps_10mm_xy_and_100mm_z_and_dedupes():
    pts = np.array([[0.004, 0.0, 0.04], [0.0, 0.004, 0.0], [0.006, 0.0, 0.0], [0.0, 0.0, 0.06]])
    vox = voxelize(pts)
    assert sorted(map(tuple, vox.tolist())) == [(0, 0, 0), (0, 0, 1), (1, 0, 0)]


def _few_points(extra_range=None):
    """A panorama at the origin with range only at a few pixels (horizon row, four directions);
    optionally a second panorama that sees the +x point `extra_range` metres away."""
    base = np.zeros((64, 128), np.float32)
    for col in (0, 32, 64, 96):
        base[31, col] = 3.0
    ranges, poses = [base], [np.eye(4)]
    if extra_range is not None:
        other = np.zeros_like(base)
        other[31, 64] = extra_range
        ranges.append(other)
        poses.append(np.eye(4))
    return D.density_maps(ranges, poses)[0].density


def test_density_counts_one_point_per_10mm_voxel():
    one = _few_points()
    # the +x point sits at x = 2.998 m: 4 mm farther stays in voxel 300, 9 mm crosses 3.005 m
    np.testing.assert_array_equal(one, _few_points(3.004))
    assert not np.array_equal(one, _few_points(3.009))  # the next voxel: one more count


def test_points_closer_than_half_a_metre_are_dropped_and_empty_maps_fail():
    near = np.full((32, 64), 0.45, np.float32)
    with pytest.raises(InputError, match="home 'tiny'.*empty density map"):
        D.density_maps([near], [np.eye(4)], name="tiny")


def test_flag_grid_and_sorting_paths_agree(box_pano, monkeypatch):
    home = grid_home(cols=2, rows=1)
    pos = [np.array([1.3, 1.4, 1.5]), np.array([5.6, 1.7, 1.6])]
    ranges = [cast(home, p, 128, yaw=0.3 * i) for i, p in enumerate(pos)]
    poses = [geometry.yaw_pose(p, 0.3 * i) for i, p in enumerate(pos)]
    fast = D.density_maps(ranges, poses)
    monkeypatch.setattr(D, "MAX_BITMAP_CELLS", 0)
    slow = D.density_maps(ranges, poses)
    for a, b in zip(fast, slow, strict=True):
        np.testing.assert_array_equal(a.density, b.density)


def test_below_horizon_map_shows_clutter_not_floor():
    home = grid_home(cols=1, rows=1, clutter=True)  # a 1.0 x 0.7 x 0.8 m box at (0.3..1.3, 0.3..1.0)
    pos = np.array([2.5, 1.8, 1.5])
    full, below = D.density_maps([cast(home, pos, 512)], [geometry.yaw_pose(pos)], name="box")
    box_px = np.rint(below.to_pixels(np.array([[0.8, 1.0]]))).astype(int)[0]  # side facing the camera
    floor_px = np.rint(below.to_pixels(np.array([[3.0, 2.0]]))).astype(int)[0]
    assert below.density[floor_px[1], floor_px[0]] == 0.0  # the walkable floor: zero occurrences
    side = below.density[box_px[1] - 1:box_px[1] + 2, box_px[0] - 1:box_px[0] + 2]
    assert side.max() > 0.1  # the box's visible side stands above the 10 % threshold


def test_non_equirect_depth_is_rejected():
    with pytest.raises(InputError, match="twice as wide"):
        D.density_maps([np.ones((32, 32), np.float32)], [np.eye(4)])


def test_the_density_step_leaves_out_the_pixels_the_depth_plugin_names(box_pano):
    from flows.panofloor.artifacts import HomeDepth

    rng, pose = box_pano
    h, w = rng.shape
    unmapped = np.zeros(rng.shape, bool)
    unmapped[: h // 2, : w // 4] = True  # a quarter turn of wall above the horizon
    plain = build_density(HomeDepth("box", ranges=[rng], poses=[pose]), MAPPER, {})
    masked = build_density(HomeDepth("box", ranges=[rng], poses=[pose], unmapped=[unmapped]), MAPPER, {})
    expected, _ = D.density_maps([np.where(unmapped, 0.0, rng).astype(np.float32)], [pose], name="box")
    np.testing.assert_array_equal(masked.density.density, expected.density)
    assert not np.array_equal(masked.density.density, plain.density.density)
    # a plugin that names nothing: the same map as before
    none = build_density(HomeDepth("box", ranges=[rng], poses=[pose], unmapped=[None]), MAPPER, {})
    np.testing.assert_array_equal(none.density.density, plain.density.density)
