"""Evaluation with the seed's protocol (section 6.1) plus ground-truth pose errors.

Held-out generated frames (of each region's first video) are left out of a reconstruction made
from the rest (keyframes + anchors); PSNR / SSIM / LPIPS are measured inside the transition mask
(s = T) of the held-out views, rendered at the pose the generator really used. Because the
generator knows its poses, the rotation / translation error of every localized frame and the
fraction of frames localized are reported too, and Inliers / Reproj as the seed's Table 2
defines them (the `epipolar` metric slot): SIFT matches between the first video's generated
frames, each at the pose the method estimated for it, and the anchor pixels of the region's two
keyframes that satisfy the epipolar constraint, and their mean reprojection error. The same
frames and keyframes for every method, so the figures compare methods (prescribed and colmap
included). The localizer's own PnP-RANSAC statistics stay as `pnp_inliers` / `pnp_reproj_px`:
diagnostics of the loop (capped by the A/B balancing), not a comparison metric."""

from __future__ import annotations

import numpy as np

from engine.artifacts import SPACE_T, Frame, Metrics
from engine.errors import InputError
from engine.geometry import pose_error
from engine.stages import Metric, Reconstructor, Renderer
from flows.transition.anchoring import AnchoringResult, RegionVideo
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


def first_video_at_estimated_poses(result: AnchoringResult, video: RegionVideo) -> list[Frame]:
    """The inner frames of the region's shared first video (as generated) that the method
    registered, each carrying the pose the method estimated for it (the keyframes, frames 0 and
    n - 1, are left out: they are the references)."""
    if video.region != result.region:
        raise InputError(f"evaluation: video of region {video.region} given for {result.region}")
    poses = {lf.index: lf.anchor.pose for lf in result.localized if lf.video == 0}
    n = len(video.frames)
    return [Frame(f.image, f.camera, np.asarray(poses[i], np.float64), name=f"v0/{i}")
            for i, f in enumerate(video.frames) if 0 < i < n - 1 and i in poses]


def geometric_consistency(result: AnchoringResult, video: RegionVideo, epipolar: Metric,
                          per_frame: bool = False) -> tuple[Metrics, list[Metrics]]:
    """Inliers / Reproj (seed Table 2) of one region: `r/inliers` (mean per scored frame),
    `r/reproj_px` (mean over all inliers), `r/reproj_median_px` (their median),
    `r/geo_frames` (frames scored), `r/geo_matches`,
    `r/geo_inlier_total`; with `per_frame`, also each frame's Metrics (for series)."""
    r = result.region
    frames = first_video_at_estimated_poses(result, video)
    keys = [result.start, result.end]
    if not frames:
        why = "the method registered no inner frame of the first video"
        return Metrics({f"{r}/geo_frames": 0.0}, {f"{r}/inliers": why, f"{r}/reproj_px": why}), []
    m = epipolar.compute(frames, keys)
    names = {"geo_inliers": "inliers", "geo_reproj_px": "reproj_px",
             "geo_reproj_median_px": "reproj_median_px"}
    values = {f"{r}/{names.get(k, k)}": v for k, v in m.values.items()}
    unavailable = {f"{r}/{names.get(k, k)}": v for k, v in m.unavailable.items()}
    per = [epipolar.compute([f], keys) for f in frames] if per_frame else []
    return Metrics(values, unavailable), per


def _region_video(videos: list[RegionVideo] | None, region: str) -> RegionVideo | None:
    return next((v for v in videos or [] if v.region == region), None)


def evaluate_region(result: AnchoringResult, composite: Composite, base: SelectedKeyframe,
                    reconstructor: Reconstructor, renderer: Renderer, psnr: Metric, ssim: Metric,
                    lpips: Metric, params: dict, epipolar: Metric | None = None,
                    videos: list[RegionVideo] | None = None) -> Metrics:
    """Step (mapped over regions): held-out NVS quality inside T and the geometric statistics.
    `epipolar` and `videos` (the shared first videos) give Inliers / Reproj; without them those
    are left out (the baselines flow computes them itself, for its per-frame series)."""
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
        values[f"{r}/pnp_inliers"] = float(np.mean([s.inliers for s in stats]))
        values[f"{r}/pnp_reproj_px"] = float(np.mean([s.reprojection_error for s in stats]))
    video = _region_video(videos, r)
    if epipolar is not None and video is not None:
        geo, _ = geometric_consistency(result, video, epipolar)
        values.update(geo.values)
        unavailable.update(geo.unavailable)
    elif epipolar is not None:
        unavailable[f"{r}/inliers"] = unavailable[f"{r}/reproj_px"] = \
            f"no shared first video of region {r} was given to the evaluation"
    return Metrics(values, unavailable)


def _weighted(regions: list[Metrics], key: str, weight: str) -> float | None:
    """Mean of the regions' `r/key` weighted by their `r/weight` (frames behind each figure)."""
    pairs = [(v, m.values.get(k[: -len(key)] + weight, 0.0)) for m in regions
             for k, v in m.values.items() if k.endswith("/" + key)]
    total = sum(w for _, w in pairs)
    return float(sum(v * w for v, w in pairs) / total) if total > 0 else None


def summarize(results: list[AnchoringResult], regions: list[Metrics]) -> Metrics:
    """Step: the flow's headline figures over all regions (Table 2 columns + GT pose errors)."""
    values: dict[str, float] = {}
    unavailable: dict[str, str] = {}
    values.update(_pose_summary(results))
    # Inliers per scored frame, Reproj per inlier, over all regions
    for key, weight in (("inliers", "geo_frames"), ("reproj_px", "geo_inlier_total")):
        v = _weighted(regions, key, weight)
        if v is not None:
            values[key] = v
        else:
            _first_reason(regions, key, unavailable)
    # medians do not pool: the mean of the regions' medians, weighted by their inliers
    v = _weighted(regions, "reproj_median_px", "geo_inlier_total")
    if v is not None:
        values["reproj_median_px"] = v
    frames = _region_values(regions, "geo_frames")
    if frames:
        values["geo_frames"] = float(sum(frames))
    for name in ("psnr", "ssim", "lpips"):
        vals = _region_values(regions, name)
        if vals:
            values[name] = float(np.mean(vals))
        else:
            _first_reason(regions, name, unavailable)
    return Metrics(values, unavailable)


def _pose_summary(results: list[AnchoringResult]) -> dict[str, float]:
    """GT pose errors (median, max), localized fraction and count, videos, PnP statistics."""
    values: dict[str, float] = {}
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
        values["pnp_inliers"] = float(np.mean([s.inliers for s in stats]))
        values["pnp_reproj_px"] = float(np.mean([s.reprojection_error for s in stats]))
    return values


def _region_values(regions: list[Metrics], key: str) -> list[float]:
    """Every region's `<region>/<key>` value."""
    return [v for m in regions for k, v in m.values.items() if k.endswith("/" + key)]


def _first_reason(regions: list[Metrics], key: str, unavailable: dict[str, str]) -> None:
    """The first region's reason for `<region>/<key>` being unavailable, as the pooled reason."""
    reasons = [why for m in regions for k, why in m.unavailable.items() if k.endswith("/" + key)]
    if reasons:
        unavailable[key] = reasons[0]
