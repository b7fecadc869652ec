"""The panofloor flow end to end (shrunken), composed as `doorway run flow=panofloor` would."""

import json
import os

import numpy as np
import pytest

from engine.artifacts import Floorplan, Opening, Panorama, Room, SceneData
from engine.errors import InputError
from engine.record import summarize
from engine.registry import PluginSpec, registry
from engine.runner import run_flow
from flows.panofloor.inputs import check_capture, list_homes
from synthhome import GridHomeConfig

SPEC = PluginSpec("testgrid", "scene_source", GridHomeConfig, "synthhome.GridHomeSource",
                  "closed-form grid homes (panofloor tests)")


@pytest.fixture
def grid_source():
    registry().add(SPEC)
    yield
    registry().remove("scene_source", "testgrid")


def compose(overrides):
    from hydra import compose as hydra_compose
    from hydra import initialize_config_module

    registry().register_configs()
    with initialize_config_module(config_module="conf", version_base="1.3"):
        return hydra_compose(config_name="config", overrides=["flow=panofloor", *overrides])


def test_flow_runs_end_to_end_and_a_bad_home_does_not_stop_the_batch(grid_source, tmp_path):
    cfg = compose(["scene_source=testgrid", "scene_source.width=256", "denoiser=none",
                   "panofloor.homes.seeds=[0,1]",
                   "panofloor.homes.set=null", "+panofloor.homes.overrides=[{seed: 2, broken: outside}]",
                   f"cache_dir={tmp_path / 'cache'}", "quiet=true"])
    out = tmp_path / "run"
    result = run_flow(cfg, str(out))
    assert result["status"] == "partial"  # two homes finished, one failed at its scene step
    (failure,) = result["failures"]
    assert failure["item"] == "brokenoutside_seed2" and failure["step"] == "scene"
    assert "outside every room" in failure["error"]
    m = result["metrics"]
    assert m["homes"] == 3 and m["homes_failed"] == 1
    assert "outside every room" in result["unavailable"]["home/brokenoutside_seed2"]
    assert m["floorplan/scenes"] == 2 and m["floorplan/room_f1"] > 0.9
    assert 0.0 < m["depth/delta1"] <= 1.0 and m["depth/mae"] > 0
    files = set(os.listdir(out / "export"))
    for name in ("seed0_density.png", "seed0_denoised.png", "seed0_floorplan.json",
                 "seed0_floorplan.png", "brokenoutside_seed2_error.txt"):
        assert name in files, name
    plan = json.load(open(out / "export" / "seed1_floorplan.json"))
    assert plan["units"] == "metres" and len(plan["rooms"]) == 4
    xs = np.concatenate([np.asarray(r["polygon"])[:, 0] for r in plan["rooms"]])
    assert -0.5 < xs.min() < 0.5 and 7.5 < xs.max() < 8.5  # the home spans x in [0, 8] m (+oracle bias)
    topics = summarize(str(out / "run.mcap"))["topics"]
    assert "/floorplan/seed0" in topics and "/density/seed0/density" in topics
    assert "/denoise/seed1" in topics


def test_changing_the_denoiser_reuses_depth_and_density(grid_source, tmp_path):
    base = ["scene_source=testgrid", "panofloor.homes.seeds=[0]", "panofloor.homes.set=null",
            f"cache_dir={tmp_path / 'cache'}", "quiet=true"]
    run_flow(compose(base + ["denoiser=none"]), str(tmp_path / "a"))
    second = run_flow(compose(base + ["denoiser=classical"]), str(tmp_path / "b"))
    steps = second["steps"]
    assert steps["density"]["status"] == "cached" or steps["density"].get("cached_elements") == 1
    assert steps["denoise"]["status"] == "ran" and steps["denoise"]["cached_elements"] == 0


def _capture(**changes):
    pano = Panorama(np.zeros((8, 16, 3), np.float32), np.eye(4), name="h/p0")
    for k, v in changes.items():
        setattr(pano, k, v)
    room = Room(np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]))
    return SceneData("h", panoramas=[pano], floorplan=Floorplan([room], [Opening(np.zeros((2, 2)))]))


@pytest.mark.parametrize("changes, message", [
    ({"pose": None}, "h/p0: missing or invalid pose"),
    ({"image": np.zeros((8, 12, 3), np.float32)}, "h/p0: equirectangular image must be twice"),
    ({"pose": np.array([[1, 0, 0, 5.0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])},
     "home 'h': camera of h/p0 lies outside every room"),
])
def test_bad_captures_get_one_line_naming_the_panorama(changes, message):
    with pytest.raises(InputError, match=message):
        check_capture(_capture(**changes), "h")


def test_homes_come_from_suite_splits_seeds_and_overrides():
    homes = list_homes({"suite": "homes", "split": "test", "set": {"panoramas": {"width": 256}}})
    assert len(homes) >= 1 and all(h.name.startswith("home") for h in homes)
    assert all(h.overrides["kind"] == "home" and h.overrides["panoramas"]["width"] == 256 for h in homes)
    assert all(h.overrides["panoramas"]["per_room"] == 1 for h in homes)  # merged, not replaced
    assert [h.name for h in list_homes({"seeds": [4, 5]})] == ["seed4", "seed5"]
    assert list_homes({})[0].overrides == {}


def test_segmenter_preset_classical_net_still_segments_a_clean_map():
    """`segmenter=classical_net` (its settings: the preset test below) still segments a clean
    map."""
    from engine.registry import instantiate
    from plugins.densitymap.roomformer import density_maps
    from flows.panofloor.evaluation import to_pixels
    from synthhome import grid_home, scene_data

    segmenter = instantiate(compose(["segmenter=classical_net"]).segmenter)
    home = scene_data(grid_home(cols=3, rows=2), width=512)
    full, _ = density_maps([p.depth for p in home.panoramas], [p.pose for p in home.panoramas])
    fp = segmenter.segment(full)
    m = registry().build("metric", "floorplan").compute(to_pixels(fp, full),
                                                       to_pixels(home.floorplan, full)).values
    assert len(fp.rooms) == 6 and m["room_f1"] == 1.0 and m["corner_f1"] > 0.9


def test_labelled_panoramas_place_windows_and_change_nothing_upstream(tmp_path):
    """`pano_semantics=oracle` on a small synthetic home: the floorplan's windows come from the
    labelled panoramas and lie on its walls; depth, density and segmentation are reused from the
    `none` run's cache."""
    base = ["panofloor.homes.seeds=[3000]", "panofloor.homes.set.panoramas.width=256",
            "panofloor.tour.enabled=false", f"cache_dir={tmp_path / 'cache'}",
            "quiet=true"]
    plain = run_flow(compose(base + ["pano_semantics=none"]), str(tmp_path / "a"))
    labelled = run_flow(compose(base + ["pano_semantics=oracle"]), str(tmp_path / "b"))
    assert labelled["steps"]["segment"]["status"] == "cached" or \
        labelled["steps"]["segment"].get("cached_elements") == 1
    plan = json.load(open(tmp_path / "b" / "export" / "seed3000_floorplan.json"))
    windows = [o for o in plan["openings"] if o["kind"] == "window"]
    assert windows
    for w in windows:  # each placed window lies on the edge of a predicted room
        seg = np.asarray(w["segment"])
        dists = []
        for room in plan["rooms"]:
            poly = np.asarray(room["polygon"])
            for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
                u = (b - a) / np.linalg.norm(b - a)
                normal = np.array([-u[1], u[0]])
                dists.append(float(np.abs((seg - a) @ normal).max()))
        assert min(dists) < 1e-6
        z0, z1 = w["height_range"]
        assert 0.3 < z0 < z1 < 2.8  # between a sill and the ceiling
    assert labelled["metrics"]["floorplan/opening_recall"] > plain["metrics"]["floorplan/opening_recall"]
    topics = summarize(str(tmp_path / "b" / "run.mcap"))["topics"]
    assert "/labels/seed3000/0" in topics  # what the labeller saw, per panorama


def test_the_learned_experiment_preset_selects_net_depth_with_its_wall_head_labels_and_its_preset():
    cfg = compose(["+experiment=panofloor_net"])
    assert cfg.pano_depth._target_ == registry().get("pano_depth", "net").target_path
    assert cfg.pano_depth.wall_head and cfg.pano_depth.flatten_floor and cfg.pano_depth.drop_beyond > 0
    assert cfg.pano_semantics._target_ == registry().get("pano_semantics", "net").target_path
    walls, net = compose(["segmenter=classical_walls"]).segmenter, compose(["segmenter=classical_net"]).segmenter
    assert cfg.segmenter == walls and walls != net
    assert cfg.segmenter.wall_contrast != registry().get("segmenter", "classical").config().wall_contrast


PRESETS = sorted(f[:-5] for f in os.listdir(os.path.join(os.path.dirname(__file__), "..", "..",
                                                          "conf", "segmenter")) if f.endswith(".yaml"))


@pytest.mark.parametrize("name", PRESETS)
def test_every_segmenter_preset_composes_into_classical_with_its_yaml_settings(name):
    """Each conf/segmenter/*.yaml (written by `doorway train segmenter`) names only settings of
    the classical plugin, each set to a value other than its default, and builds."""
    from dataclasses import asdict

    from omegaconf import OmegaConf

    from engine.registry import instantiate
    from plugins.floorplan import ClassicalSegmenterConfig

    preset = OmegaConf.to_container(OmegaConf.load(os.path.join(
        os.path.dirname(__file__), "..", "..", "conf", "segmenter", f"{name}.yaml")))
    preset.pop("defaults")
    defaults = asdict(ClassicalSegmenterConfig())
    assert preset and all(k in defaults and v != defaults[k] for k, v in preset.items())
    node = compose([f"segmenter={name}"]).segmenter
    assert node._target_ == registry().get("segmenter", "classical").target_path
    assert all(node[k] == v for k, v in {**defaults, **preset}.items())
    instantiate(node)
