"""`doorway train density` end to end on two closed-form grid homes, tiny maps, a few steps."""

import json
import os

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from engine.artifacts import DensityMap  # noqa: E402
from engine.registry import PluginSpec, registry  # noqa: E402

GRID = PluginSpec("testgrid_ldm", "scene_source", None, "synthhome.GridHomeSource",
                  "closed-form grid homes (density_ldm tests)")


@pytest.fixture
def grid_source():
    from synthhome import GridHomeConfig

    registry().add(PluginSpec(GRID.name, GRID.stage, GridHomeConfig, GRID.target, GRID.description))
    yield
    registry().remove("scene_source", GRID.name)


def test_tiny_training_run_writes_weights_the_plugin_loads(grid_source, tmp_path):
    from flows.train import main as train

    out = tmp_path / "weights"
    argv = ["density", "--out", str(out), "--seed", "1", "--train-seeds", "0,1", "--val-seeds", "1",
            "--map-size", "64", "--variants", "2", "--ae-steps", "3", "--diffusion-steps", "3",
            "--batch", "2", "--ae-crop", "32", "--diffusion-crop", "32", "--val-steps", "2",
            "--threads", "1", "--override", f"scene_source={GRID.name}",
            "--override", "scene_source.width=128", "--override", "panofloor.homes.set=null"]
    assert train(argv) == 0
    card = json.loads((out / "ldm.json").read_text())
    assert card["command"].startswith("doorway train density --out")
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

    from flows.panofloor.density import density_maps
    from flows.train.density import gt_on_grid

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
