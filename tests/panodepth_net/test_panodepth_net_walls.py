"""The `net` plugin's wall head: the ground-truth column distances it is trained on, the
`refine` and `drop_beyond` hooks of the wall snapping, the head network, its weights and its
trainer (`doorway train walls`) at toy size."""

import json

import numpy as np
import pytest

from engine.geometry import yaw_pose
from engine.registry import registry
from flows.panofloor.exact import column_distances
from plugins.panodepth.net_layout import row_latitudes, snap_walls
from tests.panodepth_net.test_panodepth_net_layout import (  # noqa: F401 - the fixture
    CAMERA, HI, LO, WIDTH, perturbed, rendered, true_wall_distance)

TINY_HOME = ["panofloor.homes.set.panoramas.width=64", "+panofloor.homes.set.rooms=2",
             "+panofloor.homes.set.clutter=1", "+panofloor.homes.set.posters=0"]
BOX = np.array([LO, [HI[0], LO[1]], HI, [LO[0], HI[1]]])


def test_column_distances_are_the_rays_to_the_outline():
    pose = yaw_pose(CAMERA, 0.0)
    np.testing.assert_allclose(column_distances(BOX, pose, WIDTH), true_wall_distance(WIDTH), rtol=1e-9)
    # a yawed camera: the same outline seen rolled by the yaw
    yawed = column_distances(BOX, yaw_pose(CAMERA, np.pi / 2), WIDTH)
    np.testing.assert_allclose(yawed, np.roll(true_wall_distance(WIDTH), -WIDTH // 4), rtol=1e-9)
    outside = yaw_pose(np.array([10.0, 0.0, 1.5]), 0.0)
    d = column_distances(BOX, outside, 64)
    assert np.isnan(d).any() and np.isfinite(d).any()  # only rays back towards the room cross it


def test_refine_sets_the_wall_distance_and_drop_beyond_removes_what_lies_past_it(rendered):  # noqa: F811
    exact = np.asarray(rendered[False].depth)
    pred = perturbed(exact)
    truth = true_wall_distance(WIDTH)
    lat = row_latitudes(exact.shape[0])[:, None]
    seen = {}

    def refine(boundary, fitted):
        seen["boundary"], seen["fitted"] = boundary, fitted
        return truth * 0.8  # pretend the walls are 20 % nearer

    out, wall = snap_walls(pred, CAMERA[2], tolerance=0.2, refine=refine)
    assert seen["boundary"].shape == seen["fitted"].shape == (WIDTH,)
    np.testing.assert_allclose(wall, truth * 0.8)
    # what lay at the true wall now lies beyond the refined one; dropped only when asked
    horiz = exact * np.cos(lat)
    beyond = (np.abs(horiz - truth[None, :]) < 0.01) & (lat > np.radians(5))
    kept, _ = snap_walls(pred, CAMERA[2], tolerance=0.2, refine=refine)
    dropped, _ = snap_walls(pred, CAMERA[2], tolerance=0.2, refine=refine, drop_beyond=0.1)
    assert (kept[beyond] > 0).all() and (dropped[beyond] == 0).mean() > 0.95
    # without a refined wall, nothing at the wall lies beyond it: dropping takes (almost) nothing
    plain, _ = snap_walls(pred, CAMERA[2], tolerance=0.2, drop_beyond=0.1)
    assert (plain[exact > 0] == 0).mean() < 0.01


torch = pytest.importorskip("torch")


def test_wall_head_starts_at_the_fitted_walls_and_rolls_with_a_yaw():
    from plugins.panodepth.net import new_wall_head

    head = new_wall_head().eval()
    rng = np.random.default_rng(0)
    x = torch.from_numpy(rng.normal(size=(2, 13, 16, 32)).astype(np.float32))
    geo = torch.from_numpy(rng.uniform(1.0, 4.0, size=(2, 2, 32)).astype(np.float32))
    with torch.no_grad():
        np.testing.assert_allclose(torch.exp(head(x, geo)).numpy(), geo[:, 0].numpy(), rtol=1e-5)
        torch.nn.init.normal_(head.out.weight, std=0.1)  # a trained head: still a yaw equivariant
        out = head(x, geo)
        rolled = head(torch.roll(x, 5, dims=-1), torch.roll(geo, 5, dims=-1))
    assert out.shape == (2, 32) and not torch.allclose(out, torch.log(geo[:, 0]))
    np.testing.assert_allclose(rolled.numpy(), torch.roll(out, 5, dims=-1).numpy(), atol=1e-5)


def test_plugin_with_a_wall_head_snaps_to_its_distances(tmp_path):
    from engine.errors import ConfigError, InputError
    from engine.testing import samples
    from plugins.panodepth.net import (default_weights, file_sha256, fit_settings, new_wall_head,
                                       save_wall_head)

    pano = samples.panorama(64)
    head = new_wall_head()
    with torch.no_grad():
        head.out.bias.fill_(np.log(0.9))  # every wall 10 % nearer than the fitted one
    path = tmp_path / "walls.pt"
    save_wall_head(head.eval(), str(path), 128, file_sha256(default_weights()))
    base = {"device": "cpu", "fit_min_columns": 4}
    plain = registry().build("pano_depth", "net", base)
    est = registry().build("pano_depth", "net", {**base, "wall_head": True, "wall_weights": str(path)})
    range_map, inputs = est.predict_with_inputs(np.asarray(pano.image, np.float32))
    fitted = {}

    def spy(boundary, fit):
        fitted["walls"] = fit
        return fit

    est.snap(range_map, pano, refine=spy)
    expected, wall = snap_walls(range_map, float(pano.pose[2, 3]), tolerance=est.config.floor_tolerance,
                                margin=est.config.wall_margin, image=pano.image,
                                edge_window=np.radians(est.config.edge_window_deg),
                                median_columns=est.config.median_columns, fit="polygon",
                                fit_settings=fit_settings(est.config),
                                refine=est.wall_refiner(inputs, range_map))
    np.testing.assert_array_equal(est.estimate(pano), expected)
    ok = np.isfinite(fitted["walls"]) & np.isfinite(wall)
    assert ok.mean() > 0.5
    # the head's distances, interpolated back from the working columns: about 0.9 x fitted
    assert abs(np.median(wall[ok] / fitted["walls"][ok]) - 0.9) < 0.05
    assert not np.array_equal(est.estimate(pano), plain.estimate(pano))
    # drop_beyond: the dropped points keep their predicted range for the depth metrics and are
    # named for the density map instead
    dropping = registry().build("pano_depth", "net", {**base, "wall_head": True, "wall_weights": str(path),
                                                      "drop_beyond": 0.05})
    full, unmapped = dropping.estimate_for_map(pano)
    assert unmapped.dtype == bool and unmapped.any() and not unmapped.all()
    np.testing.assert_array_equal(full[unmapped], range_map[unmapped])
    np.testing.assert_array_equal(full, dropping.estimate(pano))
    assert est.estimate_for_map(pano)[1] is None
    # a head trained on another depth network's features, a missing file: one line each
    other = tmp_path / "other.pt"
    save_wall_head(head, str(other), 128, "0" * 64)
    with pytest.raises(ConfigError, match="trained on another depth network"):
        registry().build("pano_depth", "net", {**base, "wall_head": True, "wall_weights": str(other)})
    with pytest.raises(InputError, match="doorway train walls"):
        registry().build("pano_depth", "net", {**base, "wall_head": True,
                                               "wall_weights": str(tmp_path / "none.pt")})


def test_train_walls_writes_a_head_and_a_card_the_plugin_loads(tmp_path):
    from engine.cli import main
    from engine.testing import samples

    out = tmp_path / "run"
    argv = ["train", "walls", f"out={out}", f"cache_dir={tmp_path / 'cache'}", "steps=3", "batch=2",
            "limit=1", "val_homes=train", "val_limit=1", "views_per_room=1", "render_width=64",
            "seed=3", "threads=1", *TINY_HOME]
    assert main(argv) == 0
    card = json.loads((out / "walls.json").read_text())
    assert card["command"] == "doorway train walls " + " ".join(argv[2:])
    assert card["data"]["homes"] == ["home3000"] and card["data"]["captured_panoramas"] == 2
    assert card["data"]["examples"] >= 2 and card["data"]["working_size"] == [128, 64]
    for name in ("fitted", "head"):
        assert 0 < card["val"][name]["median"] < 1 and 0 <= card["val"][name]["over_10pct"] <= 1
    assert card["model"]["weights_bytes"] == (out / "walls.pt").stat().st_size <= 5e6
    est = registry().build("pano_depth", "net", {"device": "cpu", "wall_head": True,
                                                 "wall_weights": str(out / "walls.pt")})
    d = est.estimate(samples.panorama(64))
    assert d.shape == (64, 128) and np.isfinite(d).all()
