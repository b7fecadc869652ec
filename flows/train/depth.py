"""`doorway train depth`: train the `net` panoramic depth network (pano_depth plugin) on the
synthetic homes with the seed's loss (Sec. 4.1, Eq. 1: BerHu - 0.5 SSIM + density-map term).

    doorway train depth --out DIR [--seed N] [--steps N] [--width W] [--homes SPLIT]
                        [--views-per-room K] [--time-limit MIN] ...   (--help lists them all)

Data: every home of the suite's `--homes` split (conf/suite/homes.yaml: train, 40 homes), loaded
through the panofloor flow's scene step (flows.train.data, sharing its cache), each captured
panorama with its ground-truth range, plus `--views-per-room` panoramas rendered at random free
positions inside every room with the scene's renderer. Everything is resized to the working
resolution `--width` x `--width`/2 (images by area averaging, range by a valid-weighted area
average). Batches are augmented by a random horizontal roll (a yaw), a horizontal flip (a
mirrored room) and a brightness/contrast jitter. Adam with a cosine learning-rate decay.

Writes DIR/net.pt (the plugin's weights: `pano_depth=net pano_depth.weights=DIR/net.pt`) and the
card DIR/net.json: the exact command, seed, data, steps, final loss terms, validation MAE / RMSE /
delta1 on the `--val-homes` split (full-size panoramas through the plugin itself) and wall time.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shlex
import sys
import time

import cv2
import numpy as np

from engine.errors import ConfigError
from flows.train.data import add_data_arguments


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="doorway train depth", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="outputs/train/depth", help="output folder (net.pt, net.json)")
    p.add_argument("--seed", type=int, default=0, help="seed of initialisation, views, batches")
    p.add_argument("--steps", type=int, default=1000, help="optimiser steps")
    p.add_argument("--batch", type=int, default=8, help="panoramas per step")
    p.add_argument("--lr", type=float, default=2e-3, help="initial learning rate (cosine decay)")
    p.add_argument("--width", type=int, default=128,
                   help="working width (height = width/2), a multiple of 32")
    add_data_arguments(p, views_per_room=2, render_width=0,
                       render_help="width of those renders before resizing (0: twice --width)")
    p.add_argument("--ssim-weight", type=float, default=0.5, help="weight of -SSIM (seed: 0.5)")
    p.add_argument("--density-weight", type=float, default=1.0,
                   help="weight of the density-map term (seed: 1)")
    p.add_argument("--density-size", type=int, default=64, help="density-map size of that term")
    p.add_argument("--time-limit", type=float, default=0.0,
                   help="stop training after this many minutes (0: none); the card says where")
    p.add_argument("--stop-after", type=int, default=0, metavar="N",
                   help="end after N steps while the learning-rate schedule still spans --steps "
                        "(replays a run that --time-limit cut at step N; 0: run all steps)")
    p.add_argument("--log-every", type=int, default=25, help="log the loss every N steps")
    p.add_argument("--init", default=None, metavar="WEIGHTS",
                   help="start from these weights (a net.pt) instead of a fresh network: "
                        "continue a CPU-limited run; the card records the file's SHA-256")
    return p


def check_sizes(args) -> None:
    """One ConfigError line for a working width or step/batch count the trainers cannot use."""
    if args.width < 32 or args.width % 32:
        raise ConfigError(f"--width {args.width}: must be a positive multiple of 32")
    if args.steps < 1 or args.batch < 1:
        raise ConfigError("--steps and --batch must be at least 1")


def main(argv: list[str]) -> int:
    args = parser().parse_args(argv)
    check_sizes(args)
    t_start = time.perf_counter()

    from engine.registry import registry
    from flows.train.data import random_panoramas, training_homes, validation_homes

    net = registry().get("pano_depth", "net").load_class()
    torch = _torch()
    torch.set_num_threads(max(1, args.threads))
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    overrides = list(args.set)
    # the starting network first: a bad --init file fails before minutes of data loading
    init = None
    if args.init:
        model, _ = net.load_weights(args.init)
        with open(args.init, "rb") as f:
            init = {"weights": args.init, "sha256": hashlib.sha256(f.read()).hexdigest()}
        log(f"starting from {args.init}")
    else:
        model = net.new_model()

    homes = training_homes(args, log)
    renderer = registry().build("renderer", "raycast") if args.views_per_room > 0 else None
    render_width = args.render_width or 2 * args.width
    images, ranges, n_captured, n_random = [], [], 0, 0
    for home in homes:
        for image, rng_map in zip(home.images, home.ranges):
            images.append(to_uint8(net.working_image(image, args.width)))
            ranges.append(working_range(rng_map, args.width))
            n_captured += 1
        if renderer is not None:
            for pano in random_panoramas(home, renderer, per_room=args.views_per_room,
                                         width=render_width, rng=rng):
                images.append(to_uint8(net.working_image(pano.image, args.width)))
                ranges.append(working_range(pano.depth, args.width))
                n_random += 1
    images_np, ranges_np = np.stack(images), np.stack(ranges)
    data_s = time.perf_counter() - t_start
    log(f"{len(homes)} homes: {n_captured} captured + {n_random} random panoramas at "
        f"{args.width}x{args.width // 2} ({data_s:.0f} s)")

    opt = torch.optim.Adam(model.parameters(), lr=args.lr, betas=(0.9, 0.999))
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=args.steps, eta_min=args.lr * 0.02)
    history: list[dict[str, float]] = []
    t_train = time.perf_counter()
    stopped_at = args.steps
    model.train()
    for step in range(1, args.steps + 1):
        x, y = batch(images_np, ranges_np, args.batch, rng)
        pred = model(torch.from_numpy(x))
        loss, terms = _loss(pred, torch.from_numpy(y), args)
        optimiser_step(opt, sched, loss)
        history.append(terms)
        if step % args.log_every == 0 or step == 1 or step == args.steps:
            recent = mean_terms(history[-args.log_every:])
            log(f"step {step}/{args.steps}  " + "  ".join(f"{k} {v:.4f}" for k, v in recent.items())
                + f"  ({time.perf_counter() - t_train:.0f} s)")
        if args.stop_after and step >= args.stop_after:
            stopped_at = step
            log(f"stopping after step {step} (--stop-after)")
            break
        if args.time_limit and time.perf_counter() - t_train > args.time_limit * 60:
            stopped_at = step
            log(f"time limit of {args.time_limit} min reached at step {step}")
            break
    train_s = time.perf_counter() - t_train

    os.makedirs(args.out, exist_ok=True)
    weights = os.path.join(args.out, "net.pt")
    model.eval()
    net.save_weights(model, weights, args.width)
    val = {}
    val_homes = validation_homes(args, log)
    if val_homes:
        # the network alone: the plugin's geometric post-processing is measured in the flow
        val = validate(net(net.Config(weights=weights, device="cpu", threads=args.threads,
                                      layout=False)), val_homes)
        val["split"] = args.val_homes
        log("val " + "  ".join(f"{k} {v}" for k, v in val.items()))
    card = write_card({
        "command": "doorway train depth " + shlex.join(argv),
        "seed": args.seed,
        "settings": vars(args),
        "data": {
            "suite": args.suite, "split": args.homes, "homes": [h.name for h in homes],
            "captured_panoramas": n_captured, "random_panoramas": n_random,
            "views_per_room": args.views_per_room, "render_width": render_width,
            "panorama_width": int(homes[0].images[0].shape[1]) if homes[0].images else None,
            "working_size": [args.width, args.width // 2], "overrides": overrides,
            "augmentation": ["horizontal roll", "horizontal flip", "brightness/contrast jitter"],
        },
        "loss": {"formula": "BerHu(range) - ssim_weight * SSIM(range/10 m) + density_weight * "
                            "BerHu(floor density maps)",
                 "ssim_weight": args.ssim_weight, "density_weight": args.density_weight,
                 "density_size": args.density_size,
                 "final": mean_terms(history[-50:]), "first": mean_terms(history[:10])},
        "optimizer": {"name": "Adam", "betas": [0.9, 0.999], "lr": args.lr, "schedule": "cosine",
                      "batch": args.batch},
        "steps": args.steps, "steps_done": stopped_at, "init": init,
        "val": val,
    }, args.out, "net.json", model, weights, torch, t_start=t_start, data_s=data_s,
        train_s=train_s, threads=args.threads)
    log(f"wrote {weights} ({card['model']['weights_bytes'] / 1e6:.2f} MB) and net.json "
        f"in {card['wall_s']:.0f} s")
    return 0


def write_card(card: dict, out: str, name: str, model, weights: str, torch, *, t_start: float,
               data_s: float, train_s: float, threads: int) -> dict:
    """`card` completed with what every weights card holds (model size and hash, versions,
    timings) and written as OUT/NAME."""
    with open(weights, "rb") as f:
        sha = hashlib.sha256(f.read()).hexdigest()
    card = {**card,
            "model": {"arch": model.arch, "parameters": int(sum(p.numel() for p in model.parameters())),
                      "weights_bytes": os.path.getsize(weights), "weights_sha256": sha},
            "versions": {"torch": torch.__version__, "numpy": np.__version__},
            "wall_s": round(time.perf_counter() - t_start, 1), "data_s": round(data_s, 1),
            "train_s": round(train_s, 1), "threads": threads}
    with open(os.path.join(out, name), "w") as f:
        json.dump(card, f, indent=2)
    return card


def _torch():
    from engine.registry import registry

    registry().get("pano_depth", "net").load_class()  # its own one-line error if torch is missing
    import torch

    return torch


def _loss(pred, gt, args):
    from flows.train.losses import depth_loss

    return depth_loss(pred, gt, ssim_weight=args.ssim_weight, density_weight=args.density_weight,
                      density_size=args.density_size)


def log(msg: str) -> None:
    print(f"[train depth] {msg}", file=sys.stderr, flush=True)


def to_uint8(image: np.ndarray) -> np.ndarray:
    return np.clip(np.rint(image * 255.0), 0, 255).astype(np.uint8)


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


def batch(images: np.ndarray, ranges: np.ndarray, size: int, rng: np.random.Generator):
    """(B x 3 x H x W float32 images, B x H x W ranges), augmented: roll, flip, photometric."""
    idx = rng.choice(len(images), size=size, replace=len(images) < size)
    xs, ys = [], []
    for i in idx:
        img, rng_map = images[i].astype(np.float32) / 255.0, ranges[i]
        shift = int(rng.integers(img.shape[1]))
        img, rng_map = np.roll(img, shift, axis=1), np.roll(rng_map, shift, axis=1)
        if rng.random() < 0.5:
            img, rng_map = img[:, ::-1], rng_map[:, ::-1]
        img = np.clip(img * rng.uniform(0.8, 1.2) + rng.uniform(-0.05, 0.05), 0.0, 1.0)
        xs.append(np.ascontiguousarray(img.transpose(2, 0, 1)))
        ys.append(np.ascontiguousarray(rng_map))
    return np.stack(xs).astype(np.float32), np.stack(ys).astype(np.float32)


def optimiser_step(opt, sched, loss) -> None:
    """One step of the trainers' optimiser and learning-rate schedule on `loss`."""
    opt.zero_grad(set_to_none=True)
    loss.backward()
    opt.step()
    sched.step()


def mean_terms(history: list[dict[str, float]]) -> dict[str, float]:
    if not history:
        return {}
    return {k: round(float(np.mean([h[k] for h in history])), 5) for k in history[0]}


def validate(estimator, homes) -> dict[str, float]:
    """Depth MAE / RMSE / delta1 of the plugin on full-size panoramas: mean over each home's
    panoramas, then over homes (as the panofloor flow's depth metrics average)."""
    from engine.registry import registry

    metric = registry().build("metric", "depth")
    per_home = []
    for home in homes:
        preds = estimator.predict(home.images)
        scores = [metric.compute(p, g).values for p, g in zip(preds, home.ranges)]
        per_home.append({k: float(np.mean([s[k] for s in scores])) for k in ("mae", "rmse", "delta1")})
    if not per_home:
        return {}
    out = {k: round(float(np.mean([h[k] for h in per_home])), 4) for k in ("mae", "rmse", "delta1")}
    out["homes"] = len(per_home)
    out["panoramas"] = int(sum(len(h.images) for h in homes))
    return out
