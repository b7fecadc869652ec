"""The `net` labeller: weights round trip, labels at the panorama's size, `doorway train
semantics` at toy size, one-line errors for bad weights."""

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from engine.artifacts import SEM  # noqa: E402
from engine.cli import main  # noqa: E402
from engine.errors import InputError  # noqa: E402
from engine.registry import registry  # noqa: E402
from plugins.panosemantics.net import load_weights, new_model, save_weights  # noqa: E402

TINY_HOME = ["panofloor.homes.set.panoramas.width=64", "+panofloor.homes.set.rooms=2",
             "+panofloor.homes.set.clutter=1", "+panofloor.homes.set.posters=0"]


def tiny_weights(tmp_path, bias=None):
    torch.manual_seed(0)
    model = new_model({"channels": [4, 6, 8, 8]})
    if bias is not None:  # make one class win everywhere
        with torch.no_grad():
            model.head.weight.zero_()
            model.head.bias.copy_(torch.tensor(bias))
    path = str(tmp_path / "semantics.pt")
    save_weights(model, path, 64)
    return path


def test_labels_are_sem_codes_at_the_panoramas_size_and_yaw_equivariant(tmp_path):
    from engine.testing import samples

    labeller = registry().build("pano_semantics", "net",
                                {"weights": tiny_weights(tmp_path, [0.0, 0.0, 5.0]), "device": "cpu"})
    pano = samples.panorama(64)
    labels = labeller.labels(pano)
    assert labels.shape == (64, 128) and labels.dtype == np.uint8
    assert (labels == SEM["window"]).all()  # the window class wins everywhere: mapped to its SEM code
    random = registry().build("pano_semantics", "net", {"weights": tiny_weights(tmp_path), "device": "cpu"})
    scores = random.scores(pano.image)
    rolled = random.scores(np.roll(pano.image, 32, axis=1))  # a yaw by a whole working column
    assert np.allclose(np.roll(scores, 32, axis=2), rolled, atol=1e-4)


def test_bad_weights_get_one_line(tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    for path, words in ((str(tmp_path / "missing.pt"), "does not exist"), (str(bad), "unreadable")):
        with pytest.raises(InputError) as err:
            load_weights(path)
        assert words in str(err.value) and "\n" not in str(err.value)
        assert "doorway train semantics" in str(err.value)


def test_train_semantics_writes_weights_and_a_card_the_plugin_loads(tmp_path):
    out = tmp_path / "run"
    argv = ["train", "semantics", f"out={out}", f"cache_dir={tmp_path / 'cache'}", "steps=2",
            "batch=2", "width=32", "limit=1", "val_homes=train", "val_limit=1", "views_per_room=1",
            "render_width=64", "seed=3", "threads=1", *TINY_HOME]
    assert main(argv) == 0
    card = json.loads((out / "semantics.json").read_text())
    assert card["command"] == "doorway train semantics " + " ".join(argv[2:])
    assert card["data"]["homes"] == ["home3000"] and card["data"]["captured_panoramas"] == 2
    assert card["data"]["random_panoramas"] >= 1 and card["data"]["working_size"] == [32, 16]
    assert abs(sum(card["data"]["class_shares"]) - 1) < 1e-6
    assert card["val"]["panoramas"] == 2 and set(card["val"]) >= {"door_iou", "window_iou"}
    assert card["model"]["weights_bytes"] == (out / "semantics.pt").stat().st_size <= 20e6
    labeller = registry().build("pano_semantics", "net", {"weights": str(out / "semantics.pt"), "device": "cpu"})
    assert labeller.width == 32


def test_train_semantics_rejects_a_bad_width(capsys):
    assert main(["train", "semantics", "width=48"]) == 2
    assert "multiple of 32" in capsys.readouterr().err
