"""The `cubemap` panoramic depth: a pinhole depth plugin on the six faces of a cube.

Each face is a 90-degree OpenCV pinhole view at the panorama's centre (image resampled from the
panorama, ground-truth z-depth too when the panorama has range, for oracle-style plugins). The
face z-depths are stitched back: every equirect ray takes the face its dominant axis points at,
the face pixel it hits (nearest, so depth edges are not blended across), and range = z / cos, the
cosine between the ray and the face's optical axis (the face geometry: engine/cubemap.py).
"""

from __future__ import annotations

import cv2
import numpy as np

from engine import geometry
from engine.artifacts import Frame, Panorama, PinholeCamera
from engine.cubemap import face_image, face_maps, face_rotations, stitch_nearest
from engine.errors import ConfigError, InputError
from engine.registry import registry
from engine.stages import DepthEstimator, PanoramaDepthEstimator
from plugins.panodepth import CubemapConfig

class CubemapPanoramaDepth(PanoramaDepthEstimator):
    Config = CubemapConfig

    def __init__(self, config=None, **fields):
        super().__init__(config, **fields)
        try:
            self.inner: DepthEstimator = registry().build("depth", self.config.depth,
                                                          self.config.depth_settings)
        except ConfigError as err:  # unknown name or bad settings: say where they came from
            raise ConfigError(f"pano_depth/cubemap: depth={self.config.depth!r}: {err}") from err
        self.rotations = face_rotations()

    def estimate(self, panorama: Panorama) -> np.ndarray:
        h, w = panorama.image.shape[:2]
        geometry.check_equirect_shape(h, w, panorama.name or "panorama")
        n = int(self.config.face_size) or max(8, h // 2)
        faces = {}
        for name, R in self.rotations.items():
            K, rays_cam, mx, my = face_maps(R, n, h, w)
            depth = None
            if panorama.depth is not None:
                rng = cv2.remap(panorama.depth.astype(np.float32), mx, my, cv2.INTER_NEAREST,
                                borderMode=cv2.BORDER_REFLECT)
                depth = (rng / np.linalg.norm(rays_cam, axis=-1)).astype(np.float32)  # range -> z
            pose = geometry.compose(np.asarray(panorama.pose, float), geometry.make_pose(R, np.zeros(3)))
            frame = Frame(face_image(panorama.image, mx, my), PinholeCamera(K, n, n), pose,
                          depth=depth, name=f"{panorama.name}/{name}")
            z = np.asarray(self.inner.estimate(frame), np.float32)
            if z.shape != (n, n):
                raise InputError(f"{frame.name}: depth plugin '{self.config.depth}' returned "
                                 f"{z.shape}, expected {(n, n)}")
            faces[name] = z
        z, cos = stitch_nearest(faces, self.rotations, K, n, h, w)
        return (z / np.maximum(cos, 1e-6)).astype(np.float32)  # z-depth -> range along the ray
