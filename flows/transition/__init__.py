"""The `transition` flow (TranSpace, seed 000): connect two indoor scenes with a synthesized
transition region. The step list reads like the method:

    scene_a, scene_b -> capture_a, capture_b -> compose -> base_view -> base_render -> base_select -> base_update
    -> side_views -> side_render[4] -> side_select[4] -> regions -> video[LEFT, RIGHT]
    -> anchoring[LEFT, RIGHT] -> evaluate[LEFT, RIGHT] -> summary;  anchoring -> reconstruct
    -> export  (video: the first generated video, which the evaluation scores too)

Every stage is a plugin slot in the config (renderer, scene_a, scene_b, capture_a, capture_b,
inpainter, depth, video,
localizer, reconstructor, metrics.*); the flow's own settings are the top-level sections
structure, layout, keyframes, selection, base, anchoring, evaluation and export
(conf/flow/transition.yaml)."""

from __future__ import annotations

from engine.dag import Flow


def build_upstream(flow: Flow, cfg):
    """The steps every consumer of the regions shares (scenes -> keyframes -> regions), with the
    transition flow's names and params, so other flows (baselines) reuse their cached outputs.
    Returns the handles (updated composite, BASE selection, region tasks)."""
    from omegaconf import OmegaConf

    from flows.transition.anchoring import pair_keyframes
    from flows.transition.base import update_with_base
    from flows.transition.capture import build_capture, record_capture
    from flows.transition.composition import compose_scene, load_scene, record_composite
    from flows.transition.keyframes import plan_base_view, plan_side_views, render_view
    from flows.transition.selection import record_selection, select_keyframe

    a = flow.step("scene_a", load_scene, plugins={"source": "scene_a"})
    b = flow.step("scene_b", load_scene, plugins={"source": "scene_b"})
    # captures (RGB-D, COLMAP MVS, meshes) become aligned mesh scenes; generated ones pass as is
    ca = flow.step("capture_a", build_capture, inputs={"data": a}, plugins={"builder": "capture_a"},
                   record=record_capture)
    cb = flow.step("capture_b", build_capture, inputs={"data": b}, plugins={"builder": "capture_b"},
                   record=record_capture)
    comp = flow.step("compose", compose_scene, inputs={"scene_a": ca, "scene_b": cb},
                     params=OmegaConf.create({"structure": cfg.structure, "layout": cfg.layout}),
                     record=record_composite)
    bview = flow.step("base_view", plan_base_view, inputs={"composite": comp}, params=cfg.keyframes)
    bframe = flow.step("base_render", render_view, inputs={"view": bview, "composite": comp},
                       plugins={"renderer": "renderer"})
    sel_plugins = {"inpainter": "inpainter", "depth": "depth"}
    bsel = flow.step("base_select", select_keyframe, inputs={"view": bframe, "composite": comp},
                     plugins=sel_plugins, params=cfg.selection, record=record_selection)
    upd = flow.step("base_update", update_with_base, inputs={"composite": comp, "base": bsel},
                    params=cfg.base)
    sviews = flow.step("side_views", plan_side_views, inputs={"composite": upd},
                       plugins={"renderer": "renderer"}, params=cfg.keyframes)
    sframes = flow.map("side_render", render_view, over=sviews, item="view",
                       inputs={"composite": upd}, plugins={"renderer": "renderer"})
    ssel = flow.map("side_select", select_keyframe, over=sframes, item="view",
                    inputs={"composite": upd}, plugins=sel_plugins, params=cfg.selection,
                    record=record_selection)
    tasks = flow.step("regions", pair_keyframes, inputs={"selected": ssel, "views": sviews,
                                                          "composite": upd}, params=cfg.keyframes)
    return upd, bsel, tasks


def build(cfg) -> Flow:
    from flows.transition.anchoring import anchor_region, record_anchoring
    from flows.transition.evaluation import evaluate_region, summarize
    from flows.transition.export import export
    from flows.transition.first_video import generate_video
    from flows.transition.reconstruction import reconstruct

    flow = Flow("transition", cfg)
    upd, bsel, tasks = build_upstream(flow, cfg)
    # the first video as its own step (the baselines flow's too: shared cache): the loop starts
    # from it, and Inliers / Reproj score its frames as generated, the same for every method
    videos = flow.map("video", generate_video, over=tasks, item="task", inputs={"composite": upd},
                      plugins={"video": "video"}, params=cfg.anchoring)
    anch = flow.map("anchoring", anchor_region, over=tasks, item="task",
                    inputs={"composite": upd, "videos": videos},
                    plugins={"video": "video", "localizer": "localizer", "depth": "depth",
                             "renderer": "renderer", "policy": "anchoring_policy"},
                    params=cfg.anchoring, record=record_anchoring)
    evals = flow.map("evaluate", evaluate_region, over=anch, item="result",
                     inputs={"composite": upd, "base": bsel, "videos": videos},
                     plugins={"reconstructor": "reconstructor", "renderer": "renderer",
                              "psnr": "metrics.psnr", "ssim": "metrics.ssim",
                              "lpips": "metrics.lpips", "epipolar": "metrics.epipolar"},
                     params=cfg.evaluation, metrics=True)
    flow.step("summary", summarize, inputs={"results": anch, "regions": evals}, metrics=True)
    recon = flow.step("reconstruct", reconstruct, inputs={"results": anch, "base": bsel},
                      plugins={"reconstructor": "reconstructor"})
    flow.step("export", export, inputs={"composite": upd, "recon": recon, "results": anch},
              plugins={"renderer": "renderer"}, params=cfg.export, cache=False)
    return flow
