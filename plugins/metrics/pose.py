"""Pose metrics: per-frame errors, ATE after SE(3)/Sim(3) Umeyama alignment, End-Gap."""

from __future__ import annotations

import numpy as np

from engine.artifacts import Metrics, PoseTrack
from engine.errors import InputError
from engine.geometry import pose_error
from engine.stages import Metric
from plugins.metrics import PoseConfig
from plugins.metrics.inputs import poses_of


def umeyama(src: np.ndarray, dst: np.ndarray, with_scale: bool = True):
    """(s, R, t) minimising sum |dst_i - (s R src_i + t)|^2 (Umeyama 1991); Nx3 inputs."""
    src, dst = np.asarray(src, np.float64), np.asarray(dst, np.float64)
    if src.shape != dst.shape or src.ndim != 2 or src.shape[1] != 3:
        raise InputError(f"umeyama: expected two Nx3 point sets, got {src.shape} and {dst.shape}")
    n = len(src)
    mu_s, mu_d = src.mean(axis=0), dst.mean(axis=0)
    xs, xd = src - mu_s, dst - mu_d
    U, D, Vt = np.linalg.svd(xd.T @ xs / n)
    S = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:  # reflection: flip the weakest axis
        S[2, 2] = -1.0
    R = U @ S @ Vt
    var_s = float((xs ** 2).sum() / n)
    s = float(np.trace(np.diag(D) @ S) / var_s) if with_scale and var_s > 0 else 1.0
    t = mu_d - s * R @ mu_s
    return s, R, t


def per_frame_errors(estimated, reference) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rotation errors deg, translation errors m, registered mask) frame by frame; frames the
    estimate did not register get NaN."""
    est, reg = poses_of(estimated, "pose prediction")
    ref, _ = poses_of(reference, "pose reference")
    if len(est) != len(ref):
        raise InputError(f"pose: {len(est)} estimated poses but {len(ref)} reference poses")
    rot = np.full(len(est), np.nan)
    trans = np.full(len(est), np.nan)
    for i in np.flatnonzero(reg):
        rot[i], trans[i] = pose_error(est[i], ref[i])
    return rot, trans, reg


def ate(estimated, reference, with_scale: bool) -> tuple[float, float]:
    """(RMSE of camera centres after Umeyama alignment of the estimate onto the reference, scale)
    over the registered frames."""
    est, reg = poses_of(estimated, "pose prediction")
    ref, _ = poses_of(reference, "pose reference")
    c_est = np.array([est[i][:3, 3] for i in np.flatnonzero(reg)])
    c_ref = np.array([ref[i][:3, 3] for i in np.flatnonzero(reg)])
    s, R, t = umeyama(c_est, c_ref, with_scale)
    aligned = s * c_est @ R.T + t
    return float(np.sqrt(np.mean(np.sum((aligned - c_ref) ** 2, axis=1)))), s


class PoseErrors(Metric):
    """prediction: estimated T_world_cam poses (PoseTrack, list of 4x4, Nx4x4); reference: the
    ground-truth poses, same count. mask: optional N bool selecting frames. Values: median/mean
    rotation error (deg) and translation error (m) per frame (not aligned; unavailable when a
    PoseTrack says its poses are in their own frame), ATE RMSE (m) after SE(3) and Sim(3)
    alignment, the Sim(3) scale, and the registered fraction."""

    Config = PoseConfig

    def compute(self, prediction, reference, mask=None) -> Metrics:
        est, reg = poses_of(prediction, "pose prediction")
        ref, _ = poses_of(reference, "pose reference")
        if len(est) != len(ref):
            raise InputError(f"pose: {len(est)} estimated poses but {len(ref)} reference poses")
        if mask is not None:
            keep = np.asarray(mask, dtype=bool).reshape(-1)
            if len(keep) != len(est):
                raise InputError(f"pose: mask has {len(keep)} entries for {len(est)} frames")
            est = [p for p, k in zip(est, keep, strict=True) if k]
            ref = [p for p, k in zip(ref, keep, strict=True) if k]
            reg = reg[keep]
        values = {"registered_fraction": float(reg.mean()) if len(reg) else 0.0,
                  "frames": float(len(reg))}
        unavailable = {}
        track = PoseTrack(est, list(reg))
        own_frame = isinstance(prediction, PoseTrack) and prediction.frame != "world"
        rot, trans, _ = per_frame_errors(track, ref)
        if own_frame:
            reason = "poses are in the estimator's own frame; compare the ATE values"
            unavailable.update({k: reason for k in ("rot_err_median_deg", "trans_err_median_m",
                                                    "rot_err_mean_deg", "trans_err_mean_m")})
        elif reg.any():
            values.update(rot_err_median_deg=float(np.nanmedian(rot)),
                          trans_err_median_m=float(np.nanmedian(trans)),
                          rot_err_mean_deg=float(np.nanmean(rot)),
                          trans_err_mean_m=float(np.nanmean(trans)))
        if int(reg.sum()) >= self.config.min_frames_sim3:
            values["ate_se3_rmse_m"], _ = ate(track, ref, with_scale=False)
            values["ate_sim3_rmse_m"], values["sim3_scale"] = ate(track, ref, with_scale=True)
        else:
            reason = f"fewer than {self.config.min_frames_sim3} registered frames"
            unavailable.update({"ate_se3_rmse_m": reason, "ate_sim3_rmse_m": reason})
        return Metrics(values, unavailable)

    def example_inputs(self) -> tuple:
        return _example_poses() + (None,)

    umeyama = staticmethod(umeyama)
    per_frame_errors = staticmethod(per_frame_errors)
    ate = staticmethod(ate)


def end_gap(estimated_last: np.ndarray, far_keyframe: np.ndarray) -> tuple[float, float]:
    """(translation m, rotation deg) between the estimated pose of the last frame and the known
    far keyframe pose."""
    rot, trans = pose_error(np.asarray(estimated_last, np.float64),
                            np.asarray(far_keyframe, np.float64))
    return trans, rot


class EndGap(Metric):
    """prediction: the estimated pose of the last frame (4x4), or a PoseTrack/pose list whose last
    entry is used; reference: the far keyframe's known pose (4x4, or a list: its last entry).
    Values `end_gap_translation_m`, `end_gap_rotation_deg`."""

    Config = PoseConfig

    def compute(self, prediction, reference, mask=None) -> Metrics:
        est, reg = poses_of(prediction, "end_gap prediction")
        ref, _ = poses_of(reference, "end_gap reference")
        if not est or not ref:
            raise InputError("end_gap: needs at least one estimated pose and the keyframe pose")
        if not reg[-1]:
            reason = "the last frame was not registered"
            return Metrics(unavailable={"end_gap_translation_m": reason,
                                        "end_gap_rotation_deg": reason})
        trans, rot = end_gap(est[-1], ref[-1])
        return Metrics(values={"end_gap_translation_m": trans, "end_gap_rotation_deg": rot})

    def example_inputs(self) -> tuple:
        est, ref = _example_poses()
        return est, ref[-1], None

    end_gap = staticmethod(end_gap)


def _example_poses(n: int = 6) -> tuple:
    """A curved reference trajectory and an estimate with drift that grows along it."""
    from engine.geometry import look_at

    ref, est = [], []
    for i in range(n):
        a = 0.3 * i
        eye = np.array([2 * np.cos(a), 2 * np.sin(a), 1.5])
        T = look_at(eye, np.zeros(3))
        ref.append(T)
        drift = look_at(eye + 0.02 * i, np.array([0.0, 0.05 * i, 0.0]))
        est.append(drift)
    return est, ref
