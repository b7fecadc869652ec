"""The baselines flow, shrunk, through engine.runner.run_flow: methods share the upstream steps
(and the one video per region), a crashing method is recorded per region while the others finish,
and the experiment configs compose."""

from __future__ import annotations

import json
import os

import pytest

from engine.registry import registry
from engine.runner import run_flow

SMALL = ["flow=baselines", "anchoring.frames=10", "selection.candidates=2", "scene_a.clutter=4",
         "scene_b.clutter=4", "renderer.base_settings.max_texels=300000", "quiet=true", "record.enabled=false"]


def compose(overrides):
    from hydra import compose as hydra_compose, initialize_config_module

    registry().register_configs()
    with initialize_config_module(config_module="conf", version_base="1.3"):
        return hydra_compose("config", overrides=overrides)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return str(tmp_path_factory.mktemp("cache"))


def run(method, cache, tmp_path, extra=()):
    cfg = compose(SMALL + [f"cache_dir={cache}", f"baselines.method={method}", *extra])
    out = str(tmp_path / method)
    try:
        return run_flow(cfg, out), out
    except Exception:  # noqa: BLE001 - the test reads metrics.json either way
        with open(os.path.join(out, "metrics.json")) as f:
            return json.load(f), out


def test_methods_share_inputs_and_a_crash_is_recorded_per_region(cache, tmp_path):
    pres, _ = run("prescribed", cache, tmp_path)
    assert pres["status"] == "ok"
    m = pres["metrics"]
    assert m["registered_fraction"] == 1.0 and m["failed_regions"] == 0
    assert "end_gap_translation_m" in pres["unavailable"]  # ends on the keyframe by construction
    assert m["rot_err_med_deg"] > 0  # the generator's hidden jitter: the prompt's path is not the truth
    # the seed's Inliers / Reproj exist for a method without PnP; its PnP diagnostics do not
    assert m["geo_frames"] >= 1 and "inliers" in m and "pnp_inliers" in pres["unavailable"]

    fwd, out = run("forward_only", cache, tmp_path)
    assert fwd["status"] == "ok"
    # everything up to the shared video came from the cache of the first method's run
    for step in ("compose", "base_select", "side_select", "regions", "video"):
        assert fwd["steps"][step]["status"] in ("cached", "unused"), (step, fwd["steps"][step])
    f, u = fwd["metrics"], fwd["unavailable"]
    # every region either is scored or carries its failure reason (in this shrunk scene the
    # front-only pass can fail the A/B balance gate on a region: recorded, the other goes on)
    failed = [r for r in ("LEFT", "RIGHT") if f"{r}/failure" in u]
    assert f["failed_regions"] == len(failed) < 2
    for r in ("LEFT", "RIGHT"):
        assert (f"{r}/psnr" in f) != (r in failed), r
    assert 0 < f["localized_fraction"] <= 1
    assert f["rot_err_med_deg"] < m["rot_err_med_deg"]  # anchoring beats the prescribed path here
    ok = [r for r in ("LEFT", "RIGHT") if r not in failed]
    for r in ok:  # End-Gap measured, or said why not
        assert f"{r}/end_gap_translation_m" in f or f"{r}/end_gap_translation_m" in u
    series = [os.path.join(d, "series.json") for d, _, files in os.walk(out) if "series.json" in files]
    assert len(series) == len(ok)  # one per scored region, for `doorway report`'s per-frame plots

    # colmap asked for an impossible matching mode: each region fails with the reason, the run
    # still writes its metrics, and the report renders the missing cells
    bad, _ = run("colmap", cache, tmp_path, ["estimators.colmap.matching=vocab"])
    assert bad["metrics"]["failed_regions"] == 2
    assert "sequential or exhaustive" in bad["unavailable"]["LEFT/failure"]
    assert "psnr" in bad["unavailable"]

    from flows.report import main as report_main

    assert report_main([str(tmp_path), "--by", "baselines.method", "--out", str(tmp_path / "rep")]) == 0
    table = open(tmp_path / "rep" / "report.md").read()
    assert "prescribed" in table and "forward_only" in table and "colmap" in table




def test_unknown_method_and_pair_are_config_errors():
    from engine.errors import ConfigError
    from flows.baselines import build

    with pytest.raises(ConfigError, match="estimators"):
        build(compose(SMALL + ["baselines.method=dust3r"]))
    with pytest.raises(ConfigError, match="not a suite pair"):
        build(compose(SMALL + ["baselines.pair=nowhere"]))
    with pytest.raises(ConfigError, match="ablation"):
        build(compose(SMALL + ["baselines.ablation=no_everything"]))


def test_pair_selection_matches_the_transition_suite_overrides():
    from omegaconf import OmegaConf

    from flows.baselines import apply_pair
    from flows.transition.suite import STRUCTURES, load_pairs, overrides_for

    ref = compose(overrides_for(load_pairs()[8], STRUCTURES[8]))
    cfg = compose(["flow=baselines", "baselines.pair=8"])
    apply_pair(cfg)
    for key in ("scene_a", "scene_b", "structure"):
        assert OmegaConf.to_container(cfg[key]) == OmegaConf.to_container(ref[key]), key
    assert cfg.structure.kind == "pony_wall"


@pytest.mark.parametrize("experiment,keys", [
    ("table1", {"baselines.method": "anchoring,forward_only,colmap,sift_chain,prescribed",
                "baselines.pair": "range(0,12)"}),
    ("table2", {"baselines.ablation": "none,no_iterative,no_blending", "baselines.pair": "range(0,6)"}),
])
def test_experiment_configs_compose_with_either_launcher(experiment, keys):
    from hydra import compose as hydra_compose, initialize_config_module

    registry().register_configs()
    for launcher, target in (("joblib", "JoblibLauncher"), ("submitit_slurm", "SlurmLauncher")):
        with initialize_config_module(config_module="conf", version_base="1.3"):
            cfg = hydra_compose("config", overrides=[f"+experiment={experiment}",
                                                     f"hydra/launcher={launcher}",
                                                     "baselines.pair=1"],
                                return_hydra_config=True)
        assert cfg.flow.name == "baselines" and cfg.baselines.pair == 1
        assert cfg.hydra.launcher._target_.endswith(target)
        assert dict(cfg.hydra.sweeper.params) == keys
