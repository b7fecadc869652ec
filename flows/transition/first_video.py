"""The first generated video of each region, as its own cached step.

The request is the one Progressive Anchoring makes for its first video (same keyframes, frame
count, prompt, seed and arc trajectory; it is built by the anchoring loop's own `generate`). The
transition flow hands it to the anchoring loop (which then does not generate it again) and to the
evaluation (Inliers / Reproj score these frames as generated); the baselines flow hands the same
video to every method, so all see the same frames and the same held-out frames. Ground-truth
poses are split off here and never given to a method."""

from __future__ import annotations

import numpy as np

from engine.stages import VideoGenerator
from flows.transition.anchoring import RegionKeyframes, RegionVideo, _Loop
from flows.transition.composition import Composite


def generate_video(task: RegionKeyframes, composite: Composite, video: VideoGenerator,
                   params) -> RegionVideo:
    """Step (mapped over regions): the first video of the anchoring loop, generated once
    (`params`: the `anchoring` section)."""
    loop = _Loop(task, composite, video, None, None, None, None, params, None)
    start, end = task.front.blended, task.rear.blended
    n = loop.settings.frames
    frames, gt = loop.generate(start, end, n)
    trajectory = [np.asarray(p, np.float64) for p in task.arc.poses(start.pose, end.pose, n)]
    return RegionVideo(task.region, task, frames, gt, trajectory)
