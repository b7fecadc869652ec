"""localizer/learned_pnp: kornia matchers (tiny random LoFTR) + the shared gated PnP."""

import os

import numpy as np
import pytest

from engine import geometry
from engine.artifacts import Localization
from engine.errors import ConfigError, InputError, PluginLoadError
from engine.registry import registry
from engine.testing import samples

pytest.importorskip("kornia")


def build(**settings):
    return registry().build("localizer", "learned_pnp", settings)


def shifted_pair():
    """An RGB-D anchor (textured plane 2 m ahead, spaces A | B) and a query pose 10 cm to the
    side, with the exact pixel correspondences between them."""
    anchor = samples.frame(160, 120, with_mask=False)
    query_pose = geometry.look_at(np.array([0.0, -0.1, 0.05]), np.array([1.0, -0.1, 0.05]))
    K = anchor.camera.K
    u, v = geometry.pixel_grid(160, 120)
    uv_a = np.stack([u[8:-8:6, 8:-8:6].ravel(), v[8:-8:6, 8:-8:6].ravel()], 1)
    X = geometry.transform_points(anchor.pose, geometry.pixels_to_rays(K, uv_a) * 2.0)
    uv_q, _ = geometry.project(K, geometry.transform_points(geometry.invert_pose(query_pose), X))
    return anchor, query_pose, uv_q, uv_a


def test_matches_go_through_the_gated_pnp(tiny_loftr, monkeypatch):
    anchor, query_pose, uv_q, uv_a = shifted_pair()
    p = build(**tiny_loftr)
    monkeypatch.setattr(p, "match", lambda q, a: (uv_q, uv_a, np.zeros(len(uv_q))))
    loc = p.localize(samples.frame(160, 120, with_mask=False), anchor)
    assert loc.success, loc.reason
    r, t = geometry.pose_error(loc.pose, query_pose)
    assert r < 0.05 and t < 1e-3
    assert loc.inliers > 0.9 * loc.matches and loc.reprojection_error < 0.1
    assert loc.balance > 0.5 and loc.space_counts["inliers_A"] > 0 and loc.space_counts["inliers_B"] > 0


def test_tiny_loftr_runs_and_reports(tiny_loftr):
    anchor = samples.frame(160, 120, with_mask=False)
    p = build(**{**tiny_loftr, "resolution": 96})
    uv_q, uv_a, score = p.match(anchor.image, anchor.image)
    assert uv_q.shape == uv_a.shape and uv_q.shape[1:] == (2,) and score.shape == (len(uv_q),)
    assert ((0 <= score) & (score <= 1)).all()
    loc = p.localize(anchor, anchor)
    assert isinstance(loc, Localization) and (loc.success or loc.reason)
    again = p.localize(anchor, anchor)
    assert (loc.success, loc.reason, loc.matches) == (again.success, again.reason, again.matches)


def test_working_resolution_maps_back_to_frame_pixels():
    from plugins.pose.learned_pnp import scale_to_frame, working_size

    assert working_size(160, 120, 80) == (80, 64) and working_size(160, 120, 0) == (160, 120)
    # working pixel 0 covers frame pixels 0 and 1 at scale 2: its centre is frame x = 0.5
    centre = np.array([[0.0, 0.0]])
    np.testing.assert_allclose(scale_to_frame(centre, (2.0, 2.0), half_pixel_ref=False), [[0.5, 0.5]])
    np.testing.assert_allclose(scale_to_frame(centre + 0.5, (2.0, 2.0), half_pixel_ref=True), [[0.5, 0.5]])
    np.testing.assert_allclose(scale_to_frame(np.array([[3.0, 4.0]]), (1.0, 1.0), False), [[3.0, 4.0]])


def test_disk_lightglue_with_local_checkpoints(models_dir):
    import torch
    from kornia.feature import DISK, LightGlue

    torch.manual_seed(0)
    disk_path, glue_path = os.path.join(models_dir, "disk.pth"), os.path.join(models_dir, "lg.pth")
    torch.save({"extractor": DISK(desc_dim=128).state_dict()}, disk_path)
    conf = {"descriptor_dim": 32, "n_layers": 1, "num_heads": 1}
    torch.save(LightGlue(None, input_dim=128, **conf).state_dict(), glue_path)
    p = build(matcher="disk_lightglue", weights=glue_path, feature_weights=disk_path,
              model_config=conf, device="cpu", resolution=0, max_keypoints=100)
    anchor = samples.frame(96, 72, with_mask=False)
    uv_q, uv_a, score = p.match(anchor.image, anchor.image)
    assert uv_q.shape == uv_a.shape and len(score) == len(uv_q)
    assert isinstance(p.localize(anchor, anchor), Localization)


def test_plugs_into_the_sift_chain_estimator(tiny_loftr):
    chain = registry().build("pose_estimator", "sift_chain", {
        "localizer": "learned_pnp", "localizer_settings": {**tiny_loftr, "min_balance": 0.0,
                                                           "min_inliers": 8}})
    seq = samples.sequence(3, 160, 120)
    track = chain.estimate(seq, seq.frames[0], seq.frames[-1])
    assert len(track.poses) == 3 and track.registered[0]
    assert all(isinstance(s, Localization) and (s.success or s.reason) for s in track.stats)


def test_experiment_config_puts_it_in_both_slots():
    from hydra import compose, initialize_config_module
    from omegaconf import OmegaConf

    registry().register_configs()
    with initialize_config_module(config_module="conf", version_base="1.3"):
        cfg = compose("config", overrides=["+experiment=learned_pose", "localizer.weights=/w/loftr.ckpt"])
    assert cfg.flow.name == "baselines"
    assert cfg.localizer._target_ == "plugins.pose.learned_pnp.LearnedPnPLocalizer"
    chain = OmegaConf.to_container(cfg.estimators.learned_chain, resolve=True)
    assert chain["localizer"] == "learned_pnp" and chain["localizer_settings"]["weights"] == "/w/loftr.ckpt"
    assert "learned_chain" in cfg.baselines.end_gap_for


def test_errors_are_one_line(tiny_loftr, hide_package):
    with pytest.raises(ConfigError, match="matcher='sift'"):
        build(matcher="sift", weights=tiny_loftr["weights"])
    with pytest.raises(InputError, match=r"localizer\.weights='/no/loftr\.ckpt': no such checkpoint"):
        build(weights="/no/loftr.ckpt")
    with pytest.raises(InputError, match="downloads are off"):
        build(weights="indoor")  # local_files_only defaults to true
    bad = build(**{**tiny_loftr, "model_config": {}})  # tiny weights, full-size architecture
    with pytest.raises(InputError, match="cannot build the loftr matcher"):
        bad.match(np.zeros((48, 64, 3), np.float32), np.zeros((48, 64, 3), np.float32))
    hide_package("kornia")
    with pytest.raises(PluginLoadError, match=r"doorway\[kornia\]"):
        build(**tiny_loftr).match(np.zeros((48, 64, 3), np.float32), np.zeros((48, 64, 3), np.float32))
