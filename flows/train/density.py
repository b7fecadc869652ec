"""`doorway train density`: the `ldm` denoiser's gated autoencoder, then its latent diffusion.

Data: (noisy, GT) density-map pairs from the synthetic homes of a scene suite (conf/suite/homes.yaml:
train split for training, val split for the validation figures; the test split is never read).
The homes come from the panofloor flow's own `scene` step, so a warm DOORWAY_CACHE is reused.
- noisy: the density map (flows.panofloor.density, the flow's exact preprocessing) of depth
  predicted by a pano_depth plugin, `oracle` by default, with its error model drawn per sample
  (scale bias/jitter, smooth noise, edge blur, missing far range): one variant per home keeps the
  flow's default settings, the others are random; a deterministic plugin (`net`) gives one map
  from the captured panoramas plus `--net-views` maps from cameras moved to random poses (one
  render per room), so its own error patterns are seen from many viewpoints;
- GT: the density of the exact range on the noisy map's grid (its bounds and metres per pixel), so
  the pair is pixel-aligned and the target is what the evaluation compares against.
Augmentation: the 8 flips/90-degree rotations. Training: the GAE on GT and noisy maps (seed Eq. 3:
BerHu + 0.05 (1 - SSIM)), frozen; then the UNet on its latents (seed Eq. 7:
|z_hat_d - z_d|_1 + 0.1 |D(z_in - z_hat_d) - D(z_gt)|_1, z_d = E(d_in) - E(d_gt)).
Writes OUT/ldm.pt (weights) and OUT/ldm.json (card: command, seed, data, steps, losses, val
metrics, wall time).
Options behind the v2 weights (plugins/density/weights/ldm_v2.json): --ae-detail (GAE with a
space-to-depth path: thin walls survive the autoencoder), --unet-zero-out and --last-t-share (the
UNet starts from z_hat_d = 0 and half of each batch trains the t = T-1 step, the x0 estimate a
1-step sampler returns), --balance-depth (oracle and net maps equally often).
`--diagnose WEIGHTS` trains nothing: floorplan F1 rows on the val split of plain, GT, AE-only,
ideal-latent and sampled maps, which tell whether the autoencoder, the UNet or the sampler loses.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from collections.abc import Sequence

import numpy as np

from engine.artifacts import SceneData
from engine.errors import ConfigError, DoorwayError
from flows.panofloor.exact import beyond_walls_dropped, gt_on_grid

DEFAULT_OUT = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
                           "plugins", "density", "weights")
DENSITY_KEYS = ("size", "min_range", "xy_step", "z_step", "pad", "floor_band")


def parse(argv: list[str]) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="doorway train density", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=DEFAULT_OUT, help="folder for ldm.pt and ldm.json")
    ap.add_argument("--seed", type=int, default=0, help="seed of everything random")
    ap.add_argument("--ae-steps", type=int, default=1000, help="autoencoder optimiser steps")
    ap.add_argument("--diffusion-steps", type=int, default=1000, help="diffusion optimiser steps")
    ap.add_argument("--batch", type=int, default=8, help="maps per optimiser step")
    ap.add_argument("--ae-crop", type=int, default=64, help="AE training crop (px; the AE is local)")
    ap.add_argument("--diffusion-crop", type=int, default=96,
                    help="diffusion training crop (px, a multiple of 32; the UNet is local)")
    ap.add_argument("--ae-lr", type=float, default=2e-3)
    ap.add_argument("--diffusion-lr", type=float, default=1e-3)
    ap.add_argument("--ae-width", type=int, default=32, help="GAE width: channels at 1/2 and 1/4 resolution (full resolution: half, decoder a quarter)")
    ap.add_argument("--ae-detail", action="store_true",
                    help="GAE detail path: 4x4 pixel blocks enter and leave the latent by space-to-depth "
                         "(near-lossless thin walls)")
    ap.add_argument("--unet-width", type=int, default=32, help="UNet channels at its first level")
    ap.add_argument("--unet-patch", type=int, default=2,
                    help="UNet input patch size: 2 (first level at 1/2 of the latent) or 1 (full)")
    ap.add_argument("--ae-from", default="",
                    help="ldm weights file whose autoencoder is reused (frozen; --ae-steps ignored)")
    ap.add_argument("--timesteps", type=int, default=1000, help="diffusion schedule length T")
    ap.add_argument("--variants", type=int, default=6, help="noisy maps per training home")
    ap.add_argument("--net-views", type=int, default=0,
                    help="extra noisy maps per training home for each deterministic depth plugin "
                         "(not oracle): each from one panorama rendered at a random pose in every "
                         "room, its GT from those renders' exact range")
    ap.add_argument("--depth", default="oracle",
                    help="comma-separated pano_depth plugins for the noisy maps (oracle, net, ...)")
    ap.add_argument("--suite", default="homes", help="scene suite (conf/suite/NAME.yaml)")
    ap.add_argument("--train-split", default="train")
    ap.add_argument("--val-split", default="val")
    ap.add_argument("--train-seeds", default="",
                    help="comma-separated scene-source seeds instead of the suite's train split")
    ap.add_argument("--val-seeds", default="", help="likewise for validation ('' with seeds: none)")
    ap.add_argument("--last-t-share", type=float, default=0.0,
                    help="fraction of each diffusion batch trained at t = T-1, the only step a 1-step "
                         "sampler queries (there the x0 prediction is the estimate of z_d from z_in "
                         "alone); the rest uniform over 0..T-1")
    ap.add_argument("--unet-zero-out", action="store_true",
                    help="zero-initialise the UNet's output layer: training starts from z_hat_d = 0 "
                         "(the autoencoder's own map) and learns corrections")
    ap.add_argument("--balance-depth", action="store_true",
                    help="diffusion batches draw each depth plugin of --depth equally often (oracle "
                         "has --variants maps per home, the others one)")
    ap.add_argument("--limit", type=int, default=0, help="first N homes of each split (0: all)")
    ap.add_argument("--map-size", type=int, default=256, help="density map size (the flow: 256)")
    ap.add_argument("--val-steps", type=int, default=100, help="sampler steps for the val figures")
    ap.add_argument("--override", action="append", default=[],
                    help="extra Hydra override for the panofloor config the homes come from")
    ap.add_argument("--target-drop-beyond", type=float, default=0.0,
                    help="drop from the GT maps' exact range what lies above a column's wall foot "
                         "beyond (1 + X) x its true wall distance (the next room seen through a "
                         "door), as `pano_depth.drop_beyond` does for `net`; 0: keep it")
    ap.add_argument("--time-limit", type=float, default=0.0,
                    help="minutes for the whole run (0: none): after 10 timed steps each phase caps "
                         "its step count to its share; the card records the steps actually run, "
                         "and those step counts without --time-limit reproduce the weights")
    ap.add_argument("--pairs-cache", default="",
                    help="npz file keeping the (noisy, GT) pairs between runs with the same data options")
    ap.add_argument("--threads", type=int, default=1,
                    help="torch CPU threads (1: on a shared, loaded machine 2 threads ran 10x slower)")
    ap.add_argument("--device", default="cpu", help="cpu | cuda")
    ap.add_argument("--diagnose", default="", metavar="WEIGHTS",
                    help="train nothing: floorplan F1 rows on --val-split for each --depth plugin of "
                         "plain, GT, AE-only, ideal-latent and sampled maps of WEIGHTS "
                         "(also written to OUT/diagnosis.md when --out is given)")
    return ap.parse_args(argv)


# -- data ------------------------------------------------------------------------------------------


def compose_panofloor(overrides: list[str]):
    from hydra import compose, initialize_config_module

    from engine.registry import registry

    registry().register_configs()
    with initialize_config_module(config_module="conf", version_base="1.3"):
        return compose("config", overrides=["flow=panofloor", "panofloor.tour.enabled=false",
                                            "denoiser=none", *overrides])


def load_scenes(opts, split: str, seeds: str) -> tuple[list[SceneData], dict]:
    """The homes of one split (flows.train.data: the panofloor flow's cached `scene` step), or of
    explicit scene-source seeds, and the flow's density-map settings."""
    from omegaconf import OmegaConf

    if seeds:
        scenes, cfg = _seed_scenes(opts, seeds)
    else:
        from flows.train import data

        cfg = data.panofloor_config(split, suite=opts.suite, overrides=opts.override)
        scenes = [h.data for h in data.load_split(split, suite=opts.suite, limit=opts.limit or None,
                                                  overrides=opts.override)]
    density = {k: v for k, v in OmegaConf.to_container(cfg.panofloor.density).items()
               if k in DENSITY_KEYS}
    density["size"] = int(opts.map_size)
    return scenes, density


def _seed_scenes(opts, seeds: str):
    """Homes `scene_source.seed=<s>` for each seed, through the same flow step (tests, studies)."""
    from engine.cache import Cache
    from engine.execute import LocalExecutor, RunState
    from engine.runner import build_flow

    homes = ["panofloor.homes.suite=null", f"panofloor.homes.seeds=[{seeds}]"]
    if opts.limit:
        homes.append(f"panofloor.homes.limit={opts.limit}")
    cfg = compose_panofloor(homes + list(opts.override))
    flow = build_flow(cfg)
    state = RunState(flow, Cache(cfg.cache_dir, "on"), None, opts.out, seed=int(cfg.seed))
    LocalExecutor(workers=1).run(state, ["scene"])
    if state.reports["scene"].status == "failed":
        raise DoorwayError(f"train density: loading homes {seeds} failed: "
                           f"{state.reports['scene'].error}")
    return [s for s in state.value("scene") if not s.meta.get("error")], cfg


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
    `overrides` (`--override +experiment=panofloor_net` gives that experiment's `net`)."""
    from engine.registry import instantiate

    cfg = compose_panofloor([f"pano_depth={name}", *overrides])
    return instantiate(cfg.pano_depth, slot="pano_depth")


def map_ranges(estimator, panorama) -> np.ndarray:
    """The range the flow's density step places on the floor plan: the plugin's
    `estimate_for_map`, with the pixels it leaves out set to 0 (flows/panofloor/depth.py)."""
    pred, leave_out = estimator.estimate_for_map(panorama)
    pred = np.asarray(pred, np.float32)
    return pred if leave_out is None else np.where(leave_out, 0.0, pred).astype(np.float32)


def make_pairs(scenes: list[SceneData], params: dict, variants: int, depth_names: list[str],
               rng: np.random.Generator, net_views: int = 0, renderer=None,
               overrides: Sequence[str] = (),
               target_drop_beyond: float = 0.0) -> tuple[np.ndarray, np.ndarray, list[dict]]:
    """(noisy N x S x S, GT N x S x S, per-pair info) for every home x variant x depth plugin:
    `variants` error-model draws for oracle; for the other (deterministic) plugins, configured
    as the flow configures them with `overrides`, the captured panoramas and `net_views` sets of
    panoramas rendered at random poses (needs `renderer`)."""
    from engine.registry import registry
    from flows.panofloor.density import density_maps

    noisy, gt, info = [], [], []
    built = {name: flow_estimator(name, overrides) for name in depth_names if name != "oracle"}
    for scene in scenes:
        captured = [p for p in scene.panoramas if p.depth is not None and p.pose is not None]
        if not captured:
            continue
        for name in depth_names:
            cls = registry().get("pano_depth", name).load_class()
            count = variants if name == "oracle" else 1 + (net_views if renderer is not None else 0)
            est = built.get(name)
            for v in range(count):
                if name == "oracle":
                    settings, panos = oracle_settings(rng, default=(v == 0)), captured
                    est = cls(cls.Config(**settings))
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
                    full, _ = density_maps(pred, poses, name=scene.name, **params)
                except DoorwayError as err:
                    print(f"  skip {scene.name} ({name} {v}): {err}", file=sys.stderr)
                    continue
                noisy.append(full.density.astype(np.float32))
                gt.append(gt_on_grid(beyond_walls_dropped(scene.floorplan, ranges, poses, target_drop_beyond),
                                     poses, full, params))
                info.append({"home": scene.meta.get("home", scene.name), "depth": name, **settings})
    if not noisy:
        raise ConfigError("train density: no usable (noisy, GT) pairs; check the homes' depth")
    return np.stack(noisy), np.stack(gt), info


def dihedral(x, k: int):
    """One of the 8 flips/90-degree rotations of (..., H, W) torch tensors."""
    import torch

    if k & 4:
        x = torch.flip(x, dims=(-1,))
    return torch.rot90(x, k & 3, dims=(-2, -1))


def batch(torch, noisy, gt, idx, crop: int, gen: np.random.Generator):
    """Augmented (noisy, GT) batch (B,1,crop,crop); crop = map size: whole maps."""
    size = noisy.shape[-1]
    xs, ys = [], []
    for i in idx:
        r, c = 0, 0
        for _ in range(10):  # crops that show some wall: mostly-empty crops teach nothing
            if crop >= size:
                break
            r, c = gen.integers(0, size - crop + 1, 2) // 4 * 4
            if noisy[i, r:r + crop, c:c + crop].max() > 0.3:
                break
        k = int(gen.integers(8))
        xs.append(dihedral(torch.from_numpy(noisy[i, r:r + crop, c:c + crop]), k))
        ys.append(dihedral(torch.from_numpy(gt[i, r:r + crop, c:c + crop]), k))
    return torch.stack(xs)[:, None].contiguous(), torch.stack(ys)[:, None].contiguous()


# -- training ----------------------------------------------------------------------------------------


def cosine_lr(opt, base: float, step: int, total: int) -> None:
    import math

    for g in opt.param_groups:
        g["lr"] = base * 0.5 * (1 + math.cos(math.pi * min(step, total) / max(total, 1)))


class StepBudget:
    """The step count of a phase: `requested`, or fewer when `seconds` is set and the first 10
    steps show that `requested` would not fit (fixed from then on, so the LR schedule is exact)."""

    def __init__(self, requested: int, seconds: float):
        self.total, self.seconds = int(requested), float(seconds)
        self.t0 = time.perf_counter()

    def after(self, step: int) -> None:
        if self.seconds > 0 and step == 10 and self.total > 10:
            per_step = (time.perf_counter() - self.t0) / 10
            self.total = max(11, min(self.total, int(self.seconds / per_step)))


def train_ae(torch, nets, opts, noisy, gt, gen, log, seconds: float = 0.0):
    ae = nets.GatedAutoencoder(width=opts.ae_width, detail=opts.ae_detail).to(opts.device)
    opt = torch.optim.Adam(ae.parameters(), lr=opts.ae_lr, betas=(0.9, 0.999))
    both = np.concatenate([gt, noisy])  # E must encode noisy maps too: z_in = E(d_in)
    losses = []
    crop = min(opts.ae_crop, both.shape[-1])
    budget = StepBudget(opts.ae_steps, seconds)
    step = 0
    while step < budget.total:
        cosine_lr(opt, opts.ae_lr, step, budget.total)
        idx = gen.integers(0, len(both), opts.batch)
        x, _ = batch(torch, both, both, idx, crop, gen)
        x = x.to(opts.device)
        loss = nets.gae_loss(ae(x), x)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
        step += 1
        budget.after(step)
        if step % 50 == 1 or step == budget.total:
            log(f"ae {step}/{budget.total} loss {np.mean(losses[-50:]):.4f}")
    ae.eval()
    for p in ae.parameters():
        p.requires_grad_(False)
    return ae, losses


def latent_scales(torch, ae, opts, noisy, gt) -> tuple[float, float]:
    """1/std of z_in and of z_d over (up to) 32 training pairs: unit-variance diffusion inputs."""
    n = min(len(noisy), 32)
    with torch.no_grad():
        zi, zg = [], []
        for s in range(0, n, 8):
            zi.append(ae.encode(torch.from_numpy(noisy[s:min(s + 8, n)])[:, None].to(opts.device)))
            zg.append(ae.encode(torch.from_numpy(gt[s:min(s + 8, n)])[:, None].to(opts.device)))
        zi, zg = torch.cat(zi), torch.cat(zg)
    return 1.0 / float(zi.std().clamp_min(1e-6)), 1.0 / float((zi - zg).std().clamp_min(1e-6))


def pair_sampler(info: list[dict], balance: bool, gen: np.random.Generator):
    """fn(n) -> n pair indices: uniform over pairs, or (balance) a depth plugin drawn uniformly
    first, then one of its pairs."""
    if not balance:
        return lambda n: gen.integers(0, len(info), n)
    groups = {}
    for i, item in enumerate(info):
        groups.setdefault(item["depth"], []).append(i)
    pools = [np.asarray(v) for _, v in sorted(groups.items())]
    return lambda n: np.array([p[gen.integers(len(p))] for p in
                               (pools[k] for k in gen.integers(0, len(pools), n))])


def train_diffusion(torch, nets, opts, ae, noisy, gt, scales, gen, log, seconds: float = 0.0,
                    info: list[dict] | None = None):
    unet = nets.LatentUNet(width=opts.unet_width, patch=opts.unet_patch).to(opts.device)
    if opts.unet_zero_out:
        with torch.no_grad():
            unet.out.weight.zero_()
            unet.out.bias.zero_()
    schedule = nets.NoiseSchedule(opts.timesteps)
    opt = torch.optim.Adam(unet.parameters(), lr=opts.diffusion_lr, betas=(0.9, 0.999))
    cond_scale, diff_scale = scales
    tgen = torch.Generator().manual_seed(opts.seed + 1)
    losses = []
    crop = min(opts.diffusion_crop // 32 * 32 or 32, noisy.shape[-1])
    budget = StepBudget(opts.diffusion_steps, seconds)
    draw = pair_sampler(info or [{"depth": ""}] * len(noisy), opts.balance_depth, gen)
    step = 0
    while step < budget.total:
        cosine_lr(opt, opts.diffusion_lr, step, budget.total)
        idx = draw(opts.batch)
        x, y = batch(torch, noisy, gt, idx, crop, gen)
        x, y = x.to(opts.device), y.to(opts.device)
        with torch.no_grad():
            z_in, z_gt = ae.encode(x), ae.encode(y)
            target = z_in - z_gt  # z_d: z_in = z_gt + E(delta) (seed Eq. 4)
            d_gt = ae.decode(z_gt)
        t = torch.randint(0, schedule.timesteps, (len(idx),), generator=tgen)
        if opts.last_t_share > 0:
            last = torch.rand(len(idx), generator=tgen) < opts.last_t_share
            t = torch.where(last, torch.full_like(t, schedule.timesteps - 1), t)
        t = t.to(opts.device)
        eps = torch.randn(target.shape, generator=tgen).to(opts.device)
        z_t = schedule.add_noise(target * diff_scale, eps, t)
        z_hat = unet(z_t, z_in * cond_scale, t) / diff_scale
        latent = (z_hat - target).abs().mean() * diff_scale
        image = (ae.decode(z_in - z_hat) - d_gt).abs().mean()
        loss = latent + 0.1 * image
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
        step += 1
        budget.after(step)
        if step % 50 == 1 or step == budget.total:
            log(f"diffusion {step}/{budget.total} loss {np.mean(losses[-50:]):.4f} "
                f"(latent {latent.item():.4f}, map {image.item():.4f})")
    unet.eval()
    return unet, schedule, losses


def val_metrics(torch, nets, ae, unet, schedule, scales, noisy, gt, steps: int, seed: int,
                device: str) -> dict:
    """Mean L1 / SSIM to GT of the plain map, the AE reconstruction and the denoised map."""
    if len(noisy) == 0:
        return {}
    cond_scale, diff_scale = scales
    out = {"plain_l1": [], "ae_l1": [], "denoised_l1": [], "residual_l1": [], "plain_ssim": [],
           "denoised_ssim": [], "residual_ssim": []}
    with torch.no_grad():
        for d, g in zip(noisy, gt):
            x = torch.from_numpy(d)[None, None].to(device)
            y = torch.from_numpy(g)[None, None].to(device)
            z_in = ae.encode(x)
            gen = torch.Generator().manual_seed(seed)
            z_d = nets.sample_difference(unet, schedule, z_in * cond_scale, steps, gen) / diff_scale
            den = ae.decode(z_in - z_d)
            res = (x + den - ae.decode(z_in)).clamp_min(0)
            den = den / den.max().clamp_min(1e-6)
            res = res / res.max().clamp_min(1e-6)
            out["plain_l1"].append(float((x - y).abs().mean()))
            out["ae_l1"].append(float((ae.decode(z_in) - y).abs().mean()))
            out["denoised_l1"].append(float((den - y).abs().mean()))
            out["plain_ssim"].append(float(nets.ssim(x, y)))
            out["denoised_ssim"].append(float(nets.ssim(den, y)))
            out["residual_l1"].append(float((res - y).abs().mean()))
            out["residual_ssim"].append(float(nets.ssim(res, y)))
    return {k: round(float(np.mean(v)), 5) for k, v in out.items()} | {"maps": len(noisy),
                                                                        "sampler_steps": steps}


def pairs(opts, gen: np.random.Generator, log):
    """Train and val pairs (from --pairs-cache when it holds the same data options)."""
    depth_names = [d for d in opts.depth.split(",") if d]
    key = json.dumps({k: getattr(opts, k) for k in (
        "seed", "variants", "net_views", "depth", "suite", "train_split", "val_split", "train_seeds",
        "val_seeds", "limit", "map_size", "override", "target_drop_beyond")})
    if opts.pairs_cache and os.path.isfile(opts.pairs_cache):
        with np.load(opts.pairs_cache, allow_pickle=False) as f:
            meta = json.loads(str(f["meta"]))
            if meta["key"] == key:
                log(f"pairs from {opts.pairs_cache}")
                gen.bit_generator.state = meta["rng"]  # continue as if they had been made here
                return (f["noisy"], f["gt"], meta["info"], f["vnoisy"], f["vgt"], meta["vinfo"],
                        meta["params"])
    train_scenes, params = load_scenes(opts, opts.train_split, opts.train_seeds)
    log(f"train homes: {len(train_scenes)}")
    renderer = None
    if opts.net_views > 0 and any(d != "oracle" for d in depth_names):
        from engine.registry import registry

        renderer = registry().build("renderer", "raycast")
    noisy, gt, info = make_pairs(train_scenes, params, opts.variants, depth_names, gen,
                                 net_views=opts.net_views, renderer=renderer,
                                 overrides=opts.override,
                                 target_drop_beyond=opts.target_drop_beyond)
    log(f"train pairs: {len(noisy)} of {noisy.shape[-1]}x{noisy.shape[-1]}")
    if opts.val_seeds or not opts.train_seeds:
        val_scenes, _ = load_scenes(opts, opts.val_split, opts.val_seeds)
        vnoisy, vgt, vinfo = make_pairs(val_scenes, params, 1, depth_names, gen,
                                        overrides=opts.override,
                                        target_drop_beyond=opts.target_drop_beyond)
    else:
        vnoisy, vgt, vinfo = noisy[:0], gt[:0], []
    log(f"val pairs: {len(vnoisy)}")
    if opts.pairs_cache:
        meta = {"key": key, "rng": gen.bit_generator.state, "info": info, "vinfo": vinfo,
                "params": params}
        np.savez(opts.pairs_cache, noisy=noisy, gt=gt, vnoisy=vnoisy, vgt=vgt,
                 meta=np.array(json.dumps(meta, default=int)))
    return noisy, gt, info, vnoisy, vgt, vinfo, params


def reproduce_command(argv: list[str], ae_steps: int, diffusion_steps: int) -> str:
    """The command that gives the same weights without a time limit."""
    out, skip = [], False
    for a in argv:
        if skip:
            skip = False
            continue
        if a in ("--time-limit", "--ae-steps", "--diffusion-steps", "--pairs-cache"):
            skip = True
            continue
        if a.split("=")[0] in ("--time-limit", "--ae-steps", "--diffusion-steps", "--pairs-cache"):
            continue
        out.append(a)
    return " ".join(["doorway train density", *out, "--ae-steps", str(ae_steps),
                     "--diffusion-steps", str(diffusion_steps)])


# -- diagnosis ---------------------------------------------------------------------------------------

DIAGNOSIS_ROWS = {
    "plain": "the input map d_in (denoiser=none)",
    "gt": "the GT density d_gt on d_in's grid (what a perfect denoiser returns)",
    "ae": "autoencoder only, D(E(d_in)) (z_hat_d = 0): what the GAE loses",
    "ideal": "ideal latent, D(z_in - z_d) = D(E(d_gt)): a perfect UNet, decoded output",
    "ideal_residual": "ideal latent, residual output d_in + D(E(d_gt)) - D(E(d_in))",
    "sampled": "the sampler's z_hat_d, decoded output D(z_in - z_hat_d) (the seed's)",
    "sampled_residual": "the sampler's z_hat_d, residual output d_in + D(z_in - z_hat_d) - D(z_in)",
}


def diagnosis_maps(torch, nets, models, d_in: np.ndarray, d_gt: np.ndarray, steps: int,
                   seed: int, finish) -> dict[str, np.ndarray]:
    """The maps of DIAGNOSIS_ROWS for one home (pre-processed as the plugin does: `finish`)."""
    ae, unet, schedule, meta = models
    cond_scale, diff_scale = meta["scales"]
    with torch.no_grad():
        x = torch.from_numpy(d_in / max(float(d_in.max()), 1e-9))[None, None]
        z_in, z_gt = ae.encode(x), ae.encode(torch.from_numpy(d_gt)[None, None])
        dec = lambda z: ae.decode(z)[0, 0].numpy()  # noqa: E731
        rec_in, rec_gt = dec(z_in), dec(z_gt)
        gen = torch.Generator().manual_seed(int(seed))
        z_hat = nets.sample_difference(unet, schedule, z_in * cond_scale, steps, gen) / diff_scale
        sampled = dec(z_in - z_hat)
    x = x[0, 0].numpy()
    return {"plain": d_in, "gt": d_gt, "ae": finish(rec_in, d_in), "ideal": finish(rec_gt, d_in),
            "ideal_residual": finish(x + rec_gt - rec_in, d_in),
            "sampled": finish(sampled, d_in), "sampled_residual": finish(x + sampled - rec_in, d_in)}


def diagnose(opts, torch, nets, ldm, log) -> int:
    """Floorplan F1 of each DIAGNOSIS_ROWS map on the val split, per depth plugin: where the
    denoiser loses (autoencoder, UNet or sampler). The homes, density maps, segmenter and metric
    are the panofloor flow's own (its cached steps)."""
    import dataclasses

    from engine.cache import Cache
    from engine.execute import LocalExecutor, RunState
    from engine.runner import build_flow
    from flows.panofloor.artifacts import HomeFloorplan
    from flows.panofloor.evaluation import evaluate
    from flows.train import data

    models = ldm.load_models(opts.diagnose, opts.device)
    defaults = ldm.Config()
    finish = lambda out, d: ldm.finish_map(out, d, defaults.zero_below, defaults.fill_above)  # noqa: E731
    lines = [f"# ldm diagnosis: {opts.diagnose}, split {opts.val_split}, sampler {opts.val_steps} "
             f"steps, seed {opts.seed}", "", "| depth | map | room F1 | corner F1 | angle F1 | "
             "openings F1 |", "|---|---|---:|---:|---:|---:|"]
    for depth in [d for d in opts.depth.split(",") if d]:
        cfg = data.panofloor_config(opts.val_split, suite=opts.suite,
                                    overrides=[f"pano_depth={depth}", "denoiser=none", *opts.override])
        flow = build_flow(cfg)
        state = RunState(flow, Cache(cfg.cache_dir, "on"), None, opts.out, seed=int(cfg.seed))
        LocalExecutor(workers=1).run(state, ["density", "depth"])
        params = {k: v for k, v in cfg.panofloor.density.items() if k in DENSITY_KEYS}
        segmenter, metric = state.plugin("segmenter"), state.plugin("metrics.floorplan")
        rows: dict[str, list] = {k: [] for k in DIAGNOSIS_ROWS}
        for home, dep in zip(state.value("density"), state.value("depth")):
            if home.error or not dep.gt_ranges:
                continue
            d_in = home.density.density.astype(np.float32)
            d_gt = gt_on_grid(dep.gt_ranges, dep.poses, home.density, params)
            maps = diagnosis_maps(torch, nets, models, d_in, d_gt, opts.val_steps, opts.seed,
                                  finish)
            for k, m in maps.items():
                grid = dataclasses.replace(home.density, density=m.astype(np.float32))
                try:
                    rows[k].append(HomeFloorplan(home.name, segmenter.segment(grid), grid, home.reference))
                except DoorwayError as err:
                    rows[k].append(HomeFloorplan(home.name, error=str(err)))
        for k, homes in rows.items():
            v = evaluate(homes, [], metric).values
            f1 = [v.get(f"floorplan/{n}_f1", float("nan")) for n in ("room", "corner", "angle", "opening")]
            lines.append(f"| {depth} | {k} | " + " | ".join(f"{x:.3f}" for x in f1) + " |")
            log(lines[-1])
    lines += ["", *[f"- {k}: {v}" for k, v in DIAGNOSIS_ROWS.items()]]
    if os.path.abspath(opts.out) != os.path.abspath(DEFAULT_OUT):  # never beside the committed weights
        with open(os.path.join(opts.out, "diagnosis.md"), "w") as f:
            f.write("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


def main(argv: list[str]) -> int:
    opts = parse(argv)
    command = "doorway train density " + " ".join(argv)
    t0 = time.perf_counter()
    from engine.registry import registry

    # the networks and the weights format belong to the plugin; reach them through the registry
    # (by name, as a flow reaches any plugin), never by importing the plugin package
    ldm = registry().get("denoiser", "ldm").load_class()
    torch = ldm.torch()
    nets = ldm.networks()
    torch.manual_seed(opts.seed)
    torch.set_num_threads(max(1, opts.threads))
    gen = np.random.default_rng(opts.seed)
    os.makedirs(opts.out, exist_ok=True)
    log_lines: list[str] = []

    def log(msg: str) -> None:
        line = f"[{time.perf_counter() - t0:7.1f}s] {msg}"
        log_lines.append(line)
        print(line, flush=True)

    if opts.diagnose:
        return diagnose(opts, torch, nets, ldm, log)

    noisy, gt, info, vnoisy, vgt, vinfo, params = pairs(opts, gen, log)
    t_data = time.perf_counter() - t0
    # time limit: 5 % + the val pass kept back, then 45 % / 55 % of the rest for AE / diffusion
    left = opts.time_limit * 60.0 - t_data - 0.05 * opts.time_limit * 60.0 \
        - 0.5 * len(vnoisy) * opts.val_steps / 10.0
    if opts.time_limit > 0 and left <= 0:
        raise ConfigError(f"train density: --time-limit {opts.time_limit} min is used up by the data "
                          f"({t_data:.0f} s); raise it or use --pairs-cache")
    share = (0.45 * left, 0.55 * left) if opts.time_limit > 0 else (0.0, 0.0)

    if opts.ae_from:
        ae, ae_card = ldm.load_autoencoder(opts.ae_from, opts.device)
        ae_losses = []
        share = (0.0, sum(share))
        log(f"autoencoder from {opts.ae_from}")
    else:
        ae, ae_losses = train_ae(torch, nets, opts, noisy, gt, gen, log, share[0])
    scales = latent_scales(torch, ae, opts, noisy, gt)
    log(f"latent scales: cond {scales[0]:.3f}, difference {scales[1]:.3f}")
    ae_source = {"file": opts.ae_from, "reproduce": ae_card.get("reproduce", "")} if opts.ae_from else None
    unet, schedule, diff_losses = train_diffusion(torch, nets, opts, ae, noisy, gt, scales, gen, log,
                                                  share[1], info=info)
    t_train = time.perf_counter() - t0 - t_data
    val = val_metrics(torch, nets, ae, unet, schedule, scales, vnoisy, vgt, opts.val_steps,
                      opts.seed, opts.device)
    log(f"val: {val}")
    card = {
        "command": command,
        "seed": opts.seed,
        "options": vars(opts),
        "data": {"suite": opts.suite if not opts.train_seeds else None,
                 "train": sorted({i["home"] for i in info}), "val": sorted({i["home"] for i in vinfo}),
                 "train_pairs": len(noisy), "val_pairs": len(vnoisy), "depth": opts.depth.split(","),
                 "density": params, "augmentation": "8 flips / 90-degree rotations",
                 "noisy_settings": info},
        "steps": {"autoencoder": len(ae_losses), "diffusion": len(diff_losses),
                  "batch": opts.batch},
        "reproduce": reproduce_command(argv, len(ae_losses), len(diff_losses)),
        "autoencoder_from": ae_source,
        "losses": {"autoencoder_first50": float(np.mean(ae_losses[:50])) if ae_losses else None,
                   "autoencoder_last50": float(np.mean(ae_losses[-50:])) if ae_losses else None,
                   "diffusion_first50": float(np.mean(diff_losses[:50])),
                   "diffusion_last50": float(np.mean(diff_losses[-50:]))},
        "val": val,
        "wall_s": {"data": round(t_data, 1), "train": round(t_train, 1),
                   "total": round(time.perf_counter() - t0, 1)},
        "machine": f"{platform.machine()}, {os.cpu_count()} cpus, torch {torch.__version__}, "
                   f"{opts.threads} threads, device {opts.device}",
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
    }
    path = os.path.join(opts.out, "ldm.pt")
    ldm.save_weights(path, ae, unet, schedule, scales, card)
    with open(os.path.join(opts.out, "ldm.json"), "w") as f:
        json.dump(card, f, indent=1, default=float)
    log(f"wrote {path} ({os.path.getsize(path) / 1e6:.2f} MB) and ldm.json")
    return 0
