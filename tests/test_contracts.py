"""Every registered built-in plugin against its stage's contract (engine.testing)."""

import pytest

from engine.registry import registry
from engine.testing import all_specs, check_plugin

BUILTIN = [s for s in all_specs() if s.package == "doorway"]


def test_every_builtin_entry_point_loads():
    failures = [f for f in registry().failures if f.package == "doorway"]
    assert not failures, failures


def test_every_stage_the_flows_use_has_a_builtin_plugin():
    stages = {s.stage for s in BUILTIN}
    for stage in ("scene_source", "renderer", "reconstructor", "metric"):
        assert stage in stages, f"no built-in {stage} plugin"


@pytest.mark.parametrize("spec", BUILTIN, ids=str)
def test_contract(spec, tmp_path):
    check_plugin(spec, tmp_path)
