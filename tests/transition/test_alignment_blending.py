"""Depth alignment (eq. 4) and blending (Laplacian pyramid, volumetric 3D filter)."""

import numpy as np
import pytest

from engine.artifacts import SPACE_A, SPACE_T, Frame
from engine.errors import InputError
from engine.testing.samples import camera
from engine.geometry import look_at
from flows.transition.alignment import align_depth, masked_mae
from flows.transition.blending import inside_boxes, laplacian_blend, volumetric_blend


def test_alignment_recovers_known_scale_and_shift_ignoring_masked_pixels():
    rng = np.random.default_rng(0)
    rendered = rng.uniform(1.0, 5.0, (48, 64)).astype(np.float32)
    mask = np.zeros_like(rendered, bool)
    mask[10:30, 20:40] = True
    est = ((rendered - 0.3) / 1.7).astype(np.float32)  # so 1.7 * est + 0.3 == rendered
    est[mask] = 50.0  # garbage inside M must not influence the fit
    al = align_depth(est, rendered, mask)
    assert al.scale == pytest.approx(1.7, abs=1e-4)
    assert al.shift == pytest.approx(0.3, abs=1e-4)
    assert al.pixels == int((~mask).sum())
    assert masked_mae(al.apply(est), rendered, ~mask) < 1e-4
    assert masked_mae(al.apply(est), rendered, mask) > 10


def flat_floor_view(h=60, w=80):
    """A straight-down view from 2.2 m: the empty floor (one constant z-depth) everywhere but a
    band M where a 0.9 m-high structure rises (depth 1.3 m)."""
    depth = np.full((h, w), 2.2, np.float32)
    mask = np.zeros((h, w), bool)
    mask[:, 30:50] = True
    depth[:, 36:44] = 1.3
    return depth, mask


def test_alignment_of_a_flat_floor_view_keeps_the_structure_depth():
    """Regression (suite pair 0): outside M the rendered depth is constant, so eq. 4's scale is
    not identifiable; the least-squares slope used to collapse to ~0 (a flat 'aligned' depth,
    MAE 0.28 m inside M for every candidate). The scale-only fit undoes the estimator's bias."""
    import cv2

    depth, mask = flat_floor_view()
    noise = cv2.resize(np.random.default_rng(3).standard_normal((6, 8)).astype(np.float32),
                       depth.shape[::-1], interpolation=cv2.INTER_CUBIC)
    est = (1.08 * depth + 0.05) * (1.0 + 0.01 * noise / noise.std())  # the oracle's error model
    al = align_depth(est, depth, mask)
    assert al.scale_only and al.shift == 0.0
    assert al.scale == pytest.approx(2.2 / (1.08 * 2.2 + 0.05), rel=0.01)
    assert masked_mae(al.apply(est), depth, mask) < 0.05
    # the structure is still told apart from the floor: a candidate that leaves it out fails
    flat = (1.08 * np.full_like(depth, 2.2) + 0.05).astype(np.float32)
    assert masked_mae(align_depth(flat, depth, mask).apply(flat), depth, mask) > 0.25


def test_alignment_with_depth_spread_keeps_the_shift():
    depth, mask = flat_floor_view()
    depth = depth + np.linspace(0.0, 0.6, depth.shape[1], dtype=np.float32)[None, :]  # a tilted view
    al = align_depth(1.08 * depth + 0.05, depth, mask)
    assert not al.scale_only
    assert al.scale == pytest.approx(1 / 1.08, rel=1e-4) and al.shift == pytest.approx(-0.05 / 1.08, abs=1e-4)


def test_alignment_needs_anchor_pixels():
    d = np.ones((8, 8), np.float32)
    with pytest.raises(InputError, match="unmasked pixels"):
        align_depth(d, d, np.ones((8, 8), bool))


@pytest.mark.parametrize("shape", [(64, 80), (61, 83)])
def test_laplacian_blend_equals_inputs_far_from_the_border(shape):
    rng = np.random.default_rng(1)
    fg = rng.random(shape + (3,)).astype(np.float32)
    bg = rng.random(shape + (3,)).astype(np.float32)
    mask = np.zeros(shape, np.float32)
    mask[:, : shape[1] // 2] = 1.0
    out = laplacian_blend(fg, bg, mask, levels=5)
    assert out.shape == fg.shape
    margin = 24  # the coarsest level (1/16) spreads the border this far at most
    np.testing.assert_allclose(out[:, : shape[1] // 2 - margin], fg[:, : shape[1] // 2 - margin], atol=2e-3)
    np.testing.assert_allclose(out[:, shape[1] // 2 + margin:], bg[:, shape[1] // 2 + margin:], atol=2e-3)
    mid = out[:, shape[1] // 2 - 2: shape[1] // 2 + 2]
    assert not np.allclose(mid, fg[:, shape[1] // 2 - 2: shape[1] // 2 + 2], atol=2e-3)


def test_volumetric_blend_keeps_only_points_inside_the_transition_boxes():
    cam = camera(64, 48)
    pose = look_at(np.zeros(3), np.array([1.0, 0.0, 0.0]))  # looks along +x
    rendered_depth = np.tile(np.linspace(2.5, 3.5, 64, dtype=np.float32), (48, 1))
    rendered_depth[:, 16:48] = 3.0  # the placeholder surface
    space = np.full((48, 64), SPACE_A, np.uint8)
    space[:, 16:48] = SPACE_T
    rendered = Frame(np.full((48, 64, 3), 0.2, np.float32), cam, pose, depth=rendered_depth, space=space)
    est = rendered_depth.copy()
    est[:, 16:32] = 2.0   # generated surface at x = 2 m: inside the box
    est[:, 32:48] = 1.0   # x = 1 m: outside the box -> rejected, takes rendered depth and colour
    generated = np.full((48, 64, 3), 0.9, np.float32)
    box = np.array([[1.8, -5.0, -5.0], [3.2, 5.0, 5.0]])
    out = volumetric_blend(generated, est, rendered, [box], feather_px=0)
    assert out.mask[:, 18:30].all() and not out.mask[:, 34:46].any()
    np.testing.assert_allclose(out.depth[:, 18:30], 2.0, atol=1e-4)
    np.testing.assert_allclose(out.depth[:, 34:46], 3.0, atol=1e-6)
    np.testing.assert_allclose(out.image[:, 34:46], 0.2, atol=1e-6)  # rejected: rendered RGB
    assert out.image[:, 20:28].mean() > 0.45  # generated colour enters (multi-band mixes a narrow strip)


def test_inside_boxes():
    pts = np.array([[0.0, 0, 0], [1.5, 0, 0], [0.5, 0.5, 0.5]])
    box = np.array([[0.0, 0, 0], [1.0, 1, 1]])
    assert inside_boxes(pts, [box]).tolist() == [True, False, True]
    assert inside_boxes(pts, [box], margin=0.6).tolist() == [True, True, True]
