"""The whole transition flow, shrunk, through engine.runner.run_flow (and a cached re-run)."""

import os

import pytest

from engine.record import summarize
from engine.registry import registry
from engine.runner import run_flow

SMALL = ["anchoring.frames=10", "selection.candidates=2", "export.flythrough_frames=3",
         "scene_a.clutter=4", "scene_b.clutter=4", "renderer.base_settings.max_texels=300000", "quiet=true"]


@pytest.fixture(scope="module")
def cfg(tmp_path_factory):
    from hydra import compose, initialize_config_module

    registry().register_configs()
    cache = tmp_path_factory.mktemp("cache")
    with initialize_config_module(config_module="conf", version_base="1.3"):
        return compose("config", overrides=SMALL + [f"cache_dir={cache}"])


def test_transition_flow_runs_end_to_end_and_rerecords_from_cache(cfg, tmp_path):
    first = run_flow(cfg, str(tmp_path / "run1"))
    assert first["status"] == "ok"
    m = first["metrics"]
    for key in ("rot_err_med_deg", "trans_err_med_m", "localized_fraction", "inliers", "reproj_px",
                "pnp_inliers", "pnp_reproj_px", "geo_frames", "psnr", "ssim", "LEFT/psnr",
                "RIGHT/rot_err_med_deg", "LEFT/inliers"):
        assert key in m, key
    assert "lpips" in first["unavailable"]  # no local weights: reported, never computed
    assert 0.0 < m["localized_fraction"] <= 1.0
    assert m["pnp_reproj_px"] < 1.0  # the gate
    assert m["inliers"] > 0 and m["geo_frames"] >= 1  # the seed's Inliers on the first video
    assert m["rot_err_med_deg"] < 1.0 and m["trans_err_med_m"] < 0.05
    for name in ("scene.ply", "transition_tsdf.ply", "flythrough.mp4"):
        assert os.path.getsize(tmp_path / "run1" / "export" / name) > 0
    topics = summarize(str(tmp_path / "run1" / "run.mcap"))["topics"]
    n_decisions = topics["/anchoring/LEFT/decisions"]["count"]
    assert n_decisions >= 1 and "/side_select/LEFT_front/scores" in topics

    second = run_flow(cfg, str(tmp_path / "run2"))
    assert second["steps"]["anchoring"]["status"] == "cached", second["steps"]
    assert second["metrics"] == pytest.approx(first["metrics"])
    topics2 = summarize(str(tmp_path / "run2" / "run.mcap"))["topics"]
    assert topics2["/anchoring/LEFT/decisions"]["count"] == n_decisions  # re-recorded from the cache
