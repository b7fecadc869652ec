"""`doorway report DIR...`: aggregate the runs of one or more (multi)runs into tables and plots.

Every run directory below the given folders (a folder holding `metrics.json` and `config.yaml`)
is one row of raw data. Runs are grouped by config keys (`--by method`, `--by anchoring.blending`;
by default the keys whose values differ between runs, seeds and scene choices excepted), and each
metric is reported as mean ± standard deviation over the runs of a group (e.g. over regions).
A failed run counts as a failure for its group, with its reason; metrics it did not produce are
missing cells ("—"), never zeros.

Outputs (into `--out`, default the first DIR): `report.md`, `report.csv`, `report_<metric>.png`
(bars per group), and, when runs write per-frame series (`series.json` anywhere in a run dir:
`{"rotation_error_deg": [...], "translation_error_m": [...], "inliers": [...],
"reprojection_error": [...], "pnp_inliers": [...], "pnp_reprojection_error": [...]}`),
`report_series_<name>.png` (per-frame curves per group), `report_inliers_reprojection.png`
(scatter of the seed's Inliers / Reproj per frame: epipolar-consistent SIFT matches to the
keyframes' anchor pixels at the method's poses) and `report_pnp_inliers_reprojection.png` (the
localizer's own PnP inliers and reprojection error, a diagnostic).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
from collections import defaultdict
from dataclasses import dataclass, field
from typing import Any

from engine.errors import InputError
from engine.runner import run_status

IGNORED_KEYS = ("seed", "cache", "cache_dir", "quiet", "record.", "executor.", "hydra.")


@dataclass
class Run:
    path: str
    config: dict[str, Any]
    status: str
    metrics: dict[str, float]
    unavailable: dict[str, str]
    error: str = ""
    wall_s: float = float("nan")
    series: dict[str, list[float]] = field(default_factory=dict)
    failed_items: list[dict[str, Any]] = field(default_factory=list)


def flatten(node: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(node, dict):
        out: dict[str, Any] = {}
        for key, value in node.items():
            out.update(flatten(value, f"{prefix}{key}."))
        return out
    if isinstance(node, list):
        return {prefix[:-1]: json.dumps(node)}
    return {prefix[:-1]: node}


def find_runs(roots: list[str]) -> list[Run]:
    import yaml

    runs = []
    for root in roots:
        if not os.path.isdir(root):
            raise InputError(f"{root}: no such directory; give run or multirun folders")
        for dirpath, _, files in os.walk(root):
            if "metrics.json" not in files:
                continue
            try:
                with open(os.path.join(dirpath, "metrics.json")) as f:
                    result = json.load(f)
                config_path = os.path.join(dirpath, "config.yaml")
                config = {}
                if os.path.exists(config_path):
                    with open(config_path) as f:
                        config = flatten(yaml.safe_load(f) or {})
            except (OSError, ValueError) as err:
                raise InputError(f"{dirpath}: unreadable run files ({err})") from err
            runs.append(Run(dirpath, config, run_status(result), result.get("metrics", {}),
                            result.get("unavailable", {}), result.get("error", ""),
                            result.get("wall_s", float("nan")), _series(dirpath),
                            result.get("failures", [])))
    if not runs:
        raise InputError(f"no runs (folders with metrics.json) under {', '.join(roots)}")
    return sorted(runs, key=lambda r: r.path)


def _series(run_dir: str) -> dict[str, list[float]]:
    out: dict[str, list[float]] = {}
    for dirpath, _, files in os.walk(run_dir):
        if "series.json" in files:
            with open(os.path.join(dirpath, "series.json")) as f:
                for key, values in json.load(f).items():
                    out.setdefault(key, []).extend(float(v) for v in values)
    return out


def varying_keys(runs: list[Run]) -> list[str]:
    keys = sorted({k for r in runs for k in r.config})
    out = []
    for key in keys:
        if any(key == p or key.startswith(p) for p in IGNORED_KEYS):
            continue
        if key.endswith(".seed") or key.startswith(("scene_a.", "scene_b.", "scene.")):
            continue  # the inputs a comparison averages over, not what it compares
        if len({json.dumps(r.config.get(key), default=str) for r in runs}) > 1:
            out.append(key)
    return out


@dataclass
class Group:
    label: str
    runs: list[Run]

    def values(self, metric: str) -> list[float]:
        return [r.metrics[metric] for r in self.runs if metric in r.metrics
                and isinstance(r.metrics[metric], (int, float)) and math.isfinite(r.metrics[metric])]

    def stat(self, metric: str) -> tuple[float, float, int]:
        vals = self.values(metric)
        if not vals:
            return float("nan"), float("nan"), 0
        mean = sum(vals) / len(vals)
        std = math.sqrt(sum((v - mean) ** 2 for v in vals) / (len(vals) - 1)) if len(vals) > 1 else 0.0
        return mean, std, len(vals)

    @property
    def failures(self) -> list[Run]:
        """Runs that produced no result (a partial run's items that finished still count)."""
        return [r for r in self.runs if r.status not in ("ok", "partial")]


def group_runs(runs: list[Run], by: list[str]) -> list[Group]:
    groups: dict[str, list[Run]] = defaultdict(list)
    for run in runs:
        label = ", ".join(f"{k}={run.config.get(k, '—')}" for k in by) if by else "all runs"
        groups[label].append(run)
    return [Group(label, members) for label, members in sorted(groups.items())]


def _cell(group: Group, metric: str) -> str:
    mean, std, n = group.stat(metric)
    if n == 0:
        return "—"
    text = f"{mean:.4g}" if n == 1 else f"{mean:.4g} ± {std:.2g}"
    return text if n == len(group.runs) else f"{text} ({n}/{len(group.runs)})"


def markdown(groups: list[Group], metrics: list[str], by: list[str]) -> str:
    head = ["group"] + metrics + ["runs", "failed"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for g in groups:
        lines.append("| " + " | ".join([g.label] + [_cell(g, m) for m in metrics]
                                       + [str(len(g.runs)), str(len(g.failures))]) + " |")
    notes = [f"- {g.label}: `{os.path.basename(r.path)}` failed: {r.error or r.status}"
             for g in groups for r in g.failures]
    notes += [f"- {g.label}: `{os.path.basename(r.path)}` partial: {f['item']} failed at "
              f"{f['step']}: {f['error']}" for g in groups for r in g.runs for f in r.failed_items]
    unavailable = sorted({f"- `{m}` unavailable: {reason}" for g in groups for r in g.runs
                          for m, reason in r.unavailable.items()})
    text = (f"Grouped by {', '.join(by) or '(nothing)'}; cells are mean ± std over runs, "
            "(n/N) when only n of N runs produced the metric, — when none did.\n\n" + "\n".join(lines))
    if notes:
        text += "\n\nFailures:\n" + "\n".join(notes)
    if unavailable:
        text += "\n\nUnavailable metrics:\n" + "\n".join(unavailable)
    return text + "\n"


def write_csv(path: str, groups: list[Group], metrics: list[str]) -> None:
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["group", "runs", "failed"] + [f"{m}_{s}" for m in metrics for s in ("mean", "std", "n")])
        for g in groups:
            row: list[Any] = [g.label, len(g.runs), len(g.failures)]
            for m in metrics:
                row += list(g.stat(m))
            writer.writerow(row)


def plots(out_dir: str, groups: list[Group], metrics: list[str]) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    labels = [g.label for g in groups]
    for metric in metrics:
        stats = [g.stat(metric) for g in groups]
        fig, ax = plt.subplots(figsize=(max(4, 1.2 * len(groups)), 3.2))
        ax.bar(range(len(groups)), [s[0] if s[2] else 0 for s in stats],
               yerr=[s[1] if s[2] else 0 for s in stats], color=["C0" if s[2] else "lightgrey" for s in stats])
        for i, s in enumerate(stats):
            if not s[2]:
                ax.text(i, 0, "missing", ha="center", va="bottom", fontsize=8)
        ax.set_xticks(range(len(groups)), labels, rotation=20, ha="right", fontsize=8)
        ax.set_title(metric)
        fig.tight_layout()
        path = os.path.join(out_dir, f"report_{_safe(metric)}.png")
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    series_names = sorted({k for g in groups for r in g.runs for k in r.series})
    for name in series_names:
        if any(name in pair for pair, _, _ in SCATTERS):
            continue
        fig, ax = plt.subplots(figsize=(6, 3.2))
        for i, g in enumerate(groups):
            for j, r in enumerate(g.runs):
                if name in r.series:
                    ax.plot(r.series[name], color=f"C{i}", alpha=0.6, label=g.label if j == 0 else None)
        ax.set_xlabel("frame along the transition")
        ax.set_ylabel(name)
        ax.legend(fontsize=7)
        fig.tight_layout()
        path = os.path.join(out_dir, f"report_series_{_safe(name)}.png")
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    for (x_name, y_name), xlabel, file in SCATTERS:
        if not {x_name, y_name} <= set(series_names):
            continue
        fig, ax = plt.subplots(figsize=(5, 3.5))
        for i, g in enumerate(groups):
            xs, ys = [], []
            for r in g.runs:  # pair within a run: one run's lists are frame-aligned
                x, y = r.series.get(x_name, []), r.series.get(y_name, [])
                n = min(len(x), len(y))
                xs += x[:n]
                ys += y[:n]
            ax.scatter(xs, ys, s=8, color=f"C{i}", label=g.label, alpha=0.6)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("mean reprojection error (px)")
        ax.legend(fontsize=7)
        fig.tight_layout()
        path = os.path.join(out_dir, file)
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written


SCATTERS = (
    (("inliers", "reprojection_error"), "epipolar inliers per frame (seed Table 2)",
     "report_inliers_reprojection.png"),
    (("pnp_inliers", "pnp_reprojection_error"), "PnP inliers per frame (localizer diagnostic)",
     "report_pnp_inliers_reprojection.png"),
)
"""Per-frame series pairs drawn as scatters (x, y), their x label and file."""


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in name)


def main(args: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="doorway report", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("dirs", nargs="+", help="run or multirun directories")
    parser.add_argument("--by", action="append", default=None,
                        help="config key to group by (repeatable); default: the keys that vary")
    parser.add_argument("--metrics", default="", help="comma-separated metrics (default: all)")
    parser.add_argument("--out", default=None, help="output folder (default: the first DIR)")
    parser.add_argument("--no-plots", action="store_true")
    opts = parser.parse_args(args)
    runs = find_runs(opts.dirs)
    by = opts.by if opts.by is not None else varying_keys(runs)
    metrics = [m for m in opts.metrics.split(",") if m] or sorted({k for r in runs for k in r.metrics})
    groups = group_runs(runs, by)
    out_dir = opts.out or opts.dirs[0]
    os.makedirs(out_dir, exist_ok=True)
    text = markdown(groups, metrics, by)
    with open(os.path.join(out_dir, "report.md"), "w") as f:
        f.write(text)
    write_csv(os.path.join(out_dir, "report.csv"), groups, metrics)
    written = [] if opts.no_plots else plots(out_dir, groups, metrics)
    print(text)
    print(f"{len(runs)} runs in {len(groups)} groups; wrote report.md, report.csv"
          + (f" and {len(written)} plots" if written else "") + f" to {out_dir}")
    return 0
