"""Every `doorway ...` command in README.md and docs/*.md is run here, so a documented command
cannot rot unnoticed.

Commands come from shell code blocks (fenced or indented) and inline code. Shell variables the
docs define (`P="..."` in docs/results.md) are expanded, `[optional]` parts kept, `a|b|c`
alternatives each checked, `...` elisions dropped. Then:
- `doorway run`: composed and its flow built through engine.cli.validate_overrides (what
  `doorway run` does before Hydra starts), with placeholder paths (`DIR`, `/data/...`) replaced by
  fixture folders of the chosen scene source and an ALL-CAPS placeholder value (`split=X`)
  replaced by a check that its key exists; the cheap ones (EXECUTED) really run, with SHRINK
  overrides appended, into run folders the other commands then read;
- `plugins`, `cache`, `inspect`, `report`, `compare`, `scenes`, `view`, `eval`, `--help`:
  executed for real on those run folders (`view` with its wait for Ctrl-C skipped, `scenes
  preview` shrunk, `eval floorplan` on the ZInD fixture, `eval anchors` on a capture of the
  known box room; with a placeholder setting such as
  `pano_depth.path=PREDICTIONS` its runs are composed and built instead);
- `train` and `bench` (minutes to hours): a trainer's settings and data overrides are composed and
  checked as `doorway train` does before it loads anything (flows.train.check_command); a
  benchmark's arguments are parsed by its own parser and its name is checked.
What cannot be run at all is in ALLOWED, each with its reason.
"""

from __future__ import annotations

import glob
import importlib
import os
import re
import shlex
import shutil
from dataclasses import dataclass

import pytest
from markdown_it import MarkdownIt
from omegaconf import OmegaConf

from engine.cli import main, validate_overrides
from engine.registry import registry

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOCS = ["README.md"] + sorted(os.path.relpath(p, ROOT) for p in glob.glob(os.path.join(ROOT, "docs", "*.md")))
SHELL = {"", "bash", "sh", "shell", "console"}

# Commands that cannot be run here, each with its reason (keep this short).
ALLOWED = {
    "doorway run inpainter=my_inpaint inpainter.weights=/models/sd2-inpaint":
        "docs/plugins.md's example third-party package (not installed)",
    "doorway run inpainter=my_inpaint_fast":
        "a preset of docs/plugins.md's example third-party package (not installed)",
    "doorway plugins show my_inpaint": "docs/plugins.md's example third-party plugin (not installed)",
    "doorway run flow=NAME stage=plugin stage.field=value": "the override grammar, not a command",
}
# Plugins a page names as "your own": registered for the test as a copy of a built-in one.
STAND_INS = {("pose_estimator", "mine"): "prescribed"}

# Run for real (with SHRINK) in this order; later commands read their run folders.
EXECUTED = [
    "doorway run",
    "doorway run flow=panofloor",
    "doorway run -m flow=panofloor denoiser=none,classical,ldm",  # compare's RUN_A, RUN_B
    "doorway run +experiment=table1 -m",                          # report's multirun
]
SHRINK = {
    # tests/transition/test_flow_smoke.py's sizes (smaller ones stop localizing)
    "transition": ["anchoring.frames=10", "selection.candidates=2", "export.flythrough_frames=3",
                   "scene_a.clutter=4", "scene_b.clutter=4", "renderer.base_settings.max_texels=300000",
                   "record.images=false", "quiet=true"],
    "panofloor": ["panofloor.homes.set.panoramas.width=128", "+panofloor.homes.set.rooms=2",
                  "+panofloor.homes.set.clutter=1", "+panofloor.homes.set.posters=0",
                  "panofloor.tour.video.width=128", "panofloor.tour.video.speed=6",
                  "panofloor.tour.eval.views=1", "path_planner.maxfun=40",
                  "path_planner.disocclusion_views=2", "record.images=false", "quiet=true"],
    # one job on the test's own process (the experiment's joblib would start a process per core),
    # on the built-in pair the transition run has cached (pair null)
    "baselines": ["baselines.method=prescribed", "baselines.pair=null", "hydra/launcher=basic"],
    "sweep": ["panofloor.tour.enabled=false"],  # the denoisers' part 1: what compare pairs
}
PREVIEW_SHRINK = ["panoramas.width=128", "sequences.width=80", "sequences.height=60", "clutter=1"]
CAPS = re.compile(r"^[A-Z][A-Z0-9_]*$")  # DIR, N, X, WEIGHTS: a value the reader fills in
PATHLIKE = re.compile(r"^(/data/|/path/|/models/|\.\.\./)|<[^>]*>")


@dataclass(frozen=True)
class Command:
    where: str
    argv: tuple[str, ...]  # after `doorway`
    elided: bool = False  # `...` or a bare name: arguments left out on purpose

    @property
    def text(self) -> str:
        return " ".join(("doorway",) + self.argv)


# -- extraction ----------------------------------------------------------------------------------


def _spans(path: str):
    """(line, text, is_block) of the shell code in one Markdown file."""
    with open(os.path.join(ROOT, path)) as f:
        text = f.read()
    for tok in MarkdownIt("commonmark").parse(text):
        if tok.type in ("fence", "code_block") and tok.info.strip() in SHELL:
            yield tok.map[0] + 1, tok.content, True
        elif tok.type == "inline":
            for child in tok.children or []:
                if child.type == "code_inline" and "doorway" in child.content:
                    yield tok.map[0] + 1, child.content, False


def _logical_lines(block: str):
    text = re.sub(r"\\\n\s*", " ", block)
    return [ln.strip() for ln in text.splitlines() if ln.strip()]


def shell_variables() -> dict[str, str]:
    """`NAME="..."` assignments of the docs' shell blocks (docs/panofloor.md uses results.md's)."""
    found = {}
    for path in DOCS:
        for _, text, block in _spans(path):
            if block:
                for line in _logical_lines(text):
                    m = re.match(r'^([A-Z][A-Z0-9_]*)="([^"]*)"$', line)
                    if m:
                        found[m.group(1)] = m.group(2)
    return found


def _expand(line: str, variables: dict[str, str]) -> str:
    line = re.sub(r"\$\(seq -s, (\d+) (\d+)\)",
                  lambda m: ",".join(str(i) for i in range(int(m.group(1)), int(m.group(2)) + 1)), line)
    for _ in range(3):  # S9 names S10
        line = re.sub(r"\$([A-Z][A-Z0-9_]*)\b", lambda m: variables.get(m.group(1), m.group(0)), line)
    return line


def _commands_in(line: str, where: str) -> list[Command]:
    tokens = shlex.split(line, comments=True)
    out = []
    while any(_is_doorway(t) for t in tokens):
        tokens = tokens[next(i for i, t in enumerate(tokens) if _is_doorway(t)) + 1:]
        end = next((i for i, t in enumerate(tokens) if t in ("&&", "||", ";", "|", ">", ">>")),
                   len(tokens))
        argv, elided = [], False
        for t in tokens[:end]:
            if t in ("...", "…") or t.rstrip("]") == "...":
                elided = True
                if argv and argv[-1].startswith("--"):
                    argv.append("DIR")  # `--out ...`: the option's value left out
                continue
            if t.startswith("[") and not t.startswith("[file:"):
                t = t[1:]  # [--seed 0], [segmenter=classical_net]: the optional part is checked
            if t.endswith("]") and t.count("[") < t.count("]"):
                t = t[:-1]
            argv.append(t)
        choices = [t.split("=", 1)[0] + "=" + alt if "=" in t else alt
                   for t in argv if "|" in t for alt in t.split("=", 1)[-1].split("|")]
        if choices:  # split=train|val|test: each alternative
            i = next(i for i, t in enumerate(argv) if "|" in t)
            out += [Command(where, tuple(argv[:i] + [c] + argv[i + 1:]), elided) for c in choices]
        else:
            bare = all(re.fullmatch(r"[a-z]+", t) for t in argv) and len(argv) <= 2
            out.append(Command(where, tuple(argv), elided or (bare and not _complete(argv))))
        tokens = tokens[end:]
    return out


def _is_doorway(token: str) -> bool:
    return token == "doorway" or token.endswith("/bin/doorway")


def _complete(argv: list[str]) -> bool:
    """A bare `doorway WORD [WORD]` that is a whole command by itself (run, plugins, cache info,
    scenes list, train depth ...) rather than a command's name in a sentence."""
    if not argv or argv[0] in ("run", "plugins", "cache", "--help"):
        return argv[:2] != ["plugins", "show"]
    if argv[0] == "scenes":
        return argv[1:] == ["list"]
    return argv[0] in ("train", "bench") and len(argv) == 2 and argv[1] != "segmenter"


def doc_commands() -> list[Command]:
    variables = shell_variables()
    seen, out = set(), []
    for path in DOCS:
        for line_no, text, block in _spans(path):
            lines = _logical_lines(text) if block else [" ".join(text.split())]
            for line in lines:
                if "doorway" not in line.split("#")[0] or re.match(r"^[A-Z][A-Z0-9_]*=\"", line):
                    continue
                try:
                    found = _commands_in(_expand(line, variables), f"{path}:{line_no}")
                except ValueError:  # prose in backticks that is no shell line
                    continue
                for cmd in found:
                    if (cmd.argv, cmd.elided) not in seen:
                        seen.add((cmd.argv, cmd.elided))
                        out.append(cmd)
    return out


COMMANDS = doc_commands()


def test_the_docs_commands_are_found():
    texts = {c.text for c in COMMANDS}
    for expected in ("doorway run", "doorway run scene_source@scene_b=colmap scene_b.path=/data/my_colmap_model",
                     "doorway cache prune --max-size 20G", "doorway view RUN_DIR --port 0"):
        assert expected in texts, expected
    # docs/results.md's $P expands to its definition
    assert any(c.argv[:2] == ("run", "flow=panofloor") and "panofloor.homes.split=test" in c.argv
               and "record.images=false" in c.argv for c in COMMANDS)
    assert set(ALLOWED) <= texts, set(ALLOWED) - texts  # no stale allow-list entries


# -- the runs the other commands read -------------------------------------------------------------


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    """A folder laid out as after the EXECUTED commands: outputs/<flow>/NN/ and multirun/..."""
    return tmp_path_factory.mktemp("docrun")


@pytest.fixture(scope="module")
def fixtures(workdir):
    """scene source name -> its fixture's path (placeholder paths of `scene_source...` keys)."""
    out = {}
    for name, spec in registry().specs["scene_source"].items():
        if spec.fixture:
            module, _, attr = spec.fixture.rpartition(".")
            out[name] = getattr(importlib.import_module(module), attr)(str(workdir / "data" / name))["path"]
    return out


@pytest.fixture(scope="module")
def executed(workdir):
    """Run EXECUTED for real, in `workdir` with its own cache; returns {command: run dir}."""
    saved = os.getcwd(), os.environ.get("DOORWAY_CACHE")
    os.chdir(workdir)
    os.environ["DOORWAY_CACHE"] = str(workdir / "cache")
    runs = {}
    try:
        for n, text in enumerate(EXECUTED):
            argv = shlex.split(text)[1:]
            flow = _flow_of(argv)
            extra = SHRINK["transition"] + (SHRINK["baselines"] if flow == "baselines" else []) \
                if flow in ("transition", "baselines") else SHRINK[flow]
            if flow == "panofloor" and "-m" in argv:
                extra = extra + SHRINK["sweep"]
            run_dir = f"outputs/{flow}/{n:02d}"
            place = [] if "-m" in argv else [f"hydra.run.dir={run_dir}"]
            assert main(argv + extra + place) == 0, text
            runs[text] = str(workdir / run_dir) if place else None
    finally:
        os.chdir(saved[0])
        if saved[1] is None:
            os.environ.pop("DOORWAY_CACHE", None)
        else:
            os.environ["DOORWAY_CACHE"] = saved[1]
    return runs


def _flow_of(argv) -> str:
    for a in argv:
        if a.startswith("flow="):
            return a.split("=", 1)[1]
        if a.startswith("+experiment="):
            return OmegaConf.load(os.path.join(ROOT, "conf", "experiment", a.split("=", 1)[1] + ".yaml")
                                  ).defaults[0]["override /flow"]
    return "transition"


def _status(path: str) -> str:
    import json

    with open(path) as f:
        return json.load(f)["status"]


def test_executed_runs_finished(executed, workdir):
    for text, run_dir in executed.items():
        if run_dir:
            assert _status(os.path.join(run_dir, "metrics.json")) == "ok", text
    jobs = glob.glob(str(workdir / "multirun" / "table1" / "*" / "prescribed" / "*" / "metrics.json"))
    assert len(jobs) == 1 and _status(jobs[0]) == "ok"


# -- doorway run ------------------------------------------------------------------------------------


def _resolve_run(argv, fixtures) -> tuple[list[str], list[str]]:
    """(overrides to compose, keys that must exist) for a documented `doorway run`."""
    overrides = [a for a in argv if not a.startswith("-") and "=" in a]
    chosen = {}  # slot -> scene source, from scene_source=NAME / scene_source@SLOT=NAME
    for o in overrides:
        key, value = o.split("=", 1)
        if key.split("@")[0] == "scene_source":
            chosen[key.split("@")[1] if "@" in key else "scene_source"] = value
    out, keys = [], []
    for o in overrides:
        key, value = o.split("=", 1)
        slot = key.rsplit(".", 1)[0]
        if key.endswith(".path") and slot in chosen:  # the reader's own folder: the fixture's
            if chosen[slot] in fixtures:  # a source that reads no folder (synthetic) takes no path
                out.append(f"{key}={fixtures[chosen[slot]]}")
        elif CAPS.match(value):
            keys.append(key.lstrip("+"))
        else:
            out.append(o)
    return out, keys


def _expand_names(cmd: Command) -> list[tuple[str, ...]]:
    """`scene_source=<name>`: once per registered scene source (a new loader is covered too)."""
    if not any("<name>" in a for a in cmd.argv):
        return [cmd.argv]
    return [tuple(a.replace("<name>", name) for a in cmd.argv)
            for name in sorted(registry().specs["scene_source"])]


RUNS = [c for c in COMMANDS if c.argv[:1] == ("run",) and c.text not in ALLOWED]


@pytest.fixture
def stand_ins():
    import dataclasses

    for (stage, name), like in STAND_INS.items():
        registry().add(dataclasses.replace(registry().get(stage, like), name=name))
    registry().register_configs()
    yield
    for stage, name in STAND_INS:
        registry().remove(stage, name)


@pytest.mark.parametrize("cmd", RUNS, ids=[c.where for c in RUNS])
def test_documented_run_composes_and_builds(cmd, fixtures, stand_ins):
    for argv in _expand_names(cmd):
        if "--help" in argv:
            assert main(list(argv)) == 0
            continue
        check_overrides(cmd, list(argv), fixtures, multirun="-m" in argv or "--multirun" in argv)


def check_overrides(cmd, argv, fixtures, multirun=False):
    """validate_overrides on a documented command's overrides (placeholders resolved)."""
    from hydra import compose, initialize_config_module

    overrides, keys = _resolve_run(argv, fixtures)
    validate_overrides(overrides, multirun=multirun)
    if keys:
        first = [o.split(",")[0] if multirun else o for o in overrides]
        with initialize_config_module(config_module="conf", version_base="1.3"):
            cfg = compose(config_name="config", overrides=first)
        for key in keys:
            assert OmegaConf.select(cfg, key, default="<missing>") != "<missing>", \
                f"{cmd.where}: `{cmd.text}` names {key}, which the config does not have"


def test_cfg_job_prints_the_config(capsys):
    """The documented `--cfg job` commands (cheap: no step runs)."""
    cfgs = [c for c in RUNS if "--cfg" in c.argv]
    assert cfgs
    for cmd in cfgs:
        assert main(list(cmd.argv)) == 0, cmd.text
        assert "flow:" in capsys.readouterr().out


# -- the other subcommands ----------------------------------------------------------------------------


class _Checked(Exception):
    """Raised where `doorway bench` has checked its command line and would start measuring."""


def _fill(argv, workdir) -> list[str]:
    """Placeholder values of a trainer's settings (`--out DIR`, `steps=N`) -> values of the right
    kind; a Hydra override of the data (`denoiser=X`) is resolved by check_overrides instead."""
    out = []
    for a in argv:
        if "=" in a and not a.startswith("-"):
            key, value = a.split("=", 1)
            if CAPS.match(value) or PATHLIKE.search(value):
                value = "1" if value in ("N", "MIN") else "0.2" if value == "X" \
                    else str(workdir / "placeholder")
            a = f"{key}={value}"
        elif CAPS.match(a) or PATHLIKE.search(a):
            a = "1" if a in ("N", "MIN") else "0.2" if a == "X" else str(workdir / "placeholder")
        out.append(a)
    return out


OFFLINE = [c for c in COMMANDS if c.argv[:1] in (("train",), ("bench",)) and c.text not in ALLOWED]


@pytest.mark.parametrize("cmd", OFFLINE, ids=[c.where for c in OFFLINE])
def test_documented_train_and_bench_commands_check(cmd, workdir, monkeypatch):
    """Trainers and benchmarks run for minutes to hours: each documented command goes as far as
    the command itself checks before it starts (settings composed, typed, range-checked; the
    data's overrides composed; a benchmark's name and module)."""
    registry().register_configs()
    argv = _fill(list(cmd.argv), workdir)
    if argv[0] == "train":
        from flows import train

        if cmd.elided and len(argv) <= 2:  # `doorway train (segmenter)` in a sentence
            assert argv[1:] == [] and main(argv) == 0 or argv[1] in train.trainers(), cmd.text
            return
        train.check_command(argv[1:])
        return
    import flows.bench

    def stop():
        raise _Checked

    monkeypatch.setattr(flows.bench, "cpu_jiffies", stop)
    with pytest.raises(_Checked):
        main(argv)


def _workdir_arg(arg: str, workdir) -> str:
    """outputs/panofloor/<time>, RUN_A, multirun/<...>: the matching folder of the executed runs."""
    named = {"RUN_A": "multirun/panofloor/*/0", "RUN_none": "multirun/panofloor/*/0",
             "RUN_B": "multirun/panofloor/*/1", "RUN_ldm": "multirun/panofloor/*/2",
             "RUN_DIR": "outputs/panofloor/01"}
    if arg == "NAME":  # `doorway plugins show NAME`: the README's example plugin
        return "raycast"
    if arg in named or "<" in arg:
        pattern = named.get(arg) or re.sub(r"<[^>]*>", "*", arg)
        matches = sorted(glob.glob(str(workdir / pattern)))
        assert matches, f"no executed run matches {arg}"
        return matches[0]
    return arg


REAL_COMMANDS = ("plugins", "cache", "inspect", "report", "compare", "scenes", "view", "eval",
                 "--help")
"""Subcommands cheap enough to execute here; a new one goes here or gets its own check."""
REAL = [c for c in COMMANDS if c.argv[:1] in [(name,) for name in REAL_COMMANDS] + [()]
        and c.text not in ALLOWED]


@pytest.mark.parametrize("cmd", REAL, ids=[c.where for c in REAL])
def test_documented_command_runs(cmd, executed, workdir, fixtures, monkeypatch, capsys):
    if cmd.elided:  # a command named in a sentence: it exists and documents itself
        try:
            code = main([cmd.argv[0], "--help"] if cmd.argv[0] != "plugins" else ["--help"])
        except SystemExit as exit_:  # argparse's --help
            code = exit_.code
        assert code == 0 and cmd.argv[-1] in capsys.readouterr().out, cmd.text
        return
    monkeypatch.chdir(workdir)
    monkeypatch.setenv("DOORWAY_CACHE", str(workdir / "cache"))
    for argv in _expand_names(cmd):
        if argv[:1] == ("eval",):
            _run_eval(cmd, list(argv), fixtures, monkeypatch)
        else:
            _run_real(cmd, [_workdir_arg(a, workdir) for a in argv], workdir, monkeypatch, capsys)


EVALUATED: set = set()


def _run_eval(cmd, argv, fixtures, monkeypatch):
    """`doorway eval floorplan FOLDER ...` on the ZInD fixture: for real (once per command line)
    where every value is given; with a placeholder setting (`pano_depth.path=PREDICTIONS`) its two
    runs are composed and built instead of run."""
    import flows.eval

    if argv[1] == "anchors":  # a capture of the known box room, big enough to localize in
        from plugins.loaders.testing.room_captures import write_room_redwood

        room = write_room_redwood(os.path.join(os.path.dirname(fixtures["rgbd"]), "anchors_room"),
                                  n=72, width=160, height=120, fx=125.0, cell=0.03)["config"]["path"]
        argv = [f"scene_source.path={room}" if a.startswith("scene_source.path=") else a for a in argv]
        assert main(argv + ["--out", os.path.join(os.path.dirname(room), "anchors_out")]) == 0, cmd.text
        return
    argv = [fixtures["zind"] if i == 2 and (CAPS.match(a) or PATHLIKE.search(a)) else a
            for i, a in enumerate(argv)]
    if not any("=" in a and CAPS.match(a.split("=", 1)[1]) for a in argv):
        if tuple(argv) not in EVALUATED:
            EVALUATED.add(tuple(argv))
            assert main(argv) == 0, cmd.text
        return
    composed = []

    def compose_only(overrides, run_dir):
        check_overrides(cmd, [o for o in overrides if not o.startswith("hydra.")], fixtures)
        composed.append(run_dir)
        return {"metrics": {}, "wall_s": 0.0}

    monkeypatch.setattr(flows.eval, "run_once", compose_only)
    assert main(argv) == 0 and len(composed) == 2, cmd.text


def _run_real(cmd, argv, workdir, monkeypatch, capsys):
    if argv[:1] == ["report"] and not glob.glob(str(workdir / "multirun" / "table2")):
        # table2's sweep is composed above; its report reads the same kind of runs as table1's
        shutil.copytree(workdir / "multirun" / "table1", workdir / "multirun" / "table2")
    if argv[:1] == ["view"]:
        import flows.view

        opened = []
        monkeypatch.setattr(flows.view, "_wait_for_interrupt", lambda: None)  # serve, then stop
        monkeypatch.setattr("webbrowser.open", opened.append)
        if "--port" not in argv:
            argv += ["--port", "0"]  # 8000 may be taken on a shared machine
        assert main(argv) == 0, cmd.text
        assert ("--no-open" in argv) == (not opened)
        assert "serving" in capsys.readouterr().out
        return
    if argv[:1] == ["report"]:
        argv += ["--no-plots"]  # a bar chart per metric (tests/engine/test_report.py draws them)
    if argv[:2] == ["scenes", "preview"]:
        argv += PREVIEW_SHRINK + ([] if "--out" in argv else ["--out", "preview.png"])
    assert main(argv) == 0, f"{cmd.where}: `{cmd.text}` failed: {capsys.readouterr().err.strip()}"


def test_every_command_is_checked():
    """Each documented command falls in one of the groups above (none is silently skipped)."""
    checked = {c.text for c in RUNS + OFFLINE + REAL} | set(ALLOWED)
    unchecked = sorted({c.text for c in COMMANDS} - checked)
    assert not unchecked, f"documented commands no test here runs (a new subcommand? add it to " \
                          f"REAL_COMMANDS or give it its own check): {unchecked}"
    assert set(EXECUTED) <= {c.text for c in RUNS}


def _python_one_liners() -> list[tuple[str, str]]:
    """(where, code) of every inline `python -c "..."` of README and docs."""
    out = []
    for path in DOCS:
        with open(os.path.join(ROOT, path)) as f:
            text = f.read()
        for tok in MarkdownIt("commonmark").parse(text):
            for child in (tok.children or []) if tok.type == "inline" else []:
                m = re.fullmatch(r'python -c "(.*)"', child.content.strip(), re.S)
                if child.type == "code_inline" and m:
                    out.append((f"{path}:{tok.map[0] + 1}", m.group(1)))
    return out


ONE_LINERS = _python_one_liners()


@pytest.mark.slow
@pytest.mark.parametrize("where,code", ONE_LINERS, ids=[w for w, _ in ONE_LINERS])
def test_documented_python_one_liners_run(where, code, tmp_path):
    """The docs' `python -c` commands (fixture writers, import checks) run as written, in an
    empty folder, from the checkout."""
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": os.pathsep.join([ROOT, os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, f"{where}: {proc.stderr[-2000:]}"
