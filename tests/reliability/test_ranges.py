"""Every numeric setting declares its valid range, and a value outside it stops `doorway run`
before anything runs: exit code 2, one `error:` line naming the key, the value and the range."""

import dataclasses
import importlib.resources
import typing
from typing import Optional

import pytest
from omegaconf import OmegaConf

from engine import settings as run_settings
from engine.cli import main, validate_overrides
from engine.config_check import (_nested_dataclass, check_config, check_section, check_value,
                                 flow_sections, schema_classes, unranged_fields)
from engine.errors import ConfigError
from engine.ranges import ranged
from engine.registry import registry

FLOWS = sorted(e.name[:-len(".yaml")] for e in importlib.resources.files("conf").joinpath("flow")
               .iterdir() if e.name.endswith(".yaml"))


def compose(overrides=()):
    from hydra import compose as hydra_compose
    from hydra import initialize_config_module

    registry().register_configs()
    with initialize_config_module(config_module="conf", version_base="1.3"):
        return hydra_compose(config_name="config", overrides=list(overrides))


def presets(group):
    folder = importlib.resources.files("conf").joinpath(group)
    return sorted(e.name[:-len(".yaml")] for e in folder.iterdir() if e.name.endswith(".yaml"))


def every_schema():
    """(where, dataclass) for every plugin config, flow schema and the run settings."""
    out = [(str(spec), spec.config) for spec in registry().all()]
    for flow in FLOWS:
        for key, schema in flow_sections(compose([f"flow={flow}"])).items():
            out += [(f"flow {flow}: {key}", cls) for cls in schema_classes(schema)]
    out.append(("run settings", run_settings.ROOT))
    for key, schema in run_settings.SECTIONS.items():
        out += [(f"run settings: {key}", cls) for cls in schema_classes(schema)]
    return out


# -- every numeric field has a range ----------------------------------------------------------------


def test_every_numeric_setting_declares_its_range():
    schemas = every_schema()
    assert len(schemas) > 60  # the plugins, three flows' sections and the run settings
    missing = [f"{where}: {name}" for where, cls in schemas for name in unranged_fields(cls)]
    assert missing == [], "numeric settings without a range (engine.ranges.ranged): " + \
        ", ".join(missing)


def test_every_flow_names_its_schema():
    for flow in FLOWS:
        assert flow_sections(compose([f"flow={flow}"])), f"conf/flow/{flow}.yaml has no flow.settings"


def test_the_walker_finds_an_unranged_field_also_in_nested_and_container_fields():
    @dataclasses.dataclass
    class Inner:
        count: int = 1
        label: str = ""

    @dataclasses.dataclass
    class Outer:
        size: float = ranged(1.0, "(0, inf)")
        sizes: list[float] = dataclasses.field(default_factory=list)
        by_name: dict[str, int] = dataclasses.field(default_factory=dict)
        limit: Optional[int] = None
        flag: bool = True
        inner: Inner = dataclasses.field(default_factory=Inner)
        anything: float = ranged(0.0, "any")

    assert sorted(unranged_fields(Outer)) == ["Outer.by_name", "Outer.inner.count", "Outer.limit",
                                             "Outer.sizes"]


# -- the measured bad values -----------------------------------------------------------------------

MEASURED = [
    ("keyframes.width=-320", "keyframes.width=-320", "[1, inf)"),
    ("anchoring.frames=0", "anchoring.frames=0", "[2, inf)"),
    ("renderer.base_settings.max_texels=-5", "renderer.base_settings.max_texels=-5", "[1, inf)"),
    ("localizer.ransac_confidence=7", "localizer.ransac_confidence=7", "(0, 1)"),
    ("export.flythrough_frames=-3", "export.flythrough_frames=-3", "[0, inf)"),
    ("structure.opening_width=-1.8", "structure.opening_width=-1.8", "(0, inf)"),
    ("scene_a.sequences.width=0", "scene_a.sequences.width=0", "[1, inf)"),
    ("seed=abc", "seed='abc'", "[0, inf)"),
]


def _one_error_line(capsys) -> str:
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(lines) == 1, lines
    assert lines[0].startswith("error: ")
    return lines[0]


def _nothing_ran(tmp_path, folder):
    assert not folder.exists()
    cache = tmp_path / "cache"  # conftest's DOORWAY_CACHE
    assert not cache.exists() or not any(p.is_file() for p in cache.rglob("*"))


@pytest.mark.parametrize("override,shown,interval", MEASURED, ids=[m[0] for m in MEASURED])
def test_a_measured_bad_value_exits_2_with_one_line_before_anything_runs(
        override, shown, interval, tmp_path, capsys):
    run_dir = tmp_path / "run"
    assert main(["run", override, f"hydra.run.dir={run_dir}", "--quiet"]) == 2
    line = _one_error_line(capsys)
    assert shown in line and interval in line, line
    _nothing_ran(tmp_path, run_dir)


def test_the_messages_name_key_value_range_and_meaning(capsys, tmp_path):
    assert main(["run", "keyframes.width=-320", f"hydra.run.dir={tmp_path}/run"]) == 2
    assert _one_error_line(capsys) == \
        "error: keyframes.width=-320 is out of range [1, inf) (image width in pixels)"
    assert main(["run", "seed=abc", f"hydra.run.dir={tmp_path}/run"]) == 2
    assert _one_error_line(capsys).startswith(
        "error: seed='abc' is not an integer; use an integer in [0, inf) (")


def test_a_sweep_is_checked_for_its_first_values_before_hydra_launches(tmp_path, capsys):
    sweep = tmp_path / "multi"
    assert main(["run", "-m", "anchoring.frames=1,16", f"hydra.sweep.dir={sweep}", "--quiet"]) == 2
    assert "anchoring.frames=1 is out of range [2, inf)" in _one_error_line(capsys)
    _nothing_ran(tmp_path, sweep)


def test_run_flow_checks_too_and_writes_no_run_folder(tmp_path):
    from engine.runner import run_flow

    cfg = compose(["flow=panofloor", "panofloor.tour.video.crf=60"])
    with pytest.raises(ConfigError, match=r"panofloor\.tour\.video\.crf=60 is out of range \[0, 51\]"):
        run_flow(cfg, str(tmp_path / "out"))
    assert not (tmp_path / "out").exists()


def test_a_bad_preset_value_in_a_nested_flow_section_names_the_full_key():
    cfg = compose(["flow=panofloor", "panofloor.clutter.threshold=2"])
    with pytest.raises(ConfigError, match=r"^panofloor\.clutter\.threshold=2 is out of range "
                                          r"\[0, 1\] \(occurrence threshold"):
        check_config(cfg)


# -- in-range values still compose; the bounds are where they are declared ---------------------------

BOUNDS = [  # (inside, just outside)
    ("keyframes.width=1", "keyframes.width=0"),
    ("localizer.ransac_confidence=0.5", "localizer.ransac_confidence=1.0"),
    ("anchoring.frames=2", "anchoring.frames=1"),
    ("export.flythrough_frames=0", "export.flythrough_frames=-1"),
    ("structure.opening_width=0.01", "structure.opening_width=0"),
    ("scene_a.sequences.width=1", "scene_a.sequences.width=0"),
    ("seed=7", "seed=-1"),
    ("renderer.base_settings.max_texels=1", "renderer.base_settings.max_texels=0"),
    ("keyframes.standoff_search=[0.5,3.0]", "keyframes.standoff_search=[0.5,0.0]"),
    ("layout.keep_fraction=1.0", "layout.keep_fraction=0.0"),
    ("record.downscale=1", "record.downscale=0"),
    ("executor=prefect executor.retries=0", "executor=prefect executor.retries=-1"),
    ("flow=baselines baselines.pair=3", "flow=baselines baselines.pair=-1"),
    ("flow=baselines baselines.pair=pair_03", "flow=baselines baselines.pair=[3]"),
    ("flow=panofloor panofloor.tour.max_homes=null", "flow=panofloor panofloor.tour.max_homes=-1"),
    ("flow=panofloor panofloor.homes.set=null", "flow=panofloor panofloor.homes.set=3"),
    ("flow=panofloor segmenter.door_ratio=1.2", "flow=panofloor segmenter.door_ratio=0"),
]


@pytest.mark.parametrize("inside,outside", BOUNDS, ids=[b[1] for b in BOUNDS])
def test_values_inside_the_range_compose_and_just_outside_do_not(inside, outside):
    check_config(compose(inside.split()))
    with pytest.raises(ConfigError, match=r"^" + outside.split()[-1].split("=")[0].replace(".", r"\.")):
        check_config(compose(outside.split()))


def test_in_range_values_pass_the_command_line_checks():
    validate_overrides(["keyframes.width=64", "keyframes.height=48", "anchoring.frames=4",
                        "localizer.ransac_confidence=0.99", "export.flythrough_frames=0"])


# -- every YAML default passes its own schema, and the schemas list exactly the YAML keys ----------


def _compositions():
    yield []
    for flow in FLOWS:
        yield [f"flow={flow}"]
    for name in presets("structure"):
        yield [f"structure={name}"]
    for name in presets("executor"):
        yield [f"executor={name}"]
    for name in presets("experiment"):
        yield [f"+experiment={name}"]
    for group in ("segmenter", "denoiser"):
        for name in presets(group):
            yield ["flow=panofloor", f"{group}={name}"]


@pytest.mark.parametrize("overrides", list(_compositions()), ids=lambda o: " ".join(o) or "default")
def test_every_yaml_default_passes_its_schema(overrides):
    check_config(compose(overrides))


def _same_keys(node, schema, where):
    cls = schema if isinstance(schema, type) else schema.pick(node)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    assert set(node.keys()) == set(fields), (where, sorted(set(node.keys()) ^ set(fields)))
    hints = typing.get_type_hints(cls)
    for name in fields:
        nested = _nested_dataclass(hints[name])
        if nested is not None:
            _same_keys(node[name], nested, f"{where}.{name}")


@pytest.mark.parametrize("overrides", [[f"flow={f}"] for f in FLOWS] +
                         [[f"structure={s}"] for s in presets("structure")] +
                         [[f"executor={e}"] for e in presets("executor")], ids=str)
def test_the_schemas_declare_exactly_the_yaml_keys(overrides):
    cfg = compose(overrides)
    sections = {**run_settings.SECTIONS, **flow_sections(cfg)}
    for key, schema in sections.items():
        _same_keys(cfg[key], schema, key)
    missing = [f.name for f in dataclasses.fields(run_settings.ROOT) if f.name not in cfg]
    assert missing == []


def test_every_plugins_test_overrides_lie_in_range():
    for spec in registry().all():
        check_section(OmegaConf.create(spec.test_overrides), spec.config, str(spec))


# -- the checks themselves -----------------------------------------------------------------------------


def test_value_checks():
    from engine.ranges import Interval

    pos = Interval.parse("(0, inf)")
    check_value("k", None, Optional[float], pos)  # unset is always fine for an Optional
    check_value("k", [1, 2.5], list[float], pos)
    with pytest.raises(ConfigError, match=r"^k=\[1, -2\]: -2 is out of range \(0, inf\) \(metres\)$"):
        check_value("k", [1, -2], list[float], pos, "metres")
    with pytest.raises(ConfigError, match=r"^k=true is not a number; use a number in \(0, inf\)$"):
        check_value("k", True, float, pos)
    with pytest.raises(ConfigError, match=r"^k=2\.5 is not an integer"):
        check_value("k", 2.5, int, pos)
    with pytest.raises(ConfigError, match=r"^k=nan is out of range"):
        check_value("k", float("nan"), float, Interval.parse("any"))
    check_value("k", -1e300, float, Interval.parse("any"))


def test_plugins_show_prints_each_range_next_to_its_type(capsys):
    assert main(["plugins", "show", "sift_pnp"]) == 0
    lines = capsys.readouterr().out.splitlines()
    row = next(ln for ln in lines if "ransac_confidence" in ln)
    assert "float" in row and "(0, 1)" in row
    assert row.index("float") < row.index("(0, 1)") < row.index("0.999")
    assert any("range" in ln and "type" in ln for ln in lines)
