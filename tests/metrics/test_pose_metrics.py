"""Umeyama on a known similarity, ATE, per-frame errors, End-Gap."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from engine.artifacts import PoseTrack
from engine.errors import InputError
from engine.geometry import make_pose
from engine.registry import registry


def metric(name, **overrides):
    cls = registry().get("metric", name).load_class()
    return cls(cls.Config(**overrides))


def trajectory(n=12, seed=0):
    rng = np.random.default_rng(seed)
    centres = np.cumsum(rng.normal(0, 0.3, (n, 3)), axis=0)
    rots = Rotation.random(n, random_state=seed).as_matrix()
    return [make_pose(R, c) for R, c in zip(rots, centres, strict=True)]


def similarity(poses, s, R, t):
    """Apply x -> s R x + t to the world (rotations rotate, centres move and scale)."""
    return [make_pose(R @ T[:3, :3], s * R @ T[:3, 3] + t) for T in poses]


def test_umeyama_recovers_a_known_similarity():
    pose_metric = metric("pose")
    rng = np.random.default_rng(1)
    src = rng.normal(size=(20, 3))
    R = Rotation.from_euler("xyz", [20, -35, 70], degrees=True).as_matrix()
    t = np.array([1.0, -2.0, 0.5])
    s, R_est, t_est = pose_metric.umeyama(src, 2.5 * src @ R.T + t, with_scale=True)
    assert s == pytest.approx(2.5)
    np.testing.assert_allclose(R_est, R, atol=1e-9)
    np.testing.assert_allclose(t_est, t, atol=1e-9)
    s1, R1, _ = pose_metric.umeyama(src, src @ R.T + t, with_scale=False)
    assert s1 == 1.0 and np.allclose(R1, R)


def test_ate_is_zero_after_alignment_and_per_frame_errors_are_exact():
    gt = trajectory()
    R = Rotation.from_euler("z", 30, degrees=True).as_matrix()
    est = similarity(gt, 0.5, R, np.array([3.0, 0.0, 1.0]))
    v = metric("pose").compute(est, gt).values
    assert v["ate_sim3_rmse_m"] == pytest.approx(0.0, abs=1e-9)
    assert v["sim3_scale"] == pytest.approx(2.0)  # maps the estimate back onto the reference
    assert v["ate_se3_rmse_m"] > 0.01  # a rigid alignment cannot undo the scale
    assert v["rot_err_median_deg"] == pytest.approx(30.0, abs=1e-6)  # unaligned rotations
    rigid = similarity(gt, 1.0, R, np.zeros(3))
    assert metric("pose").compute(rigid, gt).values["ate_se3_rmse_m"] == pytest.approx(0, abs=1e-9)


def test_translation_error_median_and_registered_frames():
    gt = trajectory(5)
    est = [T.copy() for T in gt]
    for i, d in enumerate([0.1, 0.2, 0.3, 0.4, 5.0]):
        est[i][:3, 3] += [d, 0, 0]
    track = PoseTrack(est, registered=[True, True, True, True, False], frame="world")
    v = metric("pose").compute(track, gt).values
    assert v["trans_err_median_m"] == pytest.approx(0.25)
    assert v["rot_err_median_deg"] == pytest.approx(0.0, abs=1e-6)
    assert v["registered_fraction"] == pytest.approx(0.8)
    own = PoseTrack(est, registered=[True] * 5, frame="own")
    out = metric("pose").compute(own, gt)
    assert "rot_err_median_deg" in out.unavailable and "ate_sim3_rmse_m" in out.values
    with pytest.raises(InputError, match="4 estimated poses but 5"):
        metric("pose").compute(est[:4], gt)


def test_end_gap_of_the_last_frame():
    gt = trajectory(6)
    far = gt[-1]
    last = far.copy()
    last[:3, :3] = Rotation.from_euler("y", 4, degrees=True).as_matrix() @ far[:3, :3]
    last[:3, 3] += [0.0, 0.3, 0.4]
    v = metric("end_gap").compute(gt[:-1] + [last], far).values
    assert v["end_gap_translation_m"] == pytest.approx(0.5)
    assert v["end_gap_rotation_deg"] == pytest.approx(4.0)
    lost = PoseTrack(gt, registered=[True] * 5 + [False])
    assert "end_gap_translation_m" in metric("end_gap").compute(lost, far).unavailable
