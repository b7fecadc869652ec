"""Helpers the project's trainable plugins share (`net` depth, its wall head, `net` semantics):
the augmented panorama batch, one optimiser step, loss-history means and the JSON card written
next to a weights file. torch is passed in or imported by the caller (engine.models.import_torch),
never here at module import.

The training contract itself (`Trainable.train(cfg, data) -> TrainReport`, the kinds of
`TrainData`) is in engine/stages.py; `doorway train NAME` (flows/train) composes the trainer's
settings and hands it the data.
"""

from __future__ import annotations

import hashlib
import os
import time

import numpy as np


def to_uint8(image: np.ndarray) -> np.ndarray:
    """float RGB in [0, 1] as uint8 (training sets are kept small in memory)."""
    return np.clip(np.rint(image * 255.0), 0, 255).astype(np.uint8)


def panorama_batch(images: np.ndarray, targets: np.ndarray, size: int, rng: np.random.Generator):
    """(B x 3 x H x W float32 images, B x H x W float32 targets) drawn from uint8 panoramas and
    their per-pixel targets (range, class index), augmented as panoramas allow: a random
    horizontal roll (a yaw), a horizontal flip (a mirrored room) and a brightness / contrast
    jitter of the image."""
    idx = rng.choice(len(images), size=size, replace=len(images) < size)
    xs, ys = [], []
    for i in idx:
        img, target = images[i].astype(np.float32) / 255.0, targets[i]
        shift = int(rng.integers(img.shape[1]))
        img, target = np.roll(img, shift, axis=1), np.roll(target, shift, axis=1)
        if rng.random() < 0.5:
            img, target = img[:, ::-1], target[:, ::-1]
        img = np.clip(img * rng.uniform(0.8, 1.2) + rng.uniform(-0.05, 0.05), 0.0, 1.0)
        xs.append(np.ascontiguousarray(img.transpose(2, 0, 1)))
        ys.append(np.ascontiguousarray(target))
    return np.stack(xs).astype(np.float32), np.stack(ys).astype(np.float32)


def optimiser_step(opt, sched, loss) -> None:
    """One step of the optimiser and its learning-rate schedule on `loss`."""
    opt.zero_grad(set_to_none=True)
    loss.backward()
    opt.step()
    sched.step()


def mean_terms(history: list[dict[str, float]]) -> dict[str, float]:
    """Mean of each loss term over `history` (a list of per-step {term: value})."""
    if not history:
        return {}
    return {k: round(float(np.mean([h[k] for h in history])), 5) for k in history[0]}


def write_card(card: dict, out: str, name: str, model, weights: str, torch, *, t_start: float,
               data_s: float, train_s: float, threads: int) -> dict:
    """`card` completed with what every weights card holds (model size and hash, versions,
    timings) and written as OUT/NAME (JSON)."""
    import json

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
