"""`doorway train density` end to end on two closed-form grid homes, tiny maps, a few steps."""

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from engine.artifacts import DensityMap  # noqa: E402
from engine.registry import PluginSpec, registry  # noqa: E402
from plugins.densitymap import RoomformerDensityConfig  # noqa: E402
from plugins.densitymap.roomformer import RoomformerDensity  # noqa: E402

GRID = PluginSpec("testgrid_ldm", "scene_source", None, "synthhome.GridHomeSource",
                  "closed-form grid homes (density_ldm tests)")


@pytest.fixture
def grid_source():
    from synthhome import GridHomeConfig

    registry().add(PluginSpec(GRID.name, GRID.stage, GridHomeConfig, GRID.target, GRID.description))
    yield
    registry().remove("scene_source", GRID.name)


@pytest.mark.parametrize("extra", [[], ["ae_detail=true", "unet_zero_out=true", "last_t_share=0.5",
                                         "balance_depth=true"]])
def test_tiny_training_run_writes_weights_the_plugin_loads(grid_source, tmp_path, extra):
    from flows.train import main as train

    out = tmp_path / "weights"
    argv = ["density", f"out={out}", "seed=1", "train_seeds=[0,1]", "val_seeds=[1]", "map_size=64",
            "variants=2", "ae_steps=3", "diffusion_steps=3", "batch=2", "ae_crop=32",
            "diffusion_crop=32", "val_steps=2", "threads=1", f"scene_source={GRID.name}",
            "scene_source.width=128", "panofloor.homes.set=null", *extra]
    assert train(argv) == 0
    if extra:
        from plugins.density import ldm

        assert ldm.load_models(str(out / "ldm.pt"))[0].detail
        assert json.loads((out / "ldm.json").read_text())["options"]["last_t_share"] == 0.5
    card = json.loads((out / "ldm.json").read_text())
    assert card["command"].startswith("doorway train density out=")
    assert card["seed"] == 1 and card["steps"] == {"autoencoder": 3, "diffusion": 3, "batch": 2}
    assert card["data"]["train_pairs"] == 4 and card["data"]["val_pairs"] == 1
    assert set(card["data"]["train"]) == {"seed0", "seed1"}
    assert np.isfinite(card["losses"]["diffusion_last50"]) and card["val"]["maps"] == 1
    cls = registry().get("denoiser", "ldm").load_class()
    dm = DensityMap(np.random.default_rng(0).random((64, 64)).astype(np.float32), [1.0, 2.0], [0.1, 0.2])
    den = cls(cls.Config(weights=str(out / "ldm.pt"), steps=2)).denoise(dm)
    assert den.density.shape == (64, 64) and den.origin == [1.0, 2.0] and den.scale == [0.1, 0.2]


def test_gt_counts_on_the_noisy_grid_match_the_flow_density_for_exact_depth():
    """With the exact range the noisy map is the GT map: gt_on_grid must reproduce the flow's map."""
    from synthhome import grid_home, scene_data

    from plugins.densitymap.roomformer import density_maps
    from plugins.densitymap.roomformer import gt_on_grid

    scene = scene_data(grid_home(cols=2, rows=1), width=128)
    ranges = [p.depth for p in scene.panoramas]
    poses = [p.pose for p in scene.panoramas]
    params = {"size": 64, "min_range": 0.5, "xy_step": 0.01, "z_step": 0.1, "pad": 0.1, "floor_band": 0.1}
    full, _ = density_maps(ranges, poses, **params)
    assert np.allclose(gt_on_grid(ranges, poses, full, params), full.density, atol=1e-6)
    # shifted grid: the same points land one pixel over
    shifted = DensityMap(full.density, [full.origin[0] - full.scale[0], full.origin[1]], full.scale)
    moved = gt_on_grid(ranges, poses, shifted, params)
    assert np.allclose(moved[:, 1:], full.density[:, :-1], atol=1e-6)


def test_diagnosis_rows_are_the_input_gt_and_autoencoder_maps_they_name(tiny_weights):
    """Known answers of the diagnosis maps: plain and gt pass through; with a UNet that predicts
    no difference the sampled map is the AE reconstruction and its residual form the input; the
    ideal latent of d_gt = d_in is the AE reconstruction too."""
    denoiser = registry().build("denoiser", "ldm", {"weights": tiny_weights, "device": "cpu",
                                                    "zero_below": 0.0, "fill_above": 0.0})
    models = denoiser.models()
    with torch.no_grad():
        models[1].out.weight.zero_()
        models[1].out.bias.zero_()
    rng = np.random.default_rng(0)
    d_in = (rng.random((32, 32)) * (rng.random((32, 32)) > 0.5)).astype(np.float32)
    d_in /= d_in.max()
    d_gt = np.roll(d_in, 3, axis=1)
    maps = denoiser.diagnosis_maps(d_in, d_gt, 2, 0)
    assert set(maps) == {"plain", "gt", "ae", "ideal", "ideal_residual", "sampled", "sampled_residual"}
    assert np.array_equal(maps["plain"], d_in) and np.array_equal(maps["gt"], d_gt)
    assert np.allclose(maps["sampled"], maps["ae"], atol=1e-6)
    assert np.allclose(maps["sampled_residual"], d_in, atol=1e-5)
    assert not np.allclose(maps["ideal"], maps["ae"], atol=1e-3)  # a different latent decodes differently
    same = denoiser.diagnosis_maps(d_in, d_in.copy(), 2, 0)
    assert np.allclose(same["ideal"], same["ae"], atol=1e-6)
    assert np.allclose(same["ideal_residual"], d_in, atol=1e-5)


def test_balanced_pair_sampler_draws_each_depth_plugin_equally_often():
    from plugins.density.ldm_train import pair_sampler

    info = [{"depth": "oracle"}] * 90 + [{"depth": "net"}] * 10
    idx = pair_sampler(info, True, np.random.default_rng(0))(4000)
    assert abs(float(np.mean(idx >= 90)) - 0.5) < 0.04
    plain = pair_sampler(info, False, np.random.default_rng(0))(4000)
    assert abs(float(np.mean(plain >= 90)) - 0.1) < 0.03


def test_net_views_add_maps_from_moved_cameras_with_their_own_gt():
    """--net-views: a deterministic depth plugin gets one map from the captured panoramas and one
    per view from cameras moved to random poses; each GT map is the exact range of the panoramas
    that made its noisy map (with exact depth, noisy == GT), and moved views see other maps."""
    from synthhome import CastRenderer, ExactRangeConfig, grid_home, scene_data

    from flows.train.density import make_pairs

    spec = PluginSpec("testexact_ldm", "pano_depth", ExactRangeConfig, "synthhome.ExactRange",
                      "exact range (density_ldm tests)")
    registry().add(spec)
    try:
        home = grid_home(cols=2, rows=1, window=0.0, clutter=False)
        scene = scene_data(home, width=64)
        scene.scene = home  # random_panoramas needs a scene; the caster renderer ignores it
        mapper = RoomformerDensity(RoomformerDensityConfig(size=64))
        noisy, gt, info = make_pairs([scene], mapper, 1, [spec.name], np.random.default_rng(0),
                                     net_views=2, renderer=CastRenderer(home))
    finally:
        registry().remove("pano_depth", spec.name)
    assert len(noisy) == 3 and [i.get("view", 0) for i in info] == [0, 1, 2]
    assert info[1]["moved"] == 2 and info[2]["moved"] == 2  # both rooms seen from new poses
    assert np.allclose(noisy, gt, atol=1e-6)
    assert not np.allclose(noisy[0], noisy[1]) and not np.allclose(noisy[1], noisy[2])
    assert all(n.max() == 1.0 for n in noisy)


def test_pairs_use_the_flows_plugin_settings_and_leave_out_what_the_plugin_leaves_out():
    """A deterministic plugin is configured as the flow configures it with --override, and the
    pixels its `estimate_for_map` leaves out do not reach the noisy map (as in the flow's
    density step); the GT map keeps the whole exact range."""
    from synthhome import LeaveOutRowsConfig, grid_home, scene_data

    from flows.train.density import make_pairs

    spec = PluginSpec("testrows_ldm", "pano_depth", LeaveOutRowsConfig, "synthhome.LeaveOutRows",
                      "exact range with rows left out (density_ldm tests)")
    registry().add(spec)
    try:
        scene = scene_data(grid_home(cols=2, rows=1, window=0.0, clutter=False), width=64)
        mapper = RoomformerDensity(RoomformerDensityConfig(size=64))
        whole, gt, _ = make_pairs([scene], mapper, 1, [spec.name], np.random.default_rng(0))
        upper, gt2, _ = make_pairs([scene], mapper, 1, [spec.name], np.random.default_rng(0),
                                   overrides=["pano_depth.rows=12"])
    finally:
        registry().remove("pano_depth", spec.name)
    assert np.allclose(whole, gt, atol=1e-6)  # nothing left out: the exact range's own map
    assert np.allclose(gt2, gt, atol=1e-6)
    # the top rows (the upper walls) are gone: less wall density, so the map differs from GT
    assert not np.allclose(upper, gt, atol=1e-3)


def test_gt_targets_can_drop_what_lies_beyond_the_true_walls():
    """`--target-drop-beyond`: the GT map's exact range loses what lies past the camera room's
    walls, as the experiment's `net` range does (pano_depth.drop_beyond)."""
    from engine.artifacts import Floorplan, Room, SceneData
    from engine.geometry import equirect_to_lonlat
    from engine.testing import samples
    from flows.panofloor.exact import beyond_walls_dropped

    pano = samples.panorama(64)  # exact range of a 4 x 4 m room, camera at its centre, 1.6 m up
    rng, pose = np.asarray(pano.depth, np.float32), np.asarray(pano.pose)
    room = np.array([[-2.0, -2.0], [2.0, -2.0], [2.0, 2.0], [-2.0, 2.0]])
    scene = SceneData("s", floorplan=Floorplan([Room(room, 0)]))
    np.testing.assert_array_equal(beyond_walls_dropped(scene.floorplan, [rng], [pose], 0.2)[0], rng)
    np.testing.assert_array_equal(beyond_walls_dropped(scene.floorplan, [rng], [pose], 0.0)[0], rng)
    # a floorplan whose room ends at x = 1: what the camera sees past it (x > 1.2) is dropped
    near = SceneData("s", floorplan=Floorplan([Room(room * [0.75, 1.0] - [0.5, 0.0], 0)]))
    out = beyond_walls_dropped(near.floorplan, [rng], [pose], 0.2)[0]
    h, w = rng.shape
    lon, lat = equirect_to_lonlat(*np.meshgrid(np.arange(w), np.arange(h)), w, h)
    x = rng * np.cos(lat) * np.cos(lon)
    foot = -np.arctan(1.6 / 1.0)
    past = (x > 1.25) & (np.abs(lon) < np.radians(30)) & (lat > foot)
    assert past.any() and (out[past] == 0).all()
    assert (out[x < 0] == rng[x < 0]).all()  # the other half of the room is kept
    outside = SceneData("s", floorplan=Floorplan([Room(room + [10.0, 0.0], 0)]))
    np.testing.assert_array_equal(beyond_walls_dropped(outside.floorplan, [rng], [pose], 0.2)[0], rng)
