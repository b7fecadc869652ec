"""`doorway train segmenter`: tune the `classical` segmenter's thresholds for one kind of density
map (the maps a given depth plugin and denoiser produce) and write them as a segmenter preset.
Settings: `SegmenterTrainConfig` (conf/train/segmenter.yaml).

    doorway train segmenter pano_depth=net out=conf/segmenter/classical_mine.yaml \
        select=[val,dev:homes_dev]      # then: doorway run ... segmenter=classical_mine

The thresholds of plugins/floorplan/classical.py were set on maps from measured depth; maps from
predicted depth have weaker, dotted walls and partly filled door gaps, and need other values.

Data: the density maps (after the denoiser) and GT floorplans of the `split` homes of `suite`,
computed by the panofloor flow's own steps (the overrides that are not settings of this trainer
choose its plugins, e.g. `pano_depth=net denoiser=ldm`), so a warm DOORWAY_CACHE makes loading
quick. Objective: room + corner + angle + openings F1 as the flow aggregates them, minus 5 x the
room F1's shortfall below 0.95 (a setting that loses rooms is not traded for sharper corners).
Search: the plugin's defaults plus `random` settings drawn uniformly from SPACE, then `rounds`
rounds of local search: `perturb` perturbations of each of the `keep` best so far (each
parameter redrawn with probability 0.3: Gaussian steps of 15 % of its range, times 1/round).
`start=[LOG]` continues an earlier search from its log (its settings count as evaluated);
`include=[PRESET]` adds a preset's settings to the first draws (a local search around it).
With a `pano_semantics` labeller among the overrides (`pano_semantics=net`) the flow's
`openings` step (the run's `openings` placer: windows from the panoramas, doors they confirm)
is applied before scoring, so the thresholds are tuned for the floorplan `doorway run` makes.
Choice: the `select_top` best are run on every `select` entry SPLIT[:SUITE] (held-out homes) and
the best there is written; with no `select`, the best on the tuning homes. The YAML preset's
header records the command, seed and figures; `log=FILE` keeps every evaluated setting (JSON
lines).
"""

from __future__ import annotations

import dataclasses
import json
import os
import random
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from typing import Optional

from engine.artifacts import failure_of
from engine.errors import ConfigError
from engine.ranges import ranged
from engine.stages import TrainData, TrainReport

# parameter -> ("float", low, high) | ("choice", [values]); ranges around the defaults, wide
# enough that none of the best settings of the search behind conf/segmenter/classical_net.yaml
# lies on an edge
SPACE: dict[str, tuple] = {
    "wall_contrast": ("float", 2.0, 4.5),
    "floor_window_px": ("choice", [7, 9, 11, 13, 15]),
    "wall_min": ("float", 0.04, 0.2),
    "wall_speck_px": ("choice", [48, 64, 96, 128, 192, 256]),
    "room_dynamic": ("float", 0.2, 0.6),
    "merge_wall_fraction": ("float", 0.4, 0.8),
    "merge_tolerance_px": ("choice", [1, 2, 3]),
    "min_room_area": ("float", 2.0, 5.0),
    "simplify_px": ("float", 2.0, 6.0),
    "min_edge_px": ("float", 6.0, 16.0),
    "collinear_deg": ("float", 8.0, 25.0),
    "ridge_inward_px": ("float", 2.0, 6.0),
    "ridge_outward_px": ("float", 1.0, 3.0),
    "line_fit_min_iou": ("float", 0.75, 0.95),
    "line_band_px": ("float", 2.0, 5.0),
    "line_max_shift_px": ("float", 4.0, 10.0),
    "corner_min_turn_deg": ("float", 20.0, 45.0),
    "fitted_tolerance_px": ("float", 3.0, 9.0),
    "snap_deg": ("float", 5.0, 12.0),
    "wall_window_px": ("choice", [2, 3, 4, 5]),
    "wall_reach": ("float", 0.8, 3.0),
    "max_opening_width_px": ("float", 4.0, 10.0),
    "door_ratio": ("float", 0.8, 1.2),
    "window_shift_px": ("float", 0.2, 0.6),
    "window_widening_px": ("float", 0.1, 0.4),
    "door_min": ("float", 0.4, 0.9),
    "door_max": ("float", 1.6, 3.0),
    "window_min": ("float", 0.4, 0.9),
    "window_max": ("float", 2.0, 3.5),
    "spike_turn_deg": ("float", 120.0, 180.0),
    "support_snap_ratio": ("float", 0.6, 1.5),  # 0 (off, the default) is not searched
    "corner_cut_px": ("float", 20.0, 60.0),  # likewise
    "pair_snap_deg": ("float", 8.0, 20.0),  # likewise
}
F1S = ("room_f1", "corner_f1", "angle_f1", "opening_f1")


def default_settings() -> dict:
    from engine.registry import registry

    return dataclasses.asdict(registry().get("segmenter", "classical").config())


def score(values: dict) -> float:
    return sum(values[k] for k in F1S) - 5.0 * max(0.0, 0.95 - values["room_f1"])


def draw(rng: random.Random, base: dict | None = None, scale: float = 1.0) -> dict:
    """A setting: uniform over SPACE (base None), or `base` with some parameters perturbed."""
    out = dict(base or default_settings())
    for key, spec in SPACE.items():
        if base is not None and rng.random() > 0.3:
            continue
        if spec[0] == "choice":
            out[key] = rng.choice(spec[1])
            continue
        low, high = spec[1], spec[2]
        value = rng.uniform(low, high) if base is None else \
            base[key] + rng.gauss(0.0, 0.15 * (high - low) * scale)
        out[key] = round(min(high, max(low, value)), 3)
    return out


def load_maps(split: str, *, suite: str = "homes", overrides=(), cache_dir: str | None = None):
    """[(density map after the denoiser, GT floorplan, panorama openings or None)] of a split,
    through the flow's steps; the third item holds what the flow's `openings` step uses (the
    home's labels and depth, the run's `openings` placer) when a `pano_semantics` labeller gives labels.
    Homes that failed a step are left out (named on stderr)."""
    from engine.cache import Cache
    from engine.execute import LocalExecutor, RunState
    from engine.registry import instantiate
    from engine.runner import build_flow
    from flows.train.data import panofloor_config

    cfg = panofloor_config(split, suite=suite, overrides=overrides, cache_dir=cache_dir)
    state = RunState(build_flow(cfg), Cache(cfg.cache_dir, "on"), seed=int(cfg.seed))
    LocalExecutor().run(state, ["denoise", "density", "labels", "depth"])
    placer = instantiate(cfg.openings, slot="openings")
    out = []
    for maps, dens, lab, dep in zip(state.value("denoise"), state.value("density"),
                                    state.value("labels"), state.value("depth"), strict=True):
        failed = [failure_of(x) for x in (maps, lab) if failure_of(x)]
        error = failed[0] if failed else "" if dens.reference is not None else "no GT floorplan"
        if error:
            print(f"warning: home '{maps.name}' left out: {error}", file=sys.stderr)
            continue
        extra = {"labels": lab, "depth": dep, "placer": placer} if lab.labels else None
        out.append((maps.density, dens.reference, extra))
    if not out:
        raise ConfigError(f"no usable homes in split '{split}' of suite '{suite}'")
    return out


def evaluate(maps, settings: dict) -> dict:
    """The flow's floorplan metrics of the `classical` segmenter with `settings` on `maps`."""
    from engine.registry import registry
    from flows.panofloor.evaluation import to_pixels

    from flows.panofloor.openings import labelled_openings

    segmenter = registry().build("segmenter", "classical", settings)
    metric = registry().build("metric", "floorplan")
    preds, refs = [], []
    for density, reference, extra in maps:
        floorplan = segmenter.segment(density)
        if extra is not None:  # the flow's `openings` step, as `doorway run` would apply it
            floorplan = labelled_openings(floorplan, extra["labels"], extra["depth"],
                                          extra["placer"])
        preds.append(to_pixels(floorplan, density))
        refs.append(to_pixels(reference, density))
    return {k: float(v) for k, v in metric.compute(preds, refs).values.items()}


_MAPS = None


def _init(maps) -> None:
    global _MAPS
    _MAPS = maps


def _evaluate_one(settings: dict) -> dict:
    return evaluate(_MAPS, settings)


class Evaluator:
    """Evaluates settings on one set of maps, on `workers` processes (each holds the maps)."""

    def __init__(self, maps, workers: int):
        self.maps, self.pool = maps, None
        if workers > 1:
            self.pool = ProcessPoolExecutor(workers, mp_context=get_context("fork"),
                                            initializer=_init, initargs=(maps,))

    def __call__(self, batch: list[dict]):
        """The metrics of each setting of `batch`, in order, as each becomes ready."""
        if self.pool is None:
            return (evaluate(self.maps, s) for s in batch)
        return self.pool.map(_evaluate_one, batch)

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown()


def search(evaluate_batch, *, random_settings: int, rounds: int, perturb: int, keep: int,
           seed: int, log=None, start: list[tuple[dict, dict]] = (),
           include: list[dict] = ()) -> list[tuple[dict, dict]]:
    """[(settings, metrics)] of every evaluated setting (and of `start`, the results of an
    earlier search that this one continues), best score first; the defaults and the `include`
    settings are evaluated first unless `start` holds them."""
    rng = random.Random(seed)
    results: list[tuple[dict, dict]] = list(start)
    defaults = default_settings()
    ranked = lambda: sorted(results, key=lambda sv: -score(sv[1]))  # noqa: E731 - stable: ties keep order

    def run(batch):
        for settings, values in zip(batch, evaluate_batch(batch), strict=True):
            results.append((settings, values))
            if log is not None:
                log.write(json.dumps({"settings": settings, "metrics": values}) + "\n")
                log.flush()

    first = [s for i, s in enumerate([defaults, *include])
             if not any(s == r for r, _ in results) and s not in [defaults, *include][:i]]
    run(first + [draw(rng) for _ in range(random_settings)])
    for r in range(rounds):
        run([draw(rng, s, 1.0 / (r + 1)) for s, _ in ranked()[:keep] for _ in range(perturb)])
        print(f"  round {r + 1}/{rounds}: {len(results)} settings, best score "
              f"{score(ranked()[0][1]):.3f}", file=sys.stderr)
    return ranked()


def read_log(path: str) -> list[tuple[dict, dict]]:
    """(settings, metrics) of a --log file; settings completed with today's defaults."""
    try:
        with open(path) as f:
            rows = [json.loads(line) for line in f if line.strip()]
        return [({**default_settings(), **r["settings"]}, r["metrics"]) for r in rows]
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ConfigError(f"start={path}: not a `doorway train segmenter log=FILE` file ({err})") from None


def read_preset(name: str) -> dict:
    """The full settings of a segmenter preset: conf/segmenter/NAME.yaml or a YAML path."""
    import importlib.resources

    from omegaconf import OmegaConf

    path = name if name.endswith((".yaml", ".yml")) else \
        str(importlib.resources.files("conf") / "segmenter" / f"{name}.yaml")
    try:
        values = OmegaConf.to_container(OmegaConf.load(path))
    except (OSError, ValueError) as err:
        raise ConfigError(f"include: cannot read preset {name}: {path} ({err})") from None
    values = {k: v for k, v in (values or {}).items() if k != "defaults"}
    defaults = default_settings()
    unknown = sorted(set(values) - set(defaults))
    if unknown:
        raise ConfigError(f"include: preset {name} has settings `classical` lacks: {', '.join(unknown)}")
    return {**defaults, **values}


def f1_line(values: dict) -> str:
    return " / ".join(f"{values[k]:.3f}" for k in F1S)


def preset_yaml(settings: dict, header: list[str]) -> str:
    defaults = default_settings()
    lines = [f"# {h}".rstrip() for h in header]
    lines += ["defaults:", "  - classical", "  - _self_"]
    lines += [f"{k}: {settings[k]}  # classical: {defaults[k]}" for k in defaults
              if settings.get(k, defaults[k]) != defaults[k]]
    return "\n".join(lines) + "\n"


@dataclasses.dataclass
class SegmenterTrainConfig:
    """The `classical` segmenter's thresholds tuned for one kind of density map (the maps the
    panofloor flow makes with the depth plugin and denoiser its overrides choose), written as a
    segmenter preset (conf/segmenter/NAME.yaml makes it `segmenter=NAME`)."""

    out: Optional[str] = None
    """The preset YAML to write (required; in a sweep, null = each job's folder/segmenter.yaml)."""
    suite: str = "homes"
    """Scene suite (conf/suite/NAME.yaml) of the tuning homes."""
    split: str = "train"
    """Its split the settings are tuned on (never test)."""
    select: list[str] = dataclasses.field(default_factory=list)
    """Held-out homes the final choice is made on, each SPLIT or SPLIT:SUITE (never test)."""
    select_top: int = ranged(14, "[1, inf)")
    """Best tuning settings run on `select`."""
    random: int = ranged(200, "[0, inf)")
    """Settings drawn uniformly from SPACE."""
    rounds: int = ranged(6, "[0, inf)")
    """Local-search rounds."""
    perturb: int = ranged(10, "[0, inf)")
    """Perturbations per kept setting and round."""
    keep: int = ranged(5, "[1, inf)")
    """Settings kept per round."""
    seed: int = ranged(1, "[0, inf)")
    """Seed of the draws."""
    workers: int = ranged(2, "[1, inf)")
    """Evaluation processes."""
    log: Optional[str] = None
    """JSON lines of every evaluated setting."""
    start: list[str] = dataclasses.field(default_factory=list)
    """Logs of earlier searches (same maps) this one continues: their settings count as evaluated
    and seed the local search."""
    include: list[str] = dataclasses.field(default_factory=list)
    """Segmenter presets (conf/segmenter/NAME.yaml or a path) evaluated with the first draws, so
    the local search can start from them."""
    cache_dir: Optional[str] = None
    """Step cache (null: the run config's cache_dir, $DOORWAY_CACHE)."""
    overrides: list[str] = dataclasses.field(default_factory=list)
    """Hydra overrides of the panofloor flow whose maps are tuned for (pano_depth=net,
    denoiser=ldm, ...); on the command line give them bare (any override that is not a setting
    of this trainer lands here)."""

    def __post_init__(self):
        if self.split == "test" or any(str(s).split(":")[0] == "test" for s in self.select):
            raise ConfigError("doorway train segmenter: tune and choose on train/val homes; the test "
                              "split is for the final figures only")


def train(args: SegmenterTrainConfig, data: TrainData) -> TrainReport:
    """The search, the choice on the `select` homes and the preset written to `args.out`."""
    if not args.out:
        raise ConfigError("doorway train segmenter: set out=FILE, the preset YAML to write "
                          "(conf/segmenter/NAME.yaml makes it `segmenter=NAME`)")
    started = time.time()
    start = [row for path in args.start for row in read_log(path)]  # a bad log fails first
    include = [read_preset(name) for name in args.include]
    tuning = load_maps(args.split, suite=args.suite, overrides=args.overrides,
                       cache_dir=args.cache_dir)
    print(f"tuning on {len(tuning)} homes ({args.suite}/{args.split})", file=sys.stderr)
    log = open(args.log, "w") if args.log else None  # noqa: SIM115 - closed in the finally below
    evaluator = Evaluator(tuning, args.workers)
    try:
        ranked = search(evaluator, random_settings=args.random, rounds=args.rounds,
                        perturb=args.perturb, keep=args.keep, seed=args.seed, log=log,
                        start=start, include=include)
    finally:
        evaluator.close()
        if log is not None:
            log.close()
    default = default_settings()
    defaults = next(v for s, v in ranked if s == default)
    candidates = ranked[: args.select_top] if args.select else ranked[:1]
    held_out, best = [], 0
    if args.select:
        maps = []
        for spec in args.select:
            split, _, suite = spec.partition(":")
            maps += load_maps(split, suite=suite or args.suite, overrides=args.overrides,
                              cache_dir=args.cache_dir)
        evaluator = Evaluator(maps, args.workers)
        try:
            held_out = list(evaluator([default] + [s for s, _ in candidates]))
        finally:
            evaluator.close()
        best = max(range(len(candidates)), key=lambda i: score(held_out[i + 1]))
        print(f"selection homes ({len(maps)}): defaults {f1_line(held_out[0])}", file=sys.stderr)
        for i, (_, values) in enumerate(candidates):
            mark = " <- chosen" if i == best else ""
            print(f"  #{i + 1:2d} tuning {f1_line(values)}  selection {f1_line(held_out[i + 1])}{mark}",
                  file=sys.stderr)
    chosen = candidates[best]
    header = [
        "Written by `doorway train segmenter` (flows/train/segmenter.py):",
        "  " + data.command,
        f"{len(ranked)} settings evaluated on {len(tuning)} homes ({args.suite}/{args.split}; "
        f"{len(start)} of them by the earlier searches of `start`), seed {args.seed}, "
        f"{(time.time() - started) / 60:.0f} min.",
        "Room / corner / angle / openings F1, defaults -> these settings:",
        f"  tuning homes: {f1_line(defaults)} -> {f1_line(chosen[1])}",
    ]
    if held_out:
        header.append(f"  selection homes ({', '.join(args.select)}): {f1_line(held_out[0])} -> "
                      f"{f1_line(held_out[best + 1])}")
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    tmp = args.out + ".tmp"
    with open(tmp, "w") as f:
        f.write(preset_yaml(chosen[0], header))
    os.replace(tmp, args.out)  # never a half-written preset
    print(f"wrote {args.out}: tuning homes {f1_line(defaults)} -> {f1_line(chosen[1])}")
    figures = held_out[best + 1] if held_out else chosen[1]
    return TrainReport({"preset": args.out}, {k: float(figures[k]) for k in F1S})
