"""Check a composed config against the declared types and ranges before any step runs.

Three kinds of node are checked: every node with a `_target_` against its plugin's config
dataclass (engine.registry), every section of the flow against the schema the flow names
(`flow.settings` in conf/flow/NAME.yaml: a dotted path to a dict {section: dataclass}), and the
run settings every flow shares against engine.settings. The first bad value is one ConfigError
line naming the key, the value and the valid range, e.g.

    keyframes.width=-320 is out of range [1, inf) (image width in pixels)

A numeric field's range comes from engine.ranges.ranged; for a list or dict of numbers it holds
for every number in it. A key a section's schema lacks is an error too, also one added with
`+key=value` (Hydra has no schema to refuse it with); only the top level's own keys are open.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import re
import types
import typing
from collections.abc import Mapping
from typing import Any

from engine.errors import ConfigError, did_you_mean
from engine.ranges import Interval, field_default, field_range, settings_of


def check_config(cfg) -> None:
    """Raise ConfigError (one line) for the first value of `cfg` outside its type or range."""
    from omegaconf.errors import OmegaConfBaseException

    from engine import settings

    try:
        check_section(cfg, settings.ROOT, "")
        sections = {**settings.SECTIONS, **flow_sections(cfg)}
        for key, schema in sections.items():
            if key in cfg:
                check_section(cfg[key], schema, key)
        _check_plugin_nodes(cfg, "", skip=set(sections) | {"flow", "hydra"})
    except OmegaConfBaseException as err:
        raise ConfigError(f"config: {str(err).splitlines()[0]}") from None


def flow_sections(cfg) -> dict:
    """The flow's {section: schema} named by `flow.settings` ({} when it names none)."""
    flow = cfg.get("flow") if hasattr(cfg, "get") else None
    path = flow.get("settings") if hasattr(flow, "get") else None
    if not path:
        return {}
    module, _, attr = str(path).rpartition(".")
    try:
        sections = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError, ValueError) as err:
        raise ConfigError(f"flow.settings '{path}' cannot be imported: {err}") from err
    if not isinstance(sections, Mapping):
        raise ConfigError(f"flow.settings '{path}' is a {type(sections).__name__}, not a dict of "
                          "section schemas")
    return dict(sections)


def preset_sections() -> dict[str, dict]:
    """{flow name: its {section: schema}} for every flow preset in the `conf` package
    (conf/flow/NAME.yaml naming `flow.settings`), with the run settings every flow shares."""
    import glob
    import os

    import yaml

    from engine import settings

    import conf

    out = {"run": dict(settings.SECTIONS)}
    for path in sorted(glob.glob(os.path.join(os.path.dirname(conf.__file__), "flow", "*.yaml"))):
        with open(path) as f:
            doc = yaml.safe_load(f) or {}
        flow = doc.get("flow") or {}
        if isinstance(flow, dict) and flow.get("settings"):
            out[str(flow.get("name") or os.path.basename(path)[:-5])] = flow_sections({"flow": flow})
    return out


def section_schema(name: str) -> dict[type, list[str]]:
    """{settings dataclass: the flows whose presets have it} for a dotted section (`anchoring`,
    `panofloor.tour.stereo`); a ByKey section gives each dataclass it can pick."""
    head, *rest = name.split(".")
    found: dict[type, list[str]] = {}
    for flow, sections in preset_sections().items():
        for schema in schema_classes(sections[head]) if head in sections else []:
            for part in rest:
                schema = _nested_dataclass(_hints(schema).get(part)) if schema else None
            if schema is not None:
                found.setdefault(schema, []).append(flow)
    return found


def schema_classes(schema) -> list[type]:
    """The dataclasses a section schema can be (a dataclass, or a ByKey's options)."""
    if _is_schema(schema):
        return [schema]
    return list(schema.classes()) if hasattr(schema, "classes") else []


def unranged_fields(cls: type, prefix: str = "") -> list[str]:
    """Numeric fields of a config dataclass (and the dataclasses nested in it) that declare no
    range: `Class.field` (`Class.section.field` when nested) for each."""
    prefix = prefix or f"{cls.__name__}."
    out = []
    hints = _hints(cls)
    for f in dataclasses.fields(cls):
        t = hints.get(f.name, f.type)
        if _nested_dataclass(t) is not None:
            out += unranged_fields(_nested_dataclass(t), f"{prefix}{f.name}.")
        elif is_numeric_type(t) and field_range(f) is None:
            out.append(f"{prefix}{f.name}")
    return out


def is_numeric_type(t) -> bool:
    """int or float (not bool), optionally inside Optional / Union / List / Dict / Tuple."""
    if t in (int, float):
        return True
    return any(is_numeric_type(a) for a in typing.get_args(t) if a is not type(None))


# -- checking ------------------------------------------------------------------------------------


def check_section(node, schema, path: str) -> None:
    """Check the keys of `node` that `schema` declares (recursing into nested dataclasses)."""
    from omegaconf import DictConfig, OmegaConf

    cls = schema if _is_schema(schema) else schema.pick(node)
    if cls is None or node is None:
        return
    if not isinstance(node, (DictConfig, Mapping)):
        raise ConfigError(f"{path}={_show(node)} is not a section of settings; "
                          f"`doorway run --cfg job` shows its keys")
    hints = _hints(cls)
    docs = _docs(cls)
    if path:
        _check_known(node, cls, path)
    for f in dataclasses.fields(cls):
        if f.name not in node or (isinstance(node, DictConfig) and OmegaConf.is_missing(node, f.name)):
            continue
        key = f"{path}.{f.name}" if path else f.name
        value = node[f.name]
        t = hints.get(f.name, f.type)
        nested = _nested_dataclass(t)
        other = settings_of(f)
        if nested is not None:
            check_section(value, nested, key)
        elif other is not None:
            check_value(key, value, t, None, docs.get(f.name, ""))
            named = _named_plugin_config(other[0], node, other[1], cls)
            if named is not None:
                check_section(value, named, key)
        else:
            check_value(key, value, t, field_range(f), docs.get(f.name, ""))


def _check_known(node, cls: type, path: str) -> None:
    """Raise ConfigError for the first key of `node` that `cls` has no field for (`_target_` and
    other keys starting with `_` belong to Hydra)."""
    names = [f.name for f in dataclasses.fields(cls)]
    for key in node:
        if not str(key).startswith("_") and key not in names:
            raise ConfigError(f"unknown config key '{path}.{key}'{did_you_mean(str(key), names)}; "
                              "`doorway run --cfg job` shows the keys, `doorway plugins show NAME` a "
                              "plugin's settings")


def _named_plugin_config(stage: str, node, name_field: str, cls: type) -> type | None:
    """The config dataclass of the `stage` plugin that `node[name_field]` (or its default) names
    (None when it names none)."""
    from engine.registry import registry

    name = node[name_field] if name_field in node else \
        field_default(next(f for f in dataclasses.fields(cls) if f.name == name_field))
    return registry().get(stage, str(name)).config if name else None


def check_value(key: str, value, t, interval: Interval | None, doc: str = "") -> None:
    """One setting: its type, then every number in it against `interval`."""
    value = _plain(value)
    about = f" ({doc})" if doc else ""
    expected = _expected(value, t)
    if expected is not None:
        within = f"; use {expected} in {interval}" \
            if interval is not None and interval.text != "any" else ""
        raise ConfigError(f"{key}={_show(value)} is not {expected}{within}{about}")
    if interval is None:
        return
    for number in _numbers(value):
        if not interval.contains(number):
            where = "" if number is value else f": {_show(number)}"
            raise ConfigError(f"{key}={_show(value)}{where} is out of range {interval}{about}")


def _check_plugin_nodes(node, path: str, skip: set) -> None:
    from omegaconf import DictConfig

    from engine.registry import registry

    for key in node:
        if key in skip:
            continue
        child = node[key]
        if not isinstance(child, DictConfig):
            continue
        where = f"{path}.{key}" if path else str(key)
        target = child.get("_target_")
        if target:
            spec = registry().by_target(str(target))
            if spec is not None:
                check_section(child, spec.config, where)
        else:
            _check_plugin_nodes(child, where, set())


# -- types -----------------------------------------------------------------------------------------


_SCALARS = {bool: (lambda v: isinstance(v, bool), "true or false"),
            int: (lambda v: isinstance(v, int) and not isinstance(v, bool), "an integer"),
            float: (lambda v: _is_number(v), "a number"),
            str: (lambda v: isinstance(v, str), "a string")}


def _expected(value, t) -> str | None:
    """None when `value` fits type `t`, else what was expected ("an integer", ...)."""
    if t is Any or t is object or isinstance(t, typing.TypeVar):
        return None
    origin = typing.get_origin(t)
    if origin is typing.Union or origin is types.UnionType:
        return _expected_union(value, typing.get_args(t))
    if t in _SCALARS:
        fits, what = _SCALARS[t]
        return None if fits(value) else what
    if t in (list, tuple) or origin in (list, tuple):
        return _expected_list(value, origin, typing.get_args(t))
    if t is dict or origin in (dict, Mapping):
        return _expected_mapping(value, typing.get_args(t))
    return None


def _expected_union(value, args) -> str | None:
    options = [a for a in args if a is not type(None)]
    if value is None and len(options) < len(args):
        return None
    wanted = [_expected(value, a) for a in options]
    if any(w is None for w in wanted):
        return None
    return " or ".join(dict.fromkeys(w for w in wanted if w))


def _expected_list(value, origin, args) -> str | None:
    if not isinstance(value, (list, tuple)):
        return "a list"
    inner = None
    if (origin is list and args) or (origin is tuple and len(args) == 2 and args[1] is Ellipsis):
        inner = args[0]
    if inner is not None and any(_expected(v, inner) for v in value):
        return f"a list of {_plural(_expected(None, inner) or 'values')}"
    return None


def _expected_mapping(value, args) -> str | None:
    if not isinstance(value, dict):
        return "a mapping of settings"
    inner = args[1] if len(args) == 2 else None
    if inner is not None and any(_expected(v, inner) for v in value.values()):
        return f"a mapping to {_plural(_expected(None, inner) or 'values')}"
    return None


def _plural(what: str) -> str:
    return {"an integer": "integers", "a number": "numbers", "a string": "strings",
            "true or false": "true/false values"}.get(what, what)


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _numbers(value):
    if _is_number(value):
        yield value
    elif isinstance(value, (list, tuple)):
        for v in value:
            yield from _numbers(v)
    elif isinstance(value, dict):
        for v in value.values():
            yield from _numbers(v)


def _is_schema(t) -> bool:
    return isinstance(t, type) and dataclasses.is_dataclass(t)


def _nested_dataclass(t):
    """The dataclass a field holds (also inside Optional), or None."""
    if _is_schema(t):
        return t
    args = [a for a in typing.get_args(t) if a is not type(None)]
    if typing.get_origin(t) in (typing.Union, types.UnionType) and len(args) == 1:
        return _nested_dataclass(args[0])
    return None


@functools.cache
def _hints(cls: type) -> dict:
    try:
        return typing.get_type_hints(cls)
    except Exception:  # noqa: BLE001 - an annotation that cannot be evaluated: checked as Any
        return {}


@functools.cache
def _docs(cls: type) -> dict[str, str]:
    """The first sentence of each field's docstring, as a phrase for inside parentheses."""
    from engine.registry import field_docs

    out = {}
    for fd in field_docs(cls):
        text = " ".join(fd.doc.split())
        m = re.match(r"(.+?)(?<!e\.g)(?<!i\.e)[.;](\s|$)", text)
        if m and m.group(1).count("(") == m.group(1).count(")"):
            text = m.group(1)
        text = text.rstrip(".;")
        if len(text) > 120:
            text = text[:117].rstrip() + "..."
        first = text.split(" ", 1)[0]
        if first[:1].isupper() and not any(c.isupper() for c in first[1:]):
            text = text[0].lower() + text[1:]
        out[fd.name] = text
    return out


def _plain(value):
    from omegaconf import DictConfig, ListConfig, OmegaConf

    if isinstance(value, (DictConfig, ListConfig)):
        return OmegaConf.to_container(value, resolve=True)
    return value


def _show(value) -> str:
    value = _plain(value)
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return repr(value)
    return str(value)
