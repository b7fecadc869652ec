"""Image-based rendering of captured scenes: the `base` renderer's geometry, coloured from the
captured photographs (Scene.views) that see each pixel's surface point.

A TSDF-fused room keeps colour per 2 cm voxel, averaged over every frame that saw it, so its
renders are blurrier than the photographs; features matched between generated frames and anchors
rendered from it are fewer. Here every pixel of a rendered view whose surface belongs to a
captured part (space A or B) is back-projected with the rendered depth, projected into the
`nearest` photographs of the same part (ranked by camera distance plus `angle_weight` x the
angle between viewing directions) and takes the colour of the first one whose own depth agrees
there (visible, not occluded); pixels no photograph sees keep the base colour. Panoramas are the
base renderer's.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.ndimage import map_coordinates

from engine.artifacts import SPACE_A, SPACE_B, Frame, Panorama, PinholeCamera, Scene
from engine.geometry import backproject_depth, project, transform_points, viewpoint_order
from engine.stages import Renderer
from plugins.render import CapturedViewsConfig


def colour_from_views(frame: Frame, views: list[Frame], order, depth_tol: float,
                      depth_tol_rel: float) -> np.ndarray:
    """`frame`'s image with its colours replaced where a view (tried in `order`) of the pixel's
    own space sees its surface point."""
    h, w = frame.depth.shape
    image = np.array(frame.image, np.float32, copy=True)
    space = frame.space if frame.space is not None else np.zeros((h, w), np.uint8)
    todo = (frame.depth > 0) & ~(frame.mask if frame.mask is not None else np.zeros((h, w), bool))
    todo &= (space == SPACE_A) | (space == SPACE_B)
    if not todo.any():
        return image
    world, idx = backproject_depth(frame.camera.K, np.where(todo, frame.depth, 0.0), frame.pose)
    pix_space = space.reshape(-1)[idx]
    out = image.reshape(-1, 3)
    done = np.zeros(len(idx), bool)
    for k in order:
        view = views[k]
        label = int(view.space.flat[0]) if view.space is not None else None
        sel = ~done if label is None else (~done & (pix_space == label))
        if not sel.any():
            continue
        uv, z = project(view.camera.K, transform_points(np.linalg.inv(view.pose), world[sel]))
        uu, vv = uv[:, 0], uv[:, 1]
        vh, vw = view.depth.shape
        ok = (z > 1e-3) & (uu >= 0) & (uu <= vw - 1) & (vv >= 0) & (vv <= vh - 1)
        ui = np.clip(np.rint(np.nan_to_num(uu)), 0, vw - 1).astype(np.int64)
        vi = np.clip(np.rint(np.nan_to_num(vv)), 0, vh - 1).astype(np.int64)
        seen = view.depth[vi, ui]
        ok &= (seen > 0) & (np.abs(seen - z) <= depth_tol + depth_tol_rel * z)
        if not ok.any():
            continue
        coords = np.stack([vv[ok], uu[ok]])
        colour = np.stack([map_coordinates(view.image[..., ch], coords, order=1, mode="nearest")
                           for ch in range(3)], axis=1)
        rows = np.flatnonzero(sel)[ok]
        out[idx[rows]] = colour
        done[rows] = True
        if done.all():
            break
    return out.reshape(h, w, 3)


class CapturedViewsRenderer(Renderer):
    """See plugins.render.CapturedViewsConfig and this module's docstring."""

    Config = CapturedViewsConfig

    def __init__(self, config=None, **fields):
        super().__init__(config, **fields)
        from engine.registry import registry

        self.base = registry().build("renderer", self.config.base, dict(self.config.base_settings))

    def render(self, scene: Scene, camera: PinholeCamera, pose: np.ndarray) -> Frame:
        frame = self.base.render(scene, camera, pose)
        if not scene.views:
            return frame
        c = self.config
        order = viewpoint_order([v.pose for v in scene.views], frame.pose, c.angle_weight)[: c.nearest]
        image = colour_from_views(frame, scene.views, order, c.depth_tol, c.depth_tol_rel)
        return dataclasses.replace(frame, image=image)

    def render_panorama(self, scene: Scene, width: int, pose: np.ndarray) -> Panorama:
        return self.base.render_panorama(scene, width, pose)
