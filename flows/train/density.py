"""`doorway train density`, the data side: (noisy, GT) density-map pairs for the `ldm` denoiser's
trainer (plugins/density/ldm_train.py), and its diagnosis of a weights file.

Pairs come from the synthetic homes of a scene suite (conf/suite/homes.yaml: train split for
training, val split for the validation figures; the test split is never read), through the
panofloor flow's own `scene` step, so a warm DOORWAY_CACHE is reused.
- noisy: the density map (flows.panofloor.density, the flow's exact preprocessing) of depth
  predicted by a pano_depth plugin, `oracle` by default, with its error model drawn per sample
  (scale bias/jitter, smooth noise, edge blur, missing far range): one variant per home keeps the
  flow's default settings, the others are random; a deterministic plugin (`net`) gives one map
  from the captured panoramas plus `net_views` maps from cameras moved to random poses (one
  render per room), so its own error patterns are seen from many viewpoints;
- GT: the density of the exact range on the noisy map's grid (its bounds and metres per pixel), so
  the pair is pixel-aligned and the target is what the evaluation compares against.
`diagnose=WEIGHTS` trains nothing: floorplan F1 rows on the val split of plain, GT, AE-only,
ideal-latent and sampled maps, which tell whether the autoencoder, the UNet or the sampler loses.
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
from collections.abc import Sequence

import numpy as np

from engine.artifacts import ItemFailure, SceneData, failure_of, succeeded
from engine.errors import ConfigError, DoorwayError
from engine.ranges import ranged
from engine.registry import instantiate
from engine.stages import DensityMapper, DensityPairs, DensityPairsTrainData, TrainReport
from flows.panofloor.exact import beyond_walls_dropped


@dataclasses.dataclass
class DensitySettings:
    """Which (noisy, GT) density-map pairs the `ldm` trainer learns from (flows/train/density.py)."""

    variants: int = ranged(6, "[1, inf)")
    """Noisy maps per training home from `oracle` (one with the flow's error model, the others
    drawn at random)."""
    net_views: int = ranged(0, "[0, inf)")
    """Extra noisy maps per training home for each deterministic depth plugin (not oracle): each
    from one panorama rendered at a random pose in every room, its GT from those renders' exact
    range."""
    depth: list[str] = dataclasses.field(default_factory=lambda: ["oracle"])
    """pano_depth plugins whose depth makes the noisy maps (oracle, net, ...)."""
    suite: str = "homes"
    """Scene suite (conf/suite/NAME.yaml)."""
    train_split: str = "train"
    """Its split the pairs are made from."""
    val_split: str = "val"
    """Its split the validation pairs (and the diagnosis) are made from."""
    train_seeds: list[int] = ranged([], "[0, inf)")
    """Scene-source seeds instead of the suite's train split."""
    val_seeds: list[int] = ranged([], "[0, inf)")
    """Likewise for validation ([] with train_seeds: none)."""
    limit: int = ranged(0, "[0, inf)")
    """First N homes of each split (0: all)."""
    map_size: int = ranged(256, "[32, inf)")
    """Density map size (the flow: 256)."""
    target_drop_beyond: float = ranged(0.0, "[0, inf)")
    """Drop from the GT maps' exact range what lies above a column's wall foot beyond (1 + X) x
    its true wall distance (the next room seen through a door), as `pano_depth.drop_beyond` does
    for `net`; 0: keep it."""
    pairs_cache: str = ""
    """npz file keeping the pairs between runs with the same data settings ('' for none)."""
    diagnose: str = ""
    """Train nothing: floorplan F1 rows on `val_split` for each `depth` plugin of plain, GT,
    AE-only, ideal-latent and sampled maps of this ldm weights file (also written to
    OUT/diagnosis.md when `out` is given)."""
    overrides: list[str] = dataclasses.field(default_factory=list)
    """Hydra overrides of the panofloor config the homes come from (e.g.
    `+experiment=panofloor_net`); on the command line give them bare (any override that is not a
    trainer setting lands here)."""


def compose_panofloor(overrides: list[str]):
    from hydra import compose, initialize_config_module

    from engine.registry import registry

    registry().register_configs()
    with initialize_config_module(config_module="conf", version_base="1.3"):
        return compose("config", overrides=["flow=panofloor", "panofloor.tour.enabled=false",
                                            "denoiser=none", *overrides])


def load_scenes(opts, split: str, seeds: list[int], out_dir: str | None = None) -> tuple[list[SceneData], dict]:
    """The homes of one split (flows.train.data: the panofloor flow's cached `scene` step), or of
    explicit scene-source seeds, and the flow's density-map settings."""
    from omegaconf import OmegaConf

    if seeds:
        scenes, cfg = _seed_scenes(opts, seeds, out_dir)
    else:
        from flows.train import data

        cfg = data.panofloor_config(split, suite=opts.suite, overrides=opts.overrides)
        scenes = [h.data for h in data.load_split(split, suite=opts.suite, limit=opts.limit or None,
                                                  overrides=opts.overrides)]
    density = OmegaConf.to_container(cfg.density_map, resolve=True)  # the flow's density_map plugin
    density["size"] = int(opts.map_size)
    return scenes, density


def _seed_scenes(opts, seeds: list[int], out_dir: str | None = None):
    """Homes `scene_source.seed=<s>` for each seed, through the same flow step (tests, studies)."""
    from engine.cache import Cache
    from engine.execute import LocalExecutor, RunState
    from engine.runner import build_flow

    homes = ["panofloor.homes.suite=null", f"panofloor.homes.seeds=[{','.join(map(str, seeds))}]"]
    if opts.limit:
        homes.append(f"panofloor.homes.limit={opts.limit}")
    cfg = compose_panofloor(homes + list(opts.overrides))
    flow = build_flow(cfg)
    state = RunState(flow, Cache(cfg.cache_dir, "on"), None, out_dir, seed=int(cfg.seed))
    LocalExecutor(workers=1).run(state, ["scene"])
    if state.reports["scene"].status == "failed":
        raise DoorwayError(f"train density: loading homes {seeds} failed: "
                           f"{state.reports['scene'].error}")
    return succeeded(state.value("scene")), cfg


def oracle_settings(rng: np.random.Generator, default: bool) -> dict:
    """The `oracle` error model: the flow's defaults, or a random draw around them."""
    if default:
        return {"seed": int(rng.integers(1 << 30))}
    return {"seed": int(rng.integers(1 << 30)),
            "scale_bias": float(rng.uniform(-0.04, 0.08)),
            "scale_jitter": float(rng.uniform(0.0, 0.04)),
            "noise": float(rng.uniform(0.0, 0.02)),
            "noise_cells": int(rng.choice([8, 16, 32])),
            "edge_blur_px": float(rng.uniform(0.0, 4.0)),
            "max_range": float(rng.choice([0.0, rng.uniform(5.0, 10.0)]))}


def moved_panoramas(scene: SceneData, panos: list, renderer, rng: np.random.Generator) -> list:
    """The home seen from elsewhere: per room one panorama rendered at a random pose
    (flows.train.data.random_panoramas, the captured width); a room where no pose fits keeps its
    captured panorama."""
    from flows.train.data import as_train_home, random_panoramas

    width = int(np.shape(panos[0].image)[1])
    moved = {p.room_id: p for p in random_panoramas(as_train_home(scene), renderer, per_room=1,
                                                     width=width, rng=rng)}
    return [moved.pop(p.room_id, p) for p in panos] + list(moved.values())


def flow_estimator(name: str, overrides: Sequence[str] = ()):
    """The pano_depth plugin `name` configured as the panofloor flow configures it with
    `overrides` (`+experiment=panofloor_net` gives that experiment's `net`)."""
    from engine.registry import instantiate

    cfg = compose_panofloor([f"pano_depth={name}", *overrides])
    return instantiate(cfg.pano_depth, slot="pano_depth")


def map_ranges(estimator, panorama) -> np.ndarray:
    """The range the flow's density step places on the floor plan: the plugin's
    `estimate_for_map`, with the pixels it leaves out set to 0 (flows/panofloor/depth.py)."""
    pred, leave_out = estimator.estimate_for_map(panorama)
    pred = np.asarray(pred, np.float32)
    return pred if leave_out is None else np.where(leave_out, 0.0, pred).astype(np.float32)


def make_pairs(scenes: list[SceneData], mapper: DensityMapper, variants: int, depth_names: list[str],
               rng: np.random.Generator, net_views: int = 0, renderer=None,
               overrides: Sequence[str] = (),
               target_drop_beyond: float = 0.0) -> tuple[np.ndarray, np.ndarray, list[dict]]:
    """(noisy N x S x S, GT N x S x S, per-pair info) for every home x variant x depth plugin:
    `variants` error-model draws for oracle; for the other (deterministic) plugins, configured
    as the flow configures them with `overrides`, the captured panoramas and `net_views` sets of
    panoramas rendered at random poses (needs `renderer`)."""
    from engine.registry import registry

    noisy, gt, info = [], [], []
    built = {name: flow_estimator(name, overrides) for name in depth_names if name != "oracle"}
    for scene in scenes:
        captured = [p for p in scene.panoramas if p.depth is not None and p.pose is not None]
        if not captured:
            continue
        for name in depth_names:
            count = variants if name == "oracle" else 1 + (net_views if renderer is not None else 0)
            est = built.get(name)
            for v in range(count):
                if name == "oracle":
                    settings, panos = oracle_settings(rng, default=(v == 0)), captured
                    est = registry().build("pano_depth", "oracle", settings)
                elif v == 0:
                    settings, panos = {}, captured
                else:
                    panos = moved_panoramas(scene, captured, renderer, rng)
                    settings = {"view": v,
                                "moved": sum(all(p is not c for c in captured) for p in panos)}
                ranges = [np.asarray(p.depth, np.float32) for p in panos]
                poses = [np.asarray(p.pose, float) for p in panos]
                try:
                    pred = [map_ranges(est, p) for p in panos]
                    full, _ = mapper.maps(pred, poses, name=scene.name)
                except DoorwayError as err:
                    print(f"  skip {scene.name} ({name} {v}): {err}", file=sys.stderr)
                    continue
                noisy.append(full.density.astype(np.float32))
                gt.append(mapper.on_grid(beyond_walls_dropped(scene.floorplan, ranges, poses,
                                                              target_drop_beyond), poses, full))
                info.append({"home": scene.meta.get("home", scene.name), "depth": name, **settings})
    if not noisy:
        raise ConfigError("train density: no usable (noisy, GT) pairs; check the homes' depth")
    return np.stack(noisy), np.stack(gt), info


class PairsData(DensityPairsTrainData):
    """The pairs of `DensitySettings` for the `ldm` trainer, made when first asked for."""

    def __init__(self, settings: DensitySettings, seed: int, out_dir: str, **kwargs):
        super().__init__(**kwargs)
        self.opts = settings
        self.seed = int(seed)
        self.out_dir = out_dir

    def describe(self) -> dict:
        return {"suite": self.opts.suite if not self.opts.train_seeds else None,
                "depth": list(self.opts.depth)}

    def settings(self) -> dict:
        return dataclasses.asdict(self.opts)

    def pairs(self, rng: np.random.Generator) -> DensityPairs:
        """Train and val pairs (from `pairs_cache` when it holds the same data settings)."""
        opts, log = self.opts, self.log
        depth_names = [d for d in opts.depth if d]
        key = json.dumps({"seed": self.seed, **{k: getattr(opts, k) for k in (
            "variants", "net_views", "depth", "suite", "train_split", "val_split", "train_seeds",
            "val_seeds", "limit", "map_size", "overrides", "target_drop_beyond")}})
        if opts.pairs_cache and os.path.isfile(opts.pairs_cache):
            with np.load(opts.pairs_cache, allow_pickle=False) as f:
                meta = json.loads(str(f["meta"]))
                if meta["key"] == key:
                    log(f"pairs from {opts.pairs_cache}")
                    rng.bit_generator.state = meta["rng"]  # continue as if they had been made here
                    return DensityPairs(f["noisy"], f["gt"], meta["info"], f["vnoisy"], f["vgt"],
                                        meta["vinfo"], meta["params"])
        train_scenes, params = load_scenes(opts, opts.train_split, opts.train_seeds, self.out_dir)
        from omegaconf import OmegaConf

        mapper = instantiate(OmegaConf.create(params), slot="density_map")
        log(f"train homes: {len(train_scenes)}")
        renderer = None
        if opts.net_views > 0 and any(d != "oracle" for d in depth_names):
            from engine.registry import registry

            renderer = registry().build("renderer", "raycast")
        noisy, gt, info = make_pairs(train_scenes, mapper, opts.variants, depth_names, rng,
                                     net_views=opts.net_views, renderer=renderer,
                                     overrides=opts.overrides,
                                     target_drop_beyond=opts.target_drop_beyond)
        log(f"train pairs: {len(noisy)} of {noisy.shape[-1]}x{noisy.shape[-1]}")
        if opts.val_seeds or not opts.train_seeds:
            val_scenes, _ = load_scenes(opts, opts.val_split, opts.val_seeds, self.out_dir)
            vnoisy, vgt, vinfo = make_pairs(val_scenes, mapper, 1, depth_names, rng,
                                            overrides=opts.overrides,
                                            target_drop_beyond=opts.target_drop_beyond)
        else:
            vnoisy, vgt, vinfo = noisy[:0], gt[:0], []
        log(f"val pairs: {len(vnoisy)}")
        if opts.pairs_cache:
            meta = {"key": key, "rng": rng.bit_generator.state, "info": info, "vinfo": vinfo,
                    "params": params}
            np.savez(opts.pairs_cache, noisy=noisy, gt=gt, vnoisy=vnoisy, vgt=vgt,
                     meta=np.array(json.dumps(meta, default=int)))
        return DensityPairs(noisy, gt, info, vnoisy, vgt, vinfo, params)


def instead(settings: DensitySettings, cfg, data: PairsData, out_given: bool) -> TrainReport | None:
    """`diagnose=WEIGHTS` replaces training by the diagnosis (None: train)."""
    if not settings.diagnose:
        return None
    return diagnose(settings, cfg, data, out_given)


def diagnose(opts: DensitySettings, cfg, data: PairsData, out_given: bool) -> TrainReport:
    """Floorplan F1 of each of the plugin's diagnosis maps (`LdmDenoiser.DIAGNOSIS_ROWS`) on the
    val split, per depth plugin: where the denoiser loses (autoencoder, UNet or sampler). The
    homes, density maps, segmenter and metric are the panofloor flow's own (its cached steps)."""
    from engine.cache import Cache
    from engine.execute import LocalExecutor, RunState
    from engine.registry import registry
    from engine.runner import build_flow
    from flows.panofloor.artifacts import HomeFloorplan
    from flows.panofloor.evaluation import evaluate
    from flows.train import data as homes_data

    denoiser = registry().build("denoiser", "ldm", {"weights": opts.diagnose, "device": cfg.device})
    rows_doc = denoiser.DIAGNOSIS_ROWS
    lines = [f"# ldm diagnosis: {opts.diagnose}, split {opts.val_split}, sampler {cfg.val_steps} "
             f"steps, seed {cfg.seed}", "", "| depth | map | room F1 | corner F1 | angle F1 | "
             "openings F1 |", "|---|---|---:|---:|---:|---:|"]
    for depth in [d for d in opts.depth if d]:
        pcfg = homes_data.panofloor_config(opts.val_split, suite=opts.suite,
                                           overrides=[f"pano_depth={depth}", "denoiser=none",
                                                      *opts.overrides])
        flow = build_flow(pcfg)
        state = RunState(flow, Cache(pcfg.cache_dir, "on"), None, data.out_dir, seed=int(pcfg.seed))
        LocalExecutor(workers=1).run(state, ["density", "depth"])
        mapper = state.plugin("density_map")
        segmenter, metric = state.plugin("segmenter"), state.plugin("metrics.floorplan")
        rows: dict[str, list] = {k: [] for k in rows_doc}
        for home, dep in zip(state.value("density"), state.value("depth"), strict=True):
            if failure_of(home) or not dep.gt_ranges:
                continue
            d_in = home.density.density.astype(np.float32)
            d_gt = mapper.on_grid(dep.gt_ranges, dep.poses, home.density)
            maps = denoiser.diagnosis_maps(d_in, d_gt, cfg.val_steps, cfg.seed)
            for k, m in maps.items():
                grid = dataclasses.replace(home.density, density=m.astype(np.float32))
                try:
                    rows[k].append(HomeFloorplan(home.name, segmenter.segment(grid), grid, home.reference))
                except DoorwayError as err:
                    rows[k].append(ItemFailure(home.name, "segment", str(err)))
        for k, homes in rows.items():
            v = evaluate(homes, [], metric).values
            f1 = [v.get(f"floorplan/{n}_f1", float("nan")) for n in ("room", "corner", "angle", "opening")]
            lines.append(f"| {depth} | {k} | " + " | ".join(f"{x:.3f}" for x in f1) + " |")
            data.log(lines[-1])
    lines += ["", *[f"- {k}: {v}" for k, v in rows_doc.items()]]
    files = {}
    if out_given:  # never beside the committed weights
        os.makedirs(data.out_dir, exist_ok=True)
        files["diagnosis"] = os.path.join(data.out_dir, "diagnosis.md")
        with open(files["diagnosis"], "w") as f:
            f.write("\n".join(lines) + "\n")
    print("\n".join(lines))
    return TrainReport(files)


def make_data(settings: DensitySettings, cfg, *, trainer: str, command: str,
              overrides: list[str]) -> PairsData:
    """The `density_pairs` data of `settings` for the trainer (its settings `cfg`: the seed of
    the pairs cache key, the output folder), logging `[  12.3s] ...` lines to stdout."""
    import time

    t0 = time.perf_counter()

    def log(msg: str) -> None:
        print(f"[{time.perf_counter() - t0:7.1f}s] {msg}", flush=True)

    return PairsData(settings, cfg.seed, cfg.out, trainer=trainer, command=command,
                     overrides=overrides, log=log)
