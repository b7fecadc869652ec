"""Progressive Anchoring (TranSpace section 5.2) for one LEFT / RIGHT sub-region.

Passes localize the generated frames against an evolving anchor; which frames each pass takes,
in which order, and what follows them is the `anchoring_policy` stage's (default
`bidirectional`: forward from the front keyframe to the middle, backward from the rear keyframe
to the middle; plugins/anchoring/policies.py). A frame that fails the localizer's gates ends its
pass; a frame that passes is volumetrically blended at its estimated pose and becomes the next
anchor. After a video's passes the policy decides: done; densify (the last localized frames
become new keyframes and a new video is generated over the reduced gap, up to
`max_iterations` videos); or close (the middle frame is localized against both anchors, the
better kept, then the two final segments are generated and localized).

Ground-truth poses of generated frames are split off as soon as a video arrives; the loop only
ever sees images (and, through the depth slot, the oracle's depth).

The passes of one video are independent until they meet, so they run on threads
(`concurrent_passes`, absent = true); each pass keeps its own decisions and anchors, merged in the
policy's order, so the result does not depend on the setting."""

from __future__ import annotations

import weakref
from concurrent.futures import ThreadPoolExecutor
from dataclasses import field

import numpy as np

from engine.artifacts import (
    SPACE_T, AnchoringProgress, Frame, FrameSequence, Localization, VideoRequest, artifact,
)
from engine.errors import InputError
from engine.settings import as_settings
from engine.stages import AnchoringPolicy, DepthEstimator, FrameLocalizer, Renderer, VideoGenerator
from flows.transition.alignment import align_depth
from flows.transition.blending import volumetric_blend
from flows.transition.composition import Composite
from flows.transition.keyframes import Arc, KeyframeView, make_arc, mid_radius
from flows.transition.selection import SelectedKeyframe
from flows.transition.settings import AnchoringSettings, KeyframeSettings

UNKNOWN_POSE = np.full((4, 4), np.nan)


@artifact
class RegionKeyframes:
    """The blended front and rear keyframes of one side region."""

    region: str
    front: SelectedKeyframe
    rear: SelectedKeyframe
    arc: Arc


@artifact
class LocalizedFrame:
    anchor: Frame  # what became the next anchor: blended (or raw + aligned depth without blending)
    gt_pose: np.ndarray  # evaluation only
    stats: Localization
    video: int
    index: int
    direction: str  # forward | backward | closing


@artifact
class HeldOutFrame:
    """A generated frame of the first video held out of the evaluation reconstruction."""

    image: np.ndarray
    gt_pose: np.ndarray
    index: int


@artifact
class AnchoringResult:
    region: str
    start: Frame
    end: Frame
    localized: list[LocalizedFrame]
    heldout: list[HeldOutFrame]
    decisions: list[dict] = field(default_factory=list)
    met: bool = False
    closed: bool = False
    iterations: int = 0
    videos: int = 0
    unlocalized: int = 0  # frames left without a pose when the loop ended
    attempted: int = 0
    gap_m: float = 0.0
    arc: Arc | None = None


def pair_keyframes(selected: list[SelectedKeyframe], views: list[KeyframeView],
                   composite: Composite, params) -> list[RegionKeyframes]:
    """Step: group the side keyframes into (front, rear) per region, with the arc between them
    (`params`: the `keyframes` section)."""
    clearance = as_settings(params, KeyframeSettings).arc_clearance
    by = {(s.region, s.role): s for s in selected}
    out = []
    for view in views:
        if view.role != "front":
            continue
        front, rear = by.get((view.region, "front")), by.get((view.region, "rear"))
        if front is None or rear is None:
            raise InputError(f"region {view.region} lacks a front or rear keyframe")
        side = composite.region(view.region).side
        r_mid = mid_radius(composite, view.target, side, clearance)
        arc = make_arc(front.blended.pose, rear.blended.pose, view.target, r_mid)
        out.append(RegionKeyframes(view.region, front, rear, arc))
    return out


class _Loop:
    """State of one region's anchoring (kept out of the step function for readability)."""

    def __init__(self, task, composite, video, localizer, depth, renderer, policy, settings, ctx):
        self.task, self.composite, self.ctx = task, composite, ctx
        self.settings = as_settings(settings, AnchoringSettings)
        self.video, self.localizer, self.depth, self.renderer = video, localizer, depth, renderer
        self.policy = policy
        self.localized: list[LocalizedFrame] = []
        self.decisions: list[dict] = []
        self.videos = 0

    # -- pieces -------------------------------------------------------------------------------
    def generate(self, start: Frame, end: Frame, n: int):
        """A video between two anchors; returns (frames without poses, GT poses)."""
        traj = self.task.arc.poses(start.pose, end.pose, n)
        seq: FrameSequence = self.video.generate(VideoRequest(
            start, end, frames=n, prompt=f"{self.composite.prompt}; camera arc around the "
            f"{self.task.region.lower()} side", seed=self.settings.seed * 1000 + self.videos,
            trajectory=traj, context=self.composite.scene))
        if len(seq.frames) != n:
            raise InputError(f"the video generator returned {len(seq.frames)} frames, {n} were asked")
        gt = [np.asarray(f.pose, np.float64).copy() for f in seq.frames]
        frames = [Frame(f.image, f.camera, UNKNOWN_POSE.copy(), depth=f.depth, name=f"v{self.videos}/{i}",
                        timestamp=f.timestamp) for i, f in enumerate(seq.frames)]
        self.videos += 1
        return frames, gt

    def make_anchor(self, frame: Frame, pose: np.ndarray) -> Frame:
        """The next anchor: the frame blended with the scene rendered at its estimated pose (or,
        without blending, the raw frame with its globally aligned estimated depth)."""
        rendered = self.renderer.render(self.composite.scene, frame.camera, pose)
        est = self.depth.estimate(frame)
        M = rendered.space == SPACE_T
        if self.settings.blending:
            out = volumetric_blend(frame.image, est, rendered, self.composite.boxes,
                                   levels=self.settings.levels, transition=M)
        else:
            al = align_depth(est, rendered.depth, M | (rendered.depth <= 0))
            out = Frame(frame.image, frame.camera, pose.copy(), depth=al.apply(est),
                        semantic=rendered.semantic, space=rendered.space, mask=M)
        out.name = frame.name
        return out

    @property
    def attempted(self) -> int:
        return len(self.decisions)

    def decide(self, loc: Localization, frame: Frame, video: int, index: int, direction: str,
               anchor: Frame, gt: np.ndarray, into: list | None = None) -> dict:
        from engine.geometry import pose_error

        d = {"region": self.task.region, "video": video, "index": index, "direction": direction,
             "anchor": anchor.name, "success": bool(loc.success), "reason": loc.reason,
             "matches": loc.matches, "inliers": loc.inliers,
             "reprojection_px": loc.reprojection_error, "balance": loc.balance,
             "space_counts": dict(loc.space_counts)}
        if loc.pose is not None:  # error against GT: recorded for evaluation, never fed back
            rot, trans = pose_error(loc.pose, gt)
            d.update(rot_err_deg=rot, trans_err_m=trans)
        (self.decisions if into is None else into).append(d)
        if self.ctx is not None and self.ctx.recorder is not None:  # live (thread-safe recorder)
            self.ctx.recorder.log_json(f"/anchoring/{self.task.region}/decisions", d)
        return d

    def accept(self, loc, frame, gt, video, index, direction, into: list | None = None) -> Frame:
        anchor = self.make_anchor(frame, loc.pose)
        self.localizer.derived_anchor(frame, anchor)  # e.g. sift_pnp carries the frame's features
        (self.localized if into is None else into).append(
            LocalizedFrame(anchor, gt, loc, video, index, direction))
        return anchor

    def run_pass(self, frames, gt, order, anchor, video, direction):
        """Localize frames in `order` against the evolving anchor; stop at the first failure.
        Returns (last anchor, index of the last localized frame or None, the pass's decisions,
        its localized frames); the caller merges the last two into the loop's record."""
        last, decisions, localized = None, [], []
        for i in order:
            loc = self.localizer.localize(frames[i], anchor)
            self.decide(loc, frames[i], video, i, direction, anchor, gt[i], into=decisions)
            if not loc.success:
                break
            anchor = self.accept(loc, frames[i], gt[i], video, i, direction, into=localized)
            last = i
        return anchor, last, decisions, localized

    def run_passes(self, frames, gt, passes, video):
        """Run (order, start anchor, direction) passes, on parallel threads when allowed; merge
        their records in the given order. Returns [(last anchor, last index)] per pass."""
        jobs = [(frames, gt, order, anchor, video, direction) for order, anchor, direction in passes]
        if len(jobs) > 1 and self.settings.concurrent_passes:
            with ThreadPoolExecutor(max_workers=len(jobs), thread_name_prefix="anchoring-pass") as pool:
                outs = [f.result() for f in [pool.submit(self.run_pass, *j) for j in jobs]]
        else:
            outs = [self.run_pass(*j) for j in jobs]
        for _, _, decisions, localized in outs:
            self.decisions.extend(decisions)
            self.localized.extend(localized)
        return [(anchor, last) for anchor, last, _, _ in outs]

    def policy_passes(self, frames, gt, fwd, bwd, video):
        """The policy's passes over one video. Returns the last forward and backward anchors and
        the indices of the last frames they localized (0 / the last index: none). Without a
        backward pass the rear end counts as reached when the forward pass localized the last
        frame (the rear keyframe's image, whose estimated pose then gives the End-Gap)."""
        last = len(frames) - 1
        plan = self.policy.passes(len(frames))
        passes = [(order, fwd if d == "forward" else bwd, d) for order, d in plan]
        out = self.run_passes(frames, gt, passes, video)
        lf, lb = 0, last
        for (_, d), (anchor, index) in zip(plan, out, strict=True):
            if index is None:
                continue
            if d == "forward":
                fwd, lf = anchor, max(lf, index)
            else:
                bwd, lb = anchor, min(lb, index)
        if not any(d == "backward" for _, d in plan) and lf == last:
            lb = last + 1
        return fwd, bwd, lf, lb

    def dual(self, frame, gt, fwd, bwd, video, index):
        """Closing: localize the middle frame against both anchors, keep the better passing one."""
        a = self.localizer.localize(frame, fwd)
        b = self.localizer.localize(frame, bwd)
        self.decide(a, frame, video, index, "closing/forward-anchor", fwd, gt)
        self.decide(b, frame, video, index, "closing/backward-anchor", bwd, gt)
        ok = [x for x in (a, b) if x.success]
        if not ok:
            return None
        best = min(ok, key=lambda x: (x.reprojection_error, -x.inliers))
        return self.accept(best, frame, gt, video, index, "closing")


@artifact
class RegionVideo:
    """A region's keyframes, its generated frames (poses unknown), the generator's true poses
    (evaluation only) and the trajectory the prompt asked for."""

    region: str
    task: RegionKeyframes
    frames: list[Frame]
    gt: list[np.ndarray]
    trajectory: list[np.ndarray]


def anchor_region(task: RegionKeyframes, composite: Composite, video: VideoGenerator,
                  localizer: FrameLocalizer, depth: DepthEstimator, renderer: Renderer,
                  policy: AnchoringPolicy, params, ctx=None,
                  videos: list[RegionVideo] | None = None) -> AnchoringResult:
    """Step (mapped over LEFT / RIGHT): the whole Progressive Anchoring loop of one region.
    `videos`: first videos already generated (flows.transition.first_video); the region's one,
    if there, is used instead of generating it again (the same request, so the same frames).
    `params`: the `anchoring` section."""
    P = as_settings(params, AnchoringSettings)
    loop = _Loop(task, composite, video, localizer, depth, renderer, policy, P, ctx)
    fwd, bwd = task.front.blended, task.rear.blended
    n = P.frames
    given = next((v for v in videos or [] if v.region == task.region), None)
    if given is not None and len(given.frames) == n:
        frames, gt = list(given.frames), [np.asarray(p, np.float64) for p in given.gt]
        loop.videos += 1
    else:
        frames, gt = loop.generate(fwd, bwd, n)
    every = P.heldout_every
    heldout = [HeldOutFrame(frames[i].image, gt[i], i) for i in range(1, n - 1)
               if every > 0 and i % every == every // 2]
    met = closed = False
    iterations = 0
    remaining = n - 2
    max_iter = P.max_iterations if P.iterative else 1
    while True:
        iterations += 1
        video_id = loop.videos - 1
        fwd, bwd, lf, lb = loop.policy_passes(frames, gt, fwd, bwd, video_id)
        remaining = max(0, lb - lf - 1)
        gap = float(np.linalg.norm(fwd.pose[:3, 3] - bwd.pose[:3, 3]))
        step = policy.next_step(AnchoringProgress(iterations, len(frames), lf, lb, remaining, gap))
        if step == "done" or remaining == 0:
            met = remaining == 0
            break
        if step == "close":
            met = True
            m = (lf + lb) // 2
            mid = loop.dual(frames[m], gt[m], fwd, bwd, video_id, m)
            if mid is not None:
                closed = True
                remaining = 0
                for a, b, k in ((fwd, mid, m - lf + 1), (mid, bwd, lb - m + 1)):
                    if k > 2:
                        seg, seg_gt = loop.generate(a, b, k)
                        _, _, sf, sb = loop.policy_passes(seg, seg_gt, a, b, loop.videos - 1)
                        remaining += max(0, sb - sf - 1)
                break
        if iterations >= max_iter:
            break
        # iterative densification: the last localized frames are the new keyframes
        frames, gt = loop.generate(fwd, bwd, remaining + 2)
    if not loop.localized and remaining > 0 and P.require_localized:
        first = next((d["reason"] for d in loop.decisions if not d["success"]), "no attempt")
        raise InputError(f"no generated frame of region {task.region} localized against its "
                         f"keyframes after {loop.videos} video(s) (first failure: {first}); the video "
                         "does not match the keyframes — check the video generator or relax "
                         "localizer gates")
    result = AnchoringResult(task.region, task.front.blended, task.rear.blended, loop.localized,
                             heldout, loop.decisions, met, closed, iterations, loop.videos,
                             remaining, loop.attempted, gap, task.arc)
    _LIVE[id(result)] = weakref.ref(result)
    return result


_LIVE: dict[int, weakref.ref] = {}  # results whose decisions were logged while running


def record_anchoring(recorder, topic: str, out) -> None:
    """MCAP: decisions (re-logged for cached results), estimated and GT poses, anchor images."""
    for res in out if isinstance(out, list) else [out]:
        base = f"/anchoring/{res.region}"
        live = _LIVE.pop(id(res), None)
        if live is None or live() is not res:
            for d in res.decisions:
                recorder.log_json(f"{base}/decisions", d)
        recorder.log_json(f"{base}/summary", {
            "localized": len(res.localized), "attempted": res.attempted, "videos": res.videos,
            "iterations": res.iterations, "met": res.met, "closed": res.closed,
            "unlocalized": res.unlocalized, "gap_m": res.gap_m})
        recorder.log_poses(f"{base}/poses_estimated", [lf.anchor.pose for lf in res.localized])
        recorder.log_poses(f"{base}/poses_gt", [lf.gt_pose for lf in res.localized])
        for lf in res.localized:
            recorder.log_image(f"{base}/anchors", lf.anchor.image)
