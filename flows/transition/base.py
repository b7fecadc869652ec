"""BASE reconstruction with floor-planarity regularisation, and the scene update that follows
(TranSpace section 4.2: BASE first; the reconstructed floor is then part of the scene the LEFT and
RIGHT keyframes are rendered from)."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from engine import scene_ops
from engine.artifacts import SEM, SPACE_T, Mesh
from engine.errors import InputError
from engine.geometry import backproject_depth, invert_pose, project, transform_points
from engine.settings import as_settings
from flows.transition.composition import PLACEHOLDER, Composite
from flows.transition.selection import SelectedKeyframe
from flows.transition.settings import BaseSettings


def fit_floor_plane(points: np.ndarray, max_tilt_deg: float = 5.0) -> np.ndarray:
    """z = a x + b y + c by least squares; the regularisation keeps it a floor: a tilt above
    `max_tilt_deg` is rejected in favour of the horizontal plane at the median height."""
    if len(points) < 3:
        raise InputError("BASE keyframe kept fewer than 3 floor points; the downward view must see "
                         "the transition floor (transition.keyframes.base_height)")
    A = np.column_stack([points[:, 0], points[:, 1], np.ones(len(points))])
    coef, *_ = np.linalg.lstsq(A, points[:, 2], rcond=None)
    tilt = np.degrees(np.arctan(np.hypot(coef[0], coef[1])))
    if tilt > max_tilt_deg:
        return np.array([0.0, 0.0, float(np.median(points[:, 2]))])
    return coef


def update_with_base(composite: Composite, base: SelectedKeyframe, params) -> Composite:
    """Step: replace the BASE placeholder box by a planar floor mesh coloured from the blended BASE
    keyframe (space T, semantic floor), so the side keyframes see the same floor (`params`: the
    `base` section)."""
    settings = as_settings(params, BaseSettings)
    kf = base.blended
    region = composite.region("BASE")
    kept = np.where(kf.mask, kf.depth, 0).astype(np.float32)
    pts, _ = backproject_depth(kf.camera.K, kept, kf.pose)
    plane = fit_floor_plane(pts, settings.max_tilt_deg)
    lo, hi = region.lo, region.hi
    step = settings.grid_m
    xs = np.linspace(lo[0], hi[0], max(2, int(np.ceil((hi[0] - lo[0]) / step)) + 1))
    ys = np.linspace(lo[1], hi[1], max(2, int(np.ceil((hi[1] - lo[1]) / step)) + 1))
    X, Y = np.meshgrid(xs, ys)
    Z = plane[0] * X + plane[1] * Y + plane[2]
    verts = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    colours = sample_colours(kf, verts)
    ny, nx = X.shape
    i = np.arange((ny - 1) * (nx - 1))
    r, c = i // (nx - 1), i % (nx - 1)
    v0 = r * nx + c
    faces = np.concatenate([np.stack([v0, v0 + 1, v0 + nx + 1], 1), np.stack([v0, v0 + nx + 1, v0 + nx], 1)])
    n = len(faces)
    floor = Mesh(verts, faces.astype(np.int32), vertex_colors=colours,
                 face_semantic=np.full(n, SEM["floor"], np.uint8), face_room=np.full(n, -1, np.int16),
                 face_space=np.full(n, SPACE_T, np.uint8), face_material=np.full(n, -1, np.int16))
    scene = composite.scene
    base_index = [i for i, m in enumerate(scene.materials)
                  if m.params.get(PLACEHOLDER) == float(composite.regions.index(region))]
    fm = scene_ops.face_labels(scene.mesh, "face_material")
    keep = ~np.isin(fm, base_index)
    mesh = scene.mesh
    pruned = Mesh(mesh.vertices, mesh.faces[keep],
                  vertex_colors=None if mesh.vertex_colors is None else mesh.vertex_colors,
                  **{f: (None if getattr(mesh, f) is None else getattr(mesh, f)[keep])
                     for f in scene_ops.FACE_FIELDS})
    merged = scene_ops.merge_meshes([pruned, floor])
    new_scene = dataclasses.replace(scene, mesh=merged, name=scene.name + "+base")
    return dataclasses.replace(composite, scene=new_scene)


def sample_colours(frame, points: np.ndarray) -> np.ndarray:
    """Colours of world points seen by a frame (bilinear); points outside it take the mean colour
    of the frame's kept pixels."""
    cam = transform_points(invert_pose(frame.pose), points)
    uv, z = project(frame.camera.K, cam)
    h, w = frame.image.shape[:2]
    ok = np.isfinite(uv).all(1) & (z > 0) & (uv[:, 0] >= 0) & (uv[:, 0] <= w - 1) & \
        (uv[:, 1] >= 0) & (uv[:, 1] <= h - 1)
    mean = frame.image[frame.mask].mean(0) if frame.mask is not None and frame.mask.any() \
        else frame.image.reshape(-1, 3).mean(0)
    out = np.tile(mean.astype(np.float32), (len(points), 1))
    if ok.any():
        mx = uv[ok, 0].astype(np.float32).reshape(-1, 1)
        my = uv[ok, 1].astype(np.float32).reshape(-1, 1)
        out[ok] = cv2.remap(frame.image.astype(np.float32), mx, my, cv2.INTER_LINEAR).reshape(-1, 3)
    return out.astype(np.float32)
