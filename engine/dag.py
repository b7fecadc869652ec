"""Flows as typed DAGs, checked when built.

A step is one function `fn(**inputs, **plugins, params=..., ctx=...) -> Artifact` (the hloc
pattern: callable from a notebook as it is). A flow wires steps by name:

    flow = Flow("transition", cfg)
    scene = flow.step("scene_a", load_scene, plugins={"source": "scene_a"})
    views = flow.step("keyframes", plan_keyframes, inputs={"scene": scene}, params=cfg.keyframes)
    frames = flow.map("render", render_view, over=views, item="view", plugins={"renderer": "renderer"})

`inputs` maps a parameter to the step producing it; `plugins` maps a parameter to the config path
of the plugin that fills it (instantiated only when the step really runs, so cache hits import
nothing heavy); `params` is the step's own settings; a parameter named `ctx` receives the
`StepContext` (seeded RNG, recorder, output folder). `map` runs `fn` once per element of a list
produced upstream, each element cached and scheduled on its own.

Everything is checked at `Flow.step`/`Flow.map` time (Hamilton's lesson): unknown producers,
missing or extra parameters, input types against the producer's return annotation, and plugin
slots against the stage the parameter is annotated with.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from engine.errors import ConfigError, FlowBuildError, did_you_mean
from engine.stages import Plugin

RESERVED = ("ctx", "params")


@dataclass(frozen=True)
class Handle:
    """A reference to a step's output, used to wire inputs."""

    step: str


@dataclass
class Step:
    name: str
    fn: Callable
    inputs: dict[str, str]
    plugins: dict[str, str]
    params: Any
    output_type: Any
    over: str | None = None  # producer of the list a map step iterates over
    item: str | None = None  # parameter receiving one element
    cache: bool = True
    metrics: bool = False  # merge this step's Metrics output into metrics.json
    record: Callable | None = None  # record(recorder, topic, output) after run or cache hit
    key: str = ""
    batch: str | None = None  # a map: the plain step whose list its `over` chain starts from

    def aligned(self, flow: Flow) -> list[str]:
        """The inputs of a map that are maps over the same batch: their element i belongs to
        this step's item i (a per-home list beside the home)."""
        if self.batch is None:
            return []
        return [p for p, s in self.inputs.items() if flow.steps[s].batch == self.batch]

    @property
    def is_map(self) -> bool:
        return self.over is not None

    @property
    def upstream(self) -> list[str]:
        deps = list(self.inputs.values())
        return deps + [self.over] if self.over else deps


class Flow:
    """A DAG of steps. With `item_failures`, a map element whose step raises a DoorwayError
    other than a ConfigError (one item's bad input, not the run's settings) becomes an
    `engine.artifacts.ItemFailure`; later maps over the same batch pass it on without running,
    and the run's other items go on (a batch of homes, of files)."""

    def __init__(self, name: str, cfg: Any = None, item_failures: bool = False):
        self.name = name
        self.cfg = cfg
        self.item_failures = item_failures
        self.steps: dict[str, Step] = {}

    # building ------------------------------------------------------------------------------
    def step(self, name: str, fn: Callable, *, inputs: dict[str, Handle] | None = None,
             plugins: dict[str, str] | None = None, params: Any = None, cache: bool = True,
             metrics: bool = False, record: Callable | None = None) -> Handle:
        return self._add(name, fn, inputs or {}, plugins or {}, params, cache, metrics, record)

    def map(self, name: str, fn: Callable, *, over: Handle, item: str,
            inputs: dict[str, Handle] | None = None, plugins: dict[str, str] | None = None,
            params: Any = None, cache: bool = True, metrics: bool = False,
            record: Callable | None = None) -> Handle:
        return self._add(name, fn, inputs or {}, plugins or {}, params, cache, metrics, record,
                         over=over, item=item)

    def _add(self, name, fn, inputs, plugins, params, cache, metrics, record, over=None, item=None):
        if name in self.steps:
            raise FlowBuildError(f"flow '{self.name}': step '{name}' is defined twice")
        hints = _hints(fn, name)
        sig = inspect.signature(fn)
        for handle in list(inputs.values()) + ([over] if over else []):
            if not isinstance(handle, Handle) or handle.step not in self.steps:
                known = handle.step if isinstance(handle, Handle) else repr(handle)
                raise FlowBuildError(
                    f"flow '{self.name}': step '{name}' takes input from unknown step '{known}'"
                    f"{did_you_mean(known, self.steps)}")
        given = set(inputs) | set(plugins) | ({item} if item else set())
        for reserved in RESERVED:
            if reserved in given:
                raise FlowBuildError(f"step '{name}': '{reserved}' is reserved, rename that input")
        for pname, p in sig.parameters.items():
            if pname == "ctx" or p.kind in (p.VAR_KEYWORD, p.VAR_POSITIONAL):
                continue
            if pname == "params":
                if params is None and p.default is p.empty:
                    raise FlowBuildError(f"step '{name}': {fn.__name__}() needs params=")
                continue
            if pname not in given and p.default is p.empty:
                raise FlowBuildError(
                    f"step '{name}': parameter '{pname}' of {fn.__name__}() is not wired; "
                    "give it in inputs=, plugins= or item=")
        accepts_kwargs = any(p.kind == p.VAR_KEYWORD for p in sig.parameters.values())
        for pname in given:
            if pname not in sig.parameters and not accepts_kwargs:
                raise FlowBuildError(
                    f"step '{name}': {fn.__name__}() has no parameter '{pname}'"
                    f"{did_you_mean(pname, sig.parameters)}")

        for pname, handle in inputs.items():
            self._check_edge(name, pname, hints.get(pname), handle.step,
                             self.steps[handle.step].output_type)
        if over is not None:
            produced = self.steps[over.step].output_type
            elem = _list_element(produced)
            if elem is None:
                raise FlowBuildError(
                    f"step '{name}' maps over step '{over.step}', which produces "
                    f"{_name(produced)}, not a list")
            self._check_edge(name, item, hints.get(item), over.step, elem)
        for pname, slot in plugins.items():
            self._check_plugin(name, pname, hints.get(pname), slot)

        out = hints.get("return", Any)
        if over is not None:
            out = list[out]
        self.steps[name] = Step(name, fn, {k: h.step for k, h in inputs.items()}, dict(plugins),
                                params, out, over.step if over else None, item, cache, metrics,
                                record, batch=self._batch(over))
        return Handle(name)

    def _batch(self, over: Handle | None) -> str | None:
        """The plain step whose list a map over `over` belongs to (a map of a map keeps it)."""
        if over is None:
            return None
        return self.steps[over.step].batch or over.step

    def _check_edge(self, consumer, pname, expected, producer, produced):
        if not compatible(produced, expected):
            raise FlowBuildError(
                f"flow '{self.name}': step '{consumer}' input '{pname}' expects "
                f"{_name(expected)} but step '{producer}' produces {_name(produced)}")

    def _check_plugin(self, step, pname, expected, slot):
        node = _select(self.cfg, slot)
        if node is None:
            raise FlowBuildError(f"step '{step}': no plugin configured at '{slot}'; "
                                 f"add `{slot}: <plugin>` to the flow's defaults")
        from engine.registry import registry

        target = node.get("_target_") if hasattr(node, "get") else None
        spec = registry().by_target(target) if target else None
        if spec is None or expected is None or not isinstance(expected, type):
            return
        from engine.stages import STAGES

        stage_cls = STAGES[spec.stage]
        if issubclass(expected, Plugin) and not issubclass(stage_cls, expected):
            raise FlowBuildError(
                f"step '{step}' parameter '{pname}' needs a {expected.stage or expected.__name__} "
                f"plugin but '{slot}' selects {spec.stage}/{spec.name}")

    # order ---------------------------------------------------------------------------------
    def order(self) -> list[Step]:
        """Steps in insertion order, which is topological by construction."""
        return list(self.steps.values())

    def downstream(self, name: str) -> list[str]:
        return [s.name for s in self.steps.values() if name in s.upstream]


def build_flow(cfg) -> Flow:
    """The Flow that the config's `flow.build` (a dotted path to `build(cfg) -> Flow`) makes."""
    path = cfg.flow.get("build") if "flow" in cfg else None
    if not path:
        raise ConfigError("the config has no flow.build; select a flow with flow=NAME")
    module, _, attr = path.rpartition(".")
    try:
        build = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as err:
        raise ConfigError(f"flow.build '{path}' cannot be imported: {err}") from err
    flow = build(cfg)
    if not isinstance(flow, Flow):
        raise ConfigError(f"flow.build '{path}' returned {type(flow).__name__}, not a Flow")
    return flow


# -- keys --------------------------------------------------------------------------------------


def compute_keys(flow: Flow, fingerprint: str = "stat") -> None:
    """Content-addressed key per step: step, function source, params, each plugin's resolved
    config, code version and the fingerprint of the files it reads (`fingerprint`: stat or
    content), and the keys of the inputs (a Merkle chain, so a change upstream changes every key
    below it and a change downstream changes nothing above it)."""
    from engine.cache import digest

    for step in flow.order():
        plugin_parts = {}
        for pname, slot in sorted(step.plugins.items()):
            node = _select(flow.cfg, slot)
            plugin_parts[pname] = [_plain(node), _plugin_version(node, fingerprint)]
        step.key = digest(
            step.name, _fn_version(step.fn), _plain(step.params), plugin_parts,
            {p: flow.steps[s].key for p, s in sorted(step.inputs.items())},
            flow.steps[step.over].key if step.over else None, step.item,
        )


def element_key(step_key: str, index: int, item_key: str) -> str:
    from engine.cache import digest

    return digest(step_key, index, item_key)


def _fn_version(fn: Callable) -> list[str]:
    from engine.versioning import source_closure_hash

    return [fn.__module__, fn.__qualname__, source_closure_hash(fn.__module__)]


def _plugin_version(node, fingerprint: str = "stat") -> str:
    from engine.registry import registry
    from engine.versioning import source_closure_hash

    target = node.get("_target_") if hasattr(node, "get") else None
    spec = registry().by_target(target) if target else None
    if spec is not None:
        files = spec.settings_fingerprint(node, fingerprint)
        return spec.code_version() + (f"|{files}" if files else "")
    return source_closure_hash(target.replace(":", ".").rsplit(".", 1)[0]) if target else ""


def _plain(value: Any) -> Any:
    """JSON-able form of params/config (DictConfig, dataclass, dict, scalars)."""
    try:
        from omegaconf import DictConfig, ListConfig, OmegaConf

        if isinstance(value, (DictConfig, ListConfig)):
            return OmegaConf.to_container(value, resolve=True)
    except ImportError:  # pragma: no cover
        pass
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return dataclasses.asdict(value)
    return value


def _select(cfg: Any, path: str):
    if cfg is None:
        return None
    from omegaconf import OmegaConf

    return OmegaConf.select(cfg, path)


# -- types -------------------------------------------------------------------------------------


def _hints(fn: Callable, step: str) -> dict[str, Any]:
    try:
        return typing.get_type_hints(fn)
    except Exception as err:  # noqa: BLE001
        raise FlowBuildError(f"step '{step}': cannot read the type hints of {fn.__name__}: {err}") from err


def _list_element(tp: Any):
    if typing.get_origin(tp) in (list, tuple) and typing.get_args(tp):
        return typing.get_args(tp)[0]
    return None


def compatible(produced: Any, expected: Any) -> bool:
    """Can a value of type `produced` feed a parameter annotated `expected`?"""
    if expected is None or expected is Any or produced is Any or produced is None:
        return True
    exp_origin = typing.get_origin(expected)
    if exp_origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        return any(compatible(produced, e) for e in typing.get_args(expected))
    prod_origin = typing.get_origin(produced)
    if prod_origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        return all(compatible(p, expected) for p in typing.get_args(produced) if p is not type(None))
    if exp_origin is not None or prod_origin is not None:
        if (exp_origin or expected) is not (prod_origin or produced):
            return False
        ea, pa = typing.get_args(expected), typing.get_args(produced)
        # strict=False: tuple[int, ...] and tuple[int, int] have args of different lengths
        return not ea or not pa or all(compatible(p, e) for p, e in zip(pa, ea, strict=False))
    if isinstance(produced, type) and isinstance(expected, type):
        return issubclass(produced, expected)
    return True


def _name(tp: Any) -> str:
    if tp is None:
        return "anything"
    return getattr(tp, "__name__", None) if typing.get_origin(tp) is None else str(tp).replace(
        "engine.artifacts.", "")


@dataclass
class StepContext:
    """What a running step may use besides its inputs."""

    step: str
    seed: int
    recorder: Any
    out_dir: str
    index: int | None = None
    notes: dict[str, Any] = field(default_factory=dict)

    def rng(self):
        import numpy as np

        return np.random.default_rng([self.seed, *[ord(c) for c in self.step], self.index or 0])

    @property
    def topic(self) -> str:
        return f"/{self.step}" if self.index is None else f"/{self.step}/{self.index}"
