"""MCOP slices are feathered in longitude: constant scenes stay constant, seams become ramps."""

import math

import numpy as np
import pytest

from engine.artifacts import Panorama
from engine.stages import ViewSynthesizer
from engine.testing import samples
from flows.panofloor.stereo import mcop_pair, mcop_views, mcop_weights
from plugins.viewsynth.forward_warp import ForwardWarp


class AlternatingSynth(ViewSynthesizer):
    """Stub synthesizer: view k (in call order) is a constant image, black for even k and white
    for odd k (views n-1 and 0 are both black for odd n), so every seam between two slices is a
    step of 1 and any blend a value in between."""

    def __init__(self, shape=(256, 512)):
        self.shape, self.calls = shape, 0

    def synthesize(self, source, pose):
        value = float(self.calls % 2)
        self.calls += 1
        return Panorama(np.full(self.shape + (3,), value, np.float32), pose)


def _source(h=256):
    return Panorama(np.zeros((h, 2 * h, 3), np.float32), samples.panorama(16).pose,
                    depth=np.ones((h, 2 * h), np.float32))


def test_a_constant_colour_scene_gives_a_constant_stereo_pair():
    p = samples.panorama(64)
    src = Panorama(np.full(p.image.shape, 0.37, np.float32), p.pose, depth=p.depth)
    left, right = mcop_pair(src, ForwardWarp())
    for eye in (left, right):
        np.testing.assert_allclose(eye, 0.37, atol=2e-3)  # inpainted holes: 8-bit round trip
        assert np.ptp(eye[:, :, 0], axis=1).max() < 4e-3  # no seam along any row


def test_seams_between_slices_are_ramps_not_steps():
    n, _ = mcop_views(56.0, 0.10, 0.065)
    hard, _ = mcop_pair(_source(), AlternatingSynth(), blend_deg=0.0)
    steps = np.abs(np.diff(hard[128, :, 0]))
    assert steps.max() == 1.0 and (steps == 1.0).sum() == n - 1  # pasted: a full step per border
    for blend in (6.0, 12.0):
        for eye in mcop_pair(_source(), AlternatingSynth(), blend_deg=blend):
            row = eye[128, :, 0]
            # 512 columns: a 6 deg ramp spans ~8.5 columns, so no step exceeds ~1/8
            assert np.abs(np.diff(row)).max() <= 1.2 / (blend / 360 * 512)
            assert ((row > 0.05) & (row < 0.95)).sum() >= (n - 1) * (blend / 360 * 512 - 2)
            np.testing.assert_array_equal(eye, eye[:1].repeat(256, axis=0))  # per column, all rows


def test_blend_weights_keep_the_nearest_view_away_from_borders_and_sum_to_one():
    n, dtheta = mcop_views(56.0, 0.10, 0.065)
    w = 1024
    k0, k1, w1 = mcop_weights(w, n, dtheta, +1.0, 6.0)
    lon = (np.arange(w) + 0.5) / w * 2 * np.pi - np.pi
    f = np.mod(lon + dtheta, 2 * np.pi) / (2 * np.pi / n)
    nearest = np.rint(f).astype(int) % n
    frac = f - np.floor(f)
    band = math.radians(6.0) / (2 * np.pi / n)
    away = np.abs(frac - 0.5) > band / 2 + 1e-6
    chosen = np.where(w1 > 0.5, k1, k0)
    np.testing.assert_array_equal(chosen[away], nearest[away])  # outside the band: the old rule
    assert set(np.unique(w1[away])) <= {0.0, 1.0}
    inside = ~away
    assert inside.sum() == pytest.approx(n * 6.0 / 360 * w, abs=n)  # 6 deg per border
    assert ((w1[inside] > 0) & (w1[inside] < 1)).mean() > 0.9
    np.testing.assert_array_equal(k1, (k0 + 1) % n)
