"""`doorway train depth` end to end at toy size: weights and card that the plugin loads."""

import json

import numpy as np
import pytest

pytest.importorskip("torch")

from engine.cli import main  # noqa: E402
from engine.registry import registry  # noqa: E402

TINY_HOME = ["panofloor.homes.set.panoramas.width=64", "+panofloor.homes.set.rooms=2",
             "+panofloor.homes.set.clutter=1", "+panofloor.homes.set.posters=0"]


def test_train_depth_writes_weights_and_card_the_plugin_loads(tmp_path):
    out = tmp_path / "run"
    argv = ["train", "depth", f"out={out}", f"cache_dir={tmp_path / 'cache'}", "steps=2", "batch=2",
            "width=32", "limit=1", "val_homes=train", "val_limit=1", "views_per_room=1", "seed=3",
            "threads=1", *TINY_HOME]
    assert main(argv) == 0
    card = json.loads((out / "net.json").read_text())
    assert card["command"] == "doorway train depth " + " ".join(argv[2:])
    assert card["seed"] == 3 and card["steps_done"] == 2
    assert card["data"]["homes"] == ["home3000"] and card["data"]["captured_panoramas"] == 2
    assert card["data"]["random_panoramas"] >= 1 and card["data"]["working_size"] == [32, 16]
    assert set(card["loss"]["final"]) == {"berhu", "ssim", "density", "loss"}
    assert 0 <= card["val"]["delta1"] <= 1 and card["val"]["mae"] > 0 and card["val"]["homes"] == 1
    assert card["model"]["weights_bytes"] == (out / "net.pt").stat().st_size <= 20e6
    est = registry().build("pano_depth", "net", {"weights": str(out / "net.pt"), "device": "cpu"})
    assert est.width == 32
    image = np.random.default_rng(0).random((64, 128, 3)).astype(np.float32)
    (d,) = est.predict([image])
    assert d.shape == (64, 128) and (d > 0).all()


def test_train_depth_rejects_a_bad_width(capsys):
    assert main(["train", "depth", "width=48"]) == 2
    assert "multiple of 32" in capsys.readouterr().err


def test_train_depth_continues_from_given_weights_and_stops_where_told(tmp_path):
    import hashlib

    from plugins.panodepth.net import default_weights, load_weights

    out = tmp_path / "run"
    # the `--name value` spelling of the settings (the shipped cards' commands use it)
    argv = ["train", "depth", "--out", str(out), "--cache-dir", str(tmp_path / "cache"),
            "--steps", "3", "--stop-after", "1", "--batch", "2", "--width", "32", "--limit", "1",
            "--val-homes", "",
            "--views-per-room", "0", "--threads", "1", "--lr", "1e-9", "--init", default_weights()]
    for ov in TINY_HOME:
        argv += ["--set", ov]
    assert main(argv) == 0
    card = json.loads((out / "net.json").read_text())
    assert card["steps"] == 3 and card["steps_done"] == 1
    with open(default_weights(), "rb") as f:
        assert card["init"] == {"weights": default_weights(),
                                "sha256": hashlib.sha256(f.read()).hexdigest()}
    # one step at a vanishing learning rate: the shipped network's weights, barely moved
    # (BatchNorm running statistics move with the batch; compare the convolutions only)
    start, _ = load_weights(default_weights())
    tuned, _ = load_weights(str(out / "net.pt"))
    s, t = start.state_dict(), tuned.state_dict()
    convs = [k for k in s if k.endswith("weight") and s[k].ndim == 4]
    assert convs and all(float((s[k] - t[k]).abs().max()) < 1e-6 for k in convs)
    assert main(["train", "depth", f"init={tmp_path / 'missing.pt'}", f"out={out}",
                 f"cache_dir={tmp_path / 'cache'}", "limit=1", "steps=1", "views_per_room=0",
                 "val_homes=", *TINY_HOME]) == 2
