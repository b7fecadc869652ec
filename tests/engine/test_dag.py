import numpy as np
import pytest
from omegaconf import OmegaConf

import toyplugins
from engine.artifacts import Frame, Metrics, Panorama
from engine.dag import Flow, compatible, compute_keys
from engine.errors import FlowBuildError
from engine.stages import DepthEstimator, Inpainter
from engine.testing import samples


def frames(params: dict) -> list[Frame]:
    return [samples.frame(seed=i) for i in range(params["n"])]


def one_frame() -> Frame:
    return samples.frame()


def pano() -> Panorama:
    return samples.panorama()


def uses_frame(frame: Frame) -> Metrics:
    return Metrics({"m": float(frame.image.mean())})


def uses_inpainter(frame: Frame, inpainter: Inpainter) -> Frame:
    return frame


def cfg(**extra):
    toyplugins.register()
    base = {"inpainter": {"_target_": "toyplugins.MeanFill", "level": 0.5},
            "depth": {"_target_": "toyplugins.ConstDepth", "value": 1.0}}
    base.update(extra)
    return OmegaConf.create(base)


def test_wrong_type_names_both_steps():
    flow = Flow("t", cfg())
    p = flow.step("make_pano", pano)
    with pytest.raises(FlowBuildError,
                       match="step 'use' input 'frame' expects Frame but step 'make_pano' produces Panorama"):
        flow.step("use", uses_frame, inputs={"frame": p})


def test_unknown_step_missing_and_extra_parameters():
    flow = Flow("t", cfg())
    f = flow.step("one", one_frame)
    with pytest.raises(FlowBuildError, match="unknown step 'onee'; did you mean 'one'"):
        from engine.dag import Handle

        flow.step("use", uses_frame, inputs={"frame": Handle("onee")})
    with pytest.raises(FlowBuildError, match="parameter 'frame' .* is not wired"):
        flow.step("use", uses_frame)
    with pytest.raises(FlowBuildError, match="has no parameter 'frme'"):
        flow.step("use", uses_frame, inputs={"frame": f, "frme": f})
    with pytest.raises(FlowBuildError, match="defined twice"):
        flow.step("one", one_frame)


def test_map_needs_a_list_and_checks_the_element_type():
    flow = Flow("t", cfg())
    one = flow.step("one", one_frame)
    with pytest.raises(FlowBuildError, match="not a list"):
        flow.map("m", uses_frame, over=one, item="frame")
    many = flow.step("many", frames, params={"n": 2})
    out = flow.map("m", uses_frame, over=many, item="frame")
    assert flow.steps[out.step].output_type == list[Metrics]


def test_plugin_slot_must_hold_the_right_stage():
    flow = Flow("t", cfg())
    one = flow.step("one", one_frame)
    flow.step("ok", uses_inpainter, inputs={"frame": one}, plugins={"inpainter": "inpainter"})
    with pytest.raises(FlowBuildError, match="needs a inpainter plugin but 'depth' selects depth/const_test"):
        flow.step("bad", uses_inpainter, inputs={"frame": one}, plugins={"inpainter": "depth"})
    with pytest.raises(FlowBuildError, match="no plugin configured at 'renderer'"):
        flow.step("none", uses_inpainter, inputs={"frame": one}, plugins={"inpainter": "renderer"})


def test_keys_change_downstream_only():
    def build(n, level, gain):
        c = cfg()
        c.inpainter.level = level
        flow = Flow("t", c)
        many = flow.step("many", frames, params={"n": n})
        filled = flow.map("fill", uses_inpainter, over=many, item="frame", plugins={"inpainter": "inpainter"})
        flow.step("score", lambda_score, inputs={"frames": filled}, params={"gain": gain})
        compute_keys(flow)
        return {k: s.key for k, s in flow.steps.items()}

    base = build(2, 0.5, 1.0)
    assert build(2, 0.5, 1.0) == base  # deterministic
    gain = build(2, 0.5, 2.0)
    assert gain["many"] == base["many"] and gain["fill"] == base["fill"] and gain["score"] != base["score"]
    level = build(2, 0.7, 1.0)  # a plugin setting changes its step and everything below
    assert level["many"] == base["many"] and level["fill"] != base["fill"] and level["score"] != base["score"]
    n = build(3, 0.5, 1.0)
    assert all(n[k] != base[k] for k in base)


def lambda_score(frames: list[Frame], params: dict) -> Metrics:
    return Metrics({"m": float(np.mean([f.image.mean() for f in frames])) * params["gain"]})


def test_type_compatibility_rules():
    assert compatible(Frame, Frame) and not compatible(Frame, Panorama)
    assert compatible(list[Frame], list[Frame]) and not compatible(list[Frame], list[Panorama])
    assert compatible(Frame, Frame | None) and not compatible(list[Frame], Frame)
    assert compatible(Frame, None)  # unannotated parameters accept anything
    assert not compatible(DepthEstimator, Inpainter)
