"""`doorway train semantics`: the `net` panorama labeller (door / window / other per pixel) on the
homes' rendered labels. Settings: train_settings.SemanticsTrainConfig; data:
engine.stages.HomesTrainData (the training flow's homes, flows/train/data.py).

Data: every captured panorama of the training homes plus `views_per_room` renders at random free
positions per room, with their ground-truth semantic labels (the renderer's per-face labels: a
door's jambs, lintel and threshold are `door`, a window's pane and reveals `window`). Images are
resized by area averaging to `width` x `width`/2, labels by nearest neighbour. Augmentation: a
random roll, a flip, brightness/contrast (engine.training.panorama_batch). Loss: cross-entropy with
`class_weights`. Adam with a cosine learning-rate decay.

Writes OUT/semantics.pt (`pano_semantics=net pano_semantics.weights=OUT/semantics.pt`) and the
card OUT/semantics.json: command, seed, data, losses, validation IoU per class on the validation
homes (full-size panoramas through the plugin) and wall time.
"""

from __future__ import annotations

import dataclasses
import os
import time

import cv2
import numpy as np

from engine.artifacts import SEM
from engine.errors import ConfigError
from engine.models import import_torch
from engine.panorama_input import working_image
from engine.stages import HomesTrainData, TrainReport
from engine.training import mean_terms, optimiser_step, panorama_batch, to_uint8, write_card
from plugins.panosemantics.train_settings import SemanticsTrainConfig

PLUGIN = "pano_semantics 'net'"


def class_labels(semantic: np.ndarray, width: int, classes) -> np.ndarray:
    """SEM codes -> indices into the labeller's `classes` (its `class_names()`) at the working
    size."""
    sem = np.asarray(semantic)
    out = np.zeros(sem.shape, np.uint8)
    for i, name in enumerate(classes):
        if name in SEM:
            out[sem == SEM[name]] = i
    return cv2.resize(out, (width, width // 2), interpolation=cv2.INTER_NEAREST)


def train(cfg: SemanticsTrainConfig, data: HomesTrainData) -> TrainReport:
    """Train, write OUT/semantics.pt and OUT/semantics.json (`cfg.out`, set by the flow),
    validate."""
    from plugins.panosemantics.net import NetSemantics, class_names, new_model, save_weights

    t_start = time.perf_counter()
    log, out = data.log, cfg.out
    torch = import_torch(PLUGIN)
    torch.set_num_threads(max(1, cfg.threads))
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    model = new_model()

    homes = data.homes("train")
    images, labels, n_captured, n_random = [], [], 0, 0

    def add(pano) -> None:
        if pano.semantic is None:
            raise ConfigError(f"{pano.name}: no ground-truth labels to train on")
        images.append(to_uint8(working_image(pano.image, cfg.width)))
        labels.append(class_labels(pano.semantic, cfg.width, class_names()))

    for home in homes:
        for pano in home.panoramas:
            add(pano)
            n_captured += 1
        for pano in data.random_panoramas(home, cfg.views_per_room, cfg.render_width, rng):
            add(pano)
            n_random += 1
    images_np, labels_np = np.stack(images), np.stack(labels)
    shares = np.bincount(labels_np.ravel(), minlength=3) / labels_np.size
    data_s = time.perf_counter() - t_start
    log(f"{len(homes)} homes: {n_captured} captured + {n_random} random panoramas at "
        f"{cfg.width}x{cfg.width // 2}, class shares {np.round(shares, 4).tolist()} ({data_s:.0f} s)")

    weights_t = torch.tensor(list(cfg.class_weights), dtype=torch.float32)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=cfg.steps, eta_min=cfg.lr * 0.02)
    history: list[dict[str, float]] = []
    t_train = time.perf_counter()
    model.train()
    for step in range(1, cfg.steps + 1):
        x, y = panorama_batch(images_np, labels_np, cfg.batch, rng)
        logits = model(torch.from_numpy(x))
        loss = torch.nn.functional.cross_entropy(logits, torch.from_numpy(y).long(), weight=weights_t)
        optimiser_step(opt, sched, loss)
        history.append({"ce": float(loss.detach())})
        if step % cfg.log_every == 0 or step == 1 or step == cfg.steps:
            log(f"step {step}/{cfg.steps}  ce {mean_terms(history[-cfg.log_every:])['ce']:.4f}"
                f"  ({time.perf_counter() - t_train:.0f} s)")
    train_s = time.perf_counter() - t_train

    os.makedirs(out, exist_ok=True)
    weights = os.path.join(out, "semantics.pt")
    model.eval()
    save_weights(model, weights, cfg.width)
    val = {}
    val_homes = data.homes("val")
    if val_homes:
        labeller = NetSemantics(NetSemantics.Config(weights=weights, device="cpu", threads=cfg.threads))
        val = validate(labeller, val_homes)
        val["split"] = data.describe().get("val_split")
        log("val " + "  ".join(f"{k} {v}" for k, v in val.items()))
    card = write_card({
        "command": data.command,
        "seed": cfg.seed,
        "settings": {**dataclasses.asdict(cfg), **data.settings()},
        "data": {**data.describe(), "homes": [data.home_name(h) for h in homes],
                 "captured_panoramas": n_captured, "random_panoramas": n_random,
                 "working_size": [cfg.width, cfg.width // 2],
                 "class_shares": np.round(shares, 5).tolist(),
                 "augmentation": ["horizontal roll", "horizontal flip", "brightness/contrast jitter"]},
        "loss": {"formula": "weighted cross-entropy", "class_weights": list(cfg.class_weights),
                 "final": mean_terms(history[-50:]), "first": mean_terms(history[:10])},
        "optimizer": {"name": "Adam", "lr": cfg.lr, "schedule": "cosine", "batch": cfg.batch},
        "steps": cfg.steps, "val": val,
    }, out, "semantics.json", model, weights, torch, t_start=t_start, data_s=data_s,
        train_s=train_s, threads=cfg.threads)
    log(f"wrote {weights} ({card['model']['weights_bytes'] / 1e6:.2f} MB) and semantics.json "
        f"in {card['wall_s']:.0f} s")
    return TrainReport({"weights": weights, "card": os.path.join(out, "semantics.json")},
                       {k: v for k, v in val.items() if isinstance(v, float)})


def validate(labeller, homes) -> dict:
    """Intersection over union of the door and window labels on full-size panoramas, over all
    pixels of the homes (a class absent from a panorama still counts its false positives)."""
    inter = {"door": 0, "window": 0}
    union = {"door": 0, "window": 0}
    n = 0
    for home in homes:
        for pano in home.panoramas:
            pred = labeller.labels(pano)
            for name in inter:
                g, p = pano.semantic == SEM[name], pred == SEM[name]
                inter[name] += int((g & p).sum())
                union[name] += int((g | p).sum())
            n += 1
    out = {f"{k}_iou": round(inter[k] / union[k], 4) if union[k] else None for k in inter}
    out["panoramas"] = n
    return out
