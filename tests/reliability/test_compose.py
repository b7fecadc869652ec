"""Every registered scene source composes wherever a flow takes one, from the command line alone
(`scene_source@scene_b=NAME scene_b.path=DIR`, `flow=panofloor scene_source=NAME
scene_source.path=DIR`): a choice replaces the flow's built-in synthetic settings wholesale. The
sources come from the registry, so a new loader is covered without editing this file; paths come
from each spec's `fixture`."""

from __future__ import annotations

import dataclasses
import glob
import importlib
import os
import re

import pytest
from omegaconf import OmegaConf

from engine.cli import validate_overrides
from engine.errors import InputError
from engine.registry import config_node, instantiate, registry
from flows.panofloor import homes_params
from flows.panofloor.inputs import configured, list_homes, load_home

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SOURCES = sorted(registry().specs["scene_source"])


@pytest.fixture(autouse=True)
def _configs():
    registry().register_configs()  # as `doorway run` does before validating


@pytest.fixture(scope="module")
def fixture_paths(tmp_path_factory):
    """name -> {"path": ...} written by the spec's fixture ({} for a source without one)."""
    root = tmp_path_factory.mktemp("sources")
    out = {}
    for name in SOURCES:
        spec = registry().get("scene_source", name)
        if spec.fixture:
            module, _, attr = spec.fixture.rpartition(".")
            written = getattr(importlib.import_module(module), attr)(str(root / name))
            out[name] = {"path": written["path"]}
        else:
            out[name] = {}
    return out


def compose(overrides, choices=False):
    """The composed config (with choices=True: Hydra's group choices instead)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_module

    registry().register_configs()
    with initialize_config_module(config_module="conf", version_base="1.3"):
        cfg = hydra_compose(config_name="config", overrides=list(overrides),
                            return_hydra_config=choices)
    return cfg.hydra.runtime.choices if choices else cfg


def plugin_defaults(name: str, values: dict) -> dict:
    """The plugin's own config node (dataclass defaults + _target_) with `values` set."""
    node = OmegaConf.structured(config_node(registry().get("scene_source", name)))
    return OmegaConf.to_container(OmegaConf.merge(node, values))


def cli(slot: str, name: str, values: dict) -> list[str]:
    choice = f"scene_source@{slot}={name}" if slot != "scene_source" else f"scene_source={name}"
    return [choice] + [f"{slot}.{k}={v}" for k, v in values.items()]


@pytest.mark.parametrize("slot", ["scene_a", "scene_b"])
@pytest.mark.parametrize("name", SOURCES)
def test_every_source_composes_on_each_transition_slot(name, slot, fixture_paths):
    overrides = cli(slot, name, fixture_paths[name])
    validate_overrides(overrides)  # composes and builds the flow, as `doorway run` does first
    cfg = compose(overrides)
    # nothing of the built-in pair (seed, style, captures) is merged into the chosen source
    assert OmegaConf.to_container(cfg[slot]) == plugin_defaults(name, fixture_paths[name])
    other = "scene_b" if slot == "scene_a" else "scene_a"
    assert cfg[other]._target_ == "plugins.scenes.synthetic.SyntheticScene"


@pytest.mark.parametrize("name", SOURCES)
def test_every_source_composes_in_the_baselines_flow(name, fixture_paths):
    """flow=baselines is the transition preset plus estimators: the same slots, the same rule."""
    overrides = ["flow=baselines", *cli("scene_b", name, fixture_paths[name])]
    validate_overrides(overrides)
    assert OmegaConf.to_container(compose(overrides).scene_b) == plugin_defaults(name, fixture_paths[name])


@pytest.mark.parametrize("name", SOURCES)
def test_every_source_is_panofloors_source_with_one_home(name, fixture_paths):
    overrides = ["flow=panofloor", *cli("scene_source", name, fixture_paths[name])]
    validate_overrides(overrides)
    cfg = compose(overrides)
    assert OmegaConf.to_container(cfg.scene_source) == plugin_defaults(name, fixture_paths[name])
    homes = list_homes(homes_params(cfg.panofloor.homes))
    # no synthetic seeds or synthetic-only settings: one home, the source as configured
    assert [h.overrides for h in homes] == [{}]
    source = instantiate(cfg.scene_source, slot="scene_source")
    spec = registry().get("scene_source", name)
    if spec.test_overrides:  # small captures (the contract suite's sizes) keep the load cheap
        source = type(source)(configured(source.config, dict(spec.test_overrides)))
    try:  # a wrong setting would raise ConfigError, the whole batch's problem
        data = load_home(homes[0], source, OmegaConf.to_container(cfg.panofloor.input))
    except InputError as err:  # a capture without panoramas (COLMAP, mesh) fails that home alone
        assert "panorama" in str(err)
    else:
        assert data.name and data.panoramas


def test_default_flows_keep_their_built_in_scenes():
    """The built-in scenes are preset choices (what a CLI choice replaces), with the same
    values as ever (so cached steps stay valid)."""
    assert compose([], choices=True)["scene_source@scene_a"] == "apartment_room"
    assert compose(["flow=panofloor"], choices=True)["scene_source"] == "synthetic_homes"
    transition = compose([])
    assert (transition.scene_a.seed, transition.scene_a.style) == (1, "apartment")
    assert (transition.scene_b.seed, transition.scene_b.style) == (2, "office")
    assert transition.scene_a.sequences.count == 0 and transition.scene_b.panoramas.per_room == 0
    panofloor = compose(["flow=panofloor"])
    homes = list_homes(homes_params(panofloor.panofloor.homes))
    assert [h.name for h in homes] == ["seed3048"]
    assert homes[0].overrides == {"seed": 3048, "kind": "home", "panoramas": {"width": 512},
                                  "sequences": {"count": 0}}
    # the suite's homes take the preset's settings over their own (1024 -> 512 wide)
    suite = list_homes(homes_params(compose(["flow=panofloor", "panofloor.homes.suite=homes",
                                             "panofloor.homes.seeds=[]"]).panofloor.homes))
    assert len(suite) == 52 and all(h.overrides["panoramas"]["width"] == 512 for h in suite)


def test_explicit_synthetic_choice_is_the_plain_plugin():
    cfg = compose(["flow=panofloor", "scene_source=synthetic", "scene_source.seed=7"])
    assert cfg.panofloor.homes.seeds == [] and cfg.scene_source.kind == "room"


KEY = re.compile(r"\b(scene_source|scene_a|scene_b)\.([a-z_]+)")


def test_documented_scene_source_keys_exist():
    """Every `scene_source.KEY` / `scene_a.KEY` / `scene_b.KEY` the docs name is a setting of a
    registered scene source (e.g. `path`, not `root`)."""
    fields = {f.name for name in SOURCES
              for f in dataclasses.fields(registry().get("scene_source", name).config)}
    found = []
    for path in [os.path.join(ROOT, "README.md")] + sorted(glob.glob(os.path.join(ROOT, "docs", "*.md"))):
        with open(path) as f:
            text = f.read()
        found += [(os.path.relpath(path, ROOT), m.group(0)) for m in KEY.finditer(text)]
    assert found  # the docs do show how to set a source
    unknown = [(where, key) for where, key in found if key.split(".", 1)[1] not in fields]
    assert not unknown, f"documented keys no scene source has: {unknown}"


@pytest.mark.slow
def test_a_mesh_scene_runs_through_the_transition_flow(fixture_paths, tmp_path):
    """A mesh source on slot A runs to the end (shrunken). The fixture's box has too little
    texture to localize against, so the regions report 0 localized frames instead of failing."""
    from engine.runner import run_flow

    overrides = cli("scene_a", "mesh", fixture_paths["mesh"]) + [
        "record.images=false", "anchoring.frames=4", "anchoring.max_iterations=1",
        "anchoring.require_localized=false", "selection.candidates=1", "keyframes.width=128",
        "keyframes.height=96", "renderer.base_settings.max_texels=100000", "export.flythrough_frames=3",
        f"cache_dir={tmp_path / 'cache'}", "quiet=true"]
    validate_overrides(overrides)
    result = run_flow(compose(overrides), str(tmp_path / "run"))
    assert result["status"] == "ok"
    assert all(step["status"] == "ran" for step in result["steps"].values())
    assert result["metrics"]["videos"] >= 2  # each region generated its video from the mesh scene
    saved = OmegaConf.load(tmp_path / "run" / "config.yaml")
    assert saved.scene_a._target_ == "plugins.loaders.mesh.MeshSource"
