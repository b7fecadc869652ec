"""Evaluation with the seed's protocol (section 6.1) plus ground-truth pose errors.

Held-out generated frames (of each region's first video) are left out of a reconstruction made
from the rest (keyframes + anchors); PSNR / SSIM / LPIPS are measured inside the transition mask
(s = T) of the held-out views, rendered at the pose the generator really used. Because the
generator knows its poses, the rotation / translation error of every localized frame and the
fraction of frames localized are reported too, and Inliers / Reproj as in the seed's Table 2."""

from __future__ import annotations

import numpy as np

from engine.artifacts import SPACE_T, Frame, Metrics
from engine.geometry import pose_error
from engine.stages import Metric, Reconstructor, Renderer
from flows.transition.anchoring import AnchoringResult
from flows.transition.composition import Composite
from flows.transition.reconstruction import final_scene, transition_only
from flows.transition.selection import SelectedKeyframe


def training_frames(result: AnchoringResult, base: SelectedKeyframe | None = None) -> list[Frame]:
    """Keyframes + every localized anchor except the held-out frames of the first video."""
    held = {h.index for h in result.heldout}
    frames = [result.start, result.end] + ([base.blended] if base is not None else [])
    frames += [lf.anchor for lf in result.localized if not (lf.video == 0 and lf.index in held)]
    return [transition_only(f) for f in frames]


def pose_errors(result: AnchoringResult) -> np.ndarray:
    """N x 2 (rotation deg, translation m) of every localized frame against the generator's pose."""
    errs = [pose_error(lf.anchor.pose, lf.gt_pose) for lf in result.localized]
    return np.asarray(errs, np.float64).reshape(-1, 2)


def localized_fraction(result: AnchoringResult) -> float:
    """Localized frames over the frames the final result covers (localized + left unlocalized)."""
    n = len(result.localized)
    return n / max(1, n + result.unlocalized)


def evaluate_region(result: AnchoringResult, composite: Composite, base: SelectedKeyframe,
                    reconstructor: Reconstructor, renderer: Renderer, psnr: Metric, ssim: Metric,
                    lpips: Metric, params: dict) -> Metrics:
    """Step (mapped over regions): held-out NVS quality inside T and the geometric statistics."""
    r = result.region
    values: dict[str, float] = {}
    unavailable: dict[str, str] = {}
    recon = final_scene(composite, reconstructor.reconstruct(training_frames(result, base)))
    per: dict[str, list[float]] = {"psnr": [], "ssim": [], "lpips": []}
    cam = result.start.camera
    for h in result.heldout:
        pred = renderer.render(recon, cam, h.gt_pose)
        mask = renderer.render(composite.scene, cam, h.gt_pose).space == SPACE_T
        for name, metric in (("psnr", psnr), ("ssim", ssim), ("lpips", lpips)):
            if metric is None:
                continue
            m = metric.compute(pred.image, h.image, mask)
            if name in m.values and np.isfinite(m.values[name]):
                per[name].append(m.values[name])
            for k, why in m.unavailable.items():
                unavailable[f"{r}/{k}"] = why
    for name, vals in per.items():
        if vals:
            values[f"{r}/{name}"] = float(np.mean(vals))
    errs = pose_errors(result)
    if len(errs):
        values[f"{r}/rot_err_med_deg"] = float(np.median(errs[:, 0]))
        values[f"{r}/trans_err_med_m"] = float(np.median(errs[:, 1]))
    else:
        unavailable[f"{r}/rot_err_med_deg"] = "no frame localized"
    values[f"{r}/localized_fraction"] = localized_fraction(result)
    values[f"{r}/localized"] = float(len(result.localized))
    values[f"{r}/videos"] = float(result.videos)
    stats = [lf.stats for lf in result.localized]
    if stats:
        values[f"{r}/inliers"] = float(np.mean([s.inliers for s in stats]))
        values[f"{r}/reproj_px"] = float(np.mean([s.reprojection_error for s in stats]))
    return Metrics(values, unavailable)


def summarize(results: list[AnchoringResult], regions: list[Metrics]) -> Metrics:
    """Step: the flow's headline figures over all regions (Table 2 columns + GT pose errors)."""
    values: dict[str, float] = {}
    unavailable: dict[str, str] = {}
    errs = np.concatenate([pose_errors(r) for r in results]) if results else np.zeros((0, 2))
    if len(errs):
        values["rot_err_med_deg"] = float(np.median(errs[:, 0]))
        values["trans_err_med_m"] = float(np.median(errs[:, 1]))
        values["rot_err_max_deg"] = float(np.max(errs[:, 0]))
        values["trans_err_max_m"] = float(np.max(errs[:, 1]))
    n_loc = sum(len(r.localized) for r in results)
    n_left = sum(r.unlocalized for r in results)
    values["localized_fraction"] = n_loc / max(1, n_loc + n_left)
    values["localized_frames"] = float(n_loc)
    values["videos"] = float(sum(r.videos for r in results))
    stats = [lf.stats for r in results for lf in r.localized]
    if stats:
        values["inliers"] = float(np.mean([s.inliers for s in stats]))
        values["reproj_px"] = float(np.mean([s.reprojection_error for s in stats]))
    for name in ("psnr", "ssim", "lpips"):
        vals = [v for m in regions for k, v in m.values.items() if k.endswith("/" + name)]
        if vals:
            values[name] = float(np.mean(vals))
        else:
            reasons = [why for m in regions for k, why in m.unavailable.items() if k.endswith("/" + name)]
            if reasons:
                unavailable[name] = reasons[0]
    return Metrics(values, unavailable)
