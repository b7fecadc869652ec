"""Code and data fingerprints for cache keys, computed without importing anything.

A step's cached result must be invalidated when any code that computes it changes, not only the
file that defines the step function or the plugin class: helpers imported from sibling modules
(a path planner's scoring module, the transition flow's alignment used by its selection step)
change results too. `source_closure_hash(module)` therefore hashes the module's source and,
transitively, the source of every module of the same top-level package it imports (found by
parsing its import statements), plus the engine modules that carry results rather than
infrastructure (RESULT_MODULES: conventions and shared algorithms). Engine infrastructure (DAG,
executor, cache, recording, CLI) is left out on purpose: changing how results are stored or
scheduled must not recompute them.

`path_fingerprint(path)` stands for a file or folder a plugin reads (weights, a dataset) by the
size and modification time of every file under it (`cache.fingerprint=stat`, cheap for multi-GB
model folders) or by their content (`cache.fingerprint=content`): a retrained weights file or an
edited, added or removed data file at the same path invalidates what was computed from the old.
"""

from __future__ import annotations

import ast
import hashlib
import importlib.util
import os

RESULT_MODULES = frozenset({"engine.geometry", "engine.scene_ops", "engine.tsdf", "engine.artifacts",
                            "engine.matching", "engine.gravity_net", "engine.panorama_input",
                            "engine.cubemap"})
"""Engine modules whose changes alter results (conventions, shared algorithms, artifact fields)."""

_ORIGINS: dict[str, str | None] = {}
_CLOSURES: dict[str, str] = {}


def _origin(module: str) -> str | None:
    if module not in _ORIGINS:
        try:
            spec = importlib.util.find_spec(module)
            origin = spec.origin if spec is not None else None
        except (ImportError, ValueError, AttributeError):
            origin = None
        _ORIGINS[module] = origin if origin and origin.endswith(".py") else None
    return _ORIGINS[module]


def _imports(module: str, source: bytes, is_package: bool) -> set[str]:
    """Absolute names of the modules `source` imports (relative imports resolved)."""
    try:
        tree = ast.parse(source)
    except SyntaxError:
        return set()
    package = module if is_package else module.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1] if node.level > 1 else base
                prefix = ".".join(base + ([node.module] if node.module else []))
            else:
                prefix = node.module or ""
            found.add(prefix)
            # `from pkg import mod` may name a submodule
            found.update(f"{prefix}.{alias.name}" for alias in node.names if alias.name != "*")
    return found


def _relevant(name: str, top: str) -> bool:
    return name.split(".")[0] == top or name in RESULT_MODULES


def source_closure_hash(module: str) -> str:
    """sha256 (16 hex) over the sources of `module` and every module it imports, transitively,
    that belongs to its own top-level package or to RESULT_MODULES. "" when it has no source."""
    if module in _CLOSURES:
        return _CLOSURES[module]
    top = module.split(".")[0]
    seen: dict[str, bytes] = {}
    todo = [module]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        origin = _origin(name)
        if origin is None:
            continue
        with open(origin, "rb") as f:
            source = f.read()
        seen[name] = source
        is_package = os.path.basename(origin) == "__init__.py"
        todo.extend(n for n in _imports(name, source, is_package) if _relevant(n, top) and n not in seen)
    if module not in seen:
        _CLOSURES[module] = ""
        return ""
    h = hashlib.sha256()
    for name in sorted(seen):
        h.update(name.encode() + b"\0" + hashlib.sha256(seen[name]).digest())
    _CLOSURES[module] = h.hexdigest()[:16]
    return _CLOSURES[module]


FINGERPRINTS = ("stat", "content")
"""How input files enter cache keys: "stat" (path, size and mtime of every file; cheap) or
"content" (a hash of every file's bytes; survives copies and touch, costs a read of the data)."""

_CONTENT: dict[tuple, str] = {}


def path_fingerprint(path: str, mode: str = "stat") -> str:
    """Every file under `path` (a file or a folder) by relative name and either size + mtime
    (`mode="stat"`) or its content's sha256 (`mode="content"`), hashed; "missing" when it does not
    exist (the plugin's own loading then reports it). Added, removed and edited files all change it."""
    if mode not in FINGERPRINTS:
        raise ValueError(f"fingerprint mode {mode!r}; use one of {', '.join(FINGERPRINTS)}")
    path = os.path.expanduser(str(path))
    if not os.path.exists(path):
        return "missing"
    h = hashlib.sha256(mode.encode())
    files = [path] if os.path.isfile(path) else sorted(
        os.path.join(root, f) for root, _, names in os.walk(path) for f in names)
    for f in files:
        try:
            st = os.stat(f)
            part = _file_digest(f, st) if mode == "content" else f"{st.st_size}|{st.st_mtime_ns}"
        except OSError:
            part = "unreadable"
        h.update(f"{os.path.relpath(f, path)}|{part}\0".encode())
    return h.hexdigest()[:16]


def _file_digest(path: str, st: os.stat_result) -> str:
    """sha256 of a file's bytes, remembered within the process while the file's inode, size,
    mtime and ctime stay (ctime moves on every write and cannot be set back, unlike mtime)."""
    memo = (os.path.abspath(path), st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)
    if memo not in _CONTENT:
        h = hashlib.sha256()
        with open(path, "rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
        _CONTENT[memo] = h.hexdigest()
    return _CONTENT[memo]


def clear() -> None:
    """Forget memoised hashes (tests that edit sources)."""
    _ORIGINS.clear()
    _CLOSURES.clear()
    _CONTENT.clear()
