"""One step per method kind, all returning a `MethodResult` for one region.

- `run_anchoring`: Progressive Anchoring (`anchoring`), or its front-keyframe-only variant
  (`forward_only`: `anchoring_policy=forward_only`, one forward pass, no backward pass, no closing);
  it generates its own videos (the first is the shared one: same request, same frames).
- `run_estimator`: any `pose_estimator` plugin on the shared raw frames (colmap, sift_chain,
  prescribed, or a learned one). Its poses are turned into an `AnchoringResult` (anchors = raw
  frame + depth estimate aligned to the scene rendered at the estimated pose, as the transition
  flow's "w/o blending" anchors) so the transition flow's evaluation step scores it unchanged.

A crash (any exception) or a run longer than `timeout_s` is returned as a failed result with its
reason; the evaluation records it for that region and the other regions and methods go on."""

from __future__ import annotations

import time

import numpy as np

from engine.artifacts import SPACE_T, Frame, FrameSequence, Localization, artifact
from engine.errors import InputError
from engine.settings import as_settings
from engine.stages import (AnchoringPolicy, DepthEstimator, FrameLocalizer, Renderer, SequencePoseEstimator,
                           VideoGenerator)
from flows.baselines.settings import RUN_KEYS, MethodRun
from flows.transition.alignment import align_depth
from flows.transition.anchoring import (AnchoringResult, HeldOutFrame, LocalizedFrame, RegionVideo,
                                        anchor_region)
from flows.transition.composition import Composite
from flows.transition.settings import AnchoringSettings

NAN_POSE = np.full((4, 4), np.nan)


@artifact
class MethodResult:
    method: str
    region: str
    result: AnchoringResult | None  # None when the method failed
    end_pose: np.ndarray  # estimated pose of the video's last frame (the rear keyframe's image)
    end_estimated: bool  # False: the method never estimated it (bidirectional, prescribed, failed)
    own_frame: bool  # True: poses propagated from the front keyframe (End-Gap is meaningful)
    seconds: float
    failed: str = ""
    registered: list[bool] = None  # per frame of the shared video
    rotation_error_deg: list[float] = None  # per frame, NaN where unregistered
    translation_error_m: list[float] = None
    poses: list[np.ndarray] = None  # per frame of the shared video (NaN where unregistered)
    gt: list[np.ndarray] = None  # the generator's poses of those frames (evaluation only)


def heldout_indices(n: int, every: int) -> list[int]:
    """The anchoring loop's held-out frames of the first video (inner frames i % every == every//2)."""
    return [i for i in range(1, n - 1) if every > 0 and i % every == every // 2]


def _series(poses, registered, gt):
    from engine.geometry import pose_error

    rot, trans = [], []
    for p, ok, g in zip(poses, registered, gt, strict=True):
        if ok:
            r, t = pose_error(p, g)
        else:
            r = t = float("nan")
        rot.append(float(r))
        trans.append(float(t))
    return rot, trans


def _failed(method, region, seconds, reason) -> MethodResult:
    return MethodResult(method, region, None, NAN_POSE.copy(), False, False, float(seconds),
                        reason or "failed", [], [], [], [], [])


def _guard(method, region, timeout_s, fn) -> MethodResult:
    t0 = time.perf_counter()
    try:
        out = fn()
    except Exception as err:  # noqa: BLE001 - any crash of a method is that region's failure
        return _failed(method, region, time.perf_counter() - t0,
                       f"{type(err).__name__}: {str(err).splitlines()[0][:200] if str(err) else ''}")
    seconds = time.perf_counter() - t0
    if timeout_s and seconds > timeout_s:
        return _failed(method, region, seconds, f"timed out: {seconds:.1f} s > timeout_s={timeout_s}")
    if out.seconds and timeout_s and out.seconds > timeout_s:
        return _failed(method, region, out.seconds,
                       f"timed out: {out.seconds:.1f} s > timeout_s={timeout_s}")
    if not out.seconds:  # a method that timed only its own part keeps that figure
        out.seconds = float(seconds)
    return out


def method_run(params) -> tuple[MethodRun, dict]:
    """A method step's params split into its MethodRun and the rest (the anchoring section)."""
    params = dict(params)
    run = as_settings({k: params.pop(k) for k in RUN_KEYS if k in params}, MethodRun)
    return run, params


def run_anchoring(video: RegionVideo, composite: Composite, generator: VideoGenerator,
                  localizer: FrameLocalizer, depth: DepthEstimator, renderer: Renderer,
                  policy: AnchoringPolicy, params: dict) -> MethodResult:
    """Step: (forward-only) Progressive Anchoring of one region."""
    run, P = method_run(params)
    method, timeout_s = run.method, run.timeout_s
    P = as_settings(P, AnchoringSettings)
    # a policy without a backward pass never anchors at the rear keyframe: its pose is estimated
    forward_only = not any(d == "backward" for _, d in policy.passes(P.frames))

    def go():
        res = anchor_region(video.task, composite, generator, localizer, depth, renderer, policy, P,
                            videos=[video])
        # poses of every frame the loop handled (its later videos' frames too), keyframes first,
        # then one unregistered entry per frame it left without a pose
        poses = [video.task.front.blended.pose] + [lf.anchor.pose for lf in res.localized]
        gts = [video.gt[0]] + [lf.gt_pose for lf in res.localized]
        if not forward_only:
            poses.append(video.task.rear.blended.pose)
            gts.append(video.gt[-1])
        reg = [True] * len(poses) + [False] * res.unlocalized
        poses += [NAN_POSE] * res.unlocalized
        gts += [np.eye(4)] * res.unlocalized
        # End-Gap pose: a forward-only run that reached the end localized the rear keyframe's
        # image last (the final frame of its last video)
        end_ok = forward_only and bool(res.localized) and res.unlocalized == 0
        end_lf = max(res.localized, key=lambda lf: (lf.video, lf.index)) if end_ok else None
        end_ok = end_ok and np.allclose(end_lf.gt_pose, video.gt[-1], atol=1e-6)
        rot, trans = _series(poses, reg, gts)
        return MethodResult(method, video.region, res,
                            end_lf.anchor.pose if end_ok else NAN_POSE.copy(), end_ok, forward_only,
                            0.0, "", reg, rot, trans, [np.asarray(p, np.float64) for p in poses], gts)

    return _guard(method, video.region, timeout_s, go)


def make_anchor(frame: Frame, pose: np.ndarray, composite: Composite, depth: DepthEstimator,
                renderer: Renderer) -> Frame:
    """Raw frame at an estimated pose with its depth estimate aligned (scale/shift) to the scene
    rendered there, labels from the render (the transition flow's unblended anchor)."""
    rendered = renderer.render(composite.scene, frame.camera, pose)
    est = depth.estimate(frame)
    M = rendered.space == SPACE_T
    try:
        d = align_depth(est, rendered.depth, M | (rendered.depth <= 0)).apply(est)
    except InputError:  # sees no anchor geometry: it keeps its pose but adds nothing to the fusion
        d = np.zeros_like(est, np.float32)
    return Frame(frame.image, frame.camera, np.asarray(pose, np.float64).copy(), depth=d,
                 semantic=rendered.semantic, space=rendered.space, mask=M, name=frame.name)


def run_estimator(video: RegionVideo, composite: Composite, estimator: SequencePoseEstimator,
                  depth: DepthEstimator, renderer: Renderer, params: dict) -> MethodResult:
    """Step: a sequence pose estimator on the shared frames of one region."""
    run, _ = method_run(params)
    method, timeout_s, every = run.method, run.timeout_s, run.heldout_every

    def go():
        n = len(video.frames)
        # the prompt's trajectory rides in the frames' poses (a prior; poses_known=False)
        frames = [Frame(f.image, f.camera, np.asarray(t, np.float64).copy(), depth=f.depth,
                        name=f.name, timestamp=f.timestamp)
                  for f, t in zip(video.frames, video.trajectory, strict=True)]
        start, end = video.task.front.blended, video.task.rear.blended
        t0 = time.perf_counter()
        track = estimator.estimate(FrameSequence(frames, poses_known=False, name=video.region),
                                   start, end)
        seconds = time.perf_counter() - t0  # the estimator only, not the evaluation's anchors
        if len(track.poses) != n or len(track.registered) != n:
            raise InputError(f"pose_estimator returned {len(track.poses)} poses for {n} frames")
        if track.frame != "world":
            raise InputError(f"pose_estimator returned poses in frame {track.frame!r}; align them to "
                             "the keyframes inside the plugin (see docs/baselines.md)")
        stats = list(track.stats) if len(track.stats) == n else \
            [Localization(None, bool(r), "") for r in track.registered]
        localized = [LocalizedFrame(make_anchor(frames[i], track.poses[i], composite, depth, renderer),
                                    video.gt[i], stats[i], 0, i, "estimator")
                     for i in range(1, n - 1) if track.registered[i]]
        unloc = sum(1 for i in range(1, n - 1) if not track.registered[i])
        held = [HeldOutFrame(video.frames[i].image, video.gt[i], i) for i in heldout_indices(n, every)]
        gap = float("nan")
        res = AnchoringResult(video.region, start, end, localized, held, [], unloc == 0, False, 1, 1,
                              unloc, n - 2, gap, video.task.arc)
        reg = [bool(r) for r in track.registered]
        rot, trans = _series(track.poses, reg, video.gt)
        own = method in run.end_gap_for
        end_ok = own and reg[-1]
        return MethodResult(method, video.region, res,
                            np.asarray(track.poses[-1], np.float64) if end_ok else NAN_POSE.copy(),
                            end_ok, own, seconds, "", reg, rot, trans,
                            [np.asarray(p, np.float64) for p in track.poses], video.gt)

    return _guard(method, video.region, timeout_s, go)
