"""`doorway train depth`: the `net` panoramic depth network trained with the seed's loss (Sec. 4.1,
Eq. 1: BerHu - 0.5 SSIM + density-map term, losses.py). Settings: train_settings.DepthTrainConfig;
data: engine.stages.HomesTrainData (the training flow's homes, flows/train/data.py).

Data: every captured panorama of the training homes with its ground-truth range, plus
`views_per_room` panoramas rendered at random free positions inside every room. Everything is
resized to the working resolution `width` x `width`/2 (images by area averaging, range by a
valid-weighted area average). Batches are augmented by a random horizontal roll (a yaw), a
horizontal flip (a mirrored room) and a brightness/contrast jitter. Adam with a cosine
learning-rate decay.

Writes OUT/net.pt (the plugin's weights: `pano_depth=net pano_depth.weights=OUT/net.pt`) and the
card OUT/net.json: the exact command, seed, data, steps, final loss terms, validation MAE / RMSE /
delta1 on the validation homes (full-size panoramas through the plugin itself) and wall time.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import time

import cv2
import numpy as np

from engine.models import import_torch
from engine.panorama_input import working_image
from engine.stages import HomesTrainData, TrainReport
from engine.training import mean_terms, optimiser_step, panorama_batch, to_uint8, write_card
from plugins.panodepth.train_settings import DepthTrainConfig

PLUGIN = "pano_depth 'net'"


def train(cfg: DepthTrainConfig, data: HomesTrainData) -> TrainReport:
    """Train, write OUT/net.pt and OUT/net.json (`cfg.out`, set by the flow), validate."""
    from plugins.panodepth.net import NetPanoramaDepth, load_weights, new_model, save_weights

    t_start = time.perf_counter()
    log, out = data.log, cfg.out
    torch = import_torch(PLUGIN)
    torch.set_num_threads(max(1, cfg.threads))
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    # the starting network first: a bad `init` file fails before minutes of data loading
    init = None
    if cfg.init:
        model, _ = load_weights(cfg.init)
        with open(cfg.init, "rb") as f:
            init = {"weights": cfg.init, "sha256": hashlib.sha256(f.read()).hexdigest()}
        log(f"starting from {cfg.init}")
    else:
        model = new_model()

    homes = data.homes("train")
    render_width = cfg.render_width or 2 * cfg.width
    images, ranges, n_captured, n_random = [], [], 0, 0
    for home in homes:
        for pano in captured(home):
            images.append(to_uint8(working_image(np.asarray(pano.image, np.float32), cfg.width)))
            ranges.append(working_range(np.asarray(pano.depth, np.float32), cfg.width))
            n_captured += 1
        for pano in data.random_panoramas(home, cfg.views_per_room, render_width, rng):
            images.append(to_uint8(working_image(pano.image, cfg.width)))
            ranges.append(working_range(pano.depth, cfg.width))
            n_random += 1
    images_np, ranges_np = np.stack(images), np.stack(ranges)
    data_s = time.perf_counter() - t_start
    log(f"{len(homes)} homes: {n_captured} captured + {n_random} random panoramas at "
        f"{cfg.width}x{cfg.width // 2} ({data_s:.0f} s)")

    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, betas=(0.9, 0.999))
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=cfg.steps, eta_min=cfg.lr * 0.02)
    history: list[dict[str, float]] = []
    t_train = time.perf_counter()
    stopped_at = cfg.steps
    model.train()
    for step in range(1, cfg.steps + 1):
        x, y = panorama_batch(images_np, ranges_np, cfg.batch, rng)
        pred = model(torch.from_numpy(x))
        loss, terms = _loss(pred, torch.from_numpy(y), cfg)
        optimiser_step(opt, sched, loss)
        history.append(terms)
        if step % cfg.log_every == 0 or step == 1 or step == cfg.steps:
            recent = mean_terms(history[-cfg.log_every:])
            log(f"step {step}/{cfg.steps}  " + "  ".join(f"{k} {v:.4f}" for k, v in recent.items())
                + f"  ({time.perf_counter() - t_train:.0f} s)")
        if cfg.stop_after and step >= cfg.stop_after:
            stopped_at = step
            log(f"stopping after step {step} (stop_after)")
            break
        if cfg.time_limit and time.perf_counter() - t_train > cfg.time_limit * 60:
            stopped_at = step
            log(f"time limit of {cfg.time_limit} min reached at step {step}")
            break
    train_s = time.perf_counter() - t_train

    os.makedirs(out, exist_ok=True)
    weights = os.path.join(out, "net.pt")
    model.eval()
    save_weights(model, weights, cfg.width)
    val = {}
    val_homes = data.homes("val")
    if val_homes:
        # the network alone: the plugin's geometric post-processing is measured in the flow
        estimator = NetPanoramaDepth(NetPanoramaDepth.Config(weights=weights, device="cpu",
                                                             threads=cfg.threads, layout=False))
        val = validate(estimator, val_homes, data.metric("depth"))
        val["split"] = data.describe().get("val_split")
        log("val " + "  ".join(f"{k} {v}" for k, v in val.items()))
    first = captured(homes[0])
    card = write_card({
        "command": data.command,
        "seed": cfg.seed,
        "settings": {**dataclasses.asdict(cfg), **data.settings()},
        "data": {
            **data.describe(), "homes": [data.home_name(h) for h in homes],
            "captured_panoramas": n_captured, "random_panoramas": n_random,
            "views_per_room": cfg.views_per_room, "render_width": render_width,
            "panorama_width": int(np.shape(first[0].image)[1]) if first else None,
            "working_size": [cfg.width, cfg.width // 2],
            "augmentation": ["horizontal roll", "horizontal flip", "brightness/contrast jitter"],
        },
        "loss": {"formula": "BerHu(range) - ssim_weight * SSIM(range/10 m) + density_weight * "
                            "BerHu(floor density maps)",
                 "ssim_weight": cfg.ssim_weight, "density_weight": cfg.density_weight,
                 "density_size": cfg.density_size,
                 "final": mean_terms(history[-50:]), "first": mean_terms(history[:10])},
        "optimizer": {"name": "Adam", "betas": [0.9, 0.999], "lr": cfg.lr, "schedule": "cosine",
                      "batch": cfg.batch},
        "steps": cfg.steps, "steps_done": stopped_at, "init": init,
        "val": val,
    }, out, "net.json", model, weights, torch, t_start=t_start, data_s=data_s,
        train_s=train_s, threads=cfg.threads)
    log(f"wrote {weights} ({card['model']['weights_bytes'] / 1e6:.2f} MB) and net.json "
        f"in {card['wall_s']:.0f} s")
    return TrainReport({"weights": weights, "card": os.path.join(out, "net.json")},
                       {k: v for k, v in val.items() if isinstance(v, float)})


def captured(home) -> list:
    """The home's captured panoramas that carry ground-truth range."""
    return [p for p in home.panoramas if p.depth is not None]


def _loss(pred, gt, cfg: DepthTrainConfig):
    from plugins.panodepth.losses import depth_loss

    return depth_loss(pred, gt, ssim_weight=cfg.ssim_weight, density_weight=cfg.density_weight,
                      density_size=cfg.density_size)


def working_range(range_map: np.ndarray, width: int) -> np.ndarray:
    """Range resized to width x width/2: the area average of the valid pixels (0 where fewer than
    half of a working pixel's source pixels are valid)."""
    r = np.asarray(range_map, np.float32)
    h, w = r.shape
    if (w, h) == (width, width // 2):
        return r.copy()
    valid = (r > 0).astype(np.float32)
    interp = cv2.INTER_AREA if w > width else cv2.INTER_NEAREST
    num = cv2.resize(r * valid, (width, width // 2), interpolation=interp)
    den = cv2.resize(valid, (width, width // 2), interpolation=interp)
    return np.where(den >= 0.5, num / np.maximum(den, 1e-6), 0.0).astype(np.float32)


def validate(estimator, homes, metric) -> dict[str, float]:
    """Depth MAE / RMSE / delta1 of the plugin on full-size panoramas: mean over each home's
    panoramas, then over homes (as the panofloor flow's depth metrics average)."""
    per_home, n = [], 0
    for home in homes:
        panos = captured(home)
        preds = estimator.predict([np.asarray(p.image, np.float32) for p in panos])
        scores = [metric.compute(p, np.asarray(g.depth, np.float32)).values
                  for p, g in zip(preds, panos, strict=True)]
        per_home.append({k: float(np.mean([s[k] for s in scores])) for k in ("mae", "rmse", "delta1")})
        n += len(panos)
    if not per_home:
        return {}
    out = {k: round(float(np.mean([h[k] for h in per_home])), 4) for k in ("mae", "rmse", "delta1")}
    out["homes"] = len(per_home)
    out["panoramas"] = int(n)
    return out
