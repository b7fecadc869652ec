"""Gravity, floor and scale of a capture whose world frame is arbitrary.

Input: oriented surface samples (points, unit normals pointing into free space, area weights) in
the capture's own frame, and the camera poses when there are any. Output: a similarity
T_world_capture (scale s, rotation R, translation t) after which z is up, the floor is the plane
z = 0 and units are metres.

1. Up prior: the mean of the cameras' up vectors (-y of each OpenCV camera; hand-held cameras
   are held roughly upright, and averaging over viewing directions cancels their pitch), else the
   axis named by `up` (a mesh file's own z by default).
2. Up estimate: the area-weighted mean of the sample normals (signed towards the prior) within a
   cone around the current estimate, narrowed 35 -> 15 -> 8 -> 5 degrees: floors and ceilings
   (and table tops) are the planes whose normals are parallel to gravity. Walls stay out of the
   first cone as long as the prior is within ~50 degrees of the truth.
3. Floor: among horizontal samples (normal within 10 degrees of +-up) and, with cameras, below the
   cameras, a histogram of heights; the floor is the lowest bin holding at least
   `floor_share` of the largest bin's area (a table top can out-weigh a half-seen floor, noise
   below the floor weighs little). A least-squares plane through the samples near it gives the
   final up (its normal) and the floor height (median height of those samples). No such bin, or
   a floor whose samples cover less than `min_floor_area` m^2 (occupied 10 cm cells): no floor,
   an InputError.
4. Yaw (Manhattan frame): the area-weighted circular mean of 4x the azimuth of the near-vertical
   surfaces (walls); the world x axis is turned onto the wall direction nearest to the capture's
   own x, so walls run along x and y. Too weak a wall signal keeps the capture's own azimuth.
5. Scale: `scale` when given; else 1 for metric depth (RGB-D sensors, meshes in metres); else
   (SfM units, e.g. COLMAP MVS depth) `camera_height` / the cameras' median height above the
   floor; neither: a ConfigError naming both.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from engine.errors import ConfigError, InputError

AXES = {"x": (1, 0, 0), "y": (0, 1, 0), "z": (0, 0, 1)}


@dataclasses.dataclass
class Alignment:
    T_world_capture: np.ndarray  # 4x4 similarity: world = s R p + t
    scale: float
    up_capture: np.ndarray  # unit up vector in the capture frame
    floor_height: float  # along up_capture, capture units
    yaw_deg: float
    up_source: str
    scale_source: str
    floor_area_m2: float
    manhattan_strength: float
    camera_height_m: float | None

    def as_dict(self) -> dict:
        return {"T_world_capture": self.T_world_capture.tolist(), "scale": self.scale,
                "up_capture": self.up_capture.tolist(), "floor_height_capture": self.floor_height,
                "yaw_deg": self.yaw_deg, "up_source": self.up_source,
                "scale_source": self.scale_source, "floor_area_m2": self.floor_area_m2,
                "manhattan_strength": self.manhattan_strength,
                "camera_height_m": self.camera_height_m}


def axis_vector(name: str) -> np.ndarray:
    sign = -1.0 if name.startswith("-") else 1.0
    key = name.lstrip("+-")
    if key not in AXES:
        raise ConfigError(f"capture.up={name!r} is not an axis; use auto or one of x, y, z, -x, "
                          "-y, -z")
    return sign * np.asarray(AXES[key], np.float64)


def camera_up_prior(poses: list[np.ndarray]) -> np.ndarray | None:
    """Mean up vector (-y axis) of OpenCV cameras, or None when they disagree (no common up)."""
    if not poses:
        return None
    ups = np.array([-np.asarray(T)[:3, 1] for T in poses])
    m = ups.mean(axis=0)
    n = np.linalg.norm(m)
    return m / n if n > 0.5 else None


def refine_up(normals: np.ndarray, weights: np.ndarray, prior: np.ndarray,
              cones_deg=(35.0, 15.0, 8.0, 5.0)) -> np.ndarray:
    d = prior / np.linalg.norm(prior)
    for cone in cones_deg:
        c = normals @ d
        sel = np.abs(c) > np.cos(np.radians(cone))
        if not sel.any():
            break
        m = (weights[sel, None] * np.sign(c[sel])[:, None] * normals[sel]).sum(axis=0)
        if np.linalg.norm(m) == 0:
            break
        d = m / np.linalg.norm(m)
    return d


def _basis(up: np.ndarray, ref: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Two horizontal unit vectors (e1, e2) with e1 the projection of `ref` (capture x)."""
    ref = np.array([1.0, 0, 0]) if ref is None else ref
    for cand in (ref, np.array([0, 1.0, 0]), np.array([0, 0, 1.0])):
        e1 = cand - (cand @ up) * up
        if np.linalg.norm(e1) > 0.3:
            e1 /= np.linalg.norm(e1)
            return e1, np.cross(up, e1)
    raise AssertionError("no horizontal axis")  # unreachable: up is a unit vector


def find_floor(points, normals, weights, up, cam_heights, *, bin_size, floor_share, where):
    """(floor height along up, refined up, floor sample mask) or an InputError."""
    h = points @ up
    # |n . up|: depth-map normals face the camera (a floor's point up), a mesh file's may face
    # either way; the ceiling is left out by the height test (below the cameras, or not lowest)
    facing = np.abs(normals @ up) > np.cos(np.radians(10.0))
    if cam_heights is not None and len(cam_heights):
        facing &= h < np.median(cam_heights)
    if facing.sum() < 10:
        raise InputError(f"{where}: no floor found: no surface below the cameras faces up; the "
                         "capture must see the floor (or set capture.up to the capture's up axis)")
    hs, ws = h[facing], weights[facing]
    lo, hi = hs.min(), hs.max()
    nbins = max(1, int(np.ceil((hi - lo) / bin_size)) + 1)
    hist, edges = np.histogram(hs, bins=nbins, range=(lo, lo + nbins * bin_size), weights=ws)
    # a bin and its neighbours: a floor a little tilted by noise spreads over two bins
    smooth = np.convolve(hist, [1.0, 1.0, 1.0], mode="same")
    first = int(np.flatnonzero(smooth >= floor_share * smooth.max())[0])
    band = (hs >= edges[max(first - 2, 0)]) & (hs <= edges[min(first + 3, nbins)])
    sel = np.flatnonzero(facing)[band]
    p = points[sel]
    centre = np.average(p, axis=0, weights=weights[sel])
    _, _, vt = np.linalg.svd((p - centre) * np.sqrt(weights[sel])[:, None], full_matrices=False)
    n = vt[2] if vt[2] @ up > 0 else -vt[2]
    if n @ up < np.cos(np.radians(10.0)):
        n = up  # a degenerate fit (a strip of floor): keep the normal estimate
    mask = np.zeros(len(points), bool)
    mask[sel] = True
    # the final band against the refined normal: the floor is flat to the bin size
    floor_h = float(np.median(points[sel] @ n))
    return floor_h, n, mask


def _union_area(points: np.ndarray, up: np.ndarray, s: float, cell_m: float = 0.1) -> float:
    """Square metres of floor the samples cover together: occupied 10 cm cells of the plane."""
    if not len(points):
        return 0.0
    e1, e2 = _basis(up)
    uv = np.stack([points @ e1, points @ e2], axis=1) * s
    return len(np.unique(np.floor(uv / cell_m).astype(np.int64), axis=0)) * cell_m ** 2


def manhattan_yaw(normals, weights, up, e1, e2) -> tuple[float, float]:
    """(angle of the dominant wall direction from e1 in (-45, 45] degrees, strength in [0, 1])."""
    vertical = np.abs(normals @ up) < np.sin(np.radians(15.0))
    if vertical.sum() < 10:
        return 0.0, 0.0
    n, w = normals[vertical], weights[vertical]
    theta = np.arctan2(n @ e2, n @ e1)
    z = (w * np.exp(4j * theta)).sum() / w.sum()
    return float(np.degrees(np.angle(z) / 4.0)), float(np.abs(z))


def estimate(points: np.ndarray, normals: np.ndarray, weights: np.ndarray,
             poses: list[np.ndarray], *, up: str = "auto", yaw: str = "manhattan",
             scale: float | None = None, metric: bool = True, camera_height: float | None = None,
             floor_share: float = 0.25, min_floor_area: float = 0.5, bin_m: float = 0.02,
             min_manhattan: float = 0.2, where: str = "capture") -> Alignment:
    points = np.asarray(points, np.float64)
    normals = np.asarray(normals, np.float64)
    weights = np.asarray(weights, np.float64)
    if len(points) < 50:
        raise InputError(f"{where}: only {len(points)} surface samples; the capture has too little "
                         "valid depth to find its floor")
    cam_centres = np.array([np.asarray(T)[:3, 3] for T in poses]) if poses else np.zeros((0, 3))
    if up == "auto":
        prior = camera_up_prior(poses)
        source = "camera up vectors + floor normal"
        if prior is None:
            prior, source = np.array([0.0, 0, 1]), "capture z + floor normal"
    else:
        prior, source = axis_vector(up), f"capture {up} + floor normal"
    u = refine_up(normals, weights, prior)
    # the histogram's bin in capture units: metres / the scale we know (SfM units: 1/400 of the
    # height range of the up-facing surfaces, ~1 cm in a 4 m room)
    known = scale if scale else (1.0 if metric else None)
    if known:
        bin_size = bin_m / known
    else:
        hh = points @ u
        bin_size = max(np.ptp(hh) / 400.0, 1e-9)
    cam_h = cam_centres @ u if len(cam_centres) else None
    floor_h, u, mask = find_floor(points, normals, weights, u, cam_h, bin_size=bin_size,
                                  floor_share=floor_share, where=where)
    if scale:
        s, scale_source = float(scale), "configured scale"
    elif metric:
        s, scale_source = 1.0, "metric depth"
    elif camera_height:
        if cam_h is None:
            raise ConfigError(f"{where}: capture.camera_height needs camera poses; set "
                              "capture.scale instead")
        above = np.median(cam_centres @ u) - floor_h
        if above <= 0:
            raise InputError(f"{where}: the cameras are not above the floor found; set "
                             "capture.scale")
        s, scale_source = float(camera_height) / float(above), (
            f"camera height {camera_height} m over {above:.4g} capture units")
    else:
        raise ConfigError(f"{where}: the capture's depth is in SfM units, not metres; set "
                          "capture.scale=<metres per unit> or capture.camera_height=<metres the "
                          "cameras were held above the floor>")
    area = _union_area(points[mask], u, s)
    if area < min_floor_area:
        raise InputError(f"{where}: no floor found: the lowest up-facing surface covers "
                         f"{area:.2f} m^2 < capture.min_floor_area={min_floor_area}; the capture "
                         "must see some floor (or lower min_floor_area)")
    e1, e2 = _basis(u)
    strength = 0.0
    phi = 0.0
    if yaw == "manhattan":
        phi, strength = manhattan_yaw(normals, weights, u, e1, e2)
        if strength < min_manhattan:
            phi = 0.0
    elif yaw != "keep":
        raise ConfigError(f"capture.yaw={yaw!r}; use 'manhattan' or 'keep'")
    c, sn = np.cos(np.radians(phi)), np.sin(np.radians(phi))
    x = c * e1 + sn * e2
    R = np.stack([x, np.cross(u, x), u])  # rows: world axes in capture coordinates
    T = np.eye(4)
    T[:3, :3] = s * R
    T[2, 3] = -s * floor_h
    cam_height = float(np.median(cam_centres @ u) - floor_h) * s if len(cam_centres) else None
    return Alignment(T, s, u, floor_h, phi, source, scale_source, area, strength, cam_height)


def depth_samples(frames, stride: int = 4, max_frames: int = 60):
    """Oriented surface samples from depth frames: points (world of the poses), normals facing the
    camera, weights = the surface area each sample stands for."""
    if not frames:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    pick = np.unique(np.linspace(0, len(frames) - 1, min(max_frames, len(frames))).astype(int))
    pts, nrm, wts = [], [], []
    for i in pick:
        f = frames[i]
        d = np.asarray(f.depth, np.float64)
        K = f.camera.K
        h, w = d.shape
        v, u = np.mgrid[0:h, 0:w].astype(np.float64)
        X = np.stack([(u - K[0, 2]) / K[0, 0] * d, (v - K[1, 2]) / K[1, 1] * d, d], axis=-1)
        k = stride
        c = X[k:-k:k, k:-k:k]
        dx = X[k:-k:k, 2 * k::k][:, : c.shape[1]] - X[k:-k:k, : -2 * k:k][:, : c.shape[1]]
        dy = X[2 * k::k, k:-k:k][: c.shape[0]] - X[: -2 * k:k, k:-k:k][: c.shape[0]]
        zc = c[..., 2]
        dd = [d[k:-k:k, 2 * k::k][:, : c.shape[1]], d[k:-k:k, : -2 * k:k][:, : c.shape[1]],
              d[2 * k::k, k:-k:k][: c.shape[0]], d[: -2 * k:k, k:-k:k][: c.shape[0]]]
        ok = (zc > 0) & np.all([x > 0 for x in dd], axis=0) & \
            np.all([np.abs(x - zc) < 0.05 * zc * k for x in dd], axis=0)
        n = np.cross(dx, dy)
        ln = np.linalg.norm(n, axis=-1)
        ok &= ln > 0
        n = n / np.where(ln > 0, ln, 1)[..., None]
        ray = c / np.maximum(np.linalg.norm(c, axis=-1), 1e-12)[..., None]
        cosang = np.sum(n * ray, axis=-1)
        n = np.where((cosang > 0)[..., None], -n, n)  # face the camera
        cosang = np.abs(cosang)
        ok &= cosang > 0.1
        area = (zc * k) ** 2 / (K[0, 0] * K[1, 1] * np.maximum(cosang, 0.1))
        R, t = np.asarray(f.pose)[:3, :3], np.asarray(f.pose)[:3, 3]
        pts.append(c[ok] @ R.T + t)
        nrm.append(n[ok] @ R.T)
        wts.append(area[ok] / len(pick))
    return np.concatenate(pts), np.concatenate(nrm), np.concatenate(wts)


def mesh_samples(mesh, min_samples: int = 4000):
    """Points, unit normals (right-hand rule) and areas of a triangle mesh: face centroids, or
    for a mesh of few large faces, `min_samples` points spread by area (seeded: deterministic)."""
    v = np.asarray(mesh.vertices, np.float64)[np.asarray(mesh.faces)]
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    ln = np.linalg.norm(n, axis=1)
    ok = ln > 0
    v, n, area = v[ok], n[ok] / ln[ok, None], 0.5 * ln[ok]
    if len(v) >= min_samples:
        return v.mean(axis=1), n, area
    count = np.maximum(1, np.round(area / area.sum() * min_samples)).astype(int)
    face = np.repeat(np.arange(len(v)), count)
    r = np.random.default_rng(0).random((len(face), 2))
    flip = r.sum(axis=1) > 1
    r[flip] = 1 - r[flip]
    p = v[face, 0] + r[:, :1] * (v[face, 1] - v[face, 0]) + r[:, 1:] * (v[face, 2] - v[face, 0])
    return p, n[face], (area / count)[face]
