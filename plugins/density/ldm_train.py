"""`doorway train density`: the `ldm` denoiser's gated autoencoder, then its latent diffusion.
Settings: train_settings.LdmTrainConfig; data: engine.stages.DensityPairsTrainData (the training
flow's (noisy, GT) density-map pairs, flows/train/density.py).

Augmentation: the 8 flips/90-degree rotations of random crops that show some wall. Training: the
GAE on GT and noisy maps (seed Eq. 3: BerHu + 0.05 (1 - SSIM)), frozen; then the UNet on its
latents (seed Eq. 7: |z_hat_d - z_d|_1 + 0.1 |D(z_in - z_hat_d) - D(z_gt)|_1,
z_d = E(d_in) - E(d_gt)). Writes OUT/ldm.pt (weights, with the card inside) and OUT/ldm.json
(card: command, seed, data, steps, losses, val metrics, wall time, and `reproduce`: the command
that gives the same weights without a time limit). torch is imported at module import: the
plugin imports this module only once torch is known to exist.
"""

from __future__ import annotations

import dataclasses
import json
import os
import platform
import time

import numpy as np
import torch

from engine.errors import ConfigError
from engine.models import resolve_device
from engine.stages import DensityPairsTrainData, TrainReport
from plugins.density import ldm_nets as nets
from plugins.density.train_settings import LdmTrainConfig

PLUGIN = "denoiser 'ldm'"


def dihedral(x, k: int):
    """One of the 8 flips/90-degree rotations of (..., H, W) torch tensors."""
    if k & 4:
        x = torch.flip(x, dims=(-1,))
    return torch.rot90(x, k & 3, dims=(-2, -1))


def batch(noisy, gt, idx, crop: int, gen: np.random.Generator):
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


def train_ae(opts, noisy, gt, gen, log, seconds: float = 0.0):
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
        x, _ = batch(both, both, idx, crop, gen)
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


def latent_scales(ae, opts, noisy, gt) -> tuple[float, float]:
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


def train_diffusion(opts, ae, noisy, gt, scales, gen, log, seconds: float = 0.0,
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
        x, y = batch(noisy, gt, idx, crop, gen)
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


def val_metrics(ae, unet, schedule, scales, noisy, gt, steps: int, seed: int,
                device: str) -> dict:
    """Mean L1 / SSIM to GT of the plain map, the AE reconstruction and the denoised map."""
    if len(noisy) == 0:
        return {}
    cond_scale, diff_scale = scales
    out = {"plain_l1": [], "ae_l1": [], "denoised_l1": [], "residual_l1": [], "plain_ssim": [],
           "denoised_ssim": [], "residual_ssim": []}
    with torch.no_grad():
        for d, g in zip(noisy, gt, strict=True):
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



def train(cfg: LdmTrainConfig, data: DensityPairsTrainData) -> TrainReport:
    """Train, write OUT/ldm.pt and OUT/ldm.json (`cfg.out`, set by the flow), validate."""
    from plugins.density.ldm import load_models, save_weights

    t0 = time.perf_counter()
    log = data.log
    cfg = dataclasses.replace(cfg, device=str(resolve_device(cfg.device, PLUGIN, "device")))
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(max(1, cfg.threads))
    gen = np.random.default_rng(cfg.seed)
    os.makedirs(cfg.out, exist_ok=True)

    pairs = data.pairs(gen)
    noisy, gt, info, vnoisy, vgt = pairs.noisy, pairs.gt, pairs.info, pairs.val_noisy, pairs.val_gt
    t_data = time.perf_counter() - t0
    # time limit: 5 % + the val pass kept back, then 45 % / 55 % of the rest for AE / diffusion
    left = cfg.time_limit * 60.0 - t_data - 0.05 * cfg.time_limit * 60.0 \
        - 0.5 * len(vnoisy) * cfg.val_steps / 10.0
    if cfg.time_limit > 0 and left <= 0:
        raise ConfigError(f"train density: time_limit={cfg.time_limit} min is used up by the data "
                          f"({t_data:.0f} s); raise it or keep the pairs (pairs_cache=FILE)")
    share = (0.45 * left, 0.55 * left) if cfg.time_limit > 0 else (0.0, 0.0)

    if cfg.ae_from:
        ae, _, _, meta = load_models(cfg.ae_from, cfg.device)
        for p in ae.parameters():
            p.requires_grad_(False)
        ae_card, ae_losses = meta["card"], []
        share = (0.0, sum(share))
        log(f"autoencoder from {cfg.ae_from}")
    else:
        ae, ae_losses = train_ae(cfg, noisy, gt, gen, log, share[0])
    scales = latent_scales(ae, cfg, noisy, gt)
    log(f"latent scales: cond {scales[0]:.3f}, difference {scales[1]:.3f}")
    ae_source = {"file": cfg.ae_from, "reproduce": ae_card.get("reproduce", "")} if cfg.ae_from else None
    unet, schedule, diff_losses = train_diffusion(cfg, ae, noisy, gt, scales, gen, log, share[1],
                                                  info=info)
    t_train = time.perf_counter() - t0 - t_data
    val = val_metrics(ae, unet, schedule, scales, vnoisy, vgt, cfg.val_steps, cfg.seed, cfg.device)
    log(f"val: {val}")
    card = {
        "command": data.command,
        "seed": cfg.seed,
        "options": {**dataclasses.asdict(cfg), **data.settings()},
        "data": {**data.describe(),
                 "train": sorted({i["home"] for i in info}),
                 "val": sorted({i["home"] for i in pairs.val_info}),
                 "train_pairs": len(noisy), "val_pairs": len(vnoisy),
                 "density": pairs.params, "augmentation": "8 flips / 90-degree rotations",
                 "noisy_settings": info},
        "steps": {"autoencoder": len(ae_losses), "diffusion": len(diff_losses),
                  "batch": cfg.batch},
        "reproduce": data.command_with(time_limit=None, pairs_cache=None, ae_steps=len(ae_losses),
                                       diffusion_steps=len(diff_losses)),
        "autoencoder_from": ae_source,
        "losses": {"autoencoder_first50": float(np.mean(ae_losses[:50])) if ae_losses else None,
                   "autoencoder_last50": float(np.mean(ae_losses[-50:])) if ae_losses else None,
                   "diffusion_first50": float(np.mean(diff_losses[:50])),
                   "diffusion_last50": float(np.mean(diff_losses[-50:]))},
        "val": val,
        "wall_s": {"data": round(t_data, 1), "train": round(t_train, 1),
                   "total": round(time.perf_counter() - t0, 1)},
        "machine": f"{platform.machine()}, {os.cpu_count()} cpus, torch {torch.__version__}, "
                   f"{cfg.threads} threads, device {cfg.device}",
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
    }
    path = os.path.join(cfg.out, "ldm.pt")
    save_weights(path, ae, unet, schedule, scales, card)
    with open(os.path.join(cfg.out, "ldm.json"), "w") as f:
        json.dump(card, f, indent=1, default=float)
    log(f"wrote {path} ({os.path.getsize(path) / 1e6:.2f} MB) and ldm.json")
    return TrainReport({"weights": path, "card": os.path.join(cfg.out, "ldm.json")},
                       {k: v for k, v in val.items() if isinstance(v, float)})
