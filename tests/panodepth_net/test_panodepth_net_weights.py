"""The `net` plugin's weights: the committed file, and the one-line errors for bad ones."""

import hashlib
import json
import os
import sys

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from engine.errors import ConfigError, InputError  # noqa: E402
from engine.registry import registry  # noqa: E402
from engine.testing import samples  # noqa: E402
from plugins.panodepth import NetConfig  # noqa: E402
from plugins.panodepth.net import NetPanoramaDepth, default_weights, import_torch  # noqa: E402


def test_committed_weights_load_and_match_their_card():
    path = default_weights()
    assert os.path.isfile(path), "plugins/panodepth/weights/net.pt is missing"
    assert os.path.getsize(path) <= 20e6
    with open(os.path.splitext(path)[0] + ".json") as f:
        card = json.load(f)
    with open(path, "rb") as f:
        assert hashlib.sha256(f.read()).hexdigest() == card["model"]["weights_sha256"]
    assert card["command"].startswith("doorway train depth")
    assert {"mae", "rmse", "delta1"} <= set(card["val"])
    est = registry().build("pano_depth", "net", {"device": "cpu"})
    assert est.width == card["data"]["working_size"][0]
    pano = samples.panorama(64)
    d = est.estimate(pano)
    assert d.shape == pano.image.shape[:2] and d.dtype == np.float32
    assert np.isfinite(d).all() and (d > 0).all()


def test_missing_weights_is_one_line_naming_the_trainer(tmp_path):
    missing = tmp_path / "nope" / "net.pt"
    with pytest.raises(InputError) as err:
        NetPanoramaDepth(NetConfig(weights=str(missing), device="cpu"))
    msg = str(err.value)
    assert "\n" not in msg and str(missing) in msg and "does not exist" in msg
    assert "doorway train depth" in msg


def test_corrupt_weights_is_one_line_naming_the_trainer(tmp_path):
    bad = tmp_path / "net.pt"
    bad.write_bytes(b"not a checkpoint at all")
    other = tmp_path / "other.pt"
    torch.save({"format": "something else"}, other)
    for path in (bad, other):
        with pytest.raises(InputError) as err:
            NetPanoramaDepth(NetConfig(weights=str(path), device="cpu"))
        msg = str(err.value)
        assert "\n" not in msg and "unreadable" in msg and "doorway train depth" in msg


def test_missing_torch_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "torch", None)  # `import torch` raises ImportError
    with pytest.raises(ConfigError) as err:
        import_torch()
    assert "pip install 'doorway[torch]'" in str(err.value) and "\n" not in str(err.value)


def test_device_and_width_are_checked(tmp_path):
    with pytest.raises(ConfigError, match="auto, cpu, cuda or cuda:N"):
        NetPanoramaDepth(NetConfig(device="tpu"))
    with pytest.raises(ConfigError, match="multiple of"):
        NetPanoramaDepth(NetConfig(device="cpu", width=100))


def test_non_equirect_image_is_refused():
    est = registry().build("pano_depth", "net", {"device": "cpu"})
    pano = samples.panorama(32)
    pano.image = pano.image[:, :48]
    with pytest.raises(InputError, match="twice as wide|2:1|width"):
        est.estimate(pano)
