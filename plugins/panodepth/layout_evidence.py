"""Image evidence for a panorama's room layout (the `layout` plugin, plugins/panodepth/layout.py).

Everything here reads the photograph alone; the camera's height above the floor and gravity
come from the pose. Three things are measured:

1. **Boundary evidence** per row and column: how strongly the image changes between two
   vertically neighbouring pixels (colour difference in CIE Lab after a Gaussian blur that is
   wider along longitude than along latitude, so texture averages out and long, near-horizontal
   boundaries stay), normalised by a high percentile of the hemisphere and clipped at 1 so that
   one very strong edge (a window frame, a shadow) cannot outvote the rest. The floor-wall
   boundary lies in the lower hemisphere, the ceiling-wall boundary in the upper one.
2. **Manhattan yaw** (`manhattan_yaw`): line segments (OpenCV's LSD) are lifted to great circles;
   a segment whose plane is neither horizontal nor vertical is the image of a horizontal world
   line with direction n x z (n its plane's normal). The length-weighted circular mean of four
   times those directions is the yaw of the room's axes, modulo 90 degrees (the vanishing-point
   step of PanoContext / LayoutNet's pre-processing, with gravity known).
3. **Evidence along distance** (`distance_evidence`): a vertical wall at horizontal distance D
   meets the floor at latitude -atan(h / D) and the ceiling at atan(rho h / D), where h is the
   camera height and rho = (ceiling height - h) / h; both are sampled on a log-spaced grid of D
   per column.
"""

from __future__ import annotations

import cv2
import numpy as np

SEGMENT_MIN_TILT = np.deg2rad(8.0)  # a segment's plane must be this far from horizontal and vertical


def lab_image(image: np.ndarray, width: int) -> np.ndarray:
    """float32 CIE Lab of the RGB panorama resized to width x width / 2 (area when shrinking)."""
    img = np.clip(np.asarray(image, np.float32), 0.0, 1.0)
    h, w = img.shape[:2]
    if w != width:
        interp = cv2.INTER_AREA if w > width else cv2.INTER_LINEAR
        img = cv2.resize(img, (width, width // 2), interpolation=interp)
    return cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2Lab)


def _blur_wrapped(img: np.ndarray, sx: float, sy: float) -> np.ndarray:
    """Gaussian blur, wrapping in longitude (sigmas in pixels)."""
    w = img.shape[1]
    pad = int(np.ceil(3 * sx)) + 1
    padded = np.concatenate([img[:, -pad:], img, img[:, :pad]], axis=1)
    return cv2.GaussianBlur(padded, (0, 0), sigmaX=sx, sigmaY=max(sy, 1e-3),
                            borderType=cv2.BORDER_REPLICATE)[:, pad:pad + w]


def boundary_evidence(lab: np.ndarray, sigma_lon_deg: float = 0.6,
                      sigma_lat_deg: float = 0.2, step_deg: float = 0.0,
                      percentile: float = 98.0) -> np.ndarray:
    """(H-1) x W evidence in [0, 1] of a boundary between rows v and v + 1, normalised per
    hemisphere by its `percentile` and clipped at 1. The colour change between the two rows
    after the blur; with `step_deg` > 0, times the change between the mean colours of the
    `step_deg` tall bands above and below (geometric mean): a material boundary changes the
    colour at both scales, a row of a wall's or floor's texture pattern only at the fine one."""
    h, w = lab.shape[:2]
    px_per_deg = w / 360.0
    sx = max(0.3, sigma_lon_deg * px_per_deg)
    blurred = _blur_wrapped(lab, sx, sigma_lat_deg * px_per_deg)
    diff = np.diff(blurred, axis=0)
    grad = np.sqrt((diff ** 2).sum(axis=2))
    if step_deg > 0:
        k = max(1, int(round(step_deg * px_per_deg)))
        csum = np.concatenate([np.zeros((1, w, 3), np.float64),
                               np.cumsum(_blur_wrapped(lab, sx, 0.0), axis=0, dtype=np.float64)])
        v = np.arange(h - 1)  # boundary between rows v and v + 1
        a0, b1 = np.maximum(v + 1 - k, 0), np.minimum(v + 1 + k, h)
        above = (csum[v + 1] - csum[a0]) / (v + 1 - a0)[:, None, None]
        below = (csum[b1] - csum[v + 1]) / (b1 - v - 1)[:, None, None]
        step = np.sqrt(((above - below) ** 2).sum(axis=2)).astype(np.float32)
        grad = np.sqrt(_normalise(grad, percentile) * _normalise(step, percentile))
    return _normalise(grad, percentile)


def _normalise(grad: np.ndarray, percentile: float) -> np.ndarray:
    """Each hemisphere divided by its `percentile`, clipped to [0, 1]."""
    out = np.zeros_like(grad)
    half = (grad.shape[0]) // 2
    for part in (slice(0, half), slice(half, grad.shape[0])):
        g = grad[part]
        scale = float(np.percentile(g, percentile)) if g.size else 0.0
        out[part] = np.clip(g / max(scale, 1e-6), 0.0, 1.0)
    return out


def surface_support(lab: np.ndarray, pole: float, band_deg: float, sigma_floor: float,
                    lightness_weight: float, floor: bool = True) -> np.ndarray:
    """(H-1) x W: for a boundary between rows v and v + 1, the fraction of the pixels between it
    and the band next to the pole (`band_deg` wide, ending `pole` radians from the horizon) that
    look like that band (the floor below, the ceiling above): the floor runs from the camera's
    feet to a wall's foot, so a boundary read through a window or at the top of a piece of
    furniture has something else in between. Likeness is a Gaussian of the Lab distance to the
    band's median colour (lightness down-weighted: sunlight and shade on one floor), its width
    the band's spread, at least `sigma_floor`."""
    from engine.geometry import equirect_to_lonlat

    h, w = lab.shape[:2]
    lat = equirect_to_lonlat(0, np.arange(h), 1, h)[1]
    edge_lo = pole - np.deg2rad(band_deg)
    band = (lat <= -edge_lo) & (lat > -pole) if floor else (lat >= edge_lo) & (lat < pole)
    wts = np.array([lightness_weight, 1.0, 1.0], np.float32)
    px = lab[band].reshape(-1, 3) * wts
    med = np.median(px, axis=0)
    spread = np.median(np.sqrt(((px - med) ** 2).sum(axis=1)))
    sigma = max(float(sigma_floor), 1.5 * float(spread))
    d2 = (((lab * wts) - med) ** 2).sum(axis=2)
    like = np.exp(-0.5 * d2 / sigma ** 2)
    like = np.where(np.abs(lat)[:, None] < pole, like, 0.0)
    csum = np.concatenate([np.zeros((1, w)), np.cumsum(like, axis=0)])
    v = np.arange(h - 1)
    if floor:
        stop = int(np.flatnonzero(band)[-1]) + 1 if band.any() else h  # rows v+1 .. stop-1
        start = np.minimum(v + 1, stop)
        n = np.maximum(stop - start, 1)
        out = (csum[stop][None, :] - csum[start]) / n[:, None]
        return np.where((stop - start)[:, None] > 0, out, 1.0)
    first = int(np.flatnonzero(band)[0]) if band.any() else 0  # rows first .. v
    end = np.maximum(v + 1, first)
    n = np.maximum(end - first, 1)
    out = (csum[end] - csum[first][None, :]) / n[:, None]
    return np.where((end - first)[:, None] > 0, out, 1.0)


def edge_latitudes(height: int) -> np.ndarray:
    """Latitude of the boundary between rows v and v + 1, v = 0 .. height - 2."""
    return np.pi / 2 - (np.arange(height - 1) + 1.0) / height * np.pi


def sample_rows(evidence: np.ndarray, lat: np.ndarray, pole: float = np.pi / 2) -> np.ndarray:
    """Evidence at latitudes `lat` (M x W, radians) per column by linear interpolation between
    boundary rows; 0 outside the usable band (NADIR_CUT .. ZENITH_CUT)."""
    n, w = evidence.shape
    h = n + 1
    pos = (np.pi / 2 - lat) / np.pi * h - 1.0  # fractional boundary index
    ok = (np.abs(lat) < pole) & (pos >= 0) & (pos <= n - 1)
    p = np.clip(pos, 0, n - 1)
    i0 = np.floor(p).astype(int)
    i1 = np.minimum(i0 + 1, n - 1)
    t = p - i0
    cols = np.broadcast_to(np.arange(w), lat.shape)
    val = evidence[i0, cols] * (1 - t) + evidence[i1, cols] * t
    return np.where(ok, val, 0.0)


def distance_grid(d_min: float, d_max: float, step: float) -> np.ndarray:
    """Log-spaced horizontal distances d_min .. d_max, consecutive ones a factor (1 + step) apart."""
    n = int(np.ceil(np.log(d_max / d_min) / np.log1p(step))) + 1
    return d_min * (1.0 + step) ** np.arange(n)


def column_average(evidence: np.ndarray, columns: int) -> np.ndarray:
    """Evidence averaged down to `columns` columns: each the mean of the image columns it covers
    (a whole number of them when `columns` divides the width; area-weighted otherwise)."""
    n, w = evidence.shape
    if columns == w:
        return evidence
    if w % columns:
        return cv2.resize(evidence, (columns, n), interpolation=cv2.INTER_AREA)
    return evidence.reshape(n, columns, w // columns).mean(axis=2)


def distance_evidence(floor_ev: np.ndarray, ceil_ev: np.ndarray, distances: np.ndarray,
                      camera_height: float, rho: float | None,
                      pole: float = np.pi / 2) -> np.ndarray:
    """M x W evidence of a vertical wall at each distance of `distances` per column: the floor
    boundary's evidence at -atan(h / D) plus, with `rho`, the ceiling boundary's at
    atan(rho h / D)."""
    d = distances[:, None] * np.ones((1, floor_ev.shape[1]))
    out = sample_rows(floor_ev, -np.arctan(camera_height / d), pole)
    if rho is not None and rho > 0:
        out = out + sample_rows(ceil_ev, np.arctan(rho * camera_height / d), pole)
    return out


def agreement(ev: np.ndarray, floor_d: np.ndarray, distances: np.ndarray, camera_height: float,
              ratios: np.ndarray, pole: float) -> np.ndarray:
    """Per ceiling ratio, the sum over columns of the best (over distance) floor plus ceiling
    evidence: how well the two boundaries agree under that ratio (walls are vertical)."""
    d = distances[:, None] * np.ones((1, ev.shape[1]))
    return np.array([(floor_d + sample_rows(ev, np.arctan(r * camera_height / d), pole))
                     .max(axis=0).sum() for r in ratios])


def manhattan_yaw(lab: np.ndarray, min_length_deg: float = 1.5) -> tuple[float | None, float]:
    """(yaw of the room's horizontal axes in the panorama frame, radians in [0, pi/2), or None
    when no line supports one; the concentration of the votes in [0, 1])."""
    from engine.geometry import equirect_to_lonlat, lonlat_to_dir

    h, w = lab.shape[:2]
    gray = np.clip(lab[..., 0] * (255.0 / 100.0), 0, 255).astype(np.uint8)
    lsd = cv2.createLineSegmentDetector()
    lines = lsd.detect(gray)[0]
    if lines is None:
        return None, 0.0
    seg = lines.reshape(-1, 4).astype(np.float64)
    lon1, lat1 = equirect_to_lonlat(seg[:, 0] - 0.5, seg[:, 1] - 0.5, w, h)
    lon2, lat2 = equirect_to_lonlat(seg[:, 2] - 0.5, seg[:, 3] - 0.5, w, h)
    r1, r2 = lonlat_to_dir(lon1, lat1), lonlat_to_dir(lon2, lat2)
    n = np.cross(r1, r2)
    length = np.linalg.norm(n, axis=1)  # sin of the segment's angular length
    keep = length > np.sin(np.deg2rad(min_length_deg))
    n = n[keep] / length[keep, None]
    length = np.arcsin(np.clip(length[keep], 0, 1))
    nz = np.abs(n[:, 2])
    tilt = np.sin(SEGMENT_MIN_TILT)
    horiz = (nz > tilt) & (np.sqrt(1 - nz ** 2) > tilt)
    if not horiz.any():
        return None, 0.0
    d = np.cross(n[horiz], np.array([0.0, 0.0, 1.0]))
    ang = np.arctan2(d[:, 1], d[:, 0])
    wgt = length[horiz]
    z = np.sum(wgt * np.exp(4j * ang)) / np.sum(wgt)
    return float((np.angle(z) / 4.0) % (np.pi / 2)), float(abs(z))
