import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from engine import geometry as g
from engine.errors import InputError


def random_pose(rng):
    from scipy.spatial.transform import Rotation

    return g.make_pose(Rotation.random(random_state=rng.integers(1 << 31)).as_matrix(), rng.normal(size=3))


def test_pose_inverse_and_compose_round_trip():
    rng = np.random.default_rng(0)
    for _ in range(20):
        A, B = random_pose(rng), random_pose(rng)
        assert np.allclose(g.compose(A, g.invert_pose(A)), np.eye(4), atol=1e-12)
        assert np.allclose(g.invert_pose(g.compose(A, B)), g.compose(g.invert_pose(B), g.invert_pose(A)))
        p = rng.normal(size=(5, 3))
        assert np.allclose(g.transform_points(g.invert_pose(A), g.transform_points(A, p)), p)


def test_pixel_ray_pixel_round_trip_and_z_depth():
    K = g.intrinsics_from_fov(640, 480, np.radians(70))
    rng = np.random.default_rng(1)
    uv = rng.uniform([0, 0], [639, 479], size=(100, 2))
    z = rng.uniform(0.3, 10, size=100)
    pts = g.pixels_to_rays(K, uv) * z[:, None]
    uv2, z2 = g.project(K, pts)
    assert np.allclose(uv2, uv) and np.allclose(z2, z)


def test_backproject_depth_into_world_and_back():
    K = g.intrinsics_from_fov(8, 6, np.radians(60))
    T = g.look_at(np.array([1.0, 2.0, 1.5]), np.array([3.0, 2.0, 1.0]))
    depth = np.full((6, 8), 2.5, np.float32)
    depth[0, 0] = 0.0  # invalid pixels are skipped
    pts, idx = g.backproject_depth(K, depth, T)
    assert len(pts) == 47 and 0 not in idx
    cam = g.transform_points(g.invert_pose(T), pts)
    uv, z = g.project(K, cam)
    assert np.allclose(z, 2.5)
    assert np.allclose(uv[:, 0], idx % 8) and np.allclose(uv[:, 1], idx // 8)


def test_look_at_is_opencv_camera():
    T = g.look_at(np.zeros(3), np.array([1.0, 0, 0]))
    R = T[:3, :3]
    assert np.allclose(R[:, 2], [1, 0, 0])  # z forward
    assert np.allclose(R[:, 1], [0, 0, -1])  # y down (world z up)
    assert np.isclose(np.linalg.det(R), 1.0)


@settings(max_examples=200, deadline=None)
@given(st.floats(0, 511.999), st.floats(0, 255.0))  # row 255.5 is the pole: longitude undefined
def test_equirect_pixel_direction_pixel(u, v):
    d = g.lonlat_to_dir(*g.equirect_to_lonlat(u, v, 512, 256))
    assert np.isclose(np.linalg.norm(d), 1.0)
    uv = g.dir_to_equirect(d, 512, 256)
    du = (uv[0] - u + 256) % 512 - 256  # longitude wraps
    assert abs(du) < 1e-6 and abs(uv[1] - v) < 1e-6


def test_equirect_layout():
    W, H = 8, 4
    rays = g.equirect_rays(W, H)
    lon, lat = g.dir_to_lonlat(rays)
    assert lon[0, 0] < -np.pi + 2 * np.pi / W  # column 0 starts at -pi
    assert lat[0, 0] > 0 and lat[-1, 0] < 0  # row 0 near the zenith
    # the centre columns look along +x (longitude 0)
    assert np.allclose(g.dir_to_equirect(np.array([1.0, 0, 0]), W, H), [W / 2 - 0.5, H / 2 - 0.5])


def test_equirect_backprojection_is_range():
    H = 16
    rng_map = np.full((H, 2 * H), 3.0, np.float32)
    pts, _ = g.backproject_equirect(rng_map, g.yaw_pose(np.array([1.0, 1.0, 1.6])))
    assert np.allclose(np.linalg.norm(pts - [1.0, 1.0, 1.6], axis=1), 3.0)


def test_bad_inputs_have_clear_messages():
    with pytest.raises(InputError, match="twice as wide"):
        g.equirect_rays(100, 100)
    with pytest.raises(InputError, match="NaN"):
        g.backproject_depth(np.eye(3), np.array([[np.nan, 1.0]], np.float32))
    with pytest.raises(InputError, match="coincide"):
        g.look_at(np.ones(3), np.ones(3))


def test_interpolate_poses_ends_and_rotation_errors():
    A = g.look_at(np.zeros(3), np.array([1.0, 0, 0]))
    B = g.look_at(np.array([0, 1.0, 0]), np.array([0, 2.0, 0]))
    poses = g.interpolate_poses(A, B, np.linspace(0, 1, 5))
    assert np.allclose(poses[0], A) and np.allclose(poses[-1], B)
    r, t = g.pose_error(poses[2], A)
    assert np.isclose(r, 45.0, atol=1e-6) and np.isclose(t, 0.5)
