"""`doorway train NAME [KEY=VALUE ...] [-m]`: train a plugin's own model (or tune a preset).

    doorway train depth   out=DIR seed=0 steps=1000            # pano_depth/net: depth network
    doorway train walls   out=DIR depth_weights=DIR/net.pt     # pano_depth/net: its wall head
    doorway train semantics out=DIR steps=2000 width=128       # pano_semantics/net: the labeller
    doorway train density out=DIR ae_from=plugins/density/weights/ldm_v3.pt depth=[oracle,net]
    doorway train segmenter pano_depth=net out=conf/segmenter/classical_mine.yaml select=[val]
    doorway train depth -m lr=1e-3,2e-3 steps=200              # a sweep: multirun/train/depth/...
    doorway train depth --help                                 # the settings, types and ranges

A trainer is declared by the plugin that owns the model (its PluginSpec's `trainers`, engine
TrainerSpec): the plugin's class is `Trainable` and `train(cfg, data)` builds the model, owns its
losses and writes its weights and JSON card (command, seed, data, losses, figures). The flow
(this package) owns the data and hands it over: `homes` (flows/train/data.py: the synthetic homes
of a scene suite split, through the panofloor flow's cached steps, plus random renders) or
`density_pairs` (flows/train/density.py). `segmenter` is the flow's own trainer: a threshold
search that writes a `classical` segmenter preset (flows/train/segmenter.py).

Settings compose like a run's: conf/train/NAME.yaml (whose defaults are the trainer's settings
dataclass plus its data's, stored as `train_schema/NAME`), then `key=value` overrides, typed and
range-checked before anything loads. An override whose key is not a setting of the trainer is a
Hydra override of the panofloor config the data comes from (`pano_depth=net`,
`+experiment=panofloor_net`, `panofloor.homes.set.panoramas.width=64`; it lands in the setting
`overrides`). `-m` sweeps any of them; each job writes to its own folder
(multirun/train/NAME/<time>/<job>) unless `out` names one, and its card's command repeats just
that job. `out` unset in a single run: the TrainerSpec's folder (outputs/train/NAME, the `ldm`
denoiser: plugins/density/weights). The `--name value` spelling of a setting (`--steps 3`,
`--ae-detail`, `--set OVERRIDE`) is read as `name=value`, so the commands recorded in the shipped
weights' cards still run.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.resources
import itertools
import os
import re
import shlex
import sys
import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from engine.errors import ConfigError, DoorwayError, did_you_mean

FLOW_TRAINERS = {"segmenter": ("flows.train.segmenter", "SegmenterTrainConfig", "segmenter.yaml",
                               "the `classical` segmenter's thresholds for one kind of density "
                               "map, written as a segmenter preset")}
"""Trainers of the flows themselves (no plugin owns what they tune): module, settings class, the
file `out` names in a sweep job's folder, description."""
DATA_KINDS = {"homes": ("flows.train.data", "HomesSettings"),
              "density_pairs": ("flows.train.density", "DensitySettings")}
"""engine.stages.TrainData kinds -> the module that makes them (`make_data`) and its settings."""
ALIASES = {"set": "overrides", "override": "overrides"}
"""`--NAME VALUE` spellings of settings whose key is another."""
SCHEMA_GROUP = "train_schema"
NODE = "settings"
"""The composed config holds the settings under this key: Hydra reads `KEY=VALUE` as a choice
of a config group when KEY names one (`depth`, `suite`), so the command line's keys are written
`settings.KEY` for Hydra and back again for the cards."""
_SAFE = re.compile(r"^[A-Za-z0-9_.\-/:+@%]+$")


@dataclass
class Trainer:
    """A `doorway train NAME` command, resolved: its settings and who runs it."""

    name: str
    description: str
    owner: str  # "pano_depth/net" or the flow module
    own: type  # the trainer's settings dataclass
    data: type | None  # its data's settings dataclass (None: the trainer loads its own)
    kind: str  # engine.stages.TrainData kind ("" for a flow trainer)
    out: str  # folder written when `out` is unset
    run: Callable[[Any, Any], Any]  # (own settings, TrainData) -> TrainReport
    out_name: str = ""  # `out` is this file in the folder (not the folder itself)
    schema: type = None  # own + data, the ConfigStore node `train_schema/NAME`

    def __post_init__(self):
        own = {f.name for f in dataclasses.fields(self.own)}
        data = {f.name for f in dataclasses.fields(self.data)} if self.data else set()
        clash = sorted(own & data)
        if clash:
            raise ConfigError(f"trainer '{self.name}' ({self.owner}): settings {', '.join(clash)} "
                              f"are both its own and its data's ({self.data.__name__}); rename them")
        bases = (self.own,) if self.data is None else (self.own, self.data)
        self.schema = dataclasses.make_dataclass(f"{self.own.__name__}Schema", [], bases=bases)

    def fields(self) -> dict[str, dataclasses.Field]:
        return {f.name: f for f in dataclasses.fields(self.schema)}


def trainers() -> dict[str, Trainer]:
    """Every `doorway train` command: the plugins' declared trainers and the flows' own."""
    from engine.registry import registry

    out = {}
    for name, (spec, t) in sorted(registry().trainers().items()):
        module, cls = DATA_KINDS.get(t.data, (None, None))
        if module is None:
            raise ConfigError(f"trainer '{name}' of '{spec}' wants data of kind '{t.data}', which "
                              f"no flow makes; kinds: {', '.join(DATA_KINDS)}")
        data = getattr(importlib.import_module(module), cls)
        out[name] = Trainer(name, t.description, str(spec), t.config, data, t.data,
                            t.out or os.path.join("outputs", "train", name),
                            lambda cfg, d, spec=spec: _trainable(spec).train(cfg, d))
    for name, (module, cls, out_name, description) in FLOW_TRAINERS.items():
        mod = importlib.import_module(module)
        out[name] = Trainer(name, description, module, getattr(mod, cls), None, "", "",
                            lambda cfg, d, mod=mod: mod.train(cfg, d), out_name)
    return out


def _trainable(spec):
    """The plugin class of `spec`, which must be engine.stages.Trainable."""
    from engine.stages import Trainable

    cls = spec.load_class()
    if not issubclass(cls, Trainable):
        raise ConfigError(f"plugin '{spec}' declares trainers but its class {cls.__name__} is not "
                          "engine.stages.Trainable (it needs a train(cfg, data) classmethod)")
    return cls


def find(name: str) -> Trainer:
    known = trainers()
    if name not in known:
        raise ConfigError(f"doorway train: unknown trainer '{name}'{did_you_mean(name, list(known))}; "
                          f"trainers: {', '.join(known)}")
    return known[name]


# -- the command line ---------------------------------------------------------------------------


@dataclass
class Request:
    """A parsed `doorway train NAME ...` command line."""

    argv: list[str]
    settings: list[str]  # overrides of the trainer's config (Hydra syntax)
    data: list[str]  # overrides of the data's panofloor config (may sweep)
    multirun: bool = False
    show: str = ""  # `--cfg job`: print the composed config
    help: bool = False

    @property
    def command_line(self) -> list[str]:
        """settings + data overrides, with a data sweep folded into one `overrides` sweep."""
        return self.settings + _data_override(self.data)


def parse(trainer: Trainer, argv: list[str]) -> Request:
    """Split a command line into the trainer's overrides, the data's and Hydra's flags; the
    `--name value` spelling of a setting becomes `name=value`."""
    fields = trainer.fields()
    req = Request(list(argv), [], [])
    i = 0
    while i < len(argv):
        tok = argv[i]
        i += 1
        if tok in ("-h", "--help"):
            req.help = True
        elif tok in ("-m", "--multirun"):
            req.multirun = True
        elif tok == "--cfg":
            req.show = argv[i] if i < len(argv) else "job"
            i += 1
        elif tok.startswith("--"):
            i = _long_option(trainer, fields, req, tok, argv, i)
        elif "=" in tok:
            root = tok.split("=", 1)[0].lstrip("+~").split(".")[0]
            (req.settings if root in fields or root == "hydra" else req.data).append(tok)
        else:
            raise ConfigError(f"doorway train {trainer.name}: '{tok}' is not a KEY=VALUE override; "
                              f"`doorway train {trainer.name} --help` lists the settings")
    if req.data and any(s.split("=", 1)[0].lstrip("+~") == "overrides" for s in req.settings):
        raise ConfigError(f"doorway train {trainer.name}: give the data's overrides either bare "
                          f"({' '.join(req.data)}) or as overrides=[...], not both")
    return req


def _long_option(trainer: Trainer, fields, req: Request, tok: str, argv: list[str], i: int) -> int:
    """`--name value` / `--name=value` / a bool flag / a list (`--select a b`, repeatable) into
    `req`; returns the index of the next token."""
    name, has_value, value = tok[2:].partition("=")
    key = ALIASES.get(name.replace("-", "_"), name.replace("-", "_"))
    if key not in fields:
        raise ConfigError(f"doorway train {trainer.name}: no setting '{tok}'"
                          f"{did_you_mean(key, list(fields))}; `doorway train "
                          f"{trainer.name} --help` lists them")
    kind = _kind(trainer.schema, key)
    if key == "overrides":
        values = [value] if has_value else argv[i:i + 1]
        if not values:
            raise ConfigError(f"doorway train {trainer.name}: {tok} needs an override")
        req.data += values
        return i + (0 if has_value else 1)
    if kind == "bool":
        req.settings.append(f"{key}={value.lower() if has_value else 'true'}")
        return i
    if kind == "list":
        values = [value] if has_value else []
        while not has_value and i < len(argv) and not argv[i].startswith("-") and "=" not in argv[i]:
            values.append(argv[i])
            i += 1
        items = [v for x in values for v in x.split(",") if v != ""]
        previous = [s for s in req.settings if s.startswith(f"{key}=[")]
        if previous:  # repeated: --select val --select dev
            req.settings.remove(previous[0])
            items = _unlist(previous[0]) + items
        req.settings.append(f"{key}=[{','.join(_quote(v) for v in items)}]")
        return i
    if not has_value:
        if i >= len(argv):
            raise ConfigError(f"doorway train {trainer.name}: {tok} needs a value")
        value, i = argv[i], i + 1
    req.settings.append(f"{key}={_quote(value)}")
    return i


def _kind(schema: type, key: str) -> str:
    t = typing.get_type_hints(schema).get(key)
    args = [a for a in typing.get_args(t) if a is not type(None)]
    base = args[0] if typing.get_origin(t) is typing.Union and len(args) == 1 else t
    if base is bool:
        return "bool"
    return "list" if typing.get_origin(base) in (list, tuple) else "scalar"


def _quote(value: str) -> str:
    """A value as a Hydra override writes it (quoted unless plainly safe)."""
    if _SAFE.match(value):
        return value
    return "'" + value.replace("\\", "\\\\").replace("'", "\\'") + "'"


def _unlist(override: str) -> list[str]:
    from hydra.core.override_parser.overrides_parser import OverridesParser

    (ov,) = OverridesParser.create().parse_overrides([override])
    return [str(v) for v in ov.value()]


def _data_override(data: list[str]) -> list[str]:
    """The data's overrides as one `overrides=[...]` setting; a sweep among them (`-m
    pano_depth=net,oracle`) becomes a sweep of that list."""
    if not data:
        return []
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    try:
        parsed = OverridesParser.create().parse_overrides(data)
    except HydraException as err:
        raise ConfigError(f"cannot parse the data overrides {' '.join(data)}: "
                          f"{str(err).splitlines()[0]}") from None
    options = [[f"{ov.get_key_element()}={v}" for v in ov.sweep_string_iterator()]
               if ov.is_sweep_override() else [ov.input_line] for ov in parsed]
    lists = ["[" + ",".join(_quote_element(o) for o in combo) + "]"
             for combo in itertools.product(*options)]
    return ["overrides=" + ",".join(lists)]


def _quote_element(value: str) -> str:
    return "'" + value.replace("\\", "\\\\").replace("'", "\\'") + "'"


# -- composing ----------------------------------------------------------------------------------


def register(trainer: Trainer) -> None:
    """`train_schema/NAME` (the typed settings) in Hydra's ConfigStore, and `train/NAME` itself
    when no conf/train/NAME.yaml exists (a third-party trainer)."""
    from hydra.core.config_store import ConfigStore

    cs = ConfigStore.instance()
    cs.store(group=SCHEMA_GROUP, name=trainer.name, node=trainer.schema)
    if not importlib.resources.files("conf").joinpath("train", f"{trainer.name}.yaml").is_file():
        cs.store(group="train", name=trainer.name, package="_global_",
                 node={"defaults": [f"/{SCHEMA_GROUP}/{trainer.name}@{NODE}", "_self_"]})


def to_hydra(override: str) -> str:
    """A setting's override as Hydra composes it (`steps=3` -> `settings.steps=3`)."""
    prefix = override[:len(override) - len(override.lstrip("+~"))]
    rest = override[len(prefix):]
    return override if rest.startswith("hydra.") or rest.startswith("hydra/") \
        else f"{prefix}{NODE}.{rest}"


def from_hydra(override: str) -> str:
    """The inverse of `to_hydra`."""
    prefix = override[:len(override) - len(override.lstrip("+~"))]
    rest = override[len(prefix):]
    return prefix + rest[len(NODE) + 1:] if rest.startswith(f"{NODE}.") else override


def compose(trainer: Trainer, overrides: list[str]):
    """The trainer's composed config (DictConfig) with `overrides`; one ConfigError line for a
    bad key or value."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_module
    from hydra.core.global_hydra import GlobalHydra
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    register(trainer)
    if GlobalHydra.instance().is_initialized():
        GlobalHydra.instance().clear()
    try:
        with initialize_config_module(config_module="conf", version_base="1.3"):
            return hydra_compose(config_name=f"train/{trainer.name}",
                                 overrides=[to_hydra(o) for o in overrides])
    except (HydraException, OmegaConfBaseException) as err:
        raise ConfigError(_compose_error(trainer, err)) from None


def _compose_error(trainer: Trainer, err: Exception) -> str:
    def plain(t: str) -> str:
        return t.replace(f"{NODE}.", "")

    text = plain(" ".join(line.strip() for line in str(err).splitlines()[:2] if line.strip()))
    cause = plain(str(err.__cause__ or err))
    match = re.search(r"Error merging override (\S+)", text)
    if match:
        return (f"doorway train {trainer.name}: bad value in '{match.group(1)}': "
                f"{cause.splitlines()[0]}; `doorway train {trainer.name} --help` lists the "
                "settings and their types")
    return f"doorway train {trainer.name}: {text}"


def settings_of(trainer: Trainer, cfg) -> tuple[Any, Any]:
    """(the trainer's own settings, its data's settings or None) as dataclass instances, checked
    (types, ranges, the dataclasses' own checks)."""
    from omegaconf import OmegaConf

    from engine.config_check import check_section

    check_section(cfg[NODE], trainer.schema, "")
    values = OmegaConf.to_container(cfg[NODE], resolve=True)
    own = {f.name for f in dataclasses.fields(trainer.own)}
    try:
        mine = trainer.own(**{k: v for k, v in values.items() if k in own})
        data = None if trainer.data is None else \
            trainer.data(**{k: v for k, v in values.items() if k not in own})
    except TypeError as err:
        raise ConfigError(f"doorway train {trainer.name}: {err}") from None
    return mine, data


def check(trainer: Trainer, req: Request) -> tuple[Any, Any, Any]:
    """Compose and check the settings (the first value of each sweep) and the data's overrides,
    before anything loads: one ConfigError line for the first bad one."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    first = []
    try:
        parsed = OverridesParser.create().parse_overrides(req.command_line)
    except HydraException as err:
        raise ConfigError(f"doorway train {trainer.name}: cannot parse overrides: "
                          f"{str(err).splitlines()[0]}") from None
    for ov in parsed:
        if ov.is_sweep_override():
            if not req.multirun:
                raise ConfigError(f"'{ov.input_line}' is a sweep; add -m to run it as a multirun")
            values = list(ov.sweep_string_iterator())
            first.append(f"{ov.get_key_element()}={values[0]}" if values else "")
        else:
            first.append(ov.input_line)
    cfg = compose(trainer, [o for o in first if o])
    mine, data = settings_of(trainer, cfg)
    overrides = getattr(data if data is not None else mine, "overrides", [])
    if overrides:
        check_data_overrides(trainer, list(overrides))
    return mine, data, cfg


def check_data_overrides(trainer: Trainer, overrides: list[str]) -> None:
    """The data's overrides compose the panofloor config the data comes from; an unknown key
    close to a setting of the trainer says so."""
    from flows.train.data import panofloor_config

    try:
        panofloor_config("train", overrides=overrides)
    except ConfigError as err:
        fields = list(trainer.fields())
        for o in overrides:
            key = o.split("=", 1)[0].lstrip("+~")
            hint = did_you_mean(key, fields) if "." not in key else ""
            if hint:
                raise ConfigError(f"doorway train {trainer.name}: '{o}' is no setting of the "
                                  f"trainer{hint} (nor a key of the panofloor config the data "
                                  f"comes from: {err})") from None
        raise


def check_command(argv: list[str]) -> tuple[Trainer, Request, Any, Any] | None:
    """What `doorway train ARGV` does before it loads anything: the trainer found, the command
    line parsed and its settings composed and checked (ConfigError for the first bad one); None
    for the bare command (it lists the trainers)."""
    if not argv or argv[0] in ("-h", "--help", "help"):
        return None
    trainer = find(argv[0])
    req = parse(trainer, argv[1:])
    mine, data, _ = check(trainer, req)
    return trainer, req, mine, data


# -- running ------------------------------------------------------------------------------------


def run_one(trainer: Trainer, mine, data_settings, *, command: str, overrides: list[str],
            out: str | None, out_given: bool):
    """One training run: the data handed to the trainer (or what replaces training)."""
    from engine.stages import TrainData

    mine = dataclasses.replace(mine, out=out) if hasattr(mine, "out") else mine
    if trainer.data is None:
        data = TrainData(trainer.name, command, overrides,
                         log=lambda m: print(f"[train {trainer.name}] {m}", file=sys.stderr, flush=True))
        return trainer.run(mine, data)
    module = importlib.import_module(DATA_KINDS[trainer.kind][0])
    data = module.make_data(data_settings, mine, trainer=trainer.name, command=command,
                            overrides=overrides)
    instead = getattr(module, "instead", None)
    report = instead(data_settings, mine, data, out_given) if instead is not None else None
    return report if report is not None else trainer.run(mine, data)


def main(argv: list[str]) -> int:
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(__doc__.strip())
        print("\ntrainers:")
        for name, t in trainers().items():
            print(f"  {name:10s} {t.owner}: {t.description}")
        return 0
    trainer = find(argv[0])
    req = parse(trainer, argv[1:])
    if req.help:
        print_help(trainer)
        return 0
    mine, data, cfg = check(trainer, req)
    if req.show:  # the first job's config in a sweep
        from omegaconf import OmegaConf

        print(OmegaConf.to_yaml(cfg[NODE], resolve=req.show == "job"))
        return 0
    if req.multirun:
        return multirun(trainer, req)
    out_given = bool(getattr(mine, "out", None))
    out = getattr(mine, "out", None) or trainer.out or None
    run_one(trainer, mine, data, command=shlex.join(["doorway", "train", trainer.name, *req.argv]),
            overrides=req.settings + req.data, out=out, out_given=out_given)
    return 0


FAILURES: list[str] = []


def multirun(trainer: Trainer, req: Request) -> int:
    """`-m`: Hydra's sweeper runs one job per combination; each job trains into its own folder."""
    import hydra

    from engine.cli import register_resolvers

    register(trainer)
    register_resolvers()
    FAILURES.clear()

    def task(cfg) -> float | None:
        from hydra.core.hydra_config import HydraConfig

        hc = HydraConfig.get()
        job = bare_data([from_hydra(o) for o in hc.overrides.task])
        try:
            mine, data = settings_of(trainer, cfg)
            out = getattr(mine, "out", None) or os.path.join(hc.runtime.output_dir, trainer.out_name)
            run_one(trainer, mine, data, command=shlex.join(["doorway", "train", trainer.name, *job]),
                    overrides=job, out=out.rstrip(os.sep), out_given=True)
        except DoorwayError as err:
            FAILURES.append(str(err))
            if os.environ.get("DOORWAY_DEBUG"):
                raise
            print(f"error: {err} (job {hc.job.num}: {' '.join(job)})", file=sys.stderr)
        return None

    saved = sys.argv
    sys.argv = [f"doorway train {trainer.name}", "-m",
                f"hydra.sweep.dir=multirun/train/{trainer.name}/${{now:%Y-%m-%d_%H-%M-%S}}",
                "hydra.sweep.subdir=${hydra.job.num}", "hydra/job_logging=none",
                *[to_hydra(o) for o in req.command_line]]
    try:
        hydra.main(version_base="1.3", config_path="pkg://conf",
                   config_name=f"train/{trainer.name}")(task)()
    except SystemExit as exit_:
        if exit_.code not in (0, None):
            return int(exit_.code) if isinstance(exit_.code, int) else 1
    finally:
        sys.argv = saved
    return 1 if FAILURES else 0


def bare_data(overrides: list[str]) -> list[str]:
    """A sweep job's overrides with its `overrides=[...]` list written out as bare overrides, as
    a user types them (the job's card then shows a command that repeats just that job)."""
    out = []
    for o in overrides:
        if o.split("=", 1)[0] == "overrides":
            out += _unlist(o)
        else:
            out.append(o)
    return out


def print_help(trainer: Trainer) -> None:
    from rich.console import Console

    from engine.cli import settings_table

    console = Console()
    console.print(f"[bold]doorway train {trainer.name}[/] [KEY=VALUE ...] [DATA OVERRIDES ...] [-m]"
                  f"  ({trainer.owner}): {trainer.description}")
    console.print(f"settings ({trainer.own.__module__}.{trainer.own.__qualname__}; "
                  f"conf/train/{trainer.name}.yaml):")
    console.print(settings_table(trainer.own))
    if trainer.data is not None:
        console.print(f"data settings ({trainer.kind}: {trainer.data.__module__}."
                      f"{trainer.data.__qualname__}):")
        console.print(settings_table(trainer.data))
    console.print("Any other KEY=VALUE is an override of the panofloor config the data comes "
                  "from (e.g. pano_depth=net); -m sweeps.")
