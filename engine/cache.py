"""Content-addressed step cache.

An entry lives at `<root>/<key[:2]>/<key>/` and holds the stored artifact (engine.store) plus
`meta.json`. Entries are written into a private temporary folder and renamed into place, which is
atomic on one file system: a reader, a concurrent multirun job or a killed run never sees a
half-written entry, and the first of two concurrent writers wins.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import time
from typing import Any

from engine import store
from engine.errors import ConfigError

MODES = ("on", "refresh", "off")


def digest(*parts: Any) -> str:
    """Stable hash of JSON-able parts (sorted keys)."""
    text = json.dumps(parts, sort_keys=True, default=_json_default, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _json_default(value: Any):
    import numpy as np

    if isinstance(value, np.ndarray):
        return {"shape": value.shape, "sha": hashlib.sha256(value.tobytes()).hexdigest()}
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot hash a {type(value).__name__} in a step key")


class Cache:
    def __init__(self, root: str, mode: str = "on"):
        if mode not in MODES:
            raise ConfigError(f"cache={mode!r} is not a cache mode; use one of {', '.join(MODES)}")
        self.root = os.path.abspath(os.path.expanduser(root))
        self.mode = mode
        if mode != "off":
            os.makedirs(os.path.join(self.root, "tmp"), exist_ok=True)

    @property
    def reads(self) -> bool:
        return self.mode == "on"

    @property
    def writes(self) -> bool:
        return self.mode != "off"

    def path(self, key: str) -> str:
        return os.path.join(self.root, key[:2], key)

    def has(self, key: str) -> bool:
        """Whether a read would hit (never in refresh/off mode)."""
        return self.reads and self.exists(key)

    def exists(self, key: str) -> bool:
        """Whether a complete entry is on disk, whatever the mode (e.g. written by this run)."""
        return os.path.exists(os.path.join(self.path(key), "meta.json"))

    def get(self, key: str) -> Any:
        return store.load(self.path(key))

    def put(self, key: str, value: Any, meta: dict | None = None) -> None:
        if not self.writes:
            return
        final = self.path(key)
        tmp = tempfile.mkdtemp(prefix=key[:8] + "-", dir=os.path.join(self.root, "tmp"))
        try:
            store.save(value, tmp)
            with open(os.path.join(tmp, "meta.json"), "w") as f:
                json.dump({"key": key, "written": time.time(), **(meta or {})}, f)
            os.makedirs(os.path.dirname(final), exist_ok=True)
            if os.path.exists(final):  # refresh: move the old entry aside, then swap
                trash = tempfile.mkdtemp(prefix="old-", dir=os.path.join(self.root, "tmp"))
                try:
                    os.rename(final, os.path.join(trash, "entry"))
                except FileNotFoundError:
                    pass
                shutil.rmtree(trash, ignore_errors=True)
            try:
                os.rename(tmp, final)
            except OSError:  # another writer got there first: its entry is as good as ours
                shutil.rmtree(tmp, ignore_errors=True)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
