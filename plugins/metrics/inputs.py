"""Turning what metrics receive (arrays, Frames, Panoramas, pose lists, tracks) into arrays."""

from __future__ import annotations

import numpy as np

from engine.artifacts import CameraPath, Frame, Panorama, PoseTrack
from engine.errors import InputError


def image_of(x, what: str) -> np.ndarray:
    if isinstance(x, (Frame, Panorama)):
        x = x.image
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 2:
        a = a[..., None]
    if a.ndim != 3:
        raise InputError(f"{what}: expected an HxW or HxWxC image, got shape {a.shape}")
    return a


def depth_of(x, what: str) -> np.ndarray:
    if isinstance(x, (Frame, Panorama)):
        if x.depth is None:
            raise InputError(f"{what}: the {type(x).__name__} '{x.name}' has no depth")
        x = x.depth
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 2:
        raise InputError(f"{what}: expected an HxW depth map, got shape {a.shape}")
    return a


def mask_of(mask, shape, what: str) -> np.ndarray:
    """Pixels to evaluate (True = counted); None = all pixels."""
    if mask is None:
        return np.ones(shape, dtype=bool)
    m = np.asarray(mask)
    if m.ndim == 3:
        m = m[..., 0]
    if m.shape != tuple(shape):
        raise InputError(f"{what}: mask shape {m.shape} differs from the image shape {shape}")
    return m.astype(bool)


def same_shape(a: np.ndarray, b: np.ndarray, what: str) -> None:
    if a.shape != b.shape:
        raise InputError(f"{what}: prediction {a.shape} and reference {b.shape} differ in shape")


def poses_of(x, what: str) -> tuple[list[np.ndarray], np.ndarray]:
    """(poses, registered flags) from a PoseTrack, CameraPath, list of 4x4 or Nx4x4 array."""
    if isinstance(x, PoseTrack):
        poses, reg = list(x.poses), np.asarray(x.registered, dtype=bool)
    elif isinstance(x, CameraPath):
        poses = list(x.poses)
        reg = np.ones(len(poses), dtype=bool)
    else:
        arr = np.asarray(x, dtype=np.float64)
        if arr.shape == (4, 4):
            arr = arr[None]
        if arr.ndim != 3 or arr.shape[1:] != (4, 4):
            raise InputError(f"{what}: expected 4x4 T_world_cam poses, got shape {arr.shape}")
        poses, reg = list(arr), np.ones(len(arr), dtype=bool)
    poses = [np.asarray(p, dtype=np.float64) for p in poses]
    if len(reg) != len(poses):
        raise InputError(f"{what}: {len(poses)} poses but {len(reg)} registered flags")
    for i, p in enumerate(poses):
        if p.shape != (4, 4) or (reg[i] and not np.all(np.isfinite(p))):
            raise InputError(f"{what}: pose {i} is not a finite 4x4 matrix")
    return poses, reg
