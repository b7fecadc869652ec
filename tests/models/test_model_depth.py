"""depth/depth_anything with a tiny randomly initialised Depth Anything (plumbing only)."""

import numpy as np
import pytest

from engine.errors import InputError, PluginLoadError
from engine.registry import registry
from engine.testing import samples

pytest.importorskip("transformers")


def build(**settings):
    return registry().build("depth", "depth_anything", settings)


def test_metric_depth_at_frame_resolution(tiny_depth):
    est = build(**tiny_depth)
    frame = samples.frame(70, 50)  # not a multiple of the model's patch: resized both ways
    d = est.estimate(frame)
    assert d.shape == (50, 70) and d.dtype == np.float32
    assert np.isfinite(d).all() and (d > 0).all() and d.max() < 20.0  # sigmoid x max_depth 20
    assert d.std() > 0  # a per-pixel prediction, not a constant
    model = est._model.get()[0]
    assert next(model.parameters()).dtype.is_floating_point and str(next(model.parameters()).device) == "cpu"
    assert np.array_equal(d, est.estimate(frame))  # deterministic


def test_max_depth_rescales_metric_output(tiny_depth):
    frame = samples.frame(64, 48)
    base = build(**tiny_depth).estimate(frame)
    double = build(**tiny_depth, max_depth=40.0).estimate(frame)
    np.testing.assert_allclose(double, 2.0 * base, rtol=1e-5)


def test_bfloat16_runs_and_returns_float32(tiny_depth):
    d = build(**tiny_depth, dtype="bfloat16").estimate(samples.frame(64, 48))
    assert d.dtype == np.float32 and (d > 0).all()


def test_relative_model_is_inverted_and_scaled(models_dir):
    from plugins.depth.depth_anything import write_tiny_model

    est = build(**write_tiny_model(models_dir, kind="relative"), relative_median_m=3.0)
    d = est.estimate(samples.frame(64, 48))
    valid = d > 0
    assert valid.mean() > 0.5 and abs(float(np.median(d[valid])) - 3.0) < 1e-3


def test_through_the_cubemap_wrapper(tiny_depth):
    pano = samples.panorama(32)
    wrapper = registry().build("pano_depth", "cubemap",
                               {"depth": "depth_anything", "depth_settings": tiny_depth, "face_size": 16})
    r = wrapper.estimate(pano)
    assert r.shape == pano.image.shape[:2] and r.dtype == np.float32 and (r > 0).all()
    # range = z / cos: off-axis rays are longer than the largest face z-depth allows only by 1/cos
    assert r.max() <= 20.0 * np.sqrt(3) + 1e-3


def test_missing_path_is_one_line():
    with pytest.raises(InputError, match=r"depth\.model=/nowhere/da: no such file or folder"):
        build(model="/nowhere/da", device="cpu")


def test_hub_id_not_in_cache_offline(tmp_path, monkeypatch):
    monkeypatch.setenv("HF_HOME", str(tmp_path / "hf"))
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    est = build(model="nobody/not-a-cached-depth-model", device="cpu", local_files_only=False)
    with pytest.raises(InputError, match="not in the local hub cache") as err:
        est.estimate(samples.frame(32, 24))
    assert "\n" not in str(err.value) and "HF_HUB_OFFLINE unset" in str(err.value)


def test_missing_package_names_the_extra(tiny_depth, hide_package):
    hide_package("transformers")
    est = build(**tiny_depth)
    with pytest.raises(PluginLoadError, match=r"doorway\[transformers\]"):
        est.estimate(samples.frame(32, 24))
