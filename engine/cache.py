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

import contextlib
import hashlib
import json
import os
import re
import shutil
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from engine import store
from engine.errors import ConfigError
from engine.writable import require_writable_folder

MODES = ("on", "refresh", "off")
FAILURE = "FAILED"  # marker file: the entry records a failed item, never a result to serve


def _umask() -> int:
    mask = os.umask(0o022)  # read once, at import, before any thread creates files
    os.umask(mask)
    return mask


_FOLDER_MODE = 0o777 & ~_umask()
_WARN_LOCK = threading.Lock()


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
    def __init__(self, root: str, mode: str = "on", fingerprint: str = "stat"):
        from engine.versioning import FINGERPRINTS

        if mode not in MODES:
            raise ConfigError(f"cache={mode!r} is not a cache mode; use one of {', '.join(MODES)}")
        if fingerprint not in FINGERPRINTS:
            raise ConfigError(f"cache.fingerprint={fingerprint!r} is not a fingerprint; use "
                              f"{' or '.join(FINGERPRINTS)}")
        self.root = os.path.abspath(os.path.expanduser(root))
        self.mode = mode
        self.fingerprint = fingerprint
        self._warned: set[str] = set()
        if mode != "off":
            fix = "set DOORWAY_CACHE (or cache_dir=DIR) to a folder you can write, or run with cache=off"
            require_writable_folder(self.root, "the cache folder", fix)
            try:
                os.makedirs(os.path.join(self.root, "tmp"), exist_ok=True)
            except OSError as err:
                raise ConfigError(f"the cache folder {self.root} cannot be written "
                                  f"({err.strerror or err}); {fix}") from None

    @classmethod
    def from_config(cls, cfg) -> Cache:
        """The cache a run config asks for: `cache_dir`, and `cache` as the group node
        {mode, fingerprint} (conf/cache/) or a bare mode string/bool."""
        mode, fingerprint = settings(cfg.get("cache", "on"))
        return cls(str(cfg.cache_dir), mode, fingerprint)

    @property
    def reads(self) -> bool:
        return self.mode == "on"

    @property
    def writes(self) -> bool:
        return self.mode != "off"

    def path(self, key: str) -> str:
        return os.path.join(self.root, key[:2], key)

    def has(self, key: str) -> bool:
        """Whether a read would hit (never in refresh/off mode, never a recorded failure)."""
        return self.reads and self.usable(key)

    def exists(self, key: str) -> bool:
        """Whether a complete entry is on disk, whatever the mode (e.g. written by this run),
        failures included (a worker in another process hands its output over this way). An
        entry this user may not read counts as absent and is reported once."""
        return self._present(os.path.join(self.path(key), "meta.json"))

    def usable(self, key: str) -> bool:
        """Whether a complete entry that is a result (not a recorded failure) is on disk."""
        return self.exists(key) and not os.path.lexists(os.path.join(self.path(key), FAILURE))

    def _present(self, meta_path: str) -> bool:
        try:
            with open(meta_path, "rb"):
                return True
        except FileNotFoundError:
            return False
        except OSError as err:  # another user's entry this user may not read
            self._warn("unreadable", f"cache entry {os.path.dirname(meta_path)} is not readable here "
                       f"({err.strerror}); computing it again. For a cache shared by a group, "
                       "its owner runs `chmod -R g+rX` on it and everyone uses a umask of 002")
            return False

    def _warn(self, kind: str, message: str) -> None:
        """One line per kind of problem per cache (the first entry met), to stderr; the run
        goes on."""
        with _WARN_LOCK:
            if kind in self._warned:
                return
            self._warned.add(kind)
        print(f"warning: {message} (further such entries are not reported)", file=sys.stderr)

    def get(self, key: str) -> Any:
        value = store.load(self.path(key))
        # the last use, for `prune` (a read-only shared cache is still readable)
        with contextlib.suppress(OSError):
            os.utime(os.path.join(self.path(key), "meta.json"))
        return value

    def put(self, key: str, value: Any, meta: dict | None = None, failure: bool = False) -> None:
        """Store `value` under `key`. With `failure` (a failed item, or computed from one) the
        entry is marked so that no later run is served it: a rerun retries the item. Entries get
        the permissions the umask allows (a group-shared cache works for the group). An entry
        that cannot be placed (another user's, not writable here) leaves the value in memory
        for this run and is reported once; nothing is half-moved."""
        if not self.writes:
            return
        final = self.path(key)
        tmp = tempfile.mkdtemp(prefix=key[:8] + "-", dir=os.path.join(self.root, "tmp"))
        try:
            store.save(value, tmp)
            if failure:
                open(os.path.join(tmp, FAILURE), "w").close()
            with open(os.path.join(tmp, "meta.json"), "w") as f:
                json.dump({"key": key, "written": time.time(), **(meta or {})}, f)
            for root, dirs, _ in os.walk(tmp):  # mkdtemp makes 0700 folders
                for d in [root] + [os.path.join(root, d) for d in dirs]:
                    os.chmod(d, _FOLDER_MODE)
            self._place(tmp, final, key)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise

    def _place(self, tmp: str, final: str, key: str) -> None:
        """Rename the written folder into place (atomic): over a recorded failure or, in refresh
        mode, over the old entry; otherwise the first complete entry wins."""
        fix = ("its owner runs `chmod -R g+rwX` on the cache for a group, or set DOORWAY_CACHE "
               "to your own folder")
        try:
            os.makedirs(os.path.dirname(final), exist_ok=True)
        except OSError as err:
            shutil.rmtree(tmp, ignore_errors=True)
            self._warn("unwritable", f"cache folder {os.path.dirname(final)} is not writable here "
                       f"({err.strerror}); results stay in memory for this run; {fix}")
            return
        if os.path.lexists(final):
            if self.mode != "refresh" and self.usable(key):
                shutil.rmtree(tmp, ignore_errors=True)  # a concurrent writer's entry is as good
                return
            trash = tempfile.mkdtemp(prefix="old-", dir=os.path.join(self.root, "tmp"))
            try:
                os.rename(final, os.path.join(trash, "entry"))
            except FileNotFoundError:
                pass
            except OSError as err:
                shutil.rmtree(trash, ignore_errors=True)
                shutil.rmtree(tmp, ignore_errors=True)
                self._warn("unwritable", f"cache entry {final} cannot be replaced here ({err.strerror}); "
                           f"results stay in memory for this run; {fix}")
                return
            shutil.rmtree(trash, ignore_errors=True)
        try:
            os.rename(tmp, final)
        except OSError:  # another writer got there first: its entry is as good as ours
            shutil.rmtree(tmp, ignore_errors=True)


def settings(value) -> tuple[str, str]:
    """(mode, fingerprint) from a `cache` config value: a {mode, fingerprint} node, a mode
    string, or a boolean (true: on, false: off)."""
    from engine.versioning import FINGERPRINTS

    if hasattr(value, "get") and not isinstance(value, str):
        mode, fingerprint = _mode(value.get("mode", "on")), str(value.get("fingerprint", "stat"))
    else:
        mode, fingerprint = _mode(value), "stat"
    if mode not in MODES:
        raise ConfigError(f"cache={mode!r} is not a cache mode; use one of {', '.join(MODES)}")
    if fingerprint not in FINGERPRINTS:
        raise ConfigError(f"cache.fingerprint={fingerprint!r} is not a fingerprint; use "
                          f"{' or '.join(FINGERPRINTS)}")
    return mode, fingerprint


def _mode(value) -> str:
    if value is True:
        return "on"
    if value is False:
        return "off"
    return str(value)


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
            with contextlib.suppress(OSError):  # removed while we walk (another prune, a refresh)
                total += os.lstat(os.path.join(root, name)).st_size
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
            with contextlib.suppress(OSError):  # already gone
                os.rename(os.path.join(root, e.key[:2], e.key), os.path.join(trash, "entry"))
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
