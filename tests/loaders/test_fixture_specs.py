"""Every loader spec names a fixture writer whose dataset the loader reads."""

import importlib

import pytest

from engine.artifacts import SceneData
from engine.registry import registry
from plugins.loaders import SPECS


@pytest.mark.parametrize("name", [s.name for s in SPECS])
def test_fixture_dataset_loads(name, tmp_path):
    spec = registry().get("scene_source", name)
    module, fn = spec.fixture.rsplit(".", 1)
    overrides = getattr(importlib.import_module(module), fn)(str(tmp_path))
    cls = spec.load_class()
    data = cls(cls.Config(**{**spec.test_overrides, **overrides})).load()
    assert isinstance(data, SceneData)
    assert data.scene is not None or data.sequences or data.panoramas
    assert data.meta["format"] == name
