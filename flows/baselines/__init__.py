"""The `baselines` flow: pose-estimation methods compared on the same inputs.

    scene_a, scene_b -> ... -> regions          (the transition flow's steps: shared cache)
    -> video[LEFT, RIGHT]                        (ONE generated video per region)
    -> method[LEFT, RIGHT]                       (baselines.method: anchoring | forward_only |
                                                   any name under `estimators`)
    -> evaluate[LEFT, RIGHT] -> summary

`baselines.method` picks the method: `anchoring` (Progressive Anchoring, the transition flow's
loop), `forward_only` (the same loop with `anchoring_policy=forward_only`), or the name of a
`pose_estimator` slot under `estimators` (colmap, sift_chain, prescribed; a third-party plugin
joins with `/pose_estimator@estimators.NAME: NAME` in the defaults). `baselines.pair` (a suite pair
name or index) selects a pair of the built-in 12-pair suite, as the transition suite runner does,
so the experiment configs can sweep over it."""

from __future__ import annotations

from engine.dag import Flow
from engine.errors import ConfigError
from engine.settings import as_settings
from flows.baselines.settings import BaselinesSettings
from flows.transition.settings import AnchoringSettings

ANCHORING_METHODS = ("anchoring", "forward_only")


def apply_pair(cfg) -> None:
    """Put a suite pair's scenes and structure into the config (in place), as
    flows.transition.suite.overrides_for does on the command line."""
    from omegaconf import OmegaConf, open_dict

    from flows.transition.suite import STRUCTURES, load_pairs

    pair = as_settings(cfg.baselines, BaselinesSettings).pair
    if pair is None or pair == "":
        return
    pairs = load_pairs()
    names = [p["name"] for p in pairs]
    if isinstance(pair, int) or str(pair).isdigit():
        index = int(pair)
        if not 0 <= index < len(pairs):
            raise ConfigError(f"baselines.pair={pair}: the suite has pairs 0..{len(pairs) - 1}")
    elif pair in names:
        index = names.index(pair)
    else:
        raise ConfigError(f"baselines.pair={pair!r} is not a suite pair; use an index or one of "
                          f"{', '.join(names)}")
    with open_dict(cfg):
        for side in ("a", "b"):
            for k, v in pairs[index][side].items():
                OmegaConf.update(cfg, f"scene_{side}.{k}", v, merge=False)
        cfg.structure = _structure(STRUCTURES[index % len(STRUCTURES)])  # as `structure=NAME`


ABLATIONS = {"none": {}, "no_iterative": {"iterative": False}, "no_blending": {"blending": False}}


def apply_ablation(cfg) -> None:
    """`baselines.ablation` switches one part of Progressive Anchoring off (seed Table 2)."""
    from omegaconf import open_dict

    name = as_settings(cfg.baselines, BaselinesSettings).ablation or "none"
    if name not in ABLATIONS:
        raise ConfigError(f"baselines.ablation={name!r}: use one of {', '.join(ABLATIONS)}")
    with open_dict(cfg):
        for key, value in ABLATIONS[name].items():
            cfg.anchoring[key] = value


def use_policy(cfg, name: str) -> None:
    """Fill the `anchoring_policy` slot with plugin `name` at its defaults (in place)."""
    from omegaconf import OmegaConf, open_dict

    from engine.registry import config_node, registry

    with open_dict(cfg):
        cfg.anchoring_policy = OmegaConf.structured(config_node(registry().get("anchoring_policy", name)))


def _structure(name: str):
    import os

    from omegaconf import OmegaConf

    path = os.path.join(os.path.dirname(__file__), "..", "..", "conf", "structure", f"{name}.yaml")
    return OmegaConf.load(path)


def build(cfg) -> Flow:
    from omegaconf import OmegaConf

    from flows.baselines.evaluation import evaluate_method, summarize_methods
    from flows.baselines.methods import run_anchoring, run_estimator
    from flows.transition import build_upstream
    from flows.transition.first_video import generate_video

    apply_pair(cfg)
    apply_ablation(cfg)
    B = as_settings(cfg.baselines, BaselinesSettings)
    method = B.method
    flow = Flow("baselines", cfg)
    upd, bsel, tasks = build_upstream(flow, cfg)
    videos = flow.map("video", generate_video, over=tasks, item="task", inputs={"composite": upd},
                      plugins={"video": "video"}, params=cfg.anchoring)
    common = {"method": method, "timeout_s": B.timeout_s, "end_gap_for": list(B.end_gap_for)}
    if method in ANCHORING_METHODS:
        if method == "forward_only":
            use_policy(cfg, "forward_only")
        params = {**OmegaConf.to_container(cfg.anchoring, resolve=True), **common}
        results = flow.map("method", run_anchoring, over=videos, item="video",
                           inputs={"composite": upd},
                           plugins={"generator": "video", "localizer": "localizer", "depth": "depth",
                                    "renderer": "renderer", "policy": "anchoring_policy"},
                           params=params)
    else:
        estimators = cfg.get("estimators") or {}
        if method not in estimators:
            raise ConfigError(f"baselines.method={method!r}: use anchoring, forward_only or one of the "
                              f"pose_estimator slots under `estimators` ({', '.join(estimators) or 'none'}); "
                              f"add `/pose_estimator@estimators.{method}: {method}` to the defaults")
        params = {**common, "heldout_every": as_settings(cfg.anchoring, AnchoringSettings).heldout_every}
        results = flow.map("method", run_estimator, over=videos, item="video",
                           inputs={"composite": upd},
                           plugins={"estimator": f"estimators.{method}", "depth": "depth",
                                    "renderer": "renderer"}, params=params)
    evals = flow.map("evaluate", evaluate_method, over=results, item="result",
                     inputs={"composite": upd, "base": bsel, "videos": videos},
                     plugins={"reconstructor": "reconstructor", "renderer": "renderer",
                              "psnr": "metrics.psnr", "ssim": "metrics.ssim", "lpips": "metrics.lpips",
                              "pose": "metrics.pose", "end_gap": "metrics.end_gap",
                              "epipolar": "metrics.epipolar"},
                     params=cfg.evaluation, metrics=True)
    flow.step("summary", summarize_methods, inputs={"results": results, "regions": evals}, metrics=True)
    return flow
