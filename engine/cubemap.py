"""The six 90-degree faces of a cube around a panorama's centre (OpenCV pinhole cameras): their
rotations, the remap from the panorama, and the stitch of per-face values back to equirect.
Shared by the `cubemap` depth plugin (plugins/panodepth/cubemap.py) and the cube-face labeller
(plugins/panosemantics/hf_segmentation.py).
"""

from __future__ import annotations

import cv2
import numpy as np

from engine import geometry

# optical axis of each face in the panorama frame (x at longitude 0, z up)
AXES = {"front": (1, 0, 0), "left": (0, 1, 0), "back": (-1, 0, 0), "right": (0, -1, 0),
        "up": (0, 0, 1), "down": (0, 0, -1)}


def face_rotations() -> dict[str, np.ndarray]:
    """camera-to-panorama rotation of each face (OpenCV axes, roll-free)."""
    return {name: geometry.look_at(np.zeros(3), np.array(axis, float))[:3, :3]
            for name, axis in AXES.items()}


def face_maps(rotation: np.ndarray, n: int, h: int, w: int):
    """(K, unit-z camera rays n x n x 3, remap maps x and y into a w x h panorama) of the
    90-degree face with camera-to-panorama `rotation`."""
    K = geometry.intrinsics_from_fov(n, n, np.pi / 2)
    u, v = geometry.pixel_grid(n, n)
    rays_cam = geometry.pixels_to_rays(K, np.stack([u, v], axis=-1))  # unit z
    uv = geometry.dir_to_equirect(rays_cam @ rotation.T, w, h).astype(np.float32)
    return K, rays_cam, np.mod(uv[..., 0], w), uv[..., 1]


def face_image(image: np.ndarray, mx: np.ndarray, my: np.ndarray) -> np.ndarray:
    """A face's RGB resampled (bilinear) from the panorama image."""
    out = cv2.remap(np.asarray(image, np.float32), mx, my, cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_REFLECT)
    return np.clip(out, 0, 1)


def stitch_nearest(faces: dict[str, np.ndarray], rotations: dict[str, np.ndarray], K: np.ndarray,
                   n: int, h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    """(h x w values, h x w cosines to the optical axis): every equirect ray takes the face its
    dominant axis points at and that face's pixel it hits (nearest: nothing blends across an
    edge)."""
    d = geometry.equirect_rays(w, h).reshape(-1, 3)
    first = next(iter(faces.values()))
    out = np.zeros(len(d), first.dtype)
    cosines = np.ones(len(d))
    axes = np.array([AXES[k] for k in faces], float)
    best = np.argmax(d @ axes.T, axis=1)
    for i, name in enumerate(faces):
        sel = best == i
        cam = d[sel] @ rotations[name]  # panorama -> camera (R^T d)
        px, cos = geometry.project(K, cam)
        col = np.clip(np.rint(px[:, 0]), 0, n - 1).astype(int)
        row = np.clip(np.rint(px[:, 1]), 0, n - 1).astype(int)
        out[sel] = faces[name][row, col]
        cosines[sel] = cos
    return out.reshape(h, w), cosines.reshape(h, w)
