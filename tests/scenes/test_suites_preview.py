"""Built-in suites (conf/suite) and `doorway scenes preview`."""

import os

import numpy as np
import pytest

from engine.errors import ConfigError
from flows import scenes


def test_transition_pairs_has_six_same_and_six_cross_style_pairs():
    entries = scenes.suite_entries("transition_pairs")
    assert len(entries) == 12
    kinds = [e["type"] for e in entries.values()]
    assert kinds.count("same") == 6 and kinds.count("cross") == 6
    seeds = set()
    for e in entries.values():
        a, b = e["scenes"]["a"], e["scenes"]["b"]
        assert a["kind"] == b["kind"] == "room"
        assert (a["style"] == b["style"]) == (e["type"] == "same")
        seeds |= {a["seed"], b["seed"]}
    assert len(seeds) == 24  # every scene captured separately


def test_homes_has_disjoint_splits_of_at_least_fifty_homes():
    entries = scenes.suite_entries("homes")
    assert len(entries) >= 50
    splits = {s: set(scenes.split_seeds("homes", s)) for s in ("train", "val", "test")}
    assert all(splits.values())
    assert not (splits["train"] & splits["val"] or splits["train"] & splits["test"]
                or splits["val"] & splits["test"])
    assert len(splits["test"]) >= 50  # issue 6: floorplan numbers on >= 50 held-out homes
    # the shipped net / ldm weights were trained on these exact homes (their cards name them)
    assert splits["train"] == set(range(3000, 3040)) and splits["val"] == set(range(3040, 3048))
    styles = {e["scenes"]["scene"]["style"] for e in entries.values()}
    assert styles == {"apartment", "office", "gallery"}
    assert all(e["scenes"]["scene"]["kind"] == "home" for e in entries.values())


def test_selection_suites_are_new_homes_made_like_the_homes_suite():
    homes = {s for split in ("train", "val", "test") for s in scenes.split_seeds("homes", split)}
    dev, dev2 = set(scenes.split_seeds("homes_dev", "dev")), set(scenes.split_seeds("homes_dev2", "dev2"))
    assert len(dev) == len(dev2) == 24 and not (dev & homes or dev2 & homes or dev & dev2)

    def settings(suite):
        return [{k: v for k, v in e["scenes"]["scene"].items() if k != "seed"}
                for e in scenes.suite_entries(suite).values()]

    # per-home settings (rooms, style) vary with the seed; the generator's kind and sizes do not
    made = {k: {str(s[k]) for s in settings("homes")} for k in ("kind", "room_size", "clutter", "panoramas")}
    for suite in ("homes_dev", "homes_dev2", "homes_walls", "homes_holdout"):
        for s in settings(suite):
            assert all(str(s[k]) in made[k] for k in made)


def test_the_wall_head_suite_trains_on_new_homes_and_validates_on_homes_val():
    walls = set(scenes.split_seeds("homes_walls", "train"))
    taken = {s for suite, split in (("homes", "train"), ("homes", "val"), ("homes", "test"),
                                    ("homes_dev", "dev"), ("homes_dev2", "dev2"))
             for s in scenes.split_seeds(suite, split)}
    assert len(walls) == 100 and not walls & taken
    assert scenes.split_seeds("homes_walls", "val") == scenes.split_seeds("homes", "val")
    same = scenes.suite_entries("homes")["home3040"]["scenes"]["scene"]
    assert scenes.suite_entries("homes_walls")["home3040"]["scenes"]["scene"] == same


def test_the_holdout_suite_shares_no_home_with_any_other_suite():
    import importlib.resources

    holdout = set(scenes.split_seeds("homes_holdout", "holdout"))
    others = [f.name[:-5] for f in (importlib.resources.files("conf") / "suite").iterdir()
              if f.name.endswith(".yaml") and f.name != "homes_holdout.yaml"]
    taken = {s for suite in others for split in (scenes.load_suite(suite).get("splits") or {})
             for s in scenes.split_seeds(suite, split)}
    assert "homes_walls" in others and len(taken) >= 200  # every built-in suite was read
    assert len(holdout) == 100 and not holdout & taken


def test_suite_configs_build_valid_generators():
    from scenekit_helpers import synthetic

    cfg = scenes.suite_entries("homes")["home3001"]["scenes"]["scene"]
    src = synthetic(**cfg)
    assert src.config.kind == "home" and src.config.seed == 3001


def test_unknown_suite_and_entry_names_say_what_exists():
    with pytest.raises(ConfigError, match="did you mean 'homes'"):
        scenes.load_suite("hoems")
    with pytest.raises(ConfigError, match="no entry"):
        scenes.resolve("transition_pairs/nope")
    with pytest.raises(ConfigError, match="KEY=VALUE"):
        scenes.parse_overrides(["seed"])


def test_overrides_parse_into_nested_typed_settings():
    out = scenes.parse_overrides(["seed=3", "kind=home", "sequences.width=640", "room_size=[3,4]"])
    assert out == {"seed": 3, "kind": "home", "sequences": {"width": 640}, "room_size": [3, 4]}


def test_preview_writes_a_contact_sheet(tmp_path):
    from engine.cli import main

    out = tmp_path / "sheet.png"
    assert main(["scenes", "preview", "synthetic", "seed=2", "clutter=2",
                 "panoramas.width=128", "sequences.width=64", "sequences.height=48",
                 "--out", str(out)]) == 0
    import matplotlib.image as mpimg

    img = mpimg.imread(str(out))
    assert img.shape[0] > 300 and img.shape[1] > 600 and np.std(img[..., :3]) > 0.05
    assert os.path.getsize(out) > 20_000


def test_render_benchmark_runs_and_reports_every_row(capsys):
    from engine.cli import main

    assert main(["bench", "render", "--quick", "--no-write"]) == 0
    out = capsys.readouterr().out
    for row in ("pinhole 640x480, shaded, end to end", "Embree cast only",
                "equirect 1024x512, shaded, end to end", "TSDF integration 320x240"):
        assert row in out
    assert "Mrays/s" in out and "| >= 10 |" in out
