"""Capture simulator: handheld-like camera trajectories and panorama positions inside rooms.

Free space is a room's interior shrunk by `clearance` (0.4 m) minus every clutter footprint
grown by the same margin. A trajectory is a smoothing spline through random waypoints in free
space (re-drawn until every sampled position stays in it), walked at constant speed; the camera
looks at a second smooth curve of targets on the room's walls at 0.8-1.8 m, with small smoothed
jitter in position and roll/pitch like a hand-held phone. Panoramas are gravity aligned at
1.5-1.7 m, placed at the free-space point farthest from obstacles among random candidates.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation
from shapely.geometry import Point, Polygon
from shapely.ops import unary_union

from engine.geometry import look_at, make_pose, yaw_pose


def free_space(room: Polygon, clutter: list[np.ndarray], clearance: float):
    obstacles = [Polygon(c).buffer(clearance) for c in clutter if len(c) >= 3]
    free = room.buffer(-clearance, join_style="mitre")
    if obstacles:
        free = free.difference(unary_union(obstacles))
    return free


def _sample_in(rng, region, n: int, tries: int = 4000) -> list[np.ndarray]:
    minx, miny, maxx, maxy = region.bounds
    out = []
    for _ in range(tries):
        p = np.array([rng.uniform(minx, maxx), rng.uniform(miny, maxy)])
        if region.contains(Point(*p)):
            out.append(p)
            if len(out) == n:
                break
    return out


def _pick_free(room: Polygon, clutter, clearance: float):
    for c in (clearance, clearance * 0.75, clearance * 0.5, 0.1):
        free = free_space(room, clutter, c)
        if not free.is_empty and free.area > 0.05:
            return free, c
    return room.buffer(-0.05), 0.05


def trajectory(rng, room: Polygon, clutter: list[np.ndarray], frames: int, path_length,
               clearance: float = 0.4, eye_height=(1.4, 1.65)) -> list[np.ndarray]:
    """`frames` T_world_cam poses of a smooth hand-held walk inside `room`."""
    free, _ = _pick_free(room, clutter, clearance)
    target_len = rng.uniform(*path_length)
    best = None
    for _attempt in range(25):
        pts = _sample_in(rng, free, int(rng.integers(3, 6)))
        if len(pts) < 2:
            break
        pts = np.array(pts)
        # order greedily to avoid criss-crossing
        order = [0]
        rest = list(range(1, len(pts)))
        while rest:
            last = pts[order[-1]]
            j = min(rest, key=lambda r: np.linalg.norm(pts[r] - last))
            order.append(j)
            rest.remove(j)
        pts = pts[order]
        chord = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        if chord[-1] < 1e-3:
            continue
        spline = CubicSpline(chord, pts, bc_type="natural")
        dense_t = np.linspace(0, chord[-1], 400)
        dense = spline(dense_t)
        seg = np.linalg.norm(np.diff(dense, axis=0), axis=1)
        arc = np.concatenate([[0], np.cumsum(seg)])
        length = min(target_len, arc[-1])
        start = rng.uniform(0, max(arc[-1] - length, 0))
        s = np.linspace(start, start + length, frames)
        xy = np.stack([np.interp(s, arc, dense[:, 0]), np.interp(s, arc, dense[:, 1])], axis=1)
        inside = np.mean([free.contains(Point(*p)) for p in xy])
        if best is None or inside > best[0]:
            best = (inside, xy)
        if inside == 1.0:
            break
    if best is None:  # a tiny room: stand still in its middle and look around
        c = np.asarray(room.representative_point().coords[0])
        xy = np.repeat(c[None], frames, axis=0)
    else:
        xy = best[1]
    # look-at targets: a smooth walk along the walls, on the far side of the room (a phone
    # films the room, not the wall at arm's length)
    boundary = room.exterior
    k = max(2, frames // 12 + 2)
    ts = np.sort(rng.uniform(0, 1, k)) if frames > 1 else np.array([0.0, 1.0])
    centre = xy.mean(axis=0)
    samples = np.linspace(0, boundary.length, 240, endpoint=False)
    far = [a for a in samples if _faces_viewer(room, boundary, a, centre)]
    start = far[rng.integers(len(far))] if far else rng.uniform(0, boundary.length)
    along = start + np.cumsum(rng.uniform(0.2, 1.0, k)) * rng.choice([-1, 1])
    tgt = np.array([boundary.interpolate(a % boundary.length).coords[0] for a in along])
    tgt_z = rng.uniform(0.8, 1.8, k)
    ts[0], ts[-1] = 0.0, 1.0
    ts = np.maximum.accumulate(ts + np.arange(k) * 1e-6)
    u = np.linspace(0, 1, frames)
    tx = CubicSpline(ts, tgt[:, 0])(u) if k > 2 else np.interp(u, ts, tgt[:, 0])
    ty = CubicSpline(ts, tgt[:, 1])(u) if k > 2 else np.interp(u, ts, tgt[:, 1])
    tz = np.interp(u, ts, tgt_z)
    h0 = rng.uniform(*eye_height)
    bob = 0.015 * np.sin(np.linspace(0, rng.uniform(2, 6) * np.pi, frames) + rng.uniform(0, 6))
    sigma = max(frames / 20.0, 1.0)
    jitter_pos = gaussian_filter1d(rng.normal(0, 0.01, (frames, 3)), sigma, axis=0)
    jitter_rot = gaussian_filter1d(rng.normal(0, np.radians(1.5), (frames, 3)), sigma, axis=0)
    poses = []
    for i in range(frames):
        eye = np.array([xy[i, 0], xy[i, 1], h0 + bob[i]]) + jitter_pos[i]
        target = np.array([tx[i], ty[i], tz[i]])
        if np.linalg.norm(target[:2] - eye[:2]) < 0.3:  # never stare straight down a wall corner
            target = eye + np.array([1.0, 0.0, 0.0])
        T = look_at(eye, target)
        R = T[:3, :3] @ Rotation.from_rotvec(jitter_rot[i]).as_matrix()
        poses.append(make_pose(R, eye))
    return poses


def _faces_viewer(room: Polygon, boundary, a: float, viewer: np.ndarray) -> bool:
    """A boundary point worth looking at from `viewer`: more than 1.5 m away, on a wall seen
    within 55 degrees of its normal (not grazing)."""
    p = np.asarray(boundary.interpolate(a).coords[0])
    q = np.asarray(boundary.interpolate((a + 0.01) % boundary.length).coords[0])
    to_viewer = viewer - p
    dist = np.linalg.norm(to_viewer)
    if dist < 1.5:
        return False
    tangent = (q - p) / max(np.linalg.norm(q - p), 1e-9)
    normal = np.array([-tangent[1], tangent[0]])
    if not room.contains(Point(*(p + normal * 0.05))):
        normal = -normal
    return float(np.dot(normal, to_viewer) / dist) > np.cos(np.radians(55))


def panorama_positions(rng, room: Polygon, clutter: list[np.ndarray], count: int,
                       height_range=(1.5, 1.7), clearance: float = 0.5, random_yaw: bool = True):
    """Gravity-aligned T_world_pano poses: `count` well-separated points far from obstacles."""
    free, _ = _pick_free(room, clutter, clearance)
    obstacles = unary_union([room.exterior] + [Polygon(c).exterior for c in clutter if len(c) >= 3])
    candidates = _sample_in(rng, free, 60)
    if not candidates:
        candidates = [np.asarray(room.representative_point().coords[0])]
    chosen: list[np.ndarray] = []
    for _ in range(count):
        def score(p):
            d = obstacles.distance(Point(*p))
            sep = min((np.linalg.norm(p - c) for c in chosen), default=10.0)
            return min(d, 0.5 * sep)

        best = max(candidates, key=score)
        chosen.append(best)
    poses = []
    for p in chosen:
        z = rng.uniform(*height_range)
        yaw = rng.uniform(-np.pi, np.pi) if random_yaw else 0.0
        poses.append(yaw_pose(np.array([p[0], p[1], z]), yaw))
    return poses
