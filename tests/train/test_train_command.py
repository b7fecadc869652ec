"""`doorway train NAME`: the trainers declared by their plugins, settings composed and checked like
a run's (key=value, the `--name value` spelling read the same), data overrides told apart, `-m`
sweeps with one model per job, and error messages that name the plugin that asked."""

import ast
import glob
import hashlib
import importlib.resources
import json
import os
import sys

import pytest

from engine.cli import main
from engine.config_check import unranged_fields
from engine.errors import ConfigError
from engine.registry import registry
from engine.stages import TrainData, Trainable
from flows import train

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TINY_HOME = ["panofloor.homes.set.panoramas.width=64", "+panofloor.homes.set.rooms=2",
             "+panofloor.homes.set.clutter=1", "+panofloor.homes.set.posters=0"]


def test_every_trainer_has_a_config_a_ranged_schema_and_a_trainable_owner():
    trainers = train.trainers()
    assert {"depth", "walls", "semantics", "density", "segmenter"} <= set(trainers)
    for name, t in trainers.items():
        assert importlib.resources.files("conf").joinpath("train", f"{name}.yaml").is_file(), name
        assert unranged_fields(t.schema) == [], name
        assert "out" in t.fields() and "overrides" in t.fields(), name
    for name, (spec, _) in registry().trainers().items():
        assert issubclass(spec.load_class(), Trainable), name
    assert registry().trainers()["depth"][0].name == "net"
    assert registry().trainers()["density"][0].stage == "denoiser"


def test_settings_and_data_overrides_are_told_apart():
    req = train.parse(train.find("depth"), ["steps=3", "limit=1", "pano_depth=net",
                                            "+experiment=panofloor_net", "-m", "seed=0,1"])
    assert req.settings == ["steps=3", "limit=1", "seed=0,1"] and req.multirun
    assert req.data == ["pano_depth=net", "+experiment=panofloor_net"]
    assert req.command_line[-1] == "overrides=['pano_depth=net','+experiment=panofloor_net']"
    # a sweep among the data's overrides becomes a sweep of the whole list
    swept = train.parse(train.find("depth"), ["-m", "+panofloor.homes.set.clutter=0,1", "pano_depth=net"])
    assert swept.command_line == ["overrides=['+panofloor.homes.set.clutter=0','pano_depth=net'],"
                                  "['+panofloor.homes.set.clutter=1','pano_depth=net']"]
    with pytest.raises(ConfigError, match="either bare"):
        train.parse(train.find("depth"), ["pano_depth=net", "overrides=[a=1]"])


def test_the_dash_spelling_composes_the_same_settings():
    legacy = ["--out", "/x/y", "--seed", "1", "--depth", "oracle,net", "--ae-detail", "--train-seeds",
              "3000,3001", "--val-steps", "1", "--override", "+experiment=panofloor_net"]
    plain = ["out=/x/y", "seed=1", "depth=[oracle,net]", "ae_detail=true", "train_seeds=[3000,3001]",
             "val_steps=1", "+experiment=panofloor_net"]
    a, b = train.check_command(["density", *legacy]), train.check_command(["density", *plain])
    assert a[2] == b[2] and a[3] == b[3]
    mine, data = a[2], a[3]
    assert mine.ae_detail is True and mine.seed == 1 and mine.val_steps == 1 and mine.out == "/x/y"
    assert data.depth == ["oracle", "net"] and data.train_seeds == [3000, 3001]
    assert data.overrides == ["+experiment=panofloor_net"]
    # lists: repeated flags and a flag's several values
    _, _, seg, _ = train.check_command(["segmenter", "--select", "val", "--select", "dev:homes_dev",
                                        "--random", "3", "--out", "/x/p.yaml", "pano_depth=net"])
    assert seg.select == ["val", "dev:homes_dev"] and seg.random == 3 and seg.overrides == ["pano_depth=net"]
    _, _, sem, _ = train.check_command(["semantics", "--class-weights", "1", "2", "4", "--val-homes", ""])
    assert sem.class_weights == [1.0, 2.0, 4.0]
    assert train.check_command(["semantics", "--val-homes", ""])[3].val_homes == ""


@pytest.mark.parametrize("argv, words", [
    (["depth", "stpes=3"], "did you mean 'steps'"),
    (["depth", "--stpes", "3"], "did you mean 'steps'"),
    (["depth", "steps=abc"], "steps"),
    (["depth", "batch=0"], "batch=0 is out of range [1, inf)"),
    (["depth", "steps=1,2"], "add -m"),
    (["semantics", "class_weights=[1,2]"], "three weights"),
    (["density", "unet_patch=3"], "unet_patch=3 is out of range [1, 2]"),
    (["density", "panofloor.homes.splitt=val"], "panofloor"),
    (["segmenter", "out=/x.yaml", "split=test"], "test split"),
    (["nosuch"], "unknown trainer 'nosuch'"),
])
def test_bad_settings_are_one_line_errors_before_anything_loads(argv, words, capsys):
    assert main(["train", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and words in err and "\n" not in err


def test_a_sweep_trains_one_model_per_job_and_each_card_repeats_its_job(tmp_path):
    pytest.importorskip("torch")
    sweep = tmp_path / "sweep"
    common = ["steps=1", "batch=2", "width=32", "limit=1", "val_homes=", "views_per_room=0",
              "threads=1", f"cache_dir={tmp_path / 'cache'}", *TINY_HOME]
    assert main(["train", "semantics", "-m", "seed=0,1", *common, f"hydra.sweep.dir={sweep}"]) == 0
    cards = [json.loads(open(p).read()) for p in sorted(glob.glob(str(sweep / "*" / "semantics.json")))]
    assert [c["seed"] for c in cards] == [0, 1]
    weights = [sweep / str(i) / "semantics.pt" for i in (0, 1)]
    sha = [hashlib.sha256(p.read_bytes()).hexdigest() for p in weights]
    assert sha[0] != sha[1]  # another seed, another model
    command = cards[1]["command"].split()
    assert command[:3] == ["doorway", "train", "semantics"] and "seed=1" in command
    assert TINY_HOME[0] in command  # the data's overrides written bare, as typed
    # the job's command alone, into another folder, gives that job's weights
    assert main(["train", *command[2:], f"out={tmp_path / 'again'}"]) == 0
    assert hashlib.sha256((tmp_path / "again" / "semantics.pt").read_bytes()).hexdigest() == sha[1]


def test_command_with_replaces_settings_for_a_reproducing_command():
    data = TrainData("density", "doorway train density ...",
                     ["seed=0", "time_limit=5", "ae_steps=10", "pano_depth=net"])
    assert data.command_with(time_limit=None, ae_steps=7, diffusion_steps=9) == \
        "doorway train density seed=0 pano_depth=net ae_steps=7 diffusion_steps=9"


def test_help_and_plugins_show_describe_the_trainers(capsys):
    assert main(["train", "density", "--help"]) == 0
    out = capsys.readouterr().out
    assert "ae_detail" in out and "train_seeds" in out and "[1, 2]" in out  # own and data settings
    assert main(["plugins", "show", "pano_depth/net"]) == 0
    out = capsys.readouterr().out
    assert "doorway train depth" in out and "doorway train walls" in out
    assert "views_per_room" in out and "depth_weights" in out
    assert main(["train"]) == 0 and "segmenter" in capsys.readouterr().out


def test_a_missing_torch_is_named_by_the_plugin_that_needs_it(monkeypatch):
    import numpy as np

    from engine.artifacts import DensityMap

    monkeypatch.setitem(sys.modules, "torch", None)  # `import torch` raises ImportError
    cases = [(lambda: registry().build("pano_semantics", "net", {"device": "cpu"}), "pano_semantics 'net'"),
             (lambda: registry().build("pano_depth", "net", {"device": "cpu"}), "pano_depth 'net'"),
             (lambda: registry().build("denoiser", "ldm").denoise(
                 DensityMap(np.ones((8, 8), np.float32), [0.0, 0.0], [0.1, 0.1])), "denoiser 'ldm'")]
    for build, name in cases:
        with pytest.raises(ConfigError) as err:
            build()
        msg = str(err.value)
        assert msg.startswith(f"{name} needs torch") and "pip install 'doorway[torch]'" in msg
        assert "\n" not in msg


# files of plugins/panosemantics that still borrow from plugins/panodepth, each with its reason
PENDING = {"layout_json.py": "reads HorizonNet JSON with plugins/panodepth/layout_json.py's reader",
           "photo_openings.py": "finds openings on plugins/panodepth/layout_evidence.py's boundary evidence"}


def test_panosemantics_imports_nothing_from_panodepth():
    borrowing = set()
    for path in glob.glob(os.path.join(ROOT, "plugins", "panosemantics", "*.py")):
        tree = ast.parse(open(path).read())
        names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
        names += [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
        if any(m.startswith("plugins.panodepth") for m in names):
            borrowing.add(os.path.basename(path))
    assert borrowing == {p for p in PENDING if os.path.exists(os.path.join(ROOT, "plugins",
                                                                            "panosemantics", p))}


def test_no_trainer_writes_into_the_shipped_weights_by_default():
    """Training without `out` must not overwrite a committed weight file: each plugin trainer's
    default folder is outputs/train/NAME."""
    from flows.train import trainers

    for name, t in trainers().items():
        if t.kind:  # a plugin's trainer (flow trainers write configs named by `out`)
            assert os.path.normpath(t.out) == os.path.join("outputs", "train", name), (name, t.out)
