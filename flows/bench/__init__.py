"""`doorway bench NAME`: benchmark flows that print figures (and, with `--record`, record them in
docs/benchmarks.md).

Each benchmark is a module `flows.bench.<name>` with `run(args) -> BenchResult`. Figures are medians
over repeats measured side by side in one process. A benchmark only prints by default: it never
modifies tracked files unless `--record` asks it to replace its section of docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import datetime
import importlib
import os
import platform
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from engine.errors import ConfigError, did_you_mean

BENCHMARKS = ("engine", "render", "transition", "panofloor", "colmap", "runs")
_REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
# In a checkout the figures go to the repo's docs/; from an installed wheel, to ./docs/.
DOCS = os.path.join(_REPO if os.path.exists(os.path.join(_REPO, "pyproject.toml")) else os.getcwd(),
                    "docs", "benchmarks.md")


@dataclass
class Row:
    what: str
    value: float
    unit: str
    target: str = ""  # e.g. "<= 1 ms"; empty when there is none
    met: bool | None = None
    note: str = ""


def cpu_jiffies() -> list[int] | None:
    """The machine's aggregate CPU counters from /proc/stat (user nice system idle iowait irq
    softirq steal), or None off Linux."""
    try:
        with open("/proc/stat") as f:
            return [int(x) for x in f.readline().split()[1:9]]
    except (OSError, ValueError):
        return None


def steal_share(start: list[int] | None, end: list[int] | None) -> float:
    """Fraction of the machine's CPU time taken by the hypervisor between two counters (nan
    when unknown). On a shared VM this, more than the load average, says how many of the
    nominal cores a benchmark really had."""
    if not start or not end or len(start) < 8 or len(end) < 8:
        return float("nan")
    delta = [b - a for a, b in zip(start, end, strict=True)]
    return delta[7] / sum(delta) if sum(delta) > 0 else float("nan")


@dataclass
class BenchResult:
    name: str
    rows: list[Row] = field(default_factory=list)
    steal: float = float("nan")
    """Share of CPU time stolen by the hypervisor while the benchmark ran (set by `main`)."""

    def add(self, what: str, value: float, unit: str, target: str = "", met: bool | None = None,
            note: str = "") -> None:
        self.rows.append(Row(what, value, unit, target, met, note))

    def markdown(self, command: str) -> str:
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
        lines = [f"Command: `{command}` — {datetime.date.today().isoformat()}, "
                 f"{os.cpu_count()} cores, {platform.machine()}, Python {platform.python_version()}, "
                 f"load average {load:.1f} when it finished"
                 + (f", {100 * self.steal:.0f} % of the CPU time stolen by the hypervisor while it ran"
                    if self.steal == self.steal else "")
                 + " (figures on a busy machine are pessimistic)",
                 "", "| measurement | median | unit | target | met | note |",
                 "|---|---:|---|---|---|---|"]
        for r in self.rows:
            met = "" if r.met is None else ("yes" if r.met else "**no**")
            lines.append(f"| {r.what} | {r.value:.4g} | {r.unit} | {r.target} | {met} | {r.note} |")
        return "\n".join(lines)


def median_time(fn: Callable[[], object], repeats: int = 5, warmup: int = 1) -> float:
    """Median wall time of `fn()` in seconds."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def write_section(name: str, text: str, path: str | None = None) -> None:
    """Replace the block between `<!-- bench:NAME -->` markers (appending it if absent)."""
    begin, end = f"<!-- bench:{name} -->", f"<!-- /bench:{name} -->"
    path = os.path.abspath(path or DOCS)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    doc = "# Benchmarks\n\nRegenerate each section with the command it names plus `--record`.\n"
    if os.path.exists(path):
        with open(path) as f:
            doc = f.read()
    block = f"{begin}\n## {name}\n\n{text}\n{end}"
    if begin in doc and end in doc:
        head, rest = doc.split(begin, 1)
        doc = head + block + rest.split(end, 1)[1]
    else:
        doc = doc.rstrip() + "\n\n" + block + "\n"
    with open(path + ".tmp", "w") as f:
        f.write(doc)
    os.replace(path + ".tmp", path)


def main(args: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="doorway bench", description=__doc__)
    parser.add_argument("name", help=f"one of {', '.join(BENCHMARKS)}")
    parser.add_argument("--record", action="store_true",
                        help="also write the table into its section of docs/benchmarks.md")
    parser.add_argument("--no-write", action="store_true",
                        help="print only (the default; kept for older command lines)")
    parser.add_argument("--quick", action="store_true", help="fewer repeats (for smoke tests)")
    opts, rest = parser.parse_known_args(args)
    if opts.name not in BENCHMARKS:
        raise ConfigError(f"unknown benchmark '{opts.name}'{did_you_mean(opts.name, BENCHMARKS)}; "
                          f"benchmarks: {', '.join(BENCHMARKS)}")
    try:
        module = importlib.import_module(f"flows.bench.{opts.name}")
    except ModuleNotFoundError as err:
        raise ConfigError(f"benchmark '{opts.name}' is not available in this install: {err}") from err
    start = cpu_jiffies()
    result: BenchResult = module.run(rest, quick=opts.quick)
    result.steal = steal_share(start, cpu_jiffies())
    command = "doorway bench " + " ".join([opts.name] + rest)
    text = result.markdown(command)
    print(text)
    if opts.record and opts.no_write:
        raise ConfigError("--record and --no-write contradict each other; pass one of them")
    if opts.record:
        write_section(opts.name, text)
        print(f"\nwritten to {os.path.abspath(DOCS)}")
    return 0
