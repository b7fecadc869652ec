"""The geometry conventions of Doorway, owned here and nowhere else (see docs/conventions.md).

- Units: metres and radians. Degrees appear only at the config/CLI surface.
- World frame: gravity aligned, z up.
- Poses: 4x4 float64 camera-to-world matrices, `T_world_cam` (a point p_cam maps to T @ p_cam).
- Pinhole cameras (OpenCV): x right, y down, z forward; `K` is 3x3 in pixels; the centre of pixel
  (u, v) sits at integer coordinates (u, v). Pinhole depth is z-depth.
- Panoramas (equirectangular): width = 2 x height; the panorama frame is gravity aligned with z up
  and x at longitude 0; column u covers longitude lon = (u + 0.5) / W * 2 pi - pi (column 0 starts
  at -pi), row v covers latitude lat = pi / 2 - (v + 0.5) / H * pi (row 0 at the zenith); the ray
  direction is d = (cos lat cos lon, cos lat sin lon, sin lat). Panorama depth is range (distance
  along the ray), not z-depth.
- Depth 0 means invalid. Quaternions are (x, y, z, w), as pycolmap and scipy use them.
"""

from __future__ import annotations

import functools

import numpy as np
from scipy.spatial.transform import Rotation

from engine.errors import InputError

Z_UP = np.array([0.0, 0.0, 1.0])

# -- poses -------------------------------------------------------------------------------------


def make_pose(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """4x4 rigid transform from a 3x3 rotation and a translation."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.asarray(t, dtype=np.float64).reshape(3)
    return T


def invert_pose(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform, computed without a general matrix inverse."""
    R, t = T[:3, :3], T[:3, 3]
    return make_pose(R.T, -R.T @ t)


def compose(*transforms: np.ndarray) -> np.ndarray:
    """Left-to-right product: compose(A, B, C) = A @ B @ C."""
    out = np.eye(4)
    for T in transforms:
        out = out @ T
    return out


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a 4x4 transform to Nx3 points."""
    points = np.asarray(points, dtype=np.float64)
    return points @ T[:3, :3].T + T[:3, 3]


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray = Z_UP) -> np.ndarray:
    """`T_world_cam` of an OpenCV camera at `eye` looking at `target` (y down, roll-free)."""
    eye = np.asarray(eye, dtype=np.float64)
    forward = np.asarray(target, dtype=np.float64) - eye
    if np.linalg.norm(forward) < 1e-12:
        raise InputError("look_at: eye and target coincide; give a target away from the camera")
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up)
    if np.linalg.norm(right) < 1e-9:  # looking straight up or down: pick any horizontal right
        right = np.cross(forward, np.array([0.0, 1.0, 0.0]))
        if np.linalg.norm(right) < 1e-9:
            right = np.cross(forward, np.array([1.0, 0.0, 0.0]))
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    return make_pose(np.stack([right, down, forward], axis=1), eye)


def yaw_pose(position: np.ndarray, yaw: float = 0.0) -> np.ndarray:
    """Gravity-aligned pose (z up) rotated by `yaw` about z: the pose of a panorama."""
    return make_pose(Rotation.from_euler("z", yaw).as_matrix(), position)


def rotation_error_deg(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Geodesic angle between two rotations, in degrees (a reporting unit)."""
    cos = (np.trace(R_a.T @ R_b) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


def pose_error(T_est: np.ndarray, T_gt: np.ndarray) -> tuple[float, float]:
    """(rotation error in degrees, camera-centre distance in metres)."""
    return (
        rotation_error_deg(T_est[:3, :3], T_gt[:3, :3]),
        float(np.linalg.norm(T_est[:3, 3] - T_gt[:3, 3])),
    )


def quat_xyzw_to_matrix(q: np.ndarray) -> np.ndarray:
    return Rotation.from_quat(np.asarray(q, dtype=np.float64)).as_matrix()


def matrix_to_quat_xyzw(R: np.ndarray) -> np.ndarray:
    return Rotation.from_matrix(R).as_quat()


def interpolate_poses(T_a: np.ndarray, T_b: np.ndarray, ts: np.ndarray) -> list[np.ndarray]:
    """Poses along the straight path from A to B: slerp on rotation, lerp on position."""
    from scipy.spatial.transform import Slerp

    rots = Rotation.from_matrix(np.stack([T_a[:3, :3], T_b[:3, :3]]))
    slerp = Slerp([0.0, 1.0], rots)
    ts = np.asarray(ts, dtype=np.float64)
    Rs = slerp(np.clip(ts, 0.0, 1.0)).as_matrix()
    return [make_pose(R, (1 - t) * T_a[:3, 3] + t * T_b[:3, 3]) for R, t in zip(Rs, ts, strict=True)]


# -- pinhole cameras ---------------------------------------------------------------------------


def intrinsics(fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def intrinsics_from_fov(width: int, height: int, hfov: float) -> np.ndarray:
    """K of a centred pinhole camera with horizontal field of view `hfov` (radians), square pixels."""
    f = 0.5 * width / np.tan(0.5 * hfov)
    return intrinsics(f, f, (width - 1) / 2.0, (height - 1) / 2.0)


def pixel_grid(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """(u, v) float64 arrays of shape HxW with pixel-centre coordinates."""
    return np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))


def pixels_to_rays(K: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Camera-frame rays with unit z (so t along the ray is z-depth) for Nx2 pixel coordinates."""
    uv = np.asarray(uv, dtype=np.float64)
    x = (uv[..., 0] - K[0, 2]) / K[0, 0]
    y = (uv[..., 1] - K[1, 2]) / K[1, 1]
    return np.stack([x, y, np.ones_like(x)], axis=-1)


def project(K: np.ndarray, points_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (Nx2) and z-depth (N) of camera-frame points. z <= 0 gives NaN pixels."""
    p = np.asarray(points_cam, dtype=np.float64)
    z = p[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        safe = np.where(z > 0, z, np.nan)
        u = K[0, 0] * p[..., 0] / safe + K[0, 2]
        v = K[1, 1] * p[..., 1] / safe + K[1, 2]
    return np.stack([u, v], axis=-1), z


def similarity_pose(A: np.ndarray, T: np.ndarray) -> np.ndarray:
    """A camera pose T_world_cam moved by a similarity A = [sR | t]: rotation R T_R, centre
    A(c) (the camera keeps its own axes and unit scale)."""
    A, T = np.asarray(A, np.float64), np.asarray(T, np.float64)
    s = float(np.cbrt(np.linalg.det(A[:3, :3])))
    out = np.eye(4)
    out[:3, :3] = (A[:3, :3] / s) @ T[:3, :3]
    out[:3, 3] = A[:3, :3] @ T[:3, 3] + A[:3, 3]
    return out


def viewpoint_order(poses, pose: np.ndarray, angle_weight: float) -> np.ndarray:
    """Indices of camera `poses`, the closest to a camera at `pose` first: centre distance
    (metres) plus `angle_weight` x the angle (radians) between the optical axes."""
    P = np.asarray([np.asarray(p)[:3] for p in poses], np.float64)
    pose = np.asarray(pose, np.float64)
    dist = np.linalg.norm(P[:, :, 3] - pose[:3, 3], axis=1)
    angle = np.arccos(np.clip(P[:, :, 2] @ pose[:3, 2], -1.0, 1.0))
    return np.argsort(dist + angle_weight * angle, kind="stable")


def backproject_depth(K: np.ndarray, depth: np.ndarray, T_world_cam: np.ndarray | None = None):
    """Points (Nx3) and their flat pixel indices for every valid (> 0, finite) z-depth pixel."""
    check_depth(depth, "depth")
    h, w = depth.shape
    flat = depth.reshape(-1)
    idx = np.flatnonzero(flat > 0)
    uv = np.stack([idx % w, idx // w], axis=-1).astype(np.float64)
    pts = pixels_to_rays(K, uv) * flat[idx, None]
    if T_world_cam is not None:
        pts = transform_points(T_world_cam, pts)
    return pts, idx


def check_depth(depth: np.ndarray, name: str) -> None:
    """Reject NaN/inf and negative depth with a message naming the array (0 is the invalid value)."""
    if depth.ndim != 2:
        raise InputError(f"{name}: expected an HxW depth map, got shape {depth.shape}")
    bad = ~np.isfinite(depth)
    if bad.any():
        raise InputError(
            f"{name}: {int(bad.sum())} NaN/inf depth values; mark invalid pixels with 0 instead"
        )
    if (depth < 0).any():
        raise InputError(f"{name}: negative depth values; depth is metres with 0 meaning invalid")


# -- equirectangular panoramas -----------------------------------------------------------------


def check_equirect_shape(height: int, width: int, name: str = "panorama") -> None:
    if width != 2 * height:
        raise InputError(
            f"{name}: equirectangular images must be twice as wide as high, got {width}x{height}"
        )


def equirect_to_lonlat(u: np.ndarray, v: np.ndarray, width: int, height: int):
    lon = (np.asarray(u, dtype=np.float64) + 0.5) / width * 2.0 * np.pi - np.pi
    lat = np.pi / 2.0 - (np.asarray(v, dtype=np.float64) + 0.5) / height * np.pi
    return lon, lat


def lonlat_to_equirect(lon: np.ndarray, lat: np.ndarray, width: int, height: int):
    u = (np.asarray(lon) + np.pi) / (2.0 * np.pi) * width - 0.5
    v = (np.pi / 2.0 - np.asarray(lat)) / np.pi * height - 0.5
    return u, v


def lonlat_to_dir(lon: np.ndarray, lat: np.ndarray) -> np.ndarray:
    cl = np.cos(lat)
    return np.stack([cl * np.cos(lon), cl * np.sin(lon), np.sin(lat)], axis=-1)


def dir_to_lonlat(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    d = np.asarray(d, dtype=np.float64)
    n = np.linalg.norm(d, axis=-1)
    lon = np.arctan2(d[..., 1], d[..., 0])
    lat = np.arcsin(np.clip(d[..., 2] / np.where(n > 0, n, 1.0), -1.0, 1.0))
    return lon, lat


def equirect_rays(width: int, height: int) -> np.ndarray:
    """HxWx3 unit directions (panorama frame) of every pixel centre."""
    check_equirect_shape(height, width)
    u, v = pixel_grid(width, height)
    return lonlat_to_dir(*equirect_to_lonlat(u, v, width, height))


@functools.lru_cache(maxsize=8)
def equirect_ray_components(height: int, width: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The x, y, z components of `equirect_rays` as three flat read-only float32 arrays, cached
    per resolution (hot paths that back-project many panoramas of one size)."""
    rays = equirect_rays(width, height).astype(np.float32).reshape(-1, 3)
    out = tuple(np.ascontiguousarray(rays[:, i]) for i in range(3))
    for a in out:
        a.setflags(write=False)
    return out


def dir_to_equirect(d: np.ndarray, width: int, height: int) -> np.ndarray:
    """Continuous pixel coordinates (...x2) of panorama-frame directions."""
    u, v = lonlat_to_equirect(*dir_to_lonlat(d), width, height)
    return np.stack([u, v], axis=-1)


def backproject_equirect(range_map: np.ndarray, T_world_pano: np.ndarray | None = None):
    """Points (Nx3) and flat pixel indices for every valid range pixel of a panorama."""
    check_depth(range_map, "panorama depth")
    h, w = range_map.shape
    check_equirect_shape(h, w)
    flat = range_map.reshape(-1)
    idx = np.flatnonzero(flat > 0)
    lon, lat = equirect_to_lonlat(idx % w, idx // w, w, h)
    pts = lonlat_to_dir(lon, lat) * flat[idx, None]
    if T_world_pano is not None:
        pts = transform_points(T_world_pano, pts)
    return pts, idx
