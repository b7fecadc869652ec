"""File access shared by the loaders: every failure names the file, the field and what is wrong.

Hostile files are refused before they cost memory: an image whose header claims more than
`MAX_IMAGE_PIXELS` is not decoded, a .npy is memory-mapped (never unpickled) and its dtype and
shape checked before it is copied, and numbers read from a file must be finite (`number`,
`matrix`, `rigid_pose`, `camera_matrix`).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import warnings
from numbers import Real

import numpy as np

from engine.errors import ConfigError, InputError
from engine.ranges import field_range

MAX_IMAGE_PIXELS = 16384 * 8192
"""Largest image a loader decodes: a 16K equirectangular panorama, the largest in common use (its
float32 RGB copy is 1.6 GB). A file whose header claims more is refused before decoding."""

NPY_MAGIC = b"\x93NUMPY"

ROTATION_TOLERANCE = 1e-3
"""Largest |R^T R - I| entry a pose's rotation (and |last row - [0, 0, 0, 1]|) may have: far above
the rounding of poses written with 6 decimals (1e-6); a scale off by more than 0.05 % exceeds it."""


def check_settings(config, what: str) -> None:
    """A loader's numeric settings against the ranges their fields declare (engine.ranges), for
    loaders built directly in Python; `doorway run` has checked them before any step."""
    for f in dataclasses.fields(config):
        interval, value = field_range(f), getattr(config, f.name)
        if interval is None or value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, Real) or not interval.contains(value):
            raise ConfigError(f"{what}.{f.name}={value!r} is out of range {interval}")


def require_dir(path: str, what: str) -> str:
    if not path:
        raise InputError(f"{what}: no path given; set path=<folder>")
    if not os.path.isdir(path):
        raise InputError(f"{what}: folder '{path}' does not exist")
    return path


def require_file(path: str, what: str) -> str:
    if not os.path.isfile(path):
        raise InputError(f"{what}: missing file '{path}'")
    return path


def read_json(path: str, what: str):
    require_file(path, what)
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise InputError(f"{what}: '{path}' is not valid JSON ({err})") from err


def relative_path(value, what: str) -> str:
    """A path field of a file (`what` names the file and field): it must be text."""
    if not isinstance(value, str) or not value:
        raise InputError(f"{what} = {value!r}: expected a file path (text)")
    return value


def number(value, what: str, *, low: float = -math.inf, low_open: bool = False,
           fix: str = "correct it in the file") -> float:
    """A finite real number from a file field (`what` names the file and field), >= `low`
    (> `low` with `low_open`); text, booleans and NaN/inf are refused."""
    ok = isinstance(value, Real) and not isinstance(value, bool) and math.isfinite(value)
    if ok and (value > low if low_open else value >= low):
        return float(value)
    need = "a finite number" + ("" if low == -math.inf else f" {'>' if low_open else '>='} {low:g}")
    raise InputError(f"{what} = {value!r}: expected {need}; {fix}")


def positive(value, what: str, fix: str = "correct it in the file") -> float:
    return number(value, what, low=0.0, low_open=True, fix=fix)


def count(value, what: str, fix: str = "correct it in the file") -> int:
    """A whole number >= 1 (a width, a height)."""
    if positive(value, what, fix) != int(value):
        raise InputError(f"{what} = {value!r}: expected a whole number; {fix}")
    return int(value)


def _header_pixels(path: str) -> tuple[str, int] | None:
    """('WxH = N pixels', N) from the image header without decoding it, or None where Pillow
    cannot parse the header (OpenCV then decides, under its own 2^30-pixel cap)."""
    from PIL import Image, UnidentifiedImageError

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Image.DecompressionBombWarning)
        try:
            with Image.open(path) as im:
                w, h = im.size
                return f"{w}x{h} = {w * h} pixels", w * h
        except Image.DecompressionBombError as err:  # Pillow's own cap, above ours by default
            claimed = re.search(r"\((\d+) pixels\)", str(err))
            if claimed:
                return f"{claimed.group(1)} pixels", int(claimed.group(1))
            return "more pixels than Pillow's cap", MAX_IMAGE_PIXELS + 1
        except (UnidentifiedImageError, OSError, SyntaxError, ValueError):
            return None


def _imread(path: str, flags: int, what: str, field: str) -> np.ndarray:
    import cv2

    size = _header_pixels(path)
    if size is not None and size[1] > MAX_IMAGE_PIXELS:
        raise InputError(f"{what}: {field} '{path}': its header claims {size[0]}, more than the "
                         f"{MAX_IMAGE_PIXELS} (16384x8192) a loader decodes; downscale the image "
                         "or replace the corrupt file")
    try:
        img = cv2.imread(path, flags)
    except cv2.error as err:  # OpenCV's size cap and codec assertions
        reason = str(err).strip().splitlines()[-1].split("error: ")[-1]
        raise InputError(f"{what}: {field} '{path}' is not a readable image ({reason})") from err
    if img is None:
        raise InputError(f"{what}: {field} '{path}' is not a readable image (corrupt, truncated "
                         "or of a format OpenCV cannot decode)")
    return img


def read_rgb(path: str, what: str, field: str = "image") -> np.ndarray:
    """HxWx3 float32 RGB in [0, 1] (8- or 16-bit files; alpha dropped, grey expanded).
    `what` names the file that refers to the image, `field` its entry there."""
    import cv2

    require_file(path, what)
    img = _imread(path, cv2.IMREAD_UNCHANGED, what, field)
    if img.dtype not in (np.uint8, np.uint16):
        raise InputError(f"{what}: {field} '{path}' holds {img.dtype} pixels; colour images must "
                         "be 8- or 16-bit (save it as PNG or JPEG)")
    channels = 1 if img.ndim == 2 else img.shape[2]
    if channels not in (1, 3, 4):
        raise InputError(f"{what}: {field} '{path}' has {channels} channels; expected grey, RGB "
                         "or RGBA")
    scale = 65535.0 if img.dtype == np.uint16 else 255.0
    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, axis=2)
    elif img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2RGB)
    else:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    return (img.astype(np.float32) / scale).astype(np.float32)


def _read_npy(path: str, what: str, field: str) -> np.ndarray:
    """A numeric HxW .npy as float32. Memory-mapped, so a header claiming more data than the file
    holds fails before any allocation; pickled (object) arrays are refused, never loaded."""
    with open(path, "rb") as fh:
        magic = fh.read(len(NPY_MAGIC))
    if magic != NPY_MAGIC:  # numpy would call it a pickle and suggest loading it unsafely
        raise InputError(f"{what}: {field} '{path}' is not a readable .npy file (no NUMPY "
                         "header); save depth with numpy.save as a float HxW array of metres")
    try:
        arr = np.load(path, mmap_mode="r", allow_pickle=False)
    except (ValueError, OSError, EOFError) as err:
        raise InputError(f"{what}: {field} '{path}' is not a readable .npy array (numpy: {err}); "
                         "save depth with numpy.save as a float HxW array of metres (object "
                         "arrays are never unpickled)") from err
    if not isinstance(arr, np.ndarray):  # an .npz archive
        arr.close()
        raise InputError(f"{what}: {field} '{path}' is an .npz archive; save one HxW array "
                         "with numpy.save")
    try:
        if arr.dtype.kind not in "iuf":
            raise InputError(f"{what}: {field} '{path}' holds {arr.dtype} values; depth must be "
                             "a float (or integer) HxW array of metres")
        if arr.ndim != 2:
            raise InputError(f"{what}: {field} '{path}' holds shape {arr.shape}, expected HxW "
                             "depth in metres")
        if arr.size > MAX_IMAGE_PIXELS:
            raise InputError(f"{what}: {field} '{path}' holds {arr.size} values, more than the "
                             f"{MAX_IMAGE_PIXELS} a loader reads")
        return np.array(arr, dtype=np.float32)
    finally:
        mm = getattr(arr, "_mmap", None)
        del arr
        if mm is not None:
            mm.close()


def read_depth(path: str, scale: float, what: str, field: str = "depth") -> np.ndarray:
    """HxW float32 metres: unsigned integer image x scale, or a .npy of metres; 0 (and NaN, inf,
    negative values) stays invalid. `scale` must already be validated (> 0, finite)."""
    import cv2

    require_file(path, what)
    if not (math.isfinite(scale) and scale > 0):
        raise InputError(f"{what}: depth scale {scale!r} for '{path}' must be a finite number > 0")
    if path.endswith(".npy"):
        d = _read_npy(path, what, field)
    else:
        raw = _imread(path, cv2.IMREAD_ANYDEPTH, what, field)
        if raw.ndim != 2:
            raise InputError(f"{what}: {field} '{path}' has {raw.shape[2]} channels; depth needs "
                             "one")
        if raw.dtype.kind != "u":
            raise InputError(f"{what}: {field} '{path}' holds {raw.dtype} pixels; depth images "
                             "are unsigned integers times the depth scale (float metres: .npy)")
        d = raw.astype(np.float32) * np.float32(scale)
    d[~np.isfinite(d) | (d < 0)] = 0.0
    return d


def write_rgb(path: str, image: np.ndarray) -> None:
    """Write a float RGB image in [0, 1] as an 8-bit PNG/JPEG (used by the fixtures)."""
    import cv2

    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    bgr = cv2.cvtColor((np.clip(image, 0, 1) * 255 + 0.5).astype(np.uint8), cv2.COLOR_RGB2BGR)
    if not cv2.imwrite(path, bgr):
        raise InputError(f"cannot write image '{path}'")


def write_depth_mm(path: str, depth_m: np.ndarray) -> None:
    import cv2

    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    mm = np.clip(np.round(np.asarray(depth_m) * 1000.0), 0, 65535).astype(np.uint16)
    if not cv2.imwrite(path, mm):
        raise InputError(f"cannot write depth '{path}'")


def matrix(value, shape: tuple[int, ...], what: str) -> np.ndarray:
    """A finite numeric matrix of `shape` from a file field (`what` names file and field)."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InputError(f"{what}: not a numeric matrix") from err
    if a.shape != shape:
        raise InputError(f"{what}: expected a finite {shape} matrix, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{what}: expected a finite {shape} matrix, got NaN/inf in "
                         f"{a.tolist()}")
    return a


def rigid_pose(value, what: str) -> np.ndarray:
    """A finite 4x4 rigid transform: last row 0 0 0 1, rotation orthonormal with det +1."""
    T = matrix(value, (4, 4), what)
    R = T[:3, :3]
    if np.abs(T[3] - [0, 0, 0, 1]).max() > ROTATION_TOLERANCE:
        raise InputError(f"{what}: last row is {T[3].tolist()}, a pose needs [0, 0, 0, 1]")
    err = np.abs(R.T @ R - np.eye(3)).max()
    if err > ROTATION_TOLERANCE or np.linalg.det(R) <= 0:
        raise InputError(f"{what}: the 3x3 block is not a rotation (|R^T R - I| = {err:.3g}, "
                         f"det = {np.linalg.det(R):.3g}); poses must be rigid, unscaled "
                         "camera-to-world transforms")
    return T


def camera_matrix(value, what: str) -> np.ndarray:
    """A finite pinhole K: [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0."""
    K = matrix(value, (3, 3), what)
    if K[1, 0] != 0 or np.any(K[2] != [0, 0, 1]) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise InputError(f"{what}: {K.tolist()} is not a pinhole K [[fx, s, cx], [0, fy, cy], "
                         "[0, 0, 1]] with fx, fy > 0")
    return K
