"""Offline generators: warp video round trip, oracle depth error model, blueprint candidates."""

import numpy as np
import pytest

from engine.artifacts import InpaintRequest, VideoRequest
from engine.geometry import interpolate_poses, look_at
from engine.testing.samples import frame
from flows.transition.alignment import align_depth, masked_mae
from plugins.video.warp import forward_warp


def test_forward_warp_to_its_own_pose_is_the_identity():
    f = frame(64, 48, depth=2.0)
    image, depth, written = forward_warp(f, f.pose)
    assert written.mean() > 0.99
    np.testing.assert_allclose(image[written], f.image[written], atol=1e-6)
    np.testing.assert_allclose(depth[written], 2.0, atol=1e-5)


def test_forward_warp_moves_a_plane_and_leaves_holes_marked():
    f = frame(64, 48, depth=2.0)
    moved = look_at(np.array([0.0, 0.3, 0.0]), np.array([1.0, 0.3, 0.0]))  # 0.3 m to the left
    image, depth, written = forward_warp(f, moved)
    assert 0.5 < written.mean() < 0.99  # part of the view now sees beyond the plane's edge
    fx = f.camera.K[0, 0]
    shift = int(round(fx * 0.3 / 2.0))  # parallax of a plane at 2 m
    np.testing.assert_allclose(image[10:40, 20 + shift], f.image[10:40, 20], atol=1e-6)


def test_warp_video_ends_are_the_keyframes(make_plugin):
    a = frame(64, 48, depth=2.0, with_mask=False)
    b = frame(64, 48, depth=2.0, with_mask=False)
    b.pose = look_at(np.array([0.0, 0.2, 0.0]), np.array([1.0, 0.2, 0.0]))
    traj = interpolate_poses(a.pose, b.pose, np.linspace(0, 1, 5))
    seq = make_plugin("video", "warp").generate(VideoRequest(a, b, frames=5, trajectory=traj))
    assert len(seq.frames) == 5 and not seq.poses_known
    np.testing.assert_array_equal(seq.frames[0].image, a.image)
    np.testing.assert_allclose(seq.frames[2].pose, traj[2])
    assert np.all(seq.frames[2].depth > 0)


def test_oracle_depth_error_model_is_undone_by_alignment(make_plugin):
    f = frame(64, 48, depth=2.0)
    f.depth = np.tile(np.linspace(1.5, 3.5, 64, dtype=np.float32), (48, 1))
    est = make_plugin("depth", "oracle", scale_bias=1.2, shift_bias=0.3, edge_blur_px=0.0,
                      noise=0.0).estimate(f)
    assert masked_mae(est, f.depth, np.ones_like(f.mask)) > 0.5
    al = align_depth(est, f.depth, f.mask)
    assert al.scale == pytest.approx(1 / 1.2, rel=1e-3)
    assert masked_mae(al.apply(est), f.depth, f.mask) < 1e-3


def test_blueprint_candidates_differ_and_some_leave_the_blueprint(composite, renderer, make_plugin,
                                                                  keyframes_params):
    from flows.transition.keyframes import plan_side_views, render_view

    view = render_view(plan_side_views(composite, renderer, keyframes_params)[0], composite, renderer)
    req = InpaintRequest(view=view, prompt=composite.prompt, candidates=3, seed=5, context=composite.scene)
    cands = make_plugin("inpainter", "blueprint").inpaint(req)
    assert [c.name.endswith("implausible") for c in cands] == [False, False, True]
    assert not np.allclose(cands[0].image, cands[1].image)  # seeded, different materials
    M = view.mask
    assert np.abs(cands[0].depth[M] - view.depth[M]).mean() < 0.05  # on the blueprint
    assert np.abs(cands[2].depth[M] - view.depth[M]).mean() > 0.25  # off it
