"""pano_depth `oracle`, denoisers `none`/`classical`, segmenter `classical` on constructed inputs."""

import numpy as np
import pytest

from engine.artifacts import DensityMap, Panorama
from engine.errors import InputError
from engine.registry import registry
from plugins.densitymap.roomformer import density_maps
from flows.panofloor.evaluation import to_pixels
from synthhome import grid_home, scene_data


def plugin(stage, name, **overrides):
    cls = registry().get(stage, name).load_class()
    return cls(cls.Config(**overrides))


@pytest.fixture(scope="module")
def home():
    return scene_data(grid_home(cols=3, rows=2), width=512)


def test_oracle_error_model_knobs(home):
    pano = home.panoramas[0]
    exact = plugin("pano_depth", "oracle", scale_bias=0.0, scale_jitter=0.0, noise=0.0,
                   edge_blur_px=0.0, max_range=0.0).estimate(pano)
    np.testing.assert_allclose(exact, pano.depth, rtol=1e-6)
    biased = plugin("pano_depth", "oracle", scale_bias=0.1, scale_jitter=0.0, noise=0.0,
                    edge_blur_px=0.0, max_range=0.0).estimate(pano)
    np.testing.assert_allclose(biased, pano.depth * 1.1, rtol=1e-5)
    short = plugin("pano_depth", "oracle", scale_bias=0.0, scale_jitter=0.0, noise=0.0,
                   edge_blur_px=0.0, max_range=3.0).estimate(pano)
    assert short.max() <= 3.0 and (short == 0).sum() > (pano.depth == 0).sum()
    default = plugin("pano_depth", "oracle")
    a, b = default.estimate(pano), default.estimate(pano)
    np.testing.assert_array_equal(a, b)  # seeded
    valid = (a > 0) & (pano.depth > 0)
    assert 0.95 < np.median(a[valid] / pano.depth[valid]) < 1.1


def test_oracle_blurs_across_depth_edges_only(home):
    pano = home.panoramas[0]
    blurred = plugin("pano_depth", "oracle", scale_bias=0.0, scale_jitter=0.0, noise=0.0,
                     edge_blur_px=2.0, max_range=0.0).estimate(pano)
    changed = np.abs(blurred - pano.depth) > 1e-4
    assert 0.0 < changed.mean() < 0.5  # a band around discontinuities, not the whole image


def test_oracle_needs_ground_truth_depth():
    pano = Panorama(np.zeros((16, 32, 3), np.float32), np.eye(4), name="home1/pano3")
    with pytest.raises(InputError, match="home1/pano3: no ground-truth depth"):
        plugin("pano_depth", "oracle").estimate(pano)


def test_denoisers_keep_the_grid_and_classical_removes_speckle():
    d = np.zeros((64, 64), np.float32)
    d[10, 5:60] = 1.0  # a wall
    d[40, 30] = 0.8  # an isolated speckle
    dm = DensityMap(d, origin=[1.0, 2.0], scale=[0.05, 0.04], name="m")
    same = plugin("denoiser", "none").denoise(dm)
    np.testing.assert_array_equal(same.density, d)
    out = plugin("denoiser", "classical").denoise(dm)
    assert out.origin == dm.origin and out.scale == dm.scale
    assert out.density[40, 30] == 0.0 and out.density[10, 30] > 0.5
    assert out.density.max() == pytest.approx(1.0)


def test_classical_segmenter_recovers_rooms_and_doors_of_a_grid_home(home):
    full, _ = density_maps([p.depth for p in home.panoramas], [p.pose for p in home.panoramas])
    fp = plugin("segmenter", "classical").segment(full)
    assert len(fp.rooms) == 6
    metric = plugin("metric", "floorplan")
    m = metric.compute(to_pixels(fp, full), to_pixels(home.floorplan, full)).values
    assert m["room_f1"] == 1.0 and m["corner_f1"] > 0.9
    doors = [o for o in fp.openings if o.kind == "door"]
    assert len(doors) >= 5  # 7 interior doors in a 3 x 2 grid
    for door in doors:  # every predicted door joins two rooms
        assert len(door.rooms) == 2


def test_classical_segmenter_rejects_an_empty_map():
    empty = DensityMap(np.zeros((32, 32), np.float32), [0.0, 0.0], [0.1, 0.1], name="void")
    with pytest.raises(InputError, match="'void' is empty"):
        plugin("segmenter", "classical").segment(empty)


def test_cubemap_stitches_pinhole_depth_back_to_range(home):
    pano = home.panoramas[0]
    exact = {"scale_bias": 1.0, "shift_bias": 0.0, "edge_blur_px": 0.0, "noise": 0.0}
    rng = plugin("pano_depth", "cubemap", depth="oracle", depth_settings=exact).estimate(pano)
    valid = pano.depth > 0
    rel = np.abs(rng[valid] - pano.depth[valid]) / pano.depth[valid]
    assert np.median(rel) < 0.005 and np.percentile(rel, 99) < 0.03  # nearest-pixel resampling only
    scaled = plugin("pano_depth", "cubemap", depth_settings={**exact, "scale_bias": 1.2}).estimate(pano)
    assert np.median(scaled[valid] / pano.depth[valid]) == pytest.approx(1.2, rel=0.01)


def test_cubemap_names_a_wrong_inner_plugin():
    from engine.errors import ConfigError

    with pytest.raises(ConfigError, match="cubemap: depth='nope'"):
        plugin("pano_depth", "cubemap", depth="nope")
