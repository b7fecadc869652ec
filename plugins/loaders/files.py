"""File access shared by the loaders: every failure names the file and what is wrong with it."""

from __future__ import annotations

import json
import os

import numpy as np

from engine.errors import InputError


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


def read_rgb(path: str, what: str) -> np.ndarray:
    """HxWx3 float32 RGB in [0, 1] (8- or 16-bit files; alpha dropped, grey expanded)."""
    import cv2

    require_file(path, what)
    img = cv2.imread(path, cv2.IMREAD_UNCHANGED)
    if img is None:
        raise InputError(f"{what}: '{path}' is not a readable image")
    scale = 65535.0 if img.dtype == np.uint16 else 255.0
    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, axis=2)
    elif img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2RGB)
    else:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    return (img.astype(np.float32) / scale).astype(np.float32)


def read_depth(path: str, scale: float, what: str) -> np.ndarray:
    """HxW float32 metres: integer PNG x scale, or a .npy of metres; 0 stays invalid."""
    import cv2

    require_file(path, what)
    if path.endswith(".npy"):
        d = np.load(path, allow_pickle=False).astype(np.float32)
    else:
        raw = cv2.imread(path, cv2.IMREAD_ANYDEPTH)
        if raw is None:
            raise InputError(f"{what}: '{path}' is not a readable depth image")
        if raw.ndim != 2:
            raise InputError(f"{what}: '{path}' has {raw.shape[2]} channels; depth needs one")
        d = raw.astype(np.float32) * np.float32(scale)
    if d.ndim != 2:
        raise InputError(f"{what}: '{path}' holds shape {d.shape}, expected HxW depth")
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
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InputError(f"{what}: not a numeric matrix") from err
    if a.shape != shape or not np.all(np.isfinite(a)):
        raise InputError(f"{what}: expected a finite {shape} matrix, got shape {a.shape}")
    return a
