"""Checks that the folders a run writes (the step cache, the run folder) can be written, made
before any step runs so a bad path costs one clear line instead of a traceback mid-run."""

from __future__ import annotations

import os

from engine.errors import ConfigError


def require_writable_folder(path: str, what: str, fix: str) -> None:
    """Raise ConfigError unless `path` is, or can be created as, a folder this process can write.
    `what` names the folder ("the cache folder"), `fix` says what to do instead."""
    path = os.path.abspath(os.path.expanduser(str(path)))
    existing = path
    while not os.path.exists(existing):
        parent = os.path.dirname(existing)
        if parent == existing:
            break
        existing = parent
    if not os.path.isdir(existing):
        where = "is a file" if existing == path else f"lies below {existing}, which is a file"
        raise ConfigError(f"{what} {path} {where}, not a folder; {fix}")
    if not os.access(existing, os.W_OK | os.X_OK):
        where = "is not writable" if existing == path else f"cannot be created: {existing} is not writable"
        raise ConfigError(f"{what} {path} {where}; {fix}")
