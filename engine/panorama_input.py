"""How the project's panorama networks (`net` depth, `net` semantics) read a panorama: the checked
HxWx3 RGB image and its resize to the network's working size. numpy and OpenCV only, so a plugin
imports it before it knows whether torch is installed."""

from __future__ import annotations

import cv2
import numpy as np

from engine import geometry
from engine.artifacts import Panorama
from engine.errors import InputError


def panorama_image(panorama: Panorama) -> np.ndarray:
    """The panorama's HxWx3 RGB image, checked (one InputError line naming the panorama)."""
    name = panorama.name or "panorama"
    image = np.asarray(panorama.image)
    if image.ndim != 3 or image.shape[2] != 3:
        raise InputError(f"{name}: expected an HxWx3 RGB image, got shape {image.shape}")
    geometry.check_equirect_shape(*image.shape[:2], name)
    return image


def working_image(image: np.ndarray, width: int) -> np.ndarray:
    """float32 RGB resized to width x width/2 (area averaging when shrinking)."""
    image = np.clip(np.asarray(image, np.float32), 0.0, 1.0)
    h, w = image.shape[:2]
    if (w, h) == (width, width // 2):
        return np.ascontiguousarray(image)
    interp = cv2.INTER_AREA if w > width else cv2.INTER_LINEAR
    return cv2.resize(image, (width, width // 2), interpolation=interp)
