"""Each sequence pose estimator on a small rendered sequence with known poses."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from engine.artifacts import FrameSequence
from engine.errors import InputError
from engine.geometry import pose_error
from engine.registry import registry


# 160x120 frames give ~200 SIFT features: COLMAP's initial-pair and registration floors are
# lowered (the spec's test_overrides)
SMALL_SFM = {"init_min_num_inliers": 30, "init_min_tri_angle": 4.0, "abs_pose_min_num_inliers": 15,
             "num_threads": 1}


def unposed(seq: FrameSequence) -> FrameSequence:
    """The frames as a generator would hand them over: poses unknown (NaN)."""
    frames = [dataclasses.replace(f, pose=np.full((4, 4), np.nan)) for f in seq.frames]
    return FrameSequence(frames, poses_known=False)


def errors(track, gt):
    return np.array([pose_error(p, g) for p, g, ok in zip(track.poses, gt, track.registered, strict=True) if ok])


@pytest.mark.parametrize("matching", ["sequential", "exhaustive"])
def test_colmap_registers_the_sequence_and_aligns_it_to_the_keyframes(room_sequence, matching):
    seq, gt = room_sequence
    est = registry().build("pose_estimator", "colmap", {"matching": matching, **SMALL_SFM})
    track = est.estimate(unposed(seq), seq.frames[0], seq.frames[-1])
    assert len(track.poses) == len(track.registered) == 10
    assert sum(track.registered) >= 8, track.registered
    assert track.registered[0] and track.registered[-1]
    # frame 0 is put exactly on the front keyframe; the 0 -> last distance matches the keyframes'
    np.testing.assert_allclose(track.poses[0], gt[0], atol=1e-9)
    d_est = np.linalg.norm(track.poses[-1][:3, 3] - track.poses[0][:3, 3])
    d_gt = np.linalg.norm(gt[-1][:3, 3] - gt[0][:3, 3])
    assert d_est == pytest.approx(d_gt, rel=1e-6)
    e = errors(track, gt)
    # ~200 features per 160x120 frame make this tiny SfM noisy (medians measured 0.25-1.7 deg,
    # 1.6-10 cm over runs); a sanity bound: poses follow the 0.8 m path, not garbage
    assert np.median(e[:, 0]) < 6.0 and np.median(e[:, 1]) < 0.25, e
    unregistered = [s.reason for s, ok in zip(track.stats, track.registered, strict=True) if not ok]
    assert all(unregistered)  # every unregistered frame says why


def test_keyframe_alignment_undoes_a_known_similarity(room_sequence):
    """Own-frame poses = GT under an unknown similarity (scale 0.37, rotation, shift): the
    alignment onto the two keyframes recovers every GT pose exactly."""
    from scipy.spatial.transform import Rotation

    from plugins.pose.colmap import align_to_keyframes

    _, gt = room_sequence
    S = np.eye(4)
    S[:3, :3] = 0.37 * Rotation.from_euler("xyz", [20, -35, 110], degrees=True).as_matrix()
    S[:3, 3] = [4.0, -2.0, 0.5]
    own = {}
    for i, T in enumerate(gt):
        P = np.eye(4)
        P[:3, :3] = S[:3, :3] @ T[:3, :3] / 0.37  # rotations compose; the scale acts on positions
        P[:3, 3] = S[:3, :3] @ T[:3, 3] + S[:3, 3]
        own[i] = P
    aligned = align_to_keyframes(own, len(gt) - 1, gt[0], gt[-1])
    for i, T in enumerate(gt):
        np.testing.assert_allclose(aligned[i], T, atol=1e-9)


def test_colmap_rejects_an_unknown_matching_mode(room_sequence):
    from engine.errors import ConfigError

    seq, _ = room_sequence
    est = registry().build("pose_estimator", "colmap", {"matching": "vocab"})
    with pytest.raises(ConfigError, match="sequential or exhaustive"):
        est.estimate(unposed(seq), seq.frames[0], seq.frames[-1])


def test_colmap_unaligned_sequence_is_reported_unregistered(room_sequence):
    """Frames that cannot be reconstructed (all identical) come back unregistered, not hidden."""
    seq, _ = room_sequence
    same = FrameSequence([dataclasses.replace(seq.frames[0], pose=np.full((4, 4), np.nan))
                          for _ in range(4)], poses_known=False)
    est = registry().build("pose_estimator", "colmap", SMALL_SFM)
    track = est.estimate(same, seq.frames[0], seq.frames[-1])
    assert not any(track.registered)
    assert all("not registered" in s.reason or "no keyframe alignment" in s.reason for s in track.stats)


def test_sift_chain_follows_the_sequence_from_the_front_keyframe(room_sequence):
    seq, gt = room_sequence
    est = registry().build("pose_estimator", "sift_chain",
                           {"localizer_settings": {"min_balance": 0.0, "min_inliers": 10}})
    track = est.estimate(unposed(seq), seq.frames[0], seq.frames[-1])
    assert track.registered[0] and sum(track.registered) >= 8, [s.reason for s in track.stats]
    e = errors(track, gt)
    # oracle depth is 8 % too deep before the frame-0 correction: the chain stays within a few cm
    assert np.median(e[:, 0]) < 1.0 and np.max(e[:, 1]) < 0.08, e


def test_sift_chain_with_uncorrected_depth_scale_drifts_more(room_sequence):
    """The chain's metric scale comes from the front keyframe's depth (the frame-0 scale/shift
    fit): a keyframe whose depth is 30 % off makes every later link's translation worse."""
    seq, gt = room_sequence
    est = registry().build("pose_estimator", "sift_chain",
                           {"localizer_settings": {"min_balance": 0.0, "min_inliers": 10}})
    good = errors(est.estimate(unposed(seq), seq.frames[0], seq.frames[-1]), gt)
    start = dataclasses.replace(seq.frames[0], depth=seq.frames[0].depth * 1.3)
    bad = errors(est.estimate(unposed(seq), start, seq.frames[-1]), gt)
    assert np.median(bad[:, 1]) > np.median(good[:, 1])


def test_prescribed_returns_the_requested_trajectory(room_sequence):
    seq, gt = room_sequence
    wanted = [g.copy() for g in gt]
    wanted[3][:3, 3] += 0.1
    frames = [dataclasses.replace(f, pose=w) for f, w in zip(seq.frames, wanted, strict=True)]
    est = registry().build("pose_estimator", "prescribed", {})
    track = est.estimate(FrameSequence(frames, poses_known=False), frames[0], frames[-1])
    assert all(track.registered)
    for p, w in zip(track.poses, wanted, strict=True):
        np.testing.assert_array_equal(p, w)
    with pytest.raises(InputError, match="requested pose"):
        est.estimate(unposed(seq), seq.frames[0], seq.frames[-1])
