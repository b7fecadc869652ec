"""Panoramic depth per home: the pano_depth plugin on every panorama."""

from __future__ import annotations

import numpy as np

from engine.artifacts import SceneData
from engine.errors import DoorwayError, InputError
from engine.stages import PanoramaDepthEstimator
from flows.panofloor.artifacts import HomeDepth


def predict_depth(scene: SceneData, estimator: PanoramaDepthEstimator) -> HomeDepth:
    name = scene.meta.get("home", scene.name)
    if scene.meta.get("error"):
        return HomeDepth(name, error=scene.meta["error"])
    ranges, gts, unmapped = [], [], []
    try:
        for i, pano in enumerate(scene.panoramas):
            pred, leave_out = estimator.estimate_for_map(pano)
            pred = np.asarray(pred, np.float32)
            if pred.shape != pano.image.shape[:2]:
                raise InputError(f"{pano.name or i}: depth plugin returned {pred.shape}, "
                                 f"expected {pano.image.shape[:2]}")
            ranges.append(pred)
            unmapped.append(None if leave_out is None else np.asarray(leave_out, bool))
            if pano.depth is not None:
                gts.append(np.asarray(pano.depth, np.float32))
    except DoorwayError as err:
        return HomeDepth(name, error=str(err))
    return HomeDepth(name, ranges=ranges, poses=[np.asarray(p.pose, float) for p in scene.panoramas],
                     panoramas=[p.name or f"{name}/panorama{i}" for i, p in enumerate(scene.panoramas)],
                     gt_ranges=gts if len(gts) == len(ranges) else [],
                     gt_floorplan=scene.floorplan, unmapped=unmapped)
