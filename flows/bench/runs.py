"""`doorway bench runs`: the two default runs end to end, each in a fresh process with an empty
cache: `doorway run` (the transition flow on the built-in pair) and `doorway run flow=panofloor`
(the built-in homes, tour included). For each: wall time, CPU time (user + system of the
process and its children) and peak resident memory (the largest RSS of the run's processes,
getrusage's ru_maxrss). Target: panofloor under 60 s on 2 cores. `--repeats N` runs each N
times (alternating, the median reported); `--quick` runs shrunken configs (smoke tests).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

from engine.errors import DoorwayError
from flows.bench import BenchResult

RUNS = (("transition", "`doorway run` (transition)", []),
        ("panofloor", "`doorway run flow=panofloor`", ["flow=panofloor"]))
QUICK = {"transition": ["anchoring.frames=10", "selection.candidates=2", "export.flythrough_frames=3",
                        "scene_a.clutter=4", "scene_b.clutter=4", "record.images=false"],
         "panofloor": ["panofloor.homes.set.panoramas.width=128", "+panofloor.homes.set.rooms=2",
                       "panofloor.tour.enabled=false", "record.images=false"]}
TARGET_S = {"panofloor": 60.0}


def timed_run(overrides: list[str], root: str) -> tuple[float, float, float]:
    """(wall s, CPU s, peak RSS MB) of one `doorway run OVERRIDES` in a child process, in `root`
    with an empty cache there."""
    env = {**os.environ, "DOORWAY_CACHE": os.path.join(root, "cache")}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    code = (
        "import resource, sys\n"
        "from engine.cli import main\n"
        "code = main(['run', *sys.argv[1:]])\n"
        "peak = max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,"
        " resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)\n"
        "print(f'peak_kb {peak}')\n"
        "sys.exit(code)\n")
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code, *overrides, "quiet=true",
                           f"hydra.run.dir={os.path.join(root, 'run')}"],
                          cwd=root, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        tail = (proc.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise DoorwayError(f"bench runs: `doorway run {' '.join(overrides)}` exited "
                           f"{proc.returncode}: {tail}")
    peak_kb = max(int(line.split()[1]) for line in proc.stdout.splitlines()
                  if line.startswith("peak_kb "))
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, peak_kb / 1024.0


def run(args: list[str], quick: bool = False) -> BenchResult:
    parser = argparse.ArgumentParser(prog="doorway bench runs")
    parser.add_argument("--repeats", type=int, default=1, help="runs of each flow (median)")
    opts = parser.parse_args(args)
    result = BenchResult("runs")
    figures: dict[str, list[tuple[float, float, float]]] = {name: [] for name, _, _ in RUNS}
    for _ in range(max(1, opts.repeats)):
        for name, _, overrides in RUNS:
            with tempfile.TemporaryDirectory(prefix=f"doorway-bench-{name}-") as root:
                figures[name].append(timed_run(overrides + (QUICK[name] if quick else []), root))
    for name, label, _ in RUNS:
        wall, cpu, peak = (statistics.median(f[i] for f in figures[name]) for i in range(3))
        target = TARGET_S.get(name)
        result.add(f"{label}, end to end", wall, "s", f"< {target:g} s" if target else "",
                   (wall < target) if target else None,
                   note=f"fresh process, empty cache{', shrunk' if quick else ''}")
        result.add(f"{label}, CPU time", cpu, "s", note="user + system, all its processes")
        result.add(f"{label}, peak resident memory", peak, "MB", note="largest RSS of its processes")
    return result
