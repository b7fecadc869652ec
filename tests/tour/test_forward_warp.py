"""Forward warping: identity and rotation round trips, nearest wins, holes are flags not colours."""

import numpy as np
import pytest

from engine import geometry
from engine.artifacts import Panorama
from engine.errors import InputError
from engine.testing import samples
from plugins.viewsynth import ForwardWarpConfig
from plugins.viewsynth.forward_warp import ForwardWarp, warp, zbuffer


def test_identity_pose_reproduces_the_source_exactly():
    p = samples.panorama(64)
    img, rng, written = warp(p.image, p.depth, p.pose, p.pose)
    assert written.all()
    np.testing.assert_array_equal(img, p.image)
    np.testing.assert_allclose(rng, p.depth, rtol=1e-5)


def test_yaw_by_a_quarter_turn_is_a_column_roll():
    p = samples.panorama(64)
    w = p.image.shape[1]
    target = geometry.yaw_pose(p.pose[:3, 3], np.pi / 2)
    img, _, written = warp(p.image, p.depth, p.pose, target)
    assert written.all()
    # the target looks 90 deg further counter-clockwise: world longitude L is at target L - 90
    np.testing.assert_allclose(img, np.roll(p.image, -w // 4, axis=1), atol=1e-6)


def test_zbuffer_keeps_the_nearest_point_whatever_the_order():
    pix = [np.array([5, 5, 5, 2])]
    dist = np.array([3.0, 1.0, 2.0, 4.0], np.float32)
    for order in ([0, 1, 2, 3], [2, 1, 0, 3]):
        o = np.array(order)
        d = dist[o]
        key = ((d * 1000).astype(np.int64) << 32) | np.arange(4)
        win = zbuffer([pix[0][o]], [key], 8)
        assert o[win[5]] == 1 and o[win[2]] == 3 and win[0] == -1


def _pillar_scene(height=64):
    """The sample room seen from its centre, with a near pillar (range 1 m) around longitude 0."""
    p = samples.panorama(height)
    h, w = p.depth.shape
    lon, lat = geometry.equirect_to_lonlat(*geometry.pixel_grid(w, h), w, h)
    pillar = (np.abs(lon) < 0.25) & (np.abs(lat) < 0.6)
    depth = p.depth.copy()
    depth[pillar] = 1.0 / np.cos(lon[pillar]) / np.cos(lat[pillar])
    image = p.image.copy()
    image[pillar] = [1.0, 0.0, 0.0]
    return Panorama(image, p.pose, depth=depth.astype(np.float32), name="pillar"), pillar


def test_the_nearer_surface_wins_and_uncovers_a_hole_when_moving_sideways():
    src, pillar = _pillar_scene()
    synth = ForwardWarp(ForwardWarpConfig(fill="none"))
    moved = synth.synthesize(src, geometry.yaw_pose(src.pose[:3, 3] + [0.0, 0.4, 0.0]))
    h, w = pillar.shape
    band = slice(h // 2 - 4, h // 2 + 4)
    red = (moved.image[band, :, 0] > 0.99) & (moved.image[band, :, 1] < 0.01)
    assert red.sum() > 0.8 * pillar[band].sum()  # the pillar stays in front of the wall
    # the wall strip the pillar hid from the source is now visible: flagged as holes next to the
    # pillar, beyond the resampling cracks the same move leaves in the plain (convex) room
    plain = synth.synthesize(samples.panorama(64), geometry.yaw_pose(src.pose[:3, 3] + [0.0, 0.4, 0.0]))
    lon = geometry.equirect_to_lonlat(np.arange(w), np.zeros(w), w, h)[0]
    near = np.abs(lon) < 0.8
    assert moved.mask[band][:, near].sum() >= plain.mask[band][:, near].sum() + 16


def test_black_pixels_are_not_holes():
    p = samples.panorama(32)
    p.image = np.zeros_like(p.image)
    out = ForwardWarp().synthesize(p, p.pose)
    assert not out.mask.any() and out.image.max() == 0.0


def test_holes_are_inpainted_but_stay_in_the_mask():
    src, _ = _pillar_scene()
    pose = geometry.yaw_pose(src.pose[:3, 3] + [0.0, 0.4, 0.0])
    raw = ForwardWarp(ForwardWarpConfig(fill="none")).synthesize(src, pose)
    filled = ForwardWarp().synthesize(src, pose)
    np.testing.assert_array_equal(raw.mask, filled.mask)
    assert filled.image[filled.mask].mean() > 0.1 and raw.image[raw.mask].max() == 0.0
    np.testing.assert_allclose(filled.image[~filled.mask], raw.image[~raw.mask])


def test_missing_depth_is_one_clear_error():
    p = samples.panorama(16)
    p.depth = None
    with pytest.raises(InputError, match="has no range depth"):
        ForwardWarp().synthesize(p, p.pose)


@pytest.mark.parametrize("move, yaw, width, footprint, holes", [
    ((0.4, 0.0, 0.0), 0.0, None, 12, False),     # world-aligned poses (the tour's case)
    ((-0.3, 0.5, 0.2), 1.1, None, 12, True),      # yawed, climbing, invalid source pixels
    ((0.2, -0.1, -0.3), -2.0, 256, 4, False),     # supersampled target, small footprints
    ((0.5, 0.5, 0.0), 0.3, 64, 1, True),          # nearest pixel only, smaller target
])
def test_the_optimised_warp_matches_the_original_bit_for_bit(move, yaw, width, footprint, holes):
    import legacy_warp

    src, _ = _pillar_scene(64)
    depth = src.depth.copy()
    if holes:
        depth[5:20, 30:60] = 0.0
    # a source panorama that is not world-aligned (its own yaw) and a tilted target
    src_pose = geometry.yaw_pose(src.pose[:3, 3], 0.4)
    target = geometry.yaw_pose(src.pose[:3, 3] + np.array(move), yaw)
    target[:3, :3] = target[:3, :3] @ geometry.look_at(np.zeros(3), np.array([1.0, 0.0, 0.05]))[:3, :3] \
        if holes else target[:3, :3]
    new = warp(src.image, depth, src_pose, target, width, footprint)
    old = legacy_warp.warp(src.image, depth, src_pose, target, width, footprint)
    for a, b in zip(new, old, strict=True):
        assert a.shape == b.shape and a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)
    assert (~new[2]).any()  # the move uncovers something: the hole flags are compared too


def test_a_blend_fills_only_what_no_source_sees_and_weighs_the_rest():
    p = samples.panorama(32)
    other = Panorama(np.clip(p.image * 0.5, 0, 1), p.pose, depth=p.depth, name="dim")
    pose = geometry.yaw_pose(p.pose[:3, 3] + np.array([0.4, 0.0, 0.0]))
    synth = ForwardWarp(ForwardWarpConfig(fill="none", crack_passes=0))
    a, b = synth.synthesize(p, pose), synth.synthesize(other, pose)
    blend = synth.synthesize_blend([p, other], [0.25, 0.75], pose)
    both = ~a.mask & ~b.mask
    assert both.any()
    wa, wb = 0.25 + 1e-3, 0.75 + 1e-3
    np.testing.assert_allclose(blend[both], (wa * a.image[both] + wb * b.image[both]) / (wa + wb), atol=1e-5)
    holes = a.mask & b.mask
    assert holes.any() and not blend[holes].any()  # fill none: the holes stay black
    filled = ForwardWarp(ForwardWarpConfig(crack_passes=0)).synthesize_blend([p, other], [0.25, 0.75], pose)
    assert filled[holes].any()  # inpainted once on the blend
    np.testing.assert_allclose(filled[both], blend[both], atol=1e-5)
