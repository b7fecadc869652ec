"""Room layouts predicted by another model, read from HorizonNet-format JSON files (one per
panorama), as per-pixel range: a user who ran a GPU layout model elsewhere plugs its output in.

File format (HorizonNet as zillow/salve ships its ZInD predictions; docs/panofloor.md):

    {"predictions": {"image_width": 1024, "image_height": 512,
      "room_shape": {"corners_in_uv": [[u, v], ...],                 # u, v in [0, 1]
                     "raw_predictions": {"floor_boundary": [row per column, ...]}},
      "wall_features": {"door": [[u_start, u_end], ...], "window": [...], "opening": [...]}}}

`floor_boundary` is the floor-wall boundary row of every column of the model's image (pixels of
its `image_height` rows); `corners_in_uv` are the room's corners, a ceiling point (v < 0.5) and a
floor point (v > 0.5) per corner. Either may be missing. Pixel centres follow the panorama's
equirect convention (column c at longitude (c + 0.5) / W * 2 pi - pi, row r at latitude
pi / 2 - (r + 0.5) / H * pi), which HorizonNet's own coordinate helpers use too.

Matching: the file `<name>.json` in `path` belongs to the panorama named `<name>`; a panorama
name with ZInD's `complete_room_<n>_` parts (Doorway's zind loader names panoramas
floor_complete_partial_pano, ZInD's image files and the predictions omit the complete room)
matches without them.

Geometry: with the camera `h` metres above the floor (pose z - `floor_z`), the floor boundary at
latitude lat < 0 puts the wall of that column at horizontal distance D = h / tan(-lat) along
its longitude; from corners, D is where the column's ray meets the polygon of the floor corners.
The ceiling height comes from the ceiling corners (their latitude at the corner's D; median over
corners), else `ceiling_height`. Each pixel's range is then the floor plane below the boundary,
the vertical wall at D up to the ceiling, the ceiling plane above it.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass, field

import numpy as np

from engine import geometry
from engine.artifacts import Panorama
from engine.errors import InputError
from engine.stages import PanoramaDepthEstimator
from plugins.panodepth import LayoutJsonConfig

WALL_FEATURES = ("door", "window", "opening")
_COMPLETE_ROOM = re.compile(r"complete_room_[^_]+_")


@dataclass
class LayoutPrediction:
    """One panorama's layout prediction (the model's own pixel grid)."""

    source: str
    width: int
    height: int
    floor_boundary: np.ndarray | None = None  # width rows (pixels), or None
    corners_uv: np.ndarray | None = None  # Kx2 in [0, 1], or None
    spans: dict[str, list[tuple[float, float]]] = field(default_factory=dict)  # u in [0, 1]


def _number_list(value, where: str) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InputError(f"{where}: not a list of numbers") from err
    if not np.isfinite(a).all():
        raise InputError(f"{where}: holds NaN or infinite values")
    return a


def read_prediction(path: str) -> LayoutPrediction:
    """The prediction in one HorizonNet-format JSON file (one clear InputError if malformed)."""
    try:
        with open(path) as f:
            doc = json.load(f)
    except OSError as err:
        raise InputError(f"layout_json: cannot read '{path}' ({err.strerror or err})") from err
    except ValueError as err:
        raise InputError(f"layout_json: '{path}' is not JSON ({err})") from err
    pred = doc.get("predictions") if isinstance(doc, dict) else None
    if not isinstance(pred, dict):
        raise InputError(f"layout_json: '{path}' lacks the 'predictions' object of HorizonNet's format")
    try:
        width, height = int(pred["image_width"]), int(pred["image_height"])
    except (KeyError, TypeError, ValueError) as err:
        raise InputError(f"layout_json: '{path}' predictions need image_width and image_height "
                         f"(integers), got {pred.get('image_width')!r} x {pred.get('image_height')!r}") from err
    if width < 4 or height < 2:
        raise InputError(f"layout_json: '{path}' image size {width}x{height} is too small")
    shape = pred.get("room_shape") or {}
    boundary = (shape.get("raw_predictions") or {}).get("floor_boundary")
    if boundary is not None:
        boundary = _number_list(boundary, f"{path} room_shape.raw_predictions.floor_boundary")
        if boundary.ndim != 1 or len(boundary) < 4:
            raise InputError(f"layout_json: '{path}' floor_boundary must be a list of rows, one per "
                             f"column, got shape {boundary.shape}")
    corners = shape.get("corners_in_uv")
    if corners is not None and len(corners):
        corners = _number_list(corners, f"{path} room_shape.corners_in_uv")
        if corners.ndim != 2 or corners.shape[1] != 2:
            raise InputError(f"layout_json: '{path}' corners_in_uv must be [u, v] pairs, got shape "
                             f"{corners.shape}")
    else:
        corners = None
    if boundary is None and corners is None:
        raise InputError(f"layout_json: '{path}' has neither room_shape.raw_predictions.floor_boundary "
                         "nor room_shape.corners_in_uv")
    spans: dict[str, list[tuple[float, float]]] = {}
    features = pred.get("wall_features") or {}
    for kind in WALL_FEATURES:
        items = features.get(kind) or []
        a = _number_list(items, f"{path} wall_features.{kind}") if len(items) else np.zeros((0, 2))
        if a.ndim != 2 or a.shape[1] != 2:
            raise InputError(f"layout_json: '{path}' wall_features.{kind} must be [u_start, u_end] "
                             f"pairs, got shape {a.shape}")
        spans[kind] = [(float(s), float(e)) for s, e in a]
    return LayoutPrediction(path, width, height, boundary, corners, spans)


def match_key(name: str) -> str:
    return _COMPLETE_ROOM.sub("", name)


def prediction_path(folder: str, name: str) -> str:
    """The prediction file of the panorama named `name` in `folder` (see the module docstring)."""
    if not folder:
        raise InputError("layout_json: `path` is empty; set it to the folder of per-panorama "
                         "prediction files (<panorama name>.json)")
    if not os.path.isdir(folder):
        raise InputError(f"layout_json: prediction folder '{folder}' does not exist; set `path` to "
                         "the folder holding <panorama name>.json files")
    for candidate in dict.fromkeys([name, match_key(name)]):
        p = os.path.join(folder, f"{candidate}.json")
        if os.path.isfile(p):
            return p
    raise InputError(f"layout_json: no prediction for panorama '{name}' in '{folder}' (looked for "
                     f"{name}.json" + (f" and {match_key(name)}.json" if match_key(name) != name else "") + ")")


def camera_height(panorama: Panorama, floor_z: float, where: str) -> float:
    h = float(np.asarray(panorama.pose, float)[2, 3]) - float(floor_z)
    if not h > 0:
        raise InputError(f"{where}: panorama '{panorama.name}' is {h:.3f} m above the floor "
                         f"(pose z - floor_z); the layout needs the camera above the floor")
    return h


def column_longitudes(width: int) -> np.ndarray:
    return (np.arange(width) + 0.5) / width * 2 * np.pi - np.pi


def row_latitude(rows, height: int) -> np.ndarray:
    return np.pi / 2 - (np.asarray(rows, float) + 0.5) / height * np.pi


def _wrap_interp(lon_out: np.ndarray, lon_in: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Linear interpolation over longitude, wrapping at +-pi."""
    lon = np.concatenate([lon_in[-1:] - 2 * np.pi, lon_in, lon_in[:1] + 2 * np.pi])
    val = np.concatenate([values[-1:], values, values[:1]])
    return np.interp(lon_out, lon, val)


def floor_corners(pred: LayoutPrediction) -> np.ndarray | None:
    """(lon, lat) of the floor corners (v > 0.5), in u order; None without three of them."""
    if pred.corners_uv is None:
        return None
    uv = pred.corners_uv[pred.corners_uv[:, 1] > 0.5]
    if len(uv) < 3:
        return None
    uv = uv[np.argsort(uv[:, 0], kind="stable")]
    return np.column_stack([uv[:, 0] * 2 * np.pi - np.pi, np.pi / 2 - uv[:, 1] * np.pi])


def wall_distances(pred: LayoutPrediction, h: float, width: int, boundary: str = "auto",
                   max_distance: float = 20.0) -> np.ndarray:
    """Horizontal distance (metres) from the camera to the wall along every column of a
    `width`-wide panorama. `boundary`: floor_boundary | corners | auto (the boundary when the
    file has one)."""
    use = boundary
    if use == "auto":
        use = "floor_boundary" if pred.floor_boundary is not None else "corners"
    if use == "floor_boundary":
        if pred.floor_boundary is None:
            raise InputError(f"layout_json: '{pred.source}' has no floor_boundary (boundary=floor_boundary); "
                             "use boundary=corners or auto")
        rows = pred.floor_boundary
        lat = row_latitude(rows, pred.height)
        with np.errstate(divide="ignore"):
            d = np.where(lat < 0, h / np.tan(np.maximum(-lat, 1e-6)), max_distance)
        d = np.minimum(d, max_distance)
        return _wrap_interp(column_longitudes(width), column_longitudes(len(rows)), d)
    if use != "corners":
        raise InputError(f"layout_json: boundary={boundary!r}; use floor_boundary, corners or auto")
    corners = floor_corners(pred)
    if corners is None:
        raise InputError(f"layout_json: '{pred.source}' has fewer than three floor corners "
                         "(corners_in_uv with v > 0.5)")
    lon_c, lat_c = corners[:, 0], corners[:, 1]
    dist = h / np.tan(np.maximum(-lat_c, 1e-6))
    poly = np.column_stack([dist * np.cos(lon_c), dist * np.sin(lon_c)])
    return np.minimum(ray_polygon_distance(poly, column_longitudes(width)), max_distance)


def ray_polygon_distance(poly: np.ndarray, lon: np.ndarray) -> np.ndarray:
    """Nearest positive distance along each ray from the origin (longitude `lon`) to the closed
    polygon's edges; inf where a ray meets none."""
    d = np.stack([np.cos(lon), np.sin(lon)], axis=1)  # R x 2
    a, b = poly, np.roll(poly, -1, axis=0)  # E x 2
    e = b - a
    # origin + t d = a + s e  ->  t d - s e = a
    den = d[:, None, 0] * (-e[None, :, 1]) - d[:, None, 1] * (-e[None, :, 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (a[None, :, 0] * (-e[None, :, 1]) - a[None, :, 1] * (-e[None, :, 0])) / den
        s = (d[:, None, 0] * a[None, :, 1] - d[:, None, 1] * a[None, :, 0]) / den
    ok = (np.abs(den) > 1e-12) & (t > 1e-9) & (s >= -1e-9) & (s <= 1 + 1e-9)
    return np.where(ok, t, np.inf).min(axis=1)


def ceiling_above_camera(pred: LayoutPrediction, h: float, fallback: float) -> float:
    """Metres from the camera up to the ceiling: from the ceiling corners (a ceiling point and a
    floor point at one u; median over the corners), else `fallback`."""
    if pred.corners_uv is not None:
        uv = pred.corners_uv
        ceil, floor = uv[uv[:, 1] < 0.5], uv[uv[:, 1] > 0.5]
        values = []
        for u, v in ceil:
            if not len(floor):
                break
            k = int(np.argmin(np.abs((floor[:, 0] - u + 0.5) % 1.0 - 0.5)))
            if abs((floor[k, 0] - u + 0.5) % 1.0 - 0.5) > 0.01:
                continue
            lat_f, lat_c = np.pi / 2 - floor[k, 1] * np.pi, np.pi / 2 - v * np.pi
            values.append(h / np.tan(max(-lat_f, 1e-6)) * np.tan(lat_c))
        if values:
            return float(max(np.median(values), 0.1))
    return float(fallback)


def layout_range(distances: np.ndarray, h: float, above: float, height: int) -> np.ndarray:
    """HxW range: floor below each column's wall foot, the wall at its distance, the ceiling
    above the wall's top."""
    lat = row_latitude(np.arange(height), height)[:, None]
    d = np.asarray(distances, float)[None, :]
    foot, top = -np.arctan2(h, d), np.arctan2(above, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        floor = h / np.sin(np.maximum(-lat, 1e-9))
        ceiling = above / np.sin(np.maximum(lat, 1e-9))
        wall = d / np.cos(lat)
    out = np.where(lat < foot, floor, np.where(lat > top, ceiling, wall))
    return np.where(np.isfinite(out), out, 0.0).astype(np.float32)


class LayoutJsonDepth(PanoramaDepthEstimator):
    """See plugins.panodepth.LayoutJsonConfig."""

    Config = LayoutJsonConfig

    def estimate(self, panorama: Panorama) -> np.ndarray:
        c = self.config
        h, w = panorama.image.shape[:2]
        geometry.check_equirect_shape(h, w, panorama.name or "panorama")
        pred = read_prediction(prediction_path(c.path, panorama.name))
        cam = camera_height(panorama, c.floor_z, "pano_depth/layout_json")
        dist = wall_distances(pred, cam, w, c.boundary, c.max_distance)
        above = ceiling_above_camera(pred, cam, max(c.ceiling_height - cam, 0.1))
        return layout_range(dist, cam, above, h)
