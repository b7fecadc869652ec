"""Reconstruction of the transition: the anchors stay frozen (the composite's own geometry), the
TSDF reconstructor fuses only the transition pixels of keyframes and anchor frames, and the
complete scene is the anchors plus the reconstruction cropped to the transition's x range."""

from __future__ import annotations

import dataclasses

import numpy as np

from engine import scene_ops
from engine.artifacts import SPACE_T, Frame, Scene
from engine.stages import Reconstructor
from flows.transition.anchoring import AnchoringResult
from flows.transition.composition import PLACEHOLDER, Composite
from flows.transition.selection import SelectedKeyframe


def transition_only(frame: Frame) -> Frame:
    """The frame with its depth kept only on transition pixels: the anchors are frozen (they stay
    the composite's own geometry), so only T is reconstructed, which keeps the TSDF small."""
    if frame.space is None:
        return frame
    depth = np.where(frame.space == SPACE_T, frame.depth, 0).astype(np.float32)
    return dataclasses.replace(frame, depth=depth)


def reconstruct(results: list[AnchoringResult], base: SelectedKeyframe,
                reconstructor: Reconstructor) -> Scene:
    """Step: TSDF fusion of every keyframe and localized anchor frame (all regions)."""
    frames = [base.blended]
    for r in results:
        frames += [r.start, r.end] + [lf.anchor for lf in r.localized]
    return reconstructor.reconstruct([transition_only(f) for f in frames])


def final_scene(composite: Composite, recon: Scene, margin: float = 0.05) -> Scene:
    """Anchors (and the reconstructed BASE) from the composite, the transition from the
    reconstruction cropped to the T boxes' x range."""
    mesh = composite.scene.mesh
    mats = composite.scene.materials
    fm = scene_ops.face_labels(mesh, "face_material")
    placeholder = [i for i, m in enumerate(mats) if PLACEHOLDER in m.params]
    keep = ~np.isin(fm, placeholder)
    anchors = dataclasses.replace(composite.scene, mesh=dataclasses.replace(
        mesh, faces=mesh.faces[keep], **{f: getattr(mesh, f)[keep] for f in scene_ops.FACE_FIELDS
                                         if getattr(mesh, f) is not None}))
    parts = [(anchors, None)]
    if recon.mesh is not None and len(recon.mesh.faces):
        t = dataclasses.replace(recon, tsdf=None)
        x0, x1 = -composite.depth / 2 - margin, composite.depth / 2 + margin
        t = scene_ops.prune(t, [x0, 0, 0], [1, 0, 0], keep="positive")
        t = scene_ops.prune(t, [x1, 0, 0], [1, 0, 0], keep="negative")
        if len(t.mesh.faces):
            parts.append((t, SPACE_T))
    scene = scene_ops.compose(parts, name="transition-final")
    return scene
