"""Cache keys follow the code that computes a result (helpers included) and the files it reads."""

import os
import sys
import time

import pytest

from engine import versioning
from engine.registry import PluginSpec


@pytest.fixture
def package(tmp_path, monkeypatch):
    """A throw-away top-level package `vpkg` with a step module that imports a sibling helper."""
    root = tmp_path / "vpkg"
    root.mkdir()
    (root / "__init__.py").write_text("")
    (root / "helper.py").write_text("SCALE = 2\n")
    (root / "unrelated.py").write_text("X = 1\n")
    (root / "step.py").write_text("from vpkg.helper import SCALE\nfrom . import other\nimport numpy\n"
                                  "def run(x):\n    return SCALE * x\n")
    (root / "other.py").write_text("Y = 3\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    versioning.clear()
    yield root
    versioning.clear()
    for name in [m for m in sys.modules if m.split(".")[0] == "vpkg"]:
        del sys.modules[name]


def test_a_helper_edit_changes_the_step_hash(package):
    before = versioning.source_closure_hash("vpkg.step")
    (package / "helper.py").write_text("SCALE = 3\n")
    versioning.clear()
    assert versioning.source_closure_hash("vpkg.step") != before


def test_a_relative_import_is_followed(package):
    before = versioning.source_closure_hash("vpkg.step")
    (package / "other.py").write_text("Y = 4\n")
    versioning.clear()
    assert versioning.source_closure_hash("vpkg.step") != before


def test_modules_the_step_does_not_import_do_not_matter(package):
    before = versioning.source_closure_hash("vpkg.step")
    (package / "unrelated.py").write_text("X = 2\n")
    versioning.clear()
    assert versioning.source_closure_hash("vpkg.step") == before


def test_result_bearing_engine_modules_are_in_the_closure_and_infrastructure_is_not(package):
    (package / "step.py").write_text("from engine.geometry import look_at\nfrom engine.dag import Flow\n")
    versioning.clear()
    versioning.source_closure_hash("vpkg.step")
    assert versioning._relevant("engine.geometry", "vpkg")
    assert not versioning._relevant("engine.dag", "vpkg")


def test_a_module_without_source_hashes_to_empty():
    assert versioning.source_closure_hash("no_such_module_here") == ""


def test_a_rewritten_weights_file_changes_the_fingerprint(tmp_path):
    weights = tmp_path / "w.pt"
    weights.write_bytes(b"a" * 10)
    first = versioning.path_fingerprint(str(weights))
    time.sleep(0.01)
    weights.write_bytes(b"b" * 11)
    assert versioning.path_fingerprint(str(weights)) != first
    assert versioning.path_fingerprint(str(tmp_path / "missing")) == "missing"
    folder_before = versioning.path_fingerprint(str(tmp_path))
    (tmp_path / "extra.bin").write_bytes(b"c")
    assert versioning.path_fingerprint(str(tmp_path)) != folder_before


def test_plugin_code_version_covers_shipped_data_files_and_path_settings(package, tmp_path):
    (package / "weights.bin").write_bytes(b"one")
    spec = PluginSpec("p", "depth", object, "vpkg.step.Run", "test", data_files=("weights.bin",),
                      path_settings=("weights",))
    v1 = spec.code_version()
    (package / "weights.bin").write_bytes(b"two")
    assert spec.code_version() != v1
    user = tmp_path / "user.pt"
    user.write_bytes(b"x")
    f1 = spec.settings_fingerprint({"weights": str(user)})
    os.utime(user, ns=(0, 12345))
    assert spec.settings_fingerprint({"weights": str(user)}) != f1
    assert spec.settings_fingerprint({"weights": None}) == ""
