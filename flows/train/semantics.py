"""`doorway train semantics`: train the `net` panorama labeller (pano_semantics plugin: door /
window / other per pixel) on the synthetic homes' rendered labels.

    doorway train semantics --out DIR [--seed N] [--steps N] [--width W] [--views-per-room K] ...

Data: as `doorway train depth` (flows.train.data): every captured panorama of the suite's
`--homes` split plus `--views-per-room` renders at random free positions per room, with their
ground-truth semantic labels (the renderer's per-face labels: a door's jambs, lintel and
threshold are `door`, a window's pane and reveals `window`). Images are resized by area
averaging to `--width` x `--width`/2, labels by nearest neighbour. The same augmentation (roll,
flip, brightness/contrast). Loss: cross-entropy with class weights `--class-weights` (doors and
windows cover 0.6 % and 2.2 % of the training pixels). Adam with a cosine learning-rate decay.

Writes DIR/semantics.pt (`pano_semantics=net pano_semantics.weights=DIR/semantics.pt`) and the
card DIR/semantics.json: command, seed, data, losses, validation IoU per class on the
`--val-homes` split (full-size panoramas through the plugin) and wall time.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import time

import cv2
import numpy as np

from engine.errors import ConfigError
from flows.train.data import add_data_arguments
from flows.train.depth import batch, check_sizes, mean_terms, optimiser_step, to_uint8, write_card


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="doorway train semantics", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="outputs/train/semantics", help="output folder")
    p.add_argument("--seed", type=int, default=0, help="seed of initialisation, views, batches")
    p.add_argument("--steps", type=int, default=2000, help="optimiser steps")
    p.add_argument("--batch", type=int, default=8, help="panoramas per step")
    p.add_argument("--lr", type=float, default=2e-3, help="initial learning rate (cosine decay)")
    p.add_argument("--width", type=int, default=128,
                   help="working width (height = width/2), a multiple of 32")
    p.add_argument("--class-weights", type=float, nargs=3, default=[1.0, 3.0, 3.0],
                   metavar=("OTHER", "DOOR", "WINDOW"), help="cross-entropy class weights")
    add_data_arguments(p, views_per_room=2, render_width=512)
    p.add_argument("--log-every", type=int, default=50, help="log the loss every N steps")
    return p


def log(msg: str) -> None:
    print(f"[train semantics] {msg}", file=sys.stderr, flush=True)


def class_labels(semantic: np.ndarray, width: int, classes) -> np.ndarray:
    """SEM codes -> indices into the labeller's `classes` (its `class_names()`) at the working
    size."""
    from engine.artifacts import SEM

    sem = np.asarray(semantic)
    out = np.zeros(sem.shape, np.uint8)
    for i, name in enumerate(classes):
        if name in SEM:
            out[sem == SEM[name]] = i
    return cv2.resize(out, (width, width // 2), interpolation=cv2.INTER_NEAREST)


def main(argv: list[str]) -> int:
    args = parser().parse_args(argv)
    check_sizes(args)
    t_start = time.perf_counter()

    from engine.registry import registry
    from flows.train.data import random_panoramas, training_homes, validation_homes

    net = registry().get("pano_semantics", "net").load_class()
    import torch

    torch.set_num_threads(max(1, args.threads))
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    model = net.new_model()

    homes = training_homes(args, log)
    renderer = registry().build("renderer", "raycast") if args.views_per_room > 0 else None
    images, labels, n_captured, n_random = [], [], 0, 0

    def add(pano) -> None:
        if pano.semantic is None:
            raise ConfigError(f"{pano.name}: no ground-truth labels to train on")
        images.append(to_uint8(net.working_image(pano.image, args.width)))
        labels.append(class_labels(pano.semantic, args.width, net.class_names()))

    for home in homes:
        for pano in home.data.panoramas:
            add(pano)
            n_captured += 1
        if renderer is not None:
            for pano in random_panoramas(home, renderer, per_room=args.views_per_room,
                                         width=args.render_width, rng=rng):
                add(pano)
                n_random += 1
    images_np, labels_np = np.stack(images), np.stack(labels)
    shares = np.bincount(labels_np.ravel(), minlength=3) / labels_np.size
    data_s = time.perf_counter() - t_start
    log(f"{len(homes)} homes: {n_captured} captured + {n_random} random panoramas at "
        f"{args.width}x{args.width // 2}, class shares {np.round(shares, 4).tolist()} ({data_s:.0f} s)")

    weights_t = torch.tensor(args.class_weights, dtype=torch.float32)
    opt = torch.optim.Adam(model.parameters(), lr=args.lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=args.steps, eta_min=args.lr * 0.02)
    history: list[dict[str, float]] = []
    t_train = time.perf_counter()
    model.train()
    for step in range(1, args.steps + 1):
        x, y = batch(images_np, labels_np, args.batch, rng)
        logits = model(torch.from_numpy(x))
        loss = torch.nn.functional.cross_entropy(logits, torch.from_numpy(y).long(), weight=weights_t)
        optimiser_step(opt, sched, loss)
        history.append({"ce": float(loss.detach())})
        if step % args.log_every == 0 or step == 1 or step == args.steps:
            log(f"step {step}/{args.steps}  ce {mean_terms(history[-args.log_every:])['ce']:.4f}"
                f"  ({time.perf_counter() - t_train:.0f} s)")
    train_s = time.perf_counter() - t_train

    os.makedirs(args.out, exist_ok=True)
    weights = os.path.join(args.out, "semantics.pt")
    model.eval()
    net.save_weights(model, weights, args.width)
    val = {}
    val_homes = validation_homes(args, log)
    if val_homes:
        val = validate(net(net.Config(weights=weights, device="cpu", threads=args.threads)), val_homes)
        val["split"] = args.val_homes
        log("val " + "  ".join(f"{k} {v}" for k, v in val.items()))
    card = write_card({
        "command": "doorway train semantics " + shlex.join(argv),
        "seed": args.seed,
        "settings": vars(args),
        "data": {"suite": args.suite, "split": args.homes, "homes": [h.name for h in homes],
                 "captured_panoramas": n_captured, "random_panoramas": n_random,
                 "working_size": [args.width, args.width // 2], "overrides": list(args.set),
                 "class_shares": np.round(shares, 5).tolist(),
                 "augmentation": ["horizontal roll", "horizontal flip", "brightness/contrast jitter"]},
        "loss": {"formula": "weighted cross-entropy", "class_weights": args.class_weights,
                 "final": mean_terms(history[-50:]), "first": mean_terms(history[:10])},
        "optimizer": {"name": "Adam", "lr": args.lr, "schedule": "cosine", "batch": args.batch},
        "steps": args.steps, "val": val,
    }, args.out, "semantics.json", model, weights, torch, t_start=t_start, data_s=data_s,
        train_s=train_s, threads=args.threads)
    log(f"wrote {weights} ({card['model']['weights_bytes'] / 1e6:.2f} MB) and semantics.json "
        f"in {card['wall_s']:.0f} s")
    return 0


def validate(labeller, homes) -> dict:
    """Intersection over union of the door and window labels on full-size panoramas, over all
    pixels of the split (a class absent from a panorama still counts its false positives)."""
    from engine.artifacts import SEM

    inter = {"door": 0, "window": 0}
    union = {"door": 0, "window": 0}
    n = 0
    for home in homes:
        for pano in home.data.panoramas:
            pred = labeller.labels(pano)
            for name in inter:
                g, p = pano.semantic == SEM[name], pred == SEM[name]
                inter[name] += int((g & p).sum())
                union[name] += int((g | p).sum())
            n += 1
    out = {f"{k}_iou": round(inter[k] / union[k], 4) if union[k] else None for k in inter}
    out["panoramas"] = n
    return out
