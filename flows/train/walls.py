"""`doorway train walls`: train the `net` depth plugin's wall head (`pano_depth.wall_head`,
plugins/panodepth/net_walls_model.py) on the synthetic homes.

    doorway train walls --out DIR [--seed N] [--steps N] [--views-per-room K] [--depth-weights P]

Data: as `doorway train depth` (flows.train.data): every captured panorama of the suite's
`--homes` split plus `--views-per-room` renders at random free positions per room. For each,
the plugin itself computes the head's inputs, exactly as at inference: one pass of the frozen
depth network (`--depth-weights`, default the shipped net.pt) gives its features, and the
floor-boundary fit of net_layout.py gives the two geometric distances per column. The target is
the distance from the camera to its ground-truth room's outline along each working column
(`column_distances`; the wall line runs on across a door, and behind furniture). The inputs are
computed once (the network is frozen); augmentation rolls and mirrors them in longitude. Loss:
smooth L1 (beta 0.02) on log distance. Adam with a cosine learning-rate decay.

Writes DIR/walls.pt (`pano_depth.wall_head=true pano_depth.wall_weights=DIR/walls.pt`) and the
card DIR/walls.json: command, seed, data, losses, and on the `--val-homes` split the relative
per-column error of the fitted walls and of the head (median, share over 5 % and 10 %).
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import time

import numpy as np

from engine.errors import ConfigError
from flows.panofloor.exact import camera_room, column_distances
from flows.train.data import add_data_arguments
from flows.train.depth import mean_terms, optimiser_step, write_card


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="doorway train walls", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="outputs/train/walls", help="output folder")
    p.add_argument("--seed", type=int, default=0, help="seed of initialisation, views, batches")
    p.add_argument("--steps", type=int, default=5000, help="optimiser steps")
    p.add_argument("--batch", type=int, default=16, help="panoramas per step")
    p.add_argument("--lr", type=float, default=2e-3, help="initial learning rate (cosine decay)")
    p.add_argument("--depth-weights", default=None,
                   help="the depth network whose features the head reads (default: shipped net.pt)")
    add_data_arguments(p, views_per_room=6, render_width=512)
    p.add_argument("--log-every", type=int, default=250, help="log the loss every N steps")
    return p


def log(msg: str) -> None:
    print(f"[train walls] {msg}", file=sys.stderr, flush=True)


def head_example(estimator, panorama) -> tuple[np.ndarray, np.ndarray]:
    """(the head's image inputs C x h x w float16, its geometric inputs 2 x w float32) for one
    panorama, computed by the plugin as at inference."""
    image = np.asarray(panorama.image, np.float32)
    range_map, inputs = estimator.predict_with_inputs(image)
    seen = {}

    def capture(boundary, fitted):
        seen["geo"] = estimator.wall_geometry(boundary, fitted, range_map)
        return fitted

    estimator.snap(range_map, panorama, refine=capture)
    if "geo" not in seen:  # no floor seen steeply downwards: the plugin leaves it as predicted
        raise ValueError("no floor boundary")
    return inputs[0].cpu().numpy().astype(np.float16), seen["geo"]


def examples(estimator, homes, panoramas_of) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Stacked (image inputs, geometric inputs, target distances) of every panorama whose
    camera lies in a ground-truth room, and how many were left out."""
    xs, gs, ys, skipped = [], [], [], 0
    for home in homes:
        for pano in panoramas_of(home):
            room = camera_room(home.floorplan, pano.pose)
            target = None if room is None else column_distances(room, pano.pose, estimator.width)
            if target is None or not np.isfinite(target).all():
                skipped += 1
                continue
            try:
                x, g = head_example(estimator, pano)
            except ValueError:
                skipped += 1
                continue
            xs.append(x)
            gs.append(g)
            ys.append(target.astype(np.float32))
    if not xs:
        raise ConfigError("doorway train walls: no panorama with its camera inside a ground-truth room")
    return np.stack(xs), np.stack(gs), np.stack(ys), skipped


def main(argv: list[str]) -> int:
    args = parser().parse_args(argv)
    t_start = time.perf_counter()

    from engine.registry import registry
    from flows.train.data import random_panoramas, training_homes, validation_homes

    net = registry().get("pano_depth", "net").load_class()
    import torch
    import torch.nn.functional as F

    torch.set_num_threads(max(1, args.threads))
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    depth_weights = os.path.abspath(args.depth_weights) if args.depth_weights else net.default_weights()
    estimator = net(net.Config(weights=depth_weights, device="cpu", threads=args.threads,
                               wall_head=False))
    head = net.new_wall_head()

    homes = training_homes(args, log)
    renderer = registry().build("renderer", "raycast") if args.views_per_room > 0 else None
    counts = {"captured": 0, "random": 0}

    def panoramas_of(home):
        panos = list(home.data.panoramas)
        counts["captured"] += len(panos)
        if renderer is not None:
            extra = random_panoramas(home, renderer, per_room=args.views_per_room,
                                     width=args.render_width, rng=rng)
            counts["random"] += len(extra)
            panos += extra
        return panos

    x_np, g_np, y_np, skipped = examples(estimator, homes, panoramas_of)
    data_s = time.perf_counter() - t_start
    log(f"{len(homes)} homes: {counts['captured']} captured + {counts['random']} random panoramas, "
        f"{len(x_np)} used ({skipped} without a room or floor), inputs {list(x_np.shape[1:])} "
        f"({data_s:.0f} s)")

    opt = torch.optim.Adam(head.parameters(), lr=args.lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=args.steps, eta_min=args.lr * 0.02)
    history: list[dict[str, float]] = []
    t_train = time.perf_counter()
    head.train()
    width = x_np.shape[-1]
    for step in range(1, args.steps + 1):
        idx = rng.integers(0, len(x_np), args.batch)
        x, g, y = x_np[idx].astype(np.float32), g_np[idx], y_np[idx]
        shift = int(rng.integers(0, width))  # a yaw of the camera
        x, g, y = (np.roll(v, shift, axis=-1) for v in (x, g, y))
        if rng.random() < 0.5:  # a mirrored room
            x, g, y = (v[..., ::-1] for v in (x, g, y))
        x, g, y = (torch.from_numpy(np.ascontiguousarray(v)) for v in (x, g, y))
        loss = F.smooth_l1_loss(head(x, g), torch.log(y), beta=0.02)
        optimiser_step(opt, sched, loss)
        history.append({"smooth_l1_log": float(loss.detach())})
        if step % args.log_every == 0 or step == 1 or step == args.steps:
            log(f"step {step}/{args.steps}  loss {mean_terms(history[-args.log_every:])['smooth_l1_log']:.4f}"
                f"  ({time.perf_counter() - t_train:.0f} s)")
    train_s = time.perf_counter() - t_train

    os.makedirs(args.out, exist_ok=True)
    weights = os.path.join(args.out, "walls.pt")
    head.eval()
    net.save_wall_head(head, weights, estimator.width, net.file_sha256(depth_weights))
    val = {}
    val_homes = validation_homes(args, log)
    if val_homes:
        val = validate(head, estimator, val_homes, torch)
        val["split"] = args.val_homes
        log("val " + "  ".join(f"{k} {v}" for k, v in val.items()))
    card = write_card({
        "command": "doorway train walls " + shlex.join(argv),
        "seed": args.seed,
        "settings": vars(args),
        "depth_weights": {"path": os.path.relpath(depth_weights) if args.depth_weights else "shipped net.pt",
                          "sha256": net.file_sha256(depth_weights)},
        "data": {"suite": args.suite, "split": args.homes, "homes": [h.name for h in homes],
                 "captured_panoramas": counts["captured"], "random_panoramas": counts["random"],
                 "examples": int(len(x_np)), "skipped": int(skipped),
                 "working_size": [int(width), int(x_np.shape[-2])], "overrides": list(args.set),
                 "augmentation": ["horizontal roll", "horizontal flip"]},
        "loss": {"formula": "smooth L1 (beta 0.02) on log wall distance",
                 "final": mean_terms(history[-50:]), "first": mean_terms(history[:10])},
        "optimizer": {"name": "Adam", "lr": args.lr, "schedule": "cosine", "batch": args.batch},
        "steps": args.steps, "val": val,
    }, args.out, "walls.json", head, weights, torch, t_start=t_start, data_s=data_s,
        train_s=train_s, threads=args.threads)
    log(f"wrote {weights} ({card['model']['weights_bytes'] / 1e6:.2f} MB) and walls.json "
        f"in {card['wall_s']:.0f} s")
    return 0


def validate(head, estimator, homes, torch) -> dict:
    """Relative error of each working column's wall distance against the ground-truth outline,
    over the split's captured panoramas: the fitted walls (the head's input) and the head."""
    x, g, y, skipped = examples(estimator, homes, lambda home: list(home.data.panoramas))
    with torch.inference_mode():
        pred = torch.exp(head(torch.from_numpy(x.astype(np.float32)), torch.from_numpy(g))).numpy()
    out = {}
    for name, est in (("fitted", g[:, 0]), ("head", pred)):
        err = np.abs(est / y - 1.0)
        out[name] = {"median": round(float(np.median(err)), 4),
                     "over_5pct": round(float(np.mean(err > 0.05)), 4),
                     "over_10pct": round(float(np.mean(err > 0.10)), 4)}
    out["panoramas"] = int(len(x))
    out["skipped"] = int(skipped)
    return out
