"""engine.models: device, dtype, model location and optional-package plumbing."""

import sys
import threading

import pytest

from engine.errors import ConfigError, InputError, PluginLoadError
from engine.models import (LazyModel, ModelSource, load_pretrained, require, resolve_device,
                           resolve_dtype, resolve_model)

torch = pytest.importorskip("torch")


def test_device_auto_is_cpu_without_cuda(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert resolve_device("auto", "p").type == "cpu"
    assert resolve_device("cpu", "p").type == "cpu"


def test_device_auto_is_cuda_when_torch_sees_one(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 2)
    assert resolve_device("auto", "p") == torch.device("cuda")
    assert resolve_device("cuda:1", "p") == torch.device("cuda:1")
    with pytest.raises(ConfigError, match=r"cuda:2.*2 CUDA device"):
        resolve_device("cuda:2", "p")


def test_device_errors_name_the_setting(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    with pytest.raises(ConfigError, match=r"depth\.device='cuda' but torch sees no CUDA device"):
        resolve_device("cuda", "depth/x", "depth.device")
    with pytest.raises(ConfigError, match="use auto, cpu, cuda or cuda:N"):
        resolve_device("gpu", "p")


def test_dtype_rules():
    cpu, cuda = torch.device("cpu"), torch.device("cuda")
    assert resolve_dtype("auto", cpu, "p") is torch.float32
    assert resolve_dtype("auto", cuda, "p") is torch.float16
    assert resolve_dtype("bf16", cpu, "p") is torch.bfloat16
    assert resolve_dtype("fp16", cuda, "p") is torch.float16
    with pytest.raises(ConfigError, match="on CPU"):
        resolve_dtype("float16", cpu, "p", "inpainter.dtype")
    with pytest.raises(ConfigError, match="use auto, float32"):
        resolve_dtype("int8", cpu, "p")


def test_local_paths_and_hub_ids(tmp_path, monkeypatch):
    monkeypatch.delenv("HF_HUB_OFFLINE", raising=False)
    src = resolve_model(str(tmp_path), "p")
    assert src.is_local and src.location == str(tmp_path)
    with pytest.raises(InputError, match=r"inpainter\.model=/no/such/weights: no such file or folder"):
        resolve_model("/no/such/weights", "inpainter/x", "inpainter.model")
    with pytest.raises(InputError, match="no such file"):
        resolve_model("weights/sd.safetensors", "p")
    with pytest.raises(ConfigError, match="model is empty"):
        resolve_model("", "p")
    hub = resolve_model("org/name", "p")
    assert not hub.is_local and hub.local_files_only  # offline unless the user allows network
    assert not resolve_model("org/name", "p", local_files_only=False).local_files_only
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    assert resolve_model("org/name", "p", local_files_only=False).local_files_only
    (tmp_path / "w.pth").write_bytes(b"x")
    with pytest.raises(InputError, match="is a file; it must be a model folder"):
        resolve_model(str(tmp_path / "w.pth"), "p", want="dir")


def test_load_pretrained_offline_hub_miss_is_one_line():
    def loader(location, local_files_only, **kw):
        assert local_files_only
        raise OSError("We couldn't connect to the hub\nlong traceback text")

    with pytest.raises(InputError) as err:
        load_pretrained(loader, ModelSource("org/name", False, True), "video/x", "video.model")
    msg = str(err.value)
    assert "\n" not in msg and "not in the local hub cache" in msg
    assert "video.local_files_only=false" in msg and "video.model=org/name" in msg


def test_missing_package_names_the_extra(hide_package):
    hide_package("diffusers")
    with pytest.raises(PluginLoadError, match=r"pip install 'doorway\[diffusers\]'"):
        require("diffusers", "inpainter/diffusers_inpaint")
    assert "diffusers" in sys.modules and sys.modules["diffusers"] is None


def test_lazy_model_loads_once_across_threads():
    calls = []
    lazy = LazyModel(lambda: calls.append(1) or object())
    threads = [threading.Thread(target=lazy.get) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert calls == [1] and lazy.loaded
