"""Panoramic depth per home: the pano_depth plugin on every panorama."""

from __future__ import annotations

import numpy as np

from engine.artifacts import SceneData
from engine.errors import InputError
from engine.stages import PanoramaDepthEstimator
from flows.panofloor.artifacts import HomeDepth


def predict_depth(scene: SceneData, estimator: PanoramaDepthEstimator) -> HomeDepth:
    name = scene.meta.get("home", scene.name)
    ranges, gts, unmapped, outlines = [], [], [], []
    estimates = estimator.estimate_home(list(scene.panoramas))
    for i, (pano, (pred, leave_out, outline)) in enumerate(zip(scene.panoramas, estimates, strict=True)):
        pred = np.asarray(pred, np.float32)
        if pred.shape != pano.image.shape[:2]:
            raise InputError(f"{pano.name or i}: depth plugin returned {pred.shape}, "
                             f"expected {pano.image.shape[:2]}")
        ranges.append(pred)
        unmapped.append(None if leave_out is None else np.asarray(leave_out, bool))
        outlines.append(None if outline is None else world_outline(outline, pano.pose))
        if pano.depth is not None:
            gts.append(np.asarray(pano.depth, np.float32))
    return HomeDepth(name, ranges=ranges, poses=[np.asarray(p.pose, float) for p in scene.panoramas],
                     panoramas=[p.name or f"{name}/panorama{i}" for i, p in enumerate(scene.panoramas)],
                     gt_ranges=gts if len(gts) == len(ranges) else [],
                     gt_floorplan=scene.floorplan, unmapped=unmapped,
                     outlines=outlines if any(o is not None for o in outlines) else [])


def world_outline(outline, pose) -> np.ndarray:
    """A panorama-frame top-down outline (Kx2) in world metres through the pose's yaw and xy."""
    T = np.asarray(pose, np.float64)
    return np.asarray(outline, np.float64) @ T[:2, :2].T + T[:2, 3]
