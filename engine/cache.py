"""Content-addressed step cache.

An entry lives at `<root>/<key[:2]>/<key>/` and holds the stored artifact (engine.store) plus
`meta.json`. Entries are written into a private temporary folder and renamed into place, which is
atomic on one file system: a reader, a concurrent multirun job or a killed run never sees a
half-written entry, and the first of two concurrent writers wins.

The cache only grows while it is used (a sweep writes every variant), so `prune` removes entries
by age or down to a size, least recently used first (a read refreshes the mtime of the entry's
meta.json). Removal is consistent: an entry goes with every map entry that lists it as an element,
so a later run recomputes the element instead of finding a list with a hole. `doorway cache`
is its command line (engine.cli).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import tempfile
import time
from dataclasses import dataclass, field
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
        value = store.load(self.path(key))
        try:  # the last use, for `prune` (a read-only shared cache is still readable)
            os.utime(os.path.join(self.path(key), "meta.json"))
        except OSError:
            pass
        return value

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


# -- pruning ---------------------------------------------------------------------------------------

STALE_TMP_S = 24 * 3600  # a private write folder this old belongs to a writer that was killed


@dataclass
class Entry:
    key: str
    bytes: int
    last_used: float  # epoch seconds: meta.json's mtime (written, or last read)
    step: str
    elements: list[str] = field(default_factory=list)  # a map entry's element keys


@dataclass
class PruneReport:
    removed: list[Entry]
    kept: list[Entry]
    stale_tmp: int  # abandoned write folders removed
    dry_run: bool

    @property
    def removed_bytes(self) -> int:
        return sum(e.bytes for e in self.removed)

    @property
    def kept_bytes(self) -> int:
        return sum(e.bytes for e in self.kept)


def _folder_bytes(path: str) -> int:
    total = 0
    for root, _, files in os.walk(path):
        for name in files:
            try:
                total += os.lstat(os.path.join(root, name)).st_size
            except OSError:  # removed while we walk (another prune, a refresh)
                pass
    return total


def entries(root: str) -> list[Entry]:
    """Every complete entry under a cache root (half-written folders live in tmp/ and are not
    entries)."""
    root = os.path.abspath(os.path.expanduser(root))
    found = []
    for shard in sorted(os.listdir(root)) if os.path.isdir(root) else []:
        if len(shard) != 2 or not os.path.isdir(os.path.join(root, shard)):
            continue
        for key in sorted(os.listdir(os.path.join(root, shard))):
            path = os.path.join(root, shard, key)
            meta_path = os.path.join(path, "meta.json")
            try:
                with open(meta_path) as f:
                    meta = json.load(f)
                last_used = os.stat(meta_path).st_mtime
            except (OSError, ValueError):
                continue  # not an entry (or one being removed)
            elements: list[str] = []
            if meta.get("map"):
                try:
                    elements = list(store.load(path).data["elements"])
                except Exception:  # noqa: BLE001 - an unreadable map entry lists nothing
                    elements = []
            found.append(Entry(key, _folder_bytes(path), last_used, str(meta.get("step", "?")),
                               elements))
    return found


def prune(root: str, *, max_bytes: int | None = None, older_than_s: float | None = None,
          dry_run: bool = False, now: float | None = None) -> PruneReport:
    """Remove entries last used more than `older_than_s` ago, then the least recently used until
    the rest fits in `max_bytes`; with each removed entry, the map entries that list it. Also
    removes write folders abandoned by killed writers. Nothing is removed with `dry_run`."""
    if max_bytes is None and older_than_s is None:
        raise ConfigError("cache prune needs a limit: --max-size (e.g. 20G) and/or --older-than "
                          "(e.g. 7d)")
    root = os.path.abspath(os.path.expanduser(root))
    if not os.path.isdir(root):
        raise ConfigError(f"cache directory '{root}' does not exist; set DOORWAY_CACHE or --dir")
    now = time.time() if now is None else now
    all_entries = sorted(entries(root), key=lambda e: e.last_used)  # oldest first
    users: dict[str, list[Entry]] = {}
    for e in all_entries:
        for element in e.elements:
            users.setdefault(element, []).append(e)
    gone: dict[str, Entry] = {}

    def remove(e: Entry) -> int:
        """Marks `e` and the map entries listing it; returns the bytes newly marked."""
        if e.key in gone:
            return 0
        gone[e.key] = e
        return e.bytes + sum(remove(parent) for parent in users.get(e.key, []))

    for e in all_entries:
        if older_than_s is not None and now - e.last_used > older_than_s:
            remove(e)
    if max_bytes is not None:
        size = sum(e.bytes for e in all_entries if e.key not in gone)
        for e in all_entries:
            if size <= max_bytes:
                break
            size -= remove(e)
    removed = [e for e in all_entries if e.key in gone]
    stale = []
    tmp = os.path.join(root, "tmp")
    if os.path.isdir(tmp):
        for name in os.listdir(tmp):
            path = os.path.join(tmp, name)
            try:
                if now - os.stat(path).st_mtime > STALE_TMP_S:
                    stale.append(path)
            except OSError:
                pass
    if not dry_run:
        os.makedirs(tmp, exist_ok=True)
        for e in removed:
            # renamed out of place first: a reader sees the entry whole or not at all
            trash = tempfile.mkdtemp(prefix="prune-", dir=tmp)
            try:
                os.rename(os.path.join(root, e.key[:2], e.key), os.path.join(trash, "entry"))
            except OSError:
                pass  # already gone
            shutil.rmtree(trash, ignore_errors=True)
        for path in stale:
            shutil.rmtree(path, ignore_errors=True)
    return PruneReport(removed, [e for e in all_entries if e.key not in gone], len(stale), dry_run)


_SIZE = re.compile(r"^\s*(\d+(?:\.\d*)?)\s*([kmgt]?)(?:i?b)?\s*$", re.IGNORECASE)
_AGE = re.compile(r"^\s*(\d+(?:\.\d*)?)\s*([smhdw])\s*$", re.IGNORECASE)
_UNITS = {"": 1, "k": 1024, "m": 1024 ** 2, "g": 1024 ** 3, "t": 1024 ** 4}
_SPANS = {"s": 1, "m": 60, "h": 3600, "d": 86400, "w": 7 * 86400}


def parse_size(text: str) -> int:
    """'20G', '500M', '1.5T', '123' (bytes) -> bytes (binary units)."""
    m = _SIZE.match(text)
    if not m:
        raise ConfigError(f"size '{text}' is not a size; write e.g. 20G, 500M or 1000000 (bytes)")
    return int(float(m.group(1)) * _UNITS[m.group(2).lower()])


def parse_age(text: str) -> float:
    """'7d', '12h', '30m', '2w', '90s' -> seconds."""
    m = _AGE.match(text)
    if not m:
        raise ConfigError(f"age '{text}' is not an age; write e.g. 7d, 12h, 30m, 2w or 90s")
    return float(m.group(1)) * _SPANS[m.group(2).lower()]
