"""A tiny flow for engine tests: sample views -> inpaint each (plugin slot) -> score in the mask.
Importable as `toyflow` with this folder on PYTHONPATH; its preset is conf/flow/toy.yaml."""

from __future__ import annotations

import numpy as np

from engine.artifacts import Frame, InpaintRequest, Metrics
from engine.dag import Flow, StepContext
from engine.errors import InputError
from engine.stages import Inpainter
from engine.testing import samples


def make_views(params: dict) -> list[Frame]:
    if params["views"] < 1:
        raise InputError("toy.views must be >= 1")
    return [samples.frame(params["width"], params["height"], seed=i) for i in range(params["views"])]


def inpaint_view(view: Frame, inpainter: Inpainter, params: dict, ctx: StepContext) -> Frame:
    if params.get("fail_on") == ctx.index:
        raise InputError(f"view {ctx.index} is configured to fail")
    req = InpaintRequest(view=view, prompt="wall", candidates=1, seed=int(ctx.rng().integers(1 << 30)))
    return inpainter.inpaint(req)[0]


def score(views: list[Frame], filled: list[Frame], params: dict) -> Metrics:
    errs = [float(np.abs(f.image[v.mask] - v.image[v.mask]).mean()) for v, f in zip(views, filled, strict=True)]
    return Metrics({"mask_mae": float(np.mean(errs)) * params["gain"], "views": float(len(errs))})


def record_views(recorder, topic: str, frames: list[Frame]) -> None:
    for i, f in enumerate(frames):
        recorder.log_frame(f"{topic}/{i}", f, name=f"view{i}")


def build(cfg) -> Flow:
    flow = Flow("toy", cfg)
    views = flow.step("views", make_views, record=record_views,
                      params={k: cfg.toy[k] for k in ("views", "width", "height")})
    filled = flow.map("inpaint", inpaint_view, over=views, item="view",
                      plugins={"inpainter": "inpainter"}, params={"fail_on": cfg.toy.fail_on},
                      record=record_views)  # only what it uses: a gain sweep must not re-run it
    flow.step("score", score, inputs={"views": views, "filled": filled},
              params={"gain": cfg.toy.gain}, metrics=True)
    return flow
