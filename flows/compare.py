"""`doorway compare RUN_A RUN_B`: is B better than A by more than the scenes' spread?

Two runs over the same scenes (e.g. `denoiser=none` vs `denoiser=ldm` on a split of homes) give
flow-level figures, but with 50 homes a difference of 0.01-0.02 F1 can come from which homes were
drawn. This command pairs the runs' per-scene metrics (keys `<group>/<scene>/<metric>` in
`metrics.json`, e.g. `home/home3048/corner_precision`) and bootstraps over the common scenes:
each resample draws the scenes with replacement and recomputes both runs' statistic on the same
draw, so the interval is the paired difference's.

Statistics, per metric family:
- `<name>_precision` and `<name>_recall` per scene -> `<name>_f1` = F1 of the mean precision and
  the mean recall over scenes (the RoomFormer/HEAT aggregation the panofloor flow reports);
- any other per-scene value (without such a pair) -> its mean over scenes.

Printed per statistic: A, B, B - A, the 95 % percentile interval of B - A and the share of
resamples in which B > A. An interval that excludes 0 is marked; one that contains it means the
runs do not differ beyond the spread of the scenes. `--json` prints the same as JSON.

    doorway compare outputs/plain outputs/ldm [--resamples 4000] [--seed 0] [--json] [--group home]

Only keys of one group are scenes (`--group`, default `home`): a tour run's `path/planner/...`
and `path/baseline/...` are two planners, not two scenes.
"""

from __future__ import annotations

import argparse
import json
import os
from dataclasses import asdict, dataclass

import numpy as np

from engine.errors import InputError

PAIRED = ("_precision", "_recall")


@dataclass
class Comparison:
    statistic: str
    a: float
    b: float
    difference: float
    low: float
    high: float
    b_better_share: float
    scenes: int
    only_a: int = 0
    """Scenes that only A has (left out of the pairing)."""
    only_b: int = 0
    """Scenes that only B has."""

    @property
    def significant(self) -> bool:
        return self.low > 0 or self.high < 0


def per_scene(metrics: dict[str, float], group: str | None = None) -> dict[str, dict[str, float]]:
    """{'<group>/<scene>': {metric: value}} from a run's flat metric keys with three parts (only
    those of `group` when given)."""
    out: dict[str, dict[str, float]] = {}
    for key, value in metrics.items():
        parts = key.split("/")
        if len(parts) == 3 and (group is None or parts[0] == group) \
                and isinstance(value, (int, float)) and np.isfinite(value):
            out.setdefault(f"{parts[0]}/{parts[1]}", {})[parts[2]] = float(value)
    return out


def statistics(names: set[str]) -> dict[str, tuple[str, ...]]:
    """statistic -> the per-scene metrics it is computed from: an F1 for every precision/recall
    pair, a mean for every other metric (an F1 a pair already covers is left out)."""
    stats: dict[str, tuple[str, ...]] = {}
    for name in sorted(names):
        if name.endswith(PAIRED[0]) and name[: -len(PAIRED[0])] + PAIRED[1] in names:
            stats[name[: -len(PAIRED[0])] + "_f1"] = (name, name[: -len(PAIRED[0])] + PAIRED[1])
    covered = {m for pair in stats.values() for m in pair} | set(stats)
    for name in sorted(names - covered):
        stats[name] = (name,)
    return stats


def _statistic(columns: list[np.ndarray]) -> np.ndarray:
    """Over the last axis: the mean, or the F1 of the means of (precision, recall)."""
    if len(columns) == 1:
        return columns[0].mean(axis=-1)
    p, r = columns[0].mean(axis=-1), columns[1].mean(axis=-1)
    return np.where(p + r > 0, 2 * p * r / np.maximum(p + r, 1e-300), 0.0)


def compare(metrics_a: dict[str, float], metrics_b: dict[str, float], *, resamples: int = 4000,
            seed: int = 0, group: str = "home") -> list[Comparison]:
    """Paired bootstrap of every statistic the two runs share, over the scenes of `group` both
    have (`home`: the panofloor flow's homes)."""
    a, b = per_scene(metrics_a, group), per_scene(metrics_b, group)
    scenes = sorted(set(a) & set(b))
    if not scenes:
        groups = sorted({k.split("/")[0] for k in (*metrics_a, *metrics_b) if k.count("/") == 2})
        raise InputError(f"the two runs share no per-scene metrics of group '{group}' (keys "
                         f"{group}/<scene>/<metric> in metrics.json; groups there: "
                         f"{', '.join(groups) or 'none'}); compare runs of the same flow over the "
                         "same scenes, or name the group with --group")
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, len(scenes), size=(int(resamples), len(scenes)))
    out = []
    shared = set.intersection(*[set(a[s]) & set(b[s]) for s in scenes])
    if not shared:
        raise InputError(f"the {len(scenes)} scenes both runs have share no metric; compare runs "
                         "of the same flow and settings")
    for stat, names in statistics(shared).items():
        cols_a = [np.array([a[s][n] for s in scenes]) for n in names]
        cols_b = [np.array([b[s][n] for s in scenes]) for n in names]
        va, vb = float(_statistic(cols_a)), float(_statistic(cols_b))
        diff = _statistic([c[draws] for c in cols_b]) - _statistic([c[draws] for c in cols_a])
        low, high = np.percentile(diff, [2.5, 97.5])
        out.append(Comparison(stat, va, vb, vb - va, float(low), float(high),
                              float(np.mean(diff > 0)), len(scenes), len(set(a) - set(b)),
                              len(set(b) - set(a))))
    return out


def load_metrics(path: str) -> dict[str, float]:
    file = os.path.join(path, "metrics.json") if os.path.isdir(path) else path
    if not os.path.isfile(file):
        raise InputError(f"{path}: no metrics.json; give a run directory of `doorway run`")
    try:
        with open(file) as f:
            data = json.load(f)
    except (OSError, json.JSONDecodeError) as err:
        raise InputError(f"{file}: not a readable metrics file ({err})") from None
    metrics = data.get("metrics", data) if isinstance(data, dict) else None
    if not isinstance(metrics, dict):
        raise InputError(f"{file}: expected a JSON object with a 'metrics' table")
    return metrics


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="doorway compare", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run_a", help="baseline run directory (or its metrics.json)")
    parser.add_argument("run_b", help="the run compared with it")
    parser.add_argument("--resamples", type=int, default=4000, help="bootstrap resamples")
    parser.add_argument("--seed", type=int, default=0, help="seed of the resampling")
    parser.add_argument("--json", action="store_true", help="print the comparison as JSON")
    parser.add_argument("--group", default="home",
                        help="the scenes: keys GROUP/<scene>/<metric> (default home)")
    opts = parser.parse_args(argv)
    if opts.resamples < 100:
        raise InputError(f"--resamples={opts.resamples}: use at least 100")
    rows = compare(load_metrics(opts.run_a), load_metrics(opts.run_b), resamples=opts.resamples,
                   seed=opts.seed, group=opts.group)
    if opts.json:
        print(json.dumps([asdict(r) | {"significant": r.significant} for r in rows], indent=2))
        return 0
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"B = {opts.run_b}  vs  A = {opts.run_a}  ({rows[0].scenes} paired scenes, "
                        f"{opts.resamples} resamples)")
    for col in ("statistic", "A", "B", "B - A", "95 % interval", "P(B > A)", ""):
        table.add_column(col, justify="left" if col == "statistic" else "right")
    for r in rows:
        table.add_row(r.statistic, f"{r.a:.3f}", f"{r.b:.3f}", f"{r.difference:+.3f}",
                      f"[{r.low:+.3f}, {r.high:+.3f}]", f"{r.b_better_share:.2f}",
                      "differs" if r.significant else "")
    console = Console()
    console.print(table)
    if rows[0].only_a or rows[0].only_b:
        console.print(f"[yellow]not paired: {rows[0].only_a} scenes only in A, {rows[0].only_b} only "
                      "in B (a failed home, or runs over different splits?)[/]")
    return 0
