"""The `doorway` command.

    doorway run [KEY=VALUE ...] [-m]     run a flow (Hydra overrides; -m sweeps)
    doorway plugins [show NAME]          list plugins per stage, or one plugin's settings
    doorway inspect RUN.mcap             topics, counts, time span and metrics of a recorded run
    doorway cache [info|prune] ...       size of the step cache; prune it by age or size (LRU)
    doorway bench NAME                   benchmark flows (engine, render, ...)
    doorway compare RUN_A RUN_B          paired bootstrap of two runs' per-scene metrics

Errors a user can fix print one line (`error: ...`) and exit 2; `--debug` shows the traceback.
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import json
import os
import sys

from engine.errors import ConfigError, DoorwayError, UnknownPluginError, did_you_mean

CONFIG_MODULE = "conf"
CONFIG_NAME = "config"
# Extra top-level commands live in their own modules and register here by name.
COMMANDS = {
    "bench": "flows.bench:main",
    "compare": "flows.compare:main",
    "eval": "flows.eval:main",
    "report": "flows.report:main",
    "scenes": "flows.scenes:main",
    "train": "flows.train:main",
    "view": "flows.view:main",
}


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]
    if debug:
        os.environ["DOORWAY_DEBUG"] = "1"  # the Hydra task re-raises with the traceback
    try:
        return _dispatch(argv)
    except DoorwayError as err:
        if debug:
            raise
        print(f"error: {err}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print("interrupted; finished steps stay cached, re-run to resume", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `doorway ... | head`: the reader left; no traceback for that
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


def _dispatch(argv: list[str]) -> int:
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(__doc__.strip())
        extra = ", ".join(sorted(c for c in COMMANDS if _command_available(c)))
        print(f"\nmore commands: {extra}" if extra else "")
        return 0
    command, rest = argv[0], argv[1:]
    if command == "run":
        return cmd_run(rest)
    if command == "plugins":
        return cmd_plugins(rest)
    if command == "inspect":
        return cmd_inspect(rest)
    if command == "cache":
        return cmd_cache(rest)
    if command in COMMANDS and _command_available(command):
        module, _, attr = COMMANDS[command].partition(":")
        return int(getattr(importlib.import_module(module), attr)(rest) or 0)
    known = ["run", "plugins", "inspect", "cache"] + [c for c in COMMANDS if _command_available(c)]
    raise ConfigError(f"unknown command '{command}'{did_you_mean(command, known)}; "
                      f"commands: {', '.join(known)}")


def _command_available(command: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(COMMANDS[command].partition(":")[0]) is not None


# -- run -----------------------------------------------------------------------------------------


def cmd_run(args: list[str]) -> int:
    quiet = "--quiet" in args or os.environ.get("CI") == "true"
    args = [a for a in args if a != "--quiet"]
    if quiet and not any(a.startswith("quiet=") for a in args):
        args.append("quiet=true")
    if any(a in ("-h", "--help") for a in args):
        print("usage: doorway run [flow=NAME] [STAGE=PLUGIN] [STAGE.FIELD=VALUE ...] [-m]\n"
              "  e.g. doorway run inpainter=opencv selection.max_mae=0.35 localizer.max_reprojection_px=0.8\n"
              "       doorway run -m anchoring.blending=true,false anchoring.iterative=true,false\n"
              "  `doorway plugins` lists the plugins; `doorway run --cfg job` prints the config.")
        return 0
    from engine.registry import registry

    registry().register_configs()
    register_resolvers(new_run=True)
    overrides = [a for a in args if not a.startswith("-") and "=" in a]
    validate_overrides(overrides, multirun=any(a in ("-m", "--multirun") for a in args))
    # Hydra's parser wants its flags before the overrides.
    return _hydra_run([a for a in args if a not in overrides] + overrides)


FAILURES: list[str] = []


def _task(cfg) -> float | None:
    """The Hydra task function: one job of a run or a sweep."""
    from hydra.core.hydra_config import HydraConfig

    from engine.runner import run_flow

    out_dir = HydraConfig.get().runtime.output_dir
    try:
        result = run_flow(cfg, out_dir)
    except DoorwayError as err:
        FAILURES.append(str(err))
        if os.environ.get("DOORWAY_DEBUG"):
            raise
        print(f"error: {err} (run dir: {out_dir})", file=sys.stderr)
        return None
    if not cfg.quiet:
        _print_metrics(result, out_dir)
    failed = result.get("failures", [])
    for f in failed:  # one line per failed item, last, where a script's log tail shows it
        print(f"failed: {f['item']} at step {f['step']}: {f['error']}", file=sys.stderr)
    if result["status"] == "failed" or (failed and cfg.get("strict", False)):
        FAILURES.append(f"{len(failed)} failed item(s)")
        print(f"error: {'every item failed' if result['status'] == 'failed' else 'strict=true'}"
              f": {len(failed)} of the run's items failed (run dir: {out_dir})", file=sys.stderr)
    objective = cfg.get("objective")
    return result["metrics"].get(objective) if objective else None


_RUNS_STARTED = [0]  # runs this process has started: a second run in one process gets PID-N


def _run_id() -> str:
    n = _RUNS_STARTED[0]
    return str(os.getpid()) if n <= 1 else f"{os.getpid()}-{n}"


def register_resolvers(new_run: bool = False) -> None:
    """OmegaConf resolvers conf/config.yaml uses: `doorway_run_id`, which keeps the folders of
    runs started in the same second apart: the process id, then PID-2, PID-3, ... for further
    runs of one process (the Python API, notebooks, tests). `new_run` starts the next id."""
    from omegaconf import OmegaConf

    if new_run:
        _RUNS_STARTED[0] += 1
    if not OmegaConf.has_resolver("doorway_run_id"):
        OmegaConf.register_new_resolver("doorway_run_id", _run_id)


def _hydra_run(args: list[str]) -> int:
    import hydra

    register_resolvers()
    FAILURES.clear()
    saved = sys.argv
    sys.argv = ["doorway run"] + args
    try:
        hydra.main(version_base="1.3", config_path=f"pkg://{CONFIG_MODULE}",
                   config_name=CONFIG_NAME)(_task)()
    except SystemExit as exit_:
        if exit_.code not in (0, None):
            return int(exit_.code) if isinstance(exit_.code, int) else 1
    finally:
        sys.argv = saved
    return 1 if FAILURES else 0


def validate_overrides(overrides: list[str], multirun: bool = False) -> None:
    """Compose the config once (first value of each sweep) so a typo fails in one clear line."""
    from hydra import compose, initialize_config_module
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    from engine.config_check import check_config

    parser = OverridesParser.create()
    try:
        parsed = parser.parse_overrides(overrides)
    except HydraException as err:
        raise ConfigError(f"cannot parse overrides: {_first_line(err)}") from None
    single = []
    for ov in parsed:
        if ov.is_sweep_override():
            if not multirun:
                raise ConfigError(f"'{ov.input_line}' is a sweep; add -m to run it as a multirun")
            values = list(ov.sweep_string_iterator())
            if not values:
                continue
            value = values[0]
        else:
            value = ov.get_value_element_as_str() if not ov.is_delete() else None
        key = ov.get_key_element()
        single.append(ov.input_line if not ov.is_sweep_override() else f"{key}={value}")
    try:
        with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
            cfg = compose(config_name=CONFIG_NAME, overrides=single)
            # plain-YAML flow settings have no schema: their defaults' types stand in for one
            plain = [o for o in single if "=" in o and not o.startswith(("+", "~", "hydra."))
                     and "@" not in o.split("=", 1)[0]]
            if plain:
                defaults = compose(config_name=CONFIG_NAME, overrides=[
                    o for o in single if o not in plain or "." not in o.split("=", 1)[0]])
                check_types_like_defaults(cfg, defaults, [o.split("=", 1)[0] for o in plain])
            check_config(cfg)  # every setting's type and range, before Hydra launches anything
    except (HydraException, OmegaConfBaseException) as err:
        raise ConfigError(_explain_compose_error(err, single, _key_siblings(err, single))) from None
    from engine.runner import build_flow

    build_flow(cfg)  # DAG edges checked before anything runs
    check_output_folders(single, multirun)


def check_output_folders(overrides: list[str], multirun: bool = False) -> None:
    """The run (or sweep) folder and the step cache can be written: one error line, before
    Hydra creates anything, instead of a traceback."""
    from hydra import compose, initialize_config_module

    from engine.cache import settings
    from engine.writable import require_writable_folder

    register_resolvers()
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        cfg = compose(config_name=CONFIG_NAME, overrides=overrides, return_hydra_config=True)
    key = "hydra.sweep.dir" if multirun else "hydra.run.dir"
    run_dir = cfg.hydra.sweep.dir if multirun else cfg.hydra.run.dir
    require_writable_folder(run_dir, "the run folder", f"run from a folder you can write, or set {key}=DIR")
    if settings(cfg.get("cache", "on"))[0] != "off":
        require_writable_folder(cfg.cache_dir, "the cache folder", "set DOORWAY_CACHE (or "
                                "cache_dir=DIR) to a folder you can write, or run with cache=off")


def check_types_like_defaults(cfg, defaults, keys: list[str]) -> None:
    """A number or a boolean setting given a value of another kind is an error naming the key."""
    from omegaconf import OmegaConf

    for key in keys:
        old = OmegaConf.select(defaults, key, throw_on_missing=False)
        new = OmegaConf.select(cfg, key, throw_on_missing=False)
        if old is None or new is None or isinstance(old, str):
            continue
        if isinstance(old, bool):
            ok = isinstance(new, bool)
        elif isinstance(old, (int, float)):
            ok = isinstance(new, (int, float)) and not isinstance(new, bool)
        else:
            ok = type(new) is type(old) or not isinstance(new, (str, int, float, bool))
        if not ok:
            kind = "true or false" if isinstance(old, bool) else "a number" \
                if isinstance(old, (int, float)) else type(old).__name__
            raise ConfigError(f"{key} expects {kind} (default {old!r}), got {new!r}")


def _key_siblings(err: Exception, overrides: list[str]) -> tuple[str, list[str], list[str]]:
    """(the first segment of an unknown key that the config lacks, the keys beside it, the full
    keys elsewhere in the config with the same last segment) for a did-you-mean, from the config
    composed without that override: for `panofloor.homez.split`, ('homez', the keys of
    `panofloor`, ['panofloor.homes.split']); ('', [], []) when that cannot be told."""
    from hydra import compose, initialize_config_module
    from omegaconf import DictConfig

    if "Could not override" not in str(err) and "not in struct" not in str(err):
        return "", [], []
    key = str(err).split("'")[1] if "'" in str(err) else ""
    rest = [o for o in overrides if o.split("=", 1)[0].lstrip("+~") != key]
    try:
        with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
            cfg = compose(config_name=CONFIG_NAME, overrides=rest)
        parts, node = key.split("."), cfg
        depth = 0
        while depth < len(parts) - 1 and isinstance(node, DictConfig) and parts[depth] in node:
            node, depth = node[parts[depth]], depth + 1
    except Exception:  # noqa: BLE001 - only a hint
        return "", [], []
    if not isinstance(node, DictConfig):
        return "", [], []
    return parts[depth], [str(k) for k in node], _keys_named(cfg, parts[-1])


def _keys_named(node, leaf: str, prefix: str = "") -> list[str]:
    """Full keys of `node` (a DictConfig, hydra's own section left out) whose last part is `leaf`."""
    from omegaconf import DictConfig

    found = []
    for k in node:
        full = f"{prefix}{k}"
        if full == "hydra":
            continue
        if str(k) == leaf:
            found.append(full)
        child = node._get_node(k)
        if isinstance(child, DictConfig):
            found += _keys_named(child, leaf, full + ".")
    return found


def _explain_compose_error(err: Exception, overrides: list[str] = (),
                           siblings: tuple[str, list[str], list[str]] = ("", [], [])) -> str:
    """One line for Hydra's composition errors, with a did-you-mean for unknown plugins."""
    import re

    text = _first_line(err)
    missing = re.search(r"Could not find '([^']+)/([^']+)'", str(err))
    unset = re.search(r"You must specify '([^']+)'", str(err))
    if unset:  # Hydra says this when the group has no option at all
        chosen = [o.split("=", 1)[1] for o in overrides if o.split("=", 1)[0] == unset.group(1)]
        if not chosen:
            return f"choose a plugin for '{unset.group(1)}': {unset.group(1)}=NAME (`doorway plugins`)"
        missing_group, missing_name = unset.group(1), chosen[0]
    elif missing:
        missing_group, missing_name = missing.group(1), missing.group(2)
    if unset or missing:
        group, name = missing_group.split("@")[0], missing_name
        options = re.findall(r"^\t(\S+)$", str(err), flags=re.M)
        kind = "plugin or preset" if group in _stages() else "option"
        return (f"no {group} {kind} named '{name}'{did_you_mean(name, options)}; "
                f"available: {', '.join(options) or 'none'} (`doorway plugins` lists the plugins)")
    merging = re.match(r"Error merging override (\S+)", str(err))
    if merging and err.__cause__ is not None:  # a value of the wrong type: say which and why
        return (f"bad value in '{merging.group(1)}': {str(err.__cause__).splitlines()[0]}; "
                "`doorway plugins show NAME` lists a plugin's settings and their types")
    if "Could not override" in str(err) or "not in struct" in str(err):
        key = str(err).split("'")[1] if "'" in str(err) else "?"
        stage = key.lstrip("+~").split(".")[0]
        flows = _flows_with_stage(stage) if stage in _stages() and siblings[0] == stage else []
        if flows:  # a stage this flow lacks and another has: name that flow, guess no key
            flow = next((o.split("=", 1)[1] for o in overrides if o.startswith("flow=")),
                        "transition (the default)")
            return (f"'{key}': flow {flow} has no '{stage}' stage; it belongs to "
                    f"{' and '.join(f'flow={f}' for f in flows)} (add that override)")
        missing, beside, elsewhere = siblings
        hint = did_you_mean(missing, beside) if beside else ""
        if not hint and elsewhere:  # e.g. a setting that lives in another section
            hint = f"; the config has {' and '.join(repr(k) for k in elsewhere[:3])}"
        # not Hydra's own text: it advises `+KEY=VALUE`, which for a misspelt key adds the typo
        return (f"unknown config key '{key}'{hint}; `doorway run --cfg job` shows the keys, "
                "`doorway plugins show NAME` a plugin's settings")
    return text


def _flows_with_stage(stage: str) -> list[str]:
    """The flows (conf/flow/NAME.yaml) whose defaults list chooses a plugin for `stage`."""
    import importlib.resources
    import re

    found = []
    for entry in sorted(importlib.resources.files(CONFIG_MODULE).joinpath("flow").iterdir(),
                        key=lambda e: e.name):
        if entry.name.endswith(".yaml") and re.search(
                rf"^\s*-\s*/{re.escape(stage)}(@\S+)?\s*:", entry.read_text(), flags=re.M):
            found.append(entry.name[:-len(".yaml")])
    return found


def _stages():
    from engine.stages import STAGES

    return STAGES


def _first_line(err: Exception) -> str:
    lines = [ln.strip() for ln in str(err).splitlines() if ln.strip()]
    return " ".join(lines[:3]) if lines else type(err).__name__


def _print_metrics(result: dict, out_dir: str) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{result['flow']}: {out_dir}", show_header=True)
    table.add_column("metric")
    table.add_column("value", justify="right")
    for key, value in sorted(result["metrics"].items()):
        table.add_row(key, f"{value:.4g}" if isinstance(value, float) else str(value))
    for key, reason in sorted(result["unavailable"].items()):
        table.add_row(key, f"unavailable: {reason}")
    Console(stderr=True).print(table)


# -- plugins -------------------------------------------------------------------------------------


def cmd_plugins(args: list[str]) -> int:
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    from engine.registry import registry

    reg = registry()
    console = Console()
    if args and args[0] == "show":
        if len(args) < 2:
            raise ConfigError("usage: doorway plugins show NAME (or STAGE/NAME)")
        specs = reg.find(args[1])
        if not specs:
            return _show_section(console, args[1], [s.name for s in reg.all()])
        for spec in specs:
            console.print(f"[bold]{spec.stage}/{spec.name}[/]  ({spec.package})  {spec.description}")
            console.print(f"target: {spec.target_path}")
            doc = inspect.cleandoc(spec.config.__doc__ or "")
            if doc and not doc.startswith(spec.config.__name__ + "("):
                console.print(escape(" ".join(doc.split())))  # one paragraph; [extras] are not markup
            console.print(settings_table(spec.config))
            console.print(f"select it with: doorway run {spec.stage}={spec.name} "
                          f"{spec.stage}.FIELD=VALUE")
            for trainer in spec.trainers:
                console.print(f"trains with: [bold]doorway train {trainer.name}[/] KEY=VALUE ...  "
                              f"{escape(trainer.description)} ({trainer.data} data; "
                              f"`doorway train {trainer.name} --help` adds the data's settings)")
                console.print(settings_table(trainer.config))
        return 0
    if args and args[0] not in ("list",):
        raise ConfigError(f"unknown plugins command '{args[0]}'; use `doorway plugins` or "
                          "`doorway plugins show NAME`")
    table = Table(show_header=True, title="doorway plugins")
    for col in ("stage", "name", "package", "description"):
        table.add_column(col)
    for stage, specs in sorted(reg.specs.items()):
        for name, spec in sorted(specs.items()):
            table.add_row(stage, name, spec.package, spec.description)
    console.print(table)
    for failure in reg.failures:
        console.print(f"[red]failed to load[/] {failure.entry_point} from package "
                      f"'{failure.package}': {failure.reason}")
    return 0


def _show_section(console, name: str, plugin_names: list[str]) -> int:
    """`doorway plugins show SECTION`: a flow's own settings section (`anchoring`,
    `panofloor.tour.stereo`), for a name no plugin has."""
    from rich.markup import escape

    from engine.config_check import preset_sections, section_schema

    found = section_schema(name)
    if not found:
        sections = sorted({s for secs in preset_sections().values() for s in secs})
        raise UnknownPluginError(f"no plugin or flow section named '{name}'"
                                 f"{did_you_mean(name, plugin_names + sections)}; `doorway plugins` "
                                 f"lists the plugins; flow sections: {', '.join(sections)}")
    for schema, flows in found.items():
        doc = " ".join(inspect.cleandoc(schema.__doc__ or "").split())
        where = "every run" if flows == ["run"] else f"flow {', '.join(flows)}"
        console.print(f"[bold]{name}[/]  (settings of {where})  {escape(doc)}")
        console.print(settings_table(schema))
        console.print(f"set it with: doorway run {name}.FIELD=VALUE")
    return 0


def settings_table(config: type):
    """A rich table of a settings dataclass: field, type, range, default, description."""
    import dataclasses

    from rich.markup import escape
    from rich.table import Table

    from engine.ranges import field_range
    from engine.registry import field_docs

    table = Table(show_header=True)
    for col in ("field", "type", "range", "default", "description"):
        table.add_column(col)
    ranges = {f.name: field_range(f) for f in dataclasses.fields(config)}
    for fd in field_docs(config):
        table.add_row(fd.name, fd.type, escape(str(ranges.get(fd.name) or "")),
                      escape(fd.default), escape(fd.doc))
    return table


# -- cache ---------------------------------------------------------------------------------------


def default_cache_dir() -> str:
    """The cache_dir default of conf/config.yaml, for commands that run without Hydra."""
    return os.environ.get("DOORWAY_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "doorway")


def _human(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if abs(n) < 1024:
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} TiB"


def cmd_cache(args: list[str]) -> int:
    import time

    from engine import cache

    parser = argparse.ArgumentParser(
        prog="doorway cache", description="Size of the step cache, and pruning by last use. "
        "Safe beside running jobs: a run that finds an entry gone computes it again.")
    parser.add_argument("action", nargs="?", default="info", choices=("info", "prune"))
    parser.add_argument("--dir", default=None, help="cache directory (default: $DOORWAY_CACHE "
                        "or ~/.cache/doorway, as cache_dir in conf/config.yaml)")
    parser.add_argument("--max-size", default=None, help="prune: keep at most this much, least "
                        "recently used removed first (e.g. 20G, 500M)")
    parser.add_argument("--older-than", default=None, help="prune: remove entries not used for "
                        "this long (e.g. 7d, 12h)")
    parser.add_argument("--dry-run", action="store_true", help="prune: only say what would go")
    opts = parser.parse_args(args)
    root = os.path.abspath(os.path.expanduser(opts.dir or default_cache_dir()))
    if opts.action == "info":
        if not os.path.isdir(root):
            raise ConfigError(f"cache directory '{root}' does not exist; set DOORWAY_CACHE or --dir")
        found = cache.entries(root)
        by_step: dict[str, list] = {}
        for e in found:
            by_step.setdefault(e.step, []).append(e)
        print(f"{root}: {len(found)} entries, {_human(sum(e.bytes for e in found))}")
        if found:
            oldest = min(e.last_used for e in found)
            print(f"least recently used {(time.time() - oldest) / 86400:.1f} days ago")
        for step, group in sorted(by_step.items(), key=lambda kv: -sum(e.bytes for e in kv[1]))[:15]:
            print(f"  {step:32s} {len(group):6d} entries  {_human(sum(e.bytes for e in group)):>10s}")
        return 0
    report = cache.prune(root, max_bytes=None if opts.max_size is None else cache.parse_size(opts.max_size),
                         older_than_s=None if opts.older_than is None else cache.parse_age(opts.older_than),
                         dry_run=opts.dry_run)
    verb = "would remove" if report.dry_run else "removed"
    print(f"{root}: {verb} {len(report.removed)} entries ({_human(report.removed_bytes)}) and "
          f"{report.stale_tmp} abandoned write folders; {len(report.kept)} entries "
          f"({_human(report.kept_bytes)}) kept")
    return 0


# -- inspect -------------------------------------------------------------------------------------


def cmd_inspect(args: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="doorway inspect")
    parser.add_argument("path", help="a run.mcap file or a run directory")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    opts = parser.parse_args(args)
    path = opts.path
    if os.path.isdir(path):
        path = os.path.join(path, "run.mcap")
    if not os.path.exists(path):
        raise DoorwayError(f"{path}: no such file; give a run.mcap or a run directory")
    from engine.record import summarize

    try:
        summary = summarize(path)
    except DoorwayError:
        raise
    except Exception as err:  # noqa: BLE001 - unreadable in some other way
        raise DoorwayError(f"{path}: not a readable MCAP file ({type(err).__name__}: {err})") from None
    if opts.json:
        print(json.dumps(summary, indent=2, default=str))
        return 0
    from rich.console import Console
    from rich.table import Table

    console = Console()
    span = ((summary["end_ns"] - summary["start_ns"]) / 1e9) if summary["start_ns"] else 0.0
    console.print(f"[bold]{path}[/]  {sum(t['count'] for t in summary['topics'].values())} messages"
                  f" on {len(summary['topics'])} topics over {span:.2f} s"
                  + ("" if summary["complete"] else f"  [yellow]{summary['note']}[/]"))
    run = summary["metadata"].get("run", {})
    if run:
        console.print(f"flow {run.get('flow')}  commit {run.get('git_commit')}")
    table = Table(show_header=True)
    for col in ("topic", "schema", "messages"):
        table.add_column(col)
    for topic, info in sorted(summary["topics"].items()):
        table.add_row(topic, info["schema"], str(info["count"]))
    console.print(table)
    for topic, value in sorted(summary["metrics"].items()):
        values = value.get("values", value)
        text = ", ".join(f"{k}={v:.4g}" if isinstance(v, (int, float)) else f"{k}={v}"
                         for k, v in sorted(values.items()))
        console.print(f"{topic}: {text}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
