"""Scoring every method the same way: the transition flow's `evaluate_region` (held-out PSNR /
SSIM / LPIPS inside T, GT pose errors, localized fraction) on the method's poses, the seed's
Inliers / Reproj (`epipolar` metric plugin: the shared video's frames at the method's poses
against the keyframes' anchor pixels; every method that has poses, prescribed and colmap
included), plus the `pose` metric plugin (registered fraction, ATE) over the shared video's
frames, the `end_gap` metric plugin at the far keyframe for methods that carry poses from the
front keyframe, and the method's wall time. Per-frame errors and Inliers / Reproj go to
`series.json` for `doorway report` (the localizer's PnP statistics as `pnp_*`, diagnostics)."""

from __future__ import annotations

import json
import os

import numpy as np

from engine.artifacts import Metrics
from engine.stages import Metric, Reconstructor, Renderer
from flows.baselines.methods import MethodResult
from flows.transition.anchoring import RegionVideo
from flows.transition.composition import Composite
from flows.transition.evaluation import evaluate_region, geometric_consistency, summarize
from flows.transition.selection import SelectedKeyframe

REGION_KEYS = ("psnr", "ssim", "lpips", "rot_err_med_deg", "trans_err_med_m", "localized_fraction",
               "end_gap_translation_m", "end_gap_rotation_deg", "inliers", "reproj_px")


def evaluate_method(result: MethodResult, composite: Composite, base: SelectedKeyframe,
                    reconstructor: Reconstructor, renderer: Renderer, psnr: Metric, ssim: Metric,
                    lpips: Metric, pose: Metric, end_gap: Metric, params: dict,
                    epipolar: Metric | None = None, videos: list[RegionVideo] | None = None,
                    ctx=None) -> Metrics:
    """Step (mapped over regions)."""
    r = result.region
    if result.failed:
        why = f"{result.method} failed on {r}: {result.failed}"
        return Metrics({f"{r}/failed": 1.0, f"{r}/method_s": result.seconds},
                       {f"{r}/{k}": why for k in REGION_KEYS})
    m = evaluate_region(result.result, composite, base, reconstructor, renderer, psnr, ssim, lpips,
                        dict(params))
    values, unavailable = dict(m.values), dict(m.unavailable)
    values[f"{r}/failed"] = 0.0
    values[f"{r}/method_s"] = float(result.seconds)
    _pose_scores(result, pose, values, unavailable)
    task = result.result
    if not any(lf.stats.inliers for lf in task.localized):  # no PnP evidence (prescribed, ...)
        for k in ("pnp_inliers", "pnp_reproj_px"):
            values.pop(f"{r}/{k}", None)
            unavailable[f"{r}/{k}"] = f"{result.method} reports no PnP inliers"
    video = next((v for v in videos or [] if v.region == r), None)
    per_frame = []
    if epipolar is not None and video is not None:
        geo, per_frame = geometric_consistency(task, video, epipolar,
                                               per_frame=ctx is not None and bool(ctx.out_dir))
        values.update(geo.values)
        unavailable.update(geo.unavailable)
    else:
        why = "no epipolar metric or shared video given to the evaluation"
        unavailable.update({f"{r}/inliers": why, f"{r}/reproj_px": why})
    _end_gap_scores(result, end_gap, values, unavailable)
    if ctx is not None and ctx.out_dir:
        _write_series(result, per_frame, os.path.join(ctx.out_dir, "series", r))
    return Metrics(values, unavailable)


def _pose_scores(result: MethodResult, pose: Metric, values: dict, unavailable: dict) -> None:
    """The `pose` metric (registered fraction, ATE) over every frame of the shared video,
    keyframes included."""
    from engine.artifacts import PoseTrack

    r = result.region
    track = PoseTrack([np.where(ok, p, np.eye(4)) for p, ok in zip(result.poses, result.registered, strict=True)],
                      list(result.registered), method=result.method)
    pm = pose.compute(track, result.gt)
    for k in ("registered_fraction", "ate_se3_rmse_m", "ate_sim3_rmse_m"):
        if k in pm.values:
            values[f"{r}/{k}"] = pm.values[k]
        elif k in pm.unavailable:
            unavailable[f"{r}/{k}"] = pm.unavailable[k]


def _end_gap_scores(result: MethodResult, end_gap: Metric, values: dict, unavailable: dict) -> None:
    """End-Gap at the far keyframe, for methods that carry poses from the front keyframe."""
    r = result.region
    if result.own_frame and result.end_estimated:
        g = end_gap.compute(result.end_pose, result.result.end.pose)
        values.update({f"{r}/{k}": v for k, v in g.values.items()})
        unavailable.update({f"{r}/{k}": v for k, v in g.unavailable.items()})
        return
    why = ("the method ends at the far keyframe by construction (bidirectional anchoring or "
           "prescribed path)" if not result.own_frame else
           f"{result.method} never estimated the far keyframe's frame")
    unavailable.update({f"{r}/end_gap_translation_m": why, f"{r}/end_gap_rotation_deg": why})


def _write_series(result: MethodResult, per_frame: list[Metrics], folder: str) -> None:
    """Per-frame errors and Inliers / Reproj to `series.json` for `doorway report`."""
    os.makedirs(folder, exist_ok=True)
    stats = {lf.index: lf.stats for lf in result.result.localized if lf.video == 0}
    scored = [m.values for m in per_frame if "geo_reproj_px" in m.values]  # paired lists
    series = {"rotation_error_deg": [x for x in result.rotation_error_deg if np.isfinite(x)],
              "translation_error_m": [x for x in result.translation_error_m if np.isfinite(x)],
              "inliers": [float(v["geo_inliers"]) for v in scored],
              "reprojection_error": [float(v["geo_reproj_px"]) for v in scored],
              "pnp_inliers": [float(s.inliers) for s in stats.values() if s.inliers],
              "pnp_reprojection_error": [float(s.reprojection_error) for s in stats.values()
                                         if s.inliers]}
    with open(os.path.join(folder, "series.json"), "w") as f:
        json.dump(series, f)


def summarize_methods(results: list[MethodResult], regions: list[Metrics]) -> Metrics:
    """Step: pooled over the regions that did not fail (the transition flow's summary), plus
    End-Gap means, total method time and the failed-region count with reasons."""
    ok = [x for x in results if not x.failed]
    base = summarize([x.result for x in ok], regions)
    values, unavailable = dict(base.values), dict(base.unavailable)
    for key in ("end_gap_translation_m", "end_gap_rotation_deg", "registered_fraction"):
        vals = [v for m in regions for k, v in m.values.items() if k.endswith("/" + key)]
        if vals:
            values[key] = float(np.mean(vals))
        else:
            reasons = [w for m in regions for k, w in m.unavailable.items() if k.endswith("/" + key)]
            unavailable[key] = reasons[0] if reasons else "no region produced it"
    if not values.get("pnp_inliers"):  # no PnP evidence in any region (prescribed, ...)
        for key in ("pnp_inliers", "pnp_reproj_px"):
            values.pop(key, None)
            unavailable[key] = "the method reports no PnP inliers"
    values["method_s"] = float(sum(x.seconds for x in results))
    values["failed_regions"] = float(len(results) - len(ok))
    for x in results:
        if x.failed:
            unavailable[f"{x.region}/failure"] = x.failed
    if not ok:
        for key in ("psnr", "ssim", "rot_err_med_deg", "trans_err_med_m"):
            unavailable.setdefault(key, "every region failed")
    return Metrics(values, unavailable)
