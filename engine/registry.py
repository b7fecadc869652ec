"""Plugin discovery and registration.

Built-in and third-party plugins are found the same way: entry points in the group
`doorway.plugins`, each resolving to a `PluginSpec` (or a list of them) defined in a light module:
the spec names the stage, the config dataclass and the *dotted path* of the implementation, so heavy
imports (torch, pycolmap, diffusers) wait until a flow instantiates the plugin. Each spec becomes a
Hydra ConfigStore option `<stage>/<name>` whose node is the config dataclass plus `_target_`.
"""

from __future__ import annotations

import ast
import dataclasses
import hashlib
import importlib
import importlib.metadata
import importlib.util
import inspect
import os
import textwrap
import threading
from dataclasses import dataclass, field
from typing import Any

from engine.errors import ConfigError, PluginLoadError, UnknownPluginError, did_you_mean
from engine.ranges import field_default
from engine.stages import STAGES

ENTRY_POINT_GROUP = "doorway.plugins"


@dataclass(frozen=True)
class TrainerSpec:
    """A trainer a plugin declares: `doorway train NAME` trains the plugin's own model by calling
    `train(cfg, data)` of its class (engine.stages.Trainable)."""

    name: str
    """The command's name: `doorway train NAME` (unique over all plugins)."""
    config: type
    """Dataclass of the trainer's settings (docstrings under the fields are the help text); the
    flow adds the settings of the data it hands over (conf/train/NAME.yaml composes both)."""
    description: str
    data: str = "homes"
    """The kind of engine.stages.TrainData `train` is handed (its `kind`)."""
    out: str = ""
    """Folder written when the settings name none ("" = outputs/train/NAME)."""


@dataclass(frozen=True)
class PluginSpec:
    """What a plugin package declares for one plugin."""

    name: str
    stage: str
    config: type
    target: str  # "package.module.Class" (or "package.module:Class")
    description: str
    version: str = ""  # bump to invalidate cached results without a code change
    test_overrides: dict = field(default_factory=dict, compare=False)
    """Config values for the contract suite and smoke tests (small sizes, few iterations)."""
    fixture: str = ""
    """Dotted path of `fn(tmp_dir) -> dict` that writes test data (e.g. a dataset folder for a
    loader) and returns config overrides pointing at it; used by the contract suite."""
    data_files: tuple = field(default=(), compare=False)
    """Files shipped with the plugin that shape its results (default weights), relative to the
    implementation module's folder; their content is part of the cache key."""
    path_settings: tuple = field(default=(), compare=False)
    """Config fields that name files or folders the plugin reads (weights, model folders, a
    dataset); their fingerprint is part of the cache key (engine.versioning.path_fingerprint)."""
    inputs: str = ""
    """Dotted path of a light `fn(settings) -> list[str]` naming further files or folders the plugin
    reads that no single setting names (a loader's default image folder); fingerprinted likewise."""
    trainers: tuple = field(default=(), compare=False)
    """TrainerSpecs of the models this plugin trains itself (its class is then Trainable)."""
    package: str = field(default="", compare=False)  # distribution, filled in by discovery

    def __str__(self) -> str:
        return f"{self.stage}/{self.name}"

    @property
    def target_path(self) -> str:
        return self.target.replace(":", ".")

    @property
    def module(self) -> str:
        return self.target_path.rsplit(".", 1)[0]

    def load_class(self) -> type:
        try:
            module = importlib.import_module(self.module)
            return getattr(module, self.target_path.rsplit(".", 1)[1])
        except Exception as err:  # noqa: BLE001 - the reason goes into the message
            raise PluginLoadError(
                f"plugin '{self.stage}/{self.name}' from package '{self.package or '?'}' failed to "
                f"load {self.target_path}: {type(err).__name__}: {err}",
                hint="install the package's extra or fix the import",
            ) from err

    def code_version(self) -> str:
        """Spec version + package version + a hash of the implementation's source and the sources
        it imports from its own package (engine.versioning), + the shipped data files, so a code
        or weights change invalidates cached results. Found without importing the module."""
        from engine.versioning import source_closure_hash

        h = hashlib.sha256(f"{self.version}|{_dist_version(self.package)}".encode())
        h.update(source_closure_hash(self.module).encode())
        origin = _module_origin(self.module)
        for rel in self.data_files:
            try:
                with open(os.path.join(os.path.dirname(origin or ""), rel), "rb") as f:
                    h.update(hashlib.sha256(f.read()).digest())
            except OSError:
                h.update(b"missing:" + str(rel).encode())
        return h.hexdigest()[:16]

    def settings_fingerprint(self, settings, mode: str = "stat") -> str:
        """Fingerprint of the files the plugin reads: those named by `path_settings` in a config
        node and those `inputs` lists ("" if none). `mode`: stat or content (cache.fingerprint)."""
        from engine.versioning import path_fingerprint

        parts = []
        for key in self.path_settings:
            value = settings.get(key) if hasattr(settings, "get") else None
            if value:
                parts.append(f"{key}={path_fingerprint(str(value), mode)}")
        if self.inputs:
            module, _, attr = self.inputs.replace(":", ".").rpartition(".")
            try:
                paths = getattr(importlib.import_module(module), attr)(settings)
            except Exception as err:  # noqa: BLE001 - the plugin itself reports a bad setting
                paths, parts = [], parts + [f"inputs=error:{type(err).__name__}"]
            parts += [f"{p}={path_fingerprint(str(p), mode)}" for p in paths]
        return "|".join(parts)


def files_fingerprint(node, mode: str = "stat") -> str:
    """The fingerprint of the files a plugin config node (with `_target_`) makes its plugin read
    ("" for a plugin that reads none, or a node no registered plugin owns)."""
    target = node.get("_target_") if hasattr(node, "get") else None
    spec = registry().by_target(target) if target else None
    return spec.settings_fingerprint(node, mode) if spec is not None else ""


@dataclass(frozen=True)
class LoadFailure:
    entry_point: str
    package: str
    reason: str


class Registry:
    """All plugins discovered from entry points, grouped by stage."""

    def __init__(self):
        self.specs: dict[str, dict[str, PluginSpec]] = {stage: {} for stage in STAGES}
        self.failures: list[LoadFailure] = []
        self._by_target: dict[str, PluginSpec] = {}

    # discovery ----------------------------------------------------------------------------
    def discover(self) -> Registry:
        for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
            package = ep.dist.name if ep.dist is not None else "?"
            try:
                loaded = ep.load()
                specs = loaded if isinstance(loaded, (list, tuple)) else [loaded]
                for spec in specs:
                    self.add(dataclasses.replace(spec, package=package))
            except Exception as err:  # noqa: BLE001 - a broken plugin must not break the rest
                self.failures.append(LoadFailure(f"{ep.name} = {ep.value}", package,
                                                 f"{type(err).__name__}: {err}"))
        return self

    def add(self, spec: PluginSpec) -> None:
        if not isinstance(spec, PluginSpec):
            raise TypeError(f"entry point gave {type(spec).__name__}, expected PluginSpec")
        if spec.stage not in self.specs:
            raise ValueError(f"unknown stage '{spec.stage}'{did_you_mean(spec.stage, self.specs)}")
        if not dataclasses.is_dataclass(spec.config):
            raise TypeError(f"config of '{spec.name}' must be a dataclass")
        known = self.specs[spec.stage].get(spec.name)
        if known is not None and known.target_path != spec.target_path:
            raise ValueError(f"'{spec.stage}/{spec.name}' is already registered by '{known.package}'")
        for trainer in spec.trainers:
            if not isinstance(trainer, TrainerSpec) or not dataclasses.is_dataclass(trainer.config):
                raise TypeError(f"trainers of '{spec.name}' must be TrainerSpecs with a dataclass config")
            other = self.trainers().get(trainer.name)
            if other is not None and other[0].target_path != spec.target_path:
                raise ValueError(f"trainer '{trainer.name}' of '{spec}' is already declared by "
                                 f"'{other[0]}'")
        self.specs[spec.stage][spec.name] = spec
        self._by_target[spec.target_path] = spec

    # look-up -------------------------------------------------------------------------------
    def get(self, stage: str, name: str) -> PluginSpec:
        if stage not in self.specs:
            raise UnknownPluginError(
                f"unknown stage '{stage}'{did_you_mean(stage, self.specs)}; "
                f"stages: {', '.join(sorted(self.specs))}"
            )
        try:
            return self.specs[stage][name]
        except KeyError:
            names = sorted(self.specs[stage])
            raise UnknownPluginError(
                f"no {stage} plugin named '{name}'{did_you_mean(name, names)}; "
                f"available: {', '.join(names) or 'none'}",
                hint="`doorway plugins` lists them",
            ) from None

    def build(self, stage: str, name: str, settings: dict | None = None) -> Any:
        """An instance of plugin `stage/name` with `settings` over its defaults: how a plugin
        uses another stage's plugin (e.g. a generator that renders) without importing it."""
        spec = self.get(stage, name)
        cls = spec.load_class()
        try:
            config = cls.Config(**dict(settings or {}))
        except TypeError as err:
            raise ConfigError(f"settings for plugin '{spec}': {err}") from err
        return cls(config)

    def find(self, name: str) -> list[PluginSpec]:
        """Specs named `name` (or `stage/name`) in any stage."""
        if "/" in name:
            stage, plugin = name.split("/", 1)
            return [self.get(stage, plugin)]
        return [s[name] for s in self.specs.values() if name in s]

    def by_target(self, target: str) -> PluginSpec | None:
        return self._by_target.get(target.replace(":", "."))

    def all(self) -> list[PluginSpec]:
        return [spec for stage in self.specs.values() for spec in stage.values()]

    def trainers(self) -> dict[str, tuple[PluginSpec, TrainerSpec]]:
        """Every declared trainer by name, with the plugin that declares it."""
        return {t.name: (spec, t) for spec in self.all() for t in spec.trainers}

    # Hydra ---------------------------------------------------------------------------------
    def remove(self, stage: str, name: str) -> None:
        """Forget a plugin and its ConfigStore option (tests that register a temporary plugin:
        a stale option would be pickled into later launcher jobs that cannot import it)."""
        self.specs.get(stage, {}).pop(name, None)
        try:
            from hydra.core.config_store import ConfigStore

            ConfigStore.instance().repo.get(stage, {}).pop(f"{name}.yaml", None)
        except ImportError:  # pragma: no cover - hydra is a core dependency
            pass

    def register_configs(self) -> None:
        """Store every plugin as a ConfigStore option in its stage's group."""
        from hydra.core.config_store import ConfigStore

        cs = ConfigStore.instance()
        for spec in self.all():
            try:
                cs.store(group=spec.stage, name=spec.name, node=config_node(spec))
            except Exception as err:  # noqa: BLE001 - e.g. a config field OmegaConf cannot type
                self.specs[spec.stage].pop(spec.name, None)
                self.failures.append(LoadFailure(f"{spec.stage}/{spec.name}", spec.package,
                                                 f"config is not a valid structured config: "
                                                 f"{str(err).splitlines()[0]}"))


def config_node(spec: PluginSpec) -> type:
    """The plugin's config dataclass extended with a `_target_` default (a structured config)."""
    return dataclasses.make_dataclass(
        f"{spec.config.__name__}Node",
        [("_target_", str, dataclasses.field(default=spec.target_path))],
        bases=(spec.config,),
    )


def instantiate(node: Any, *, slot: str = "") -> Any:
    """Build the plugin a config node describes, with errors that name the plugin and the key."""
    from omegaconf import DictConfig, OmegaConf

    if isinstance(node, DictConfig):
        target = node.get("_target_")
        values = OmegaConf.to_container(node, resolve=True)
    else:
        target = getattr(node, "_target_", None)
        values = dataclasses.asdict(node)
    if not target:
        raise PluginLoadError(f"config '{slot}' has no _target_; select a plugin for it")
    values.pop("_target_", None)
    spec = registry().by_target(target)
    label = f"{spec.stage}/{spec.name}" if spec else target
    cls = spec.load_class() if spec else _locate(target, slot)
    try:
        config = cls.Config(**values)
    except TypeError as err:
        raise PluginLoadError(f"config of plugin '{label}' at '{slot}': {err}") from err
    try:
        return cls(config)
    except Exception as err:
        from engine.errors import DoorwayError

        if isinstance(err, DoorwayError):
            raise
        raise PluginLoadError(
            f"plugin '{label}' at '{slot}' failed to start: {type(err).__name__}: {err}"
        ) from err


def _locate(target: str, slot: str) -> type:
    module, _, attr = target.replace(":", ".").rpartition(".")
    try:
        return getattr(importlib.import_module(module), attr)
    except Exception as err:  # noqa: BLE001
        raise PluginLoadError(f"'{slot}': cannot import _target_ '{target}': {err}") from err


# -- field documentation ------------------------------------------------------------------------


@dataclass(frozen=True)
class FieldDoc:
    name: str
    type: str
    default: str
    doc: str


def field_docs(config: type) -> list[FieldDoc]:
    """Fields of a config dataclass with the docstring written under each (nerfstudio style)."""
    docs: dict[str, str] = {}
    for klass in reversed(config.__mro__):
        if klass is object:
            continue
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        except (OSError, TypeError, SyntaxError):
            continue
        body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
        for stmt, nxt in zip(body, body[1:] + [None], strict=True):
            if isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name) \
                    and isinstance(nxt, ast.Expr) and isinstance(getattr(nxt, "value", None), ast.Constant) \
                    and isinstance(nxt.value.value, str):
                docs[stmt.target.id] = inspect.cleandoc(nxt.value.value)
    out = []
    for f in dataclasses.fields(config):
        value = field_default(f)
        default = "(required)" if value is dataclasses.MISSING else repr(value)
        typ = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
        out.append(FieldDoc(f.name, typ, default, docs.get(f.name, "")))
    return out


# -- the process-wide registry ------------------------------------------------------------------

_REGISTRY: Registry | None = None
_LOCK = threading.Lock()


def registry(refresh: bool = False) -> Registry:
    """The registry of this process, discovered once (`refresh=True` after installing packages)."""
    global _REGISTRY
    with _LOCK:
        if _REGISTRY is None or refresh:
            importlib.invalidate_caches()
            _REGISTRY = Registry().discover()
        return _REGISTRY


def _module_origin(module: str) -> str | None:
    try:
        spec = importlib.util.find_spec(module)
        return spec.origin if spec is not None else None
    except (ImportError, ValueError):
        return None


def _dist_version(package: str) -> str:
    try:
        return importlib.metadata.version(package) if package else ""
    except importlib.metadata.PackageNotFoundError:
        return ""
