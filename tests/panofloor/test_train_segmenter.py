"""`doorway train segmenter`: the search, the choice on held-out homes and the preset it writes."""

import json

import pytest
from omegaconf import OmegaConf

from engine.errors import ConfigError
from plugins.densitymap.roomformer import density_maps
from flows.train import main as train
from flows.train import segmenter as tune
from flows.panofloor.artifacts import HomeDepth, HomeLabels
from synthhome import grid_home, scene_data


def fake_metrics(settings):
    """F1s that peak at simplify_px = 5 and door_ratio = 1.0 (the defaults: 3.0 and 0.8)."""
    shape = 1.0 - 0.05 * abs(settings["simplify_px"] - 5.0) - 0.5 * abs(settings["door_ratio"] - 1.0)
    return {"room_f1": 0.96, "corner_f1": shape, "angle_f1": shape, "opening_f1": shape}


def test_search_improves_on_the_defaults_and_stays_inside_the_space():
    calls = []

    def evaluate_batch(batch):
        calls.append(len(batch))
        return [fake_metrics(s) for s in batch]

    ranked = tune.search(evaluate_batch, random_settings=20, rounds=3, perturb=4, keep=2, seed=0)
    assert calls == [21, 8, 8, 8] and len(ranked) == 45
    scores = [tune.score(v) for _, v in ranked]
    assert scores == sorted(scores, reverse=True)
    assert tune.default_settings() in [s for s, _ in ranked]
    best = ranked[0][0]
    assert tune.score(ranked[0][1]) > tune.score(fake_metrics(tune.default_settings())) + 0.1
    assert abs(best["simplify_px"] - 5.0) < 1.0 and abs(best["door_ratio"] - 1.0) < 0.1
    for settings, _ in ranked:
        for key, spec in tune.SPACE.items():
            if spec[0] == "choice":
                assert settings[key] in spec[1] or settings[key] == tune.default_settings()[key]
            else:
                assert spec[1] <= settings[key] <= spec[2] or settings == tune.default_settings()


def test_a_setting_that_loses_rooms_scores_below_one_that_keeps_them():
    keeps = {"room_f1": 0.96, "corner_f1": 0.6, "angle_f1": 0.4, "opening_f1": 0.2}
    loses = {"room_f1": 0.90, "corner_f1": 0.7, "angle_f1": 0.5, "opening_f1": 0.25}
    assert tune.score(keeps) > tune.score(loses)


@pytest.fixture(scope="module")
def grid_maps():
    home = scene_data(grid_home(cols=3, rows=2), width=512)
    full, _ = density_maps([p.depth for p in home.panoramas], [p.pose for p in home.panoramas])
    return [(full, home.floorplan, None)]


def test_evaluate_runs_the_classical_segmenter_and_the_flow_metric(grid_maps):
    values = tune.evaluate(grid_maps, tune.default_settings())
    assert values["room_f1"] == 1.0 and values["corner_f1"] > 0.9
    broken = dict(tune.default_settings(), min_room_area=1000.0)  # every room merged away
    assert tune.evaluate(grid_maps, broken)["room_f1"] < 0.5


def test_evaluate_applies_the_flows_panorama_openings_when_the_maps_carry_labels(grid_maps):
    """With labels (here: none of them a door, and no door kept for the tour's sake) the flow's
    `openings` step drops every door the segmenter found, as `doorway run ... pano_semantics=...`
    would."""
    import numpy as np

    from engine.artifacts import SEM

    density, reference, _ = grid_maps[0]
    home = scene_data(grid_home(cols=3, rows=2), width=512)
    from engine.registry import registry

    placer = registry().build("openings", "labelled", {"door_keep_connected": False})
    labels = HomeLabels(home.name, [np.full(p.depth.shape, SEM["wall"], np.uint8)
                                    for p in home.panoramas])
    depth = HomeDepth(home.name, [p.depth for p in home.panoramas], [p.pose for p in home.panoramas])
    extra = {"labels": labels, "depth": depth, "placer": placer}
    plain = tune.evaluate(grid_maps, tune.default_settings())
    labelled = tune.evaluate([(density, reference, extra)], tune.default_settings())
    assert plain["opening_recall"] > 0 and labelled["opening_recall"] == 0
    assert labelled["room_f1"] == plain["room_f1"] and labelled["corner_f1"] == plain["corner_f1"]


def test_main_chooses_on_the_selection_homes_and_writes_a_classical_preset(tmp_path, monkeypatch):
    loaded = []

    def fake_load(split, suite="homes", overrides=(), cache_dir=None):
        loaded.append((split, suite, tuple(overrides)))
        return [split]  # the "maps" only tell the fake evaluator which homes it scores

    def fake_evaluate(maps, settings):
        if maps == ["train"]:
            return fake_metrics(settings)
        # on the selection homes the best tuning setting is not the best: a low wall_contrast is
        shape = 1.0 - 0.1 * abs(settings["wall_contrast"] - 2.0)
        return {"room_f1": 0.97, "corner_f1": shape, "angle_f1": shape, "opening_f1": shape}

    monkeypatch.setattr(tune, "load_maps", fake_load)
    monkeypatch.setattr(tune, "evaluate", fake_evaluate)
    out = tmp_path / "segmenter" / "classical_mine.yaml"
    argv = ["segmenter", "pano_depth=net", f"out={out}", "random=12", "rounds=2", "perturb=3",
            "keep=2", "workers=1", "select=[val,dev:homes_dev]", "select_top=6",
            f"log={tmp_path / 'log.jsonl'}"]
    assert train(argv) == 0
    assert loaded == [("train", "homes", ("pano_depth=net",)), ("val", "homes", ("pano_depth=net",)),
                      ("dev", "homes_dev", ("pano_depth=net",))]
    preset = OmegaConf.to_container(OmegaConf.load(out))
    assert preset.pop("defaults") == ["classical", "_self_"]
    defaults = tune.default_settings()
    assert preset and all(defaults[k] != v for k, v in preset.items())
    chosen = {**defaults, **preset}
    # the choice is the candidate best on the selection homes, among the 6 best tuning settings
    lines = [line for line in open(tmp_path / "log.jsonl")]
    assert len(lines) == 1 + 12 + 2 * 2 * 3
    ranked = sorted((json.loads(x) for x in lines), key=lambda r: -tune.score(r["metrics"]))[:6]
    top = [r["settings"] for r in ranked]
    assert chosen in top
    assert chosen == min(top, key=lambda s: abs(s["wall_contrast"] - 2.0))
    text = out.read_text()
    assert "doorway train segmenter pano_depth=net out=" in text and "selection homes" in text
    assert not (tmp_path / "segmenter" / "classical_mine.yaml.tmp").exists()


def test_tuning_or_choosing_on_the_test_split_is_refused(tmp_path):
    with pytest.raises(ConfigError, match="test split"):
        train(["segmenter", f"out={tmp_path / 'x.yaml'}", "select=[test]"])


def test_a_search_continues_from_the_log_of_an_earlier_one(tmp_path):
    batches = []

    def evaluate_batch(batch):
        batches.append(len(batch))
        return [fake_metrics(s) for s in batch]

    path = tmp_path / "first.jsonl"
    with open(path, "w") as log:
        first = tune.search(evaluate_batch, random_settings=5, rounds=1, perturb=2, keep=1, seed=0,
                            log=log)
    start = tune.read_log(str(path))
    assert sorted(map(str, start)) == sorted(map(str, first))
    batches.clear()
    second = tune.search(evaluate_batch, random_settings=0, rounds=2, perturb=3, keep=1, seed=1,
                         start=start)
    assert batches == [0, 3, 3]  # nothing of the first search (the defaults included) is rerun
    assert len(second) == len(first) + 6
    assert tune.score(second[0][1]) >= tune.score(first[0][1])
    (tmp_path / "bad.jsonl").write_text("not json\n")
    with pytest.raises(ConfigError, match="start="):
        tune.read_log(str(tmp_path / "bad.jsonl"))


def test_include_reads_a_preset_and_puts_it_in_the_first_draws():
    preset = tune.read_preset("classical_net")
    defaults = tune.default_settings()
    assert preset.keys() == defaults.keys() and preset != defaults
    first = []

    def evaluate_batch(batch):
        first.append(batch) if not first else None
        return [fake_metrics(s) for s in batch]

    tune.search(evaluate_batch, random_settings=3, rounds=0, perturb=1, keep=1, seed=0,
                include=[preset, defaults])
    assert first[0][:2] == [defaults, preset] and len(first[0]) == 5  # the defaults only once
    with pytest.raises(ConfigError, match="cannot read"):
        tune.read_preset("no_such_preset")
