"""Shared loading plumbing for the real-model adapters (diffusers, transformers, kornia) and the
project's own small torch networks.

Every adapter plugin resolves the same four things before it touches weights:
- the device: `auto` (CUDA when torch sees one, else CPU), `cpu`, `cuda` or `cuda:N`;
- the dtype: `auto` (float16 on CUDA, float32 on CPU), `float32`, `float16`, `bfloat16`;
- the model: a local directory/file, or a hub id. A hub id is fetched only when the user allows
  network (`local_files_only=false` and HF_HUB_OFFLINE unset); otherwise it must already be in the
  local hub cache. A path that does not exist is one InputError line naming the setting;
- the optional package (diffusers, transformers, kornia), imported lazily with a one-line error
  naming the extra to install.

The project's own networks (`net` depth and semantics, the `ldm` denoiser) share the rest:
`import_torch(plugin)` (the missing-torch error names the plugin that asked), `resolve_device`,
`torch_threads` (one inference at a time at a fixed thread count) and the tensors-only
checkpoint format (`write_checkpoint` / `read_checkpoint`).

Nothing heavy is imported at module import time: torch and the model packages are imported inside
the functions, so the core install and the default flows never load them.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import re
import threading
import warnings
from dataclasses import dataclass
from typing import Any
from collections.abc import Callable

from engine.errors import ConfigError, InputError, PluginLoadError

EXTRAS = {"diffusers": "diffusers", "transformers": "transformers", "kornia": "kornia",
          "accelerate": "diffusers", "safetensors": "transformers", "torch": "torch"}
"""Which `doorway[...]` extra brings each optional package."""

_HUB_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*(/[A-Za-z0-9][A-Za-z0-9_.-]*)?$")
_TRUE = {"1", "true", "yes", "on"}


@dataclass
class ModelLoadConfig:
    """Settings every model adapter shares (inherited by the adapters' config classes)."""

    model: str = ""
    """Local directory/file of the weights, or a hub id (fetched only with local_files_only=false
    and HF_HUB_OFFLINE unset; otherwise it must be in the local hub cache)."""
    device: str = "auto"
    """auto (CUDA when torch sees one, else CPU) | cpu | cuda | cuda:N."""
    dtype: str = "auto"
    """auto (float16 on CUDA, float32 on CPU) | float32 | float16 | bfloat16."""
    local_files_only: bool = True
    """Never reach the network: hub ids must already be in the local cache. Set false to allow
    downloads (HF_HUB_OFFLINE=1 still forbids them)."""


def require(package: str, plugin: str, extra: str | None = None) -> Any:
    """Import an optional package, or raise one line naming the extra that installs it."""
    try:
        return importlib.import_module(package)
    except ImportError as err:
        extra = extra or EXTRAS.get(package.split(".")[0], package.split(".")[0])
        raise PluginLoadError(
            f"{plugin}: needs the Python package '{package.split('.')[0]}' ({type(err).__name__}: "
            f"{err}); install it with: pip install 'doorway[{extra}]'") from err


def resolve_device(setting: str, plugin: str, key: str = "device"):
    """torch.device for `auto|cpu|cuda|cuda:N`; asking for CUDA without one is a ConfigError."""
    torch = require("torch", plugin)
    s = str(setting or "auto").strip().lower()
    if s == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if s == "cpu":
        return torch.device("cpu")
    m = re.fullmatch(r"cuda(?::(\d+))?", s)
    if not m:
        raise ConfigError(f"{plugin}: {key}={setting!r}; use auto, cpu, cuda or cuda:N")
    if not torch.cuda.is_available():
        raise ConfigError(f"{plugin}: {key}={setting!r} but torch sees no CUDA device; "
                          f"use {key}=cpu or {key}=auto")
    index = int(m.group(1) or 0)
    if index >= torch.cuda.device_count():
        raise ConfigError(f"{plugin}: {key}={setting!r} but torch sees "
                          f"{torch.cuda.device_count()} CUDA device(s)")
    return torch.device(f"cuda:{index}")


_DTYPES = {"float32": "float32", "fp32": "float32", "float16": "float16", "fp16": "float16",
           "half": "float16", "bfloat16": "bfloat16", "bf16": "bfloat16"}


def resolve_dtype(setting: str, device, plugin: str, key: str = "dtype"):
    """torch dtype for `auto|float32|float16|bfloat16` on `device` (auto: fp16 on CUDA, fp32 on
    CPU). float16 on CPU is refused: most CPU kernels lack it."""
    torch = require("torch", plugin)
    s = str(setting or "auto").strip().lower()
    if s == "auto":
        return torch.float16 if device.type == "cuda" else torch.float32
    if s not in _DTYPES:
        raise ConfigError(f"{plugin}: {key}={setting!r}; use auto, float32, float16 or bfloat16")
    if _DTYPES[s] == "float16" and device.type == "cpu":
        raise ConfigError(f"{plugin}: {key}={setting!r} on CPU is not supported by most kernels; "
                          f"use {key}=float32 (or bfloat16)")
    return getattr(torch, _DTYPES[s])


def hub_offline(local_files_only: bool) -> bool:
    return bool(local_files_only) or os.environ.get("HF_HUB_OFFLINE", "").strip().lower() in _TRUE


@dataclass(frozen=True)
class ModelSource:
    """Where weights come from: `location` is a local path or a hub id; `local_files_only` is what
    to pass to `from_pretrained`."""

    location: str
    is_local: bool
    local_files_only: bool

    def describe(self) -> str:
        return self.location if self.is_local else f"hub id '{self.location}'"


def resolve_model(model: str, plugin: str, key: str = "model", local_files_only: bool = True,
                  want: str = "any") -> ModelSource:
    """Decide whether `model` is a local path or a hub id. A string that names an existing path
    is local; a string that looks like a path (absolute, ./, ~, a file suffix, more than one '/')
    but does not exist is an InputError naming the setting; otherwise it is a hub id.
    `want` = dir | file | any checks the kind of a local path."""
    raw = str(model or "").strip()
    if not raw:
        raise ConfigError(f"{plugin}: {key} is empty; set {key}=/path/to/weights (or a hub id)")
    path = os.path.expanduser(raw)
    if os.path.exists(path):
        if want == "dir" and not os.path.isdir(path):
            raise InputError(f"{plugin}: {key}={raw} is a file; it must be a model folder "
                             "(the output of save_pretrained)")
        if want == "file" and not os.path.isfile(path):
            raise InputError(f"{plugin}: {key}={raw} is a folder; it must be a weights file")
        return ModelSource(os.path.abspath(path), True, True)
    looks_like_path = (os.path.isabs(raw) or raw.startswith((".", "~")) or raw.count("/") > 1
                       or os.sep != "/" and os.sep in raw
                       or bool(re.search(r"\.(ckpt|pth|pt|bin|safetensors|onnx)$", raw)))
    if looks_like_path or not _HUB_ID.match(raw):
        raise InputError(f"{plugin}: {key}={raw}: no such file or folder; point {key} at the "
                         "downloaded weights (or give a hub id)")
    return ModelSource(raw, False, hub_offline(local_files_only))


def load_pretrained(loader: Callable, source: ModelSource, plugin: str, key: str = "model",
                    **kwargs) -> Any:
    """`loader(source.location, local_files_only=..., **kwargs)` (a from_pretrained), with its
    failures turned into one line that says what is missing and how to get it."""
    try:
        with warnings.catch_warnings():  # newer releases rename torch_dtype; both still work
            warnings.filterwarnings("ignore", message=".*torch_dtype.*", category=FutureWarning)
            return loader(source.location, local_files_only=source.local_files_only, **kwargs)
    except Exception as err:  # noqa: BLE001 - hub, file-format and config errors alike
        first = (str(err).strip().splitlines() or [type(err).__name__])[0][:240]
        if not source.is_local and source.local_files_only:
            raise InputError(
                f"{plugin}: {key}={source.location} is not a local path and is not in the local "
                f"hub cache ({first}); download it where there is network "
                f"(`hf download {source.location}`) and set {key}=/that/folder, or allow "
                f"downloads with {_sibling(key, 'local_files_only')}=false"
                f"{' and HF_HUB_OFFLINE unset' if hub_offline(False) else ''}") from err
        raise InputError(f"{plugin}: cannot load {key}={source.describe()}: "
                         f"{type(err).__name__}: {first}") from err


def _sibling(key: str, name: str) -> str:
    """`inpainter.model` -> `inpainter.local_files_only`: the setting beside `key`."""
    return f"{key.rsplit('.', 1)[0]}.{name}" if "." in key else name


def torch_generator(device, seed: int):
    """A seeded torch.Generator on `device` (diffusers draws its noise from it)."""
    torch = require("torch", "engine.models")
    g = torch.Generator(device=device if device.type == "cuda" else "cpu")
    return g.manual_seed(int(seed) & 0x7FFFFFFFFFFFFFFF)


class LazyModel:
    """Loads once, on first use, under a lock (flows call plugins from parallel threads)."""

    def __init__(self, load: Callable[[], Any]):
        self._load = load
        self._value = None
        self._lock = threading.Lock()

    def get(self) -> Any:
        if self._value is None:
            with self._lock:
                if self._value is None:
                    self._value = self._load()
        return self._value

    @property
    def loaded(self) -> bool:
        return self._value is not None


# -- the project's own small torch networks (net depth, net semantics, ldm denoiser) -------------


def torch_installed() -> bool:
    """Whether torch can be imported (without importing it: a default chosen by this stays cheap
    to compose)."""
    import importlib.util

    return importlib.util.find_spec("torch") is not None


def import_torch(plugin: str):
    """torch, or one ConfigError line naming `plugin` (e.g. "pano_semantics 'net'") and the
    extra that installs it."""
    try:
        import torch
    except ImportError as err:
        raise ConfigError(f"{plugin} needs torch, which is not installed ({err}); "
                          "install it with pip install 'doorway[torch]'") from None
    return torch


_INFERENCE = threading.Lock()


@contextlib.contextmanager
def torch_threads(torch, threads: int):
    """torch's intra-op thread count set to `threads` (0: unchanged) while inside, then restored
    (the setting is process-wide: other torch plugins of the run keep theirs). One inference at a
    time: the flow's workers would otherwise restore each other's setting mid-run, and a result
    computed with another thread count differs in the last bits (runs must repeat exactly)."""
    with _INFERENCE:
        before = torch.get_num_threads()
        if threads > 0 and threads != before:
            torch.set_num_threads(threads)
        try:
            yield
        finally:
            if threads > 0 and threads != before:
                torch.set_num_threads(before)


def file_sha256(path: str) -> str:
    import hashlib

    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def write_checkpoint(model, path: str, fmt: str, plugin: str, **values) -> None:
    """Write `model`'s architecture (`model.arch`), float32 tensors and plain `values` as a `fmt`
    checkpoint: a file of tensors and plain values only, which `read_checkpoint` loads with
    `weights_only=True` (no code runs)."""
    torch = import_torch(plugin)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    state = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    torch.save({"format": fmt, "arch": model.arch, **values, "state_dict": state}, path)


def read_checkpoint(path: str, fmt: str, plugin: str, hint: str, build):
    """`build(checkpoint dict)` of a `fmt` checkpoint read with `weights_only=True`; one
    InputError line naming `plugin` and `hint` for a missing or unreadable file (one that
    `build` fails on included)."""
    torch = import_torch(plugin)
    if not os.path.isfile(path):
        raise InputError(f"{plugin}: weights file '{path}' does not exist; {hint}")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
        if not isinstance(ckpt, dict) or ckpt.get("format") != fmt:
            raise ValueError(f"not a {fmt} checkpoint")
        return build(ckpt)
    except Exception as err:  # noqa: BLE001 - any unreadable file is the same one-line error
        reason = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise InputError(f"{plugin}: weights file '{path}' is unreadable ({reason[:120]}); "
                         f"{hint}") from None
