"""Same inputs for every method: the ONE generated video of each region.

The request is the one Progressive Anchoring makes for its first video (same keyframes, frame
count, prompt, seed and arc trajectory; it is built by the anchoring loop's own `generate`), so
every method sees the same frames as the anchoring method's first pass and the same held-out
frames. Ground-truth poses are split off here and never given to a method."""

from __future__ import annotations

import numpy as np

from engine.artifacts import Frame, artifact
from engine.stages import VideoGenerator
from flows.transition.anchoring import RegionKeyframes, _Loop
from flows.transition.composition import Composite


@artifact
class RegionVideo:
    """A region's keyframes, its generated frames (poses unknown), the generator's true poses
    (evaluation only) and the trajectory the prompt asked for."""

    region: str
    task: RegionKeyframes
    frames: list[Frame]
    gt: list[np.ndarray]
    trajectory: list[np.ndarray]


def generate_video(task: RegionKeyframes, composite: Composite, video: VideoGenerator,
                   params: dict) -> RegionVideo:
    """Step (mapped over regions): the first video of the anchoring loop, generated once."""
    loop = _Loop(task, composite, video, None, None, None, params, None)
    start, end = task.front.blended, task.rear.blended
    n = int(params["frames"])
    frames, gt = loop.generate(start, end, n)
    trajectory = [np.asarray(p, np.float64) for p in task.arc.poses(start.pose, end.pose, n)]
    return RegionVideo(task.region, task, frames, gt, trajectory)
