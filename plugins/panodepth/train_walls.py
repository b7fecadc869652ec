"""`doorway train walls`: the `net` plugin's wall head (`pano_depth.wall_head`, net_walls_model.py).
Settings: train_settings.WallsTrainConfig; data: engine.stages.HomesTrainData.

Data: every captured panorama of the training homes plus `views_per_room` renders at random free
positions per room. For each, the plugin itself computes the head's inputs, exactly as at
inference: one pass of the frozen depth network (`depth_weights`, default the shipped net.pt)
gives its features, and the floor-boundary fit of net_layout.py gives the two geometric
distances per column. The target is the distance from the camera to its ground-truth room's
outline along each working column (`HomesTrainData.room_distances`; the wall line runs on
across a door, and behind furniture). The inputs are computed once (the network is frozen);
augmentation rolls and mirrors them in longitude. Loss: smooth L1 (beta 0.02) on log distance.
Adam with a cosine learning-rate decay.

Writes OUT/walls.pt (`pano_depth.wall_head=true pano_depth.wall_weights=OUT/walls.pt`) and the
card OUT/walls.json: command, seed, data, losses, and on the validation homes the relative
per-column error of the fitted walls and of the head (median, share over 5 % and 10 %).
"""

from __future__ import annotations

import dataclasses
import os
import time

import numpy as np

from engine.errors import ConfigError
from engine.models import file_sha256, import_torch
from engine.stages import HomesTrainData, TrainReport
from engine.training import mean_terms, optimiser_step, write_card
from plugins.panodepth.train_settings import WallsTrainConfig

PLUGIN = "pano_depth 'net'"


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


def examples(estimator, data: HomesTrainData, homes,
             panoramas_of) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Stacked (image inputs, geometric inputs, target distances) of every panorama whose
    camera lies in a ground-truth room, and how many were left out."""
    xs, gs, ys, skipped = [], [], [], 0
    for home in homes:
        for pano in panoramas_of(home):
            target = data.room_distances(home, pano.pose, estimator.width)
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


def train(cfg: WallsTrainConfig, data: HomesTrainData) -> TrainReport:
    """Train, write OUT/walls.pt and OUT/walls.json (`cfg.out`, set by the flow), validate."""
    from plugins.panodepth.net import NetPanoramaDepth, default_weights, new_wall_head, save_wall_head

    t_start = time.perf_counter()
    log, out = data.log, cfg.out
    torch = import_torch(PLUGIN)
    import torch.nn.functional as F

    torch.set_num_threads(max(1, cfg.threads))
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    depth_weights = os.path.abspath(cfg.depth_weights) if cfg.depth_weights else default_weights()
    estimator = NetPanoramaDepth(NetPanoramaDepth.Config(weights=depth_weights, device="cpu",
                                                         threads=cfg.threads, wall_head=False))
    head = new_wall_head()

    homes = data.homes("train")
    counts = {"captured": 0, "random": 0}

    def panoramas_of(home):
        panos = list(home.panoramas)
        counts["captured"] += len(panos)
        extra = data.random_panoramas(home, cfg.views_per_room, cfg.render_width, rng)
        counts["random"] += len(extra)
        return panos + extra

    x_np, g_np, y_np, skipped = examples(estimator, data, homes, panoramas_of)
    data_s = time.perf_counter() - t_start
    log(f"{len(homes)} homes: {counts['captured']} captured + {counts['random']} random panoramas, "
        f"{len(x_np)} used ({skipped} without a room or floor), inputs {list(x_np.shape[1:])} "
        f"({data_s:.0f} s)")

    opt = torch.optim.Adam(head.parameters(), lr=cfg.lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=cfg.steps, eta_min=cfg.lr * 0.02)
    history: list[dict[str, float]] = []
    t_train = time.perf_counter()
    head.train()
    width = x_np.shape[-1]
    for step in range(1, cfg.steps + 1):
        idx = rng.integers(0, len(x_np), cfg.batch)
        x, g, y = x_np[idx].astype(np.float32), g_np[idx], y_np[idx]
        shift = int(rng.integers(0, width))  # a yaw of the camera
        x, g, y = (np.roll(v, shift, axis=-1) for v in (x, g, y))
        if rng.random() < 0.5:  # a mirrored room
            x, g, y = (v[..., ::-1] for v in (x, g, y))
        x, g, y = (torch.from_numpy(np.ascontiguousarray(v)) for v in (x, g, y))
        loss = F.smooth_l1_loss(head(x, g), torch.log(y), beta=0.02)
        optimiser_step(opt, sched, loss)
        history.append({"smooth_l1_log": float(loss.detach())})
        if step % cfg.log_every == 0 or step == 1 or step == cfg.steps:
            log(f"step {step}/{cfg.steps}  loss {mean_terms(history[-cfg.log_every:])['smooth_l1_log']:.4f}"
                f"  ({time.perf_counter() - t_train:.0f} s)")
    train_s = time.perf_counter() - t_train

    os.makedirs(out, exist_ok=True)
    weights = os.path.join(out, "walls.pt")
    head.eval()
    save_wall_head(head, weights, estimator.width, file_sha256(depth_weights))
    val = {}
    val_homes = data.homes("val")
    if val_homes:
        val = validate(head, estimator, data, val_homes, torch)
        val["split"] = data.describe().get("val_split")
        log("val " + "  ".join(f"{k} {v}" for k, v in val.items()))
    card = write_card({
        "command": data.command,
        "seed": cfg.seed,
        "settings": {**dataclasses.asdict(cfg), **data.settings()},
        "depth_weights": {"path": os.path.relpath(depth_weights) if cfg.depth_weights else "shipped net.pt",
                          "sha256": file_sha256(depth_weights)},
        "data": {**data.describe(), "homes": [data.home_name(h) for h in homes],
                 "captured_panoramas": counts["captured"], "random_panoramas": counts["random"],
                 "examples": int(len(x_np)), "skipped": int(skipped),
                 "working_size": [int(width), int(x_np.shape[-2])],
                 "augmentation": ["horizontal roll", "horizontal flip"]},
        "loss": {"formula": "smooth L1 (beta 0.02) on log wall distance",
                 "final": mean_terms(history[-50:]), "first": mean_terms(history[:10])},
        "optimizer": {"name": "Adam", "lr": cfg.lr, "schedule": "cosine", "batch": cfg.batch},
        "steps": cfg.steps, "val": val,
    }, out, "walls.json", head, weights, torch, t_start=t_start, data_s=data_s,
        train_s=train_s, threads=cfg.threads)
    log(f"wrote {weights} ({card['model']['weights_bytes'] / 1e6:.2f} MB) and walls.json "
        f"in {card['wall_s']:.0f} s")
    metrics = {f"{k}_{m}": v for k, d in val.items() if isinstance(d, dict) for m, v in d.items()}
    return TrainReport({"weights": weights, "card": os.path.join(out, "walls.json")}, metrics)


def validate(head, estimator, data: HomesTrainData, homes, torch) -> dict:
    """Relative error of each working column's wall distance against the ground-truth outline,
    over the homes' captured panoramas: the fitted walls (the head's input) and the head."""
    x, g, y, skipped = examples(estimator, data, homes, lambda home: list(home.panoramas))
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
