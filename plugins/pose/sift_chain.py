"""Frame-to-frame SIFT-PnP chaining on raw generated frames (the `sift_chain` baseline).

Frame i is localized against the last frame that localized (at first the front keyframe, which
is RGB-D): no blending, no rendered anchors, no backward pass. The localizer is the `sift_pnp`
plugin built through the registry. Depth of a raw frame (for back-projecting its keypoints when
it becomes the anchor) comes from the `depth` plugin, corrected by ONE global scale and shift
fitted between the depth estimate of frame 0 and the front keyframe's depth (frame 0 shows the
front keyframe): the chain never sees rendered geometry afterwards. A raw frame has no space
labels, so its pixels all count as anchor space A and the A/B balance gate is off by default."""

from __future__ import annotations

import numpy as np

from engine.artifacts import SPACE_A, Frame, FrameSequence, Localization, PoseTrack
from engine.errors import InputError
from engine.registry import registry
from engine.stages import SequencePoseEstimator
from plugins.pose import SiftChainConfig


def fit_scale_shift(estimated: np.ndarray, reference: np.ndarray) -> tuple[float, float]:
    """Least-squares gamma, beta with gamma * estimated + beta ~ reference over valid pixels."""
    use = (estimated > 0) & (reference > 0) & np.isfinite(estimated)
    if use.sum() < 50:
        raise InputError("sift_chain: fewer than 50 pixels with valid depth in frame 0 and the front "
                         "keyframe; cannot fix the depth scale")
    A = np.stack([estimated[use], np.ones(int(use.sum()))], 1).astype(np.float64)
    (g, b), *_ = np.linalg.lstsq(A, reference[use].astype(np.float64), rcond=None)
    return float(g), float(b)


class SiftChainEstimator(SequencePoseEstimator):
    """See plugins.pose.SiftChainConfig."""

    Config = SiftChainConfig

    def estimate(self, sequence: FrameSequence, start: Frame, end: Frame) -> PoseTrack:
        c = self.config
        if start.depth is None:
            raise InputError("sift_chain: the front keyframe has no depth; it must be RGB-D")
        localizer = registry().build("localizer", c.localizer, dict(c.localizer_settings))
        depth = registry().build("depth", c.depth, dict(c.depth_settings))
        frames = sequence.frames
        g, b = fit_scale_shift(depth.estimate(frames[0]), np.asarray(start.depth))
        n = len(frames)
        poses = [np.full((4, 4), np.nan) for _ in range(n)]
        registered = [False] * n
        stats = [Localization(None, False, "not attempted (the chain stopped)") for _ in range(n)]
        poses[0], registered[0] = np.asarray(start.pose, np.float64).copy(), True
        stats[0] = Localization(poses[0], True, "front keyframe")
        anchor = Frame(start.image, start.camera, poses[0], depth=start.depth,
                       space=np.full(start.image.shape[:2], SPACE_A, np.uint8), name="start")
        misses = 0
        for i in range(1, n):
            loc = localizer.localize(frames[i], anchor)
            stats[i] = loc
            if not loc.success:
                misses += 1
                if c.max_consecutive_failures and misses >= c.max_consecutive_failures:
                    break  # the chain is broken: the rest stays unregistered
                continue
            misses = 0
            poses[i], registered[i] = np.asarray(loc.pose, np.float64), True
            est = depth.estimate(frames[i])
            d = np.where(est > 0, g * est + b, 0).astype(np.float32)
            anchor = Frame(frames[i].image, frames[i].camera, poses[i], depth=d,
                           space=np.full(d.shape, SPACE_A, np.uint8), name=f"chain/{i}")
        return PoseTrack(poses, registered, stats, method="sift_chain", frame="world")
