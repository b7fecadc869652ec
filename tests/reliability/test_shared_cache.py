"""A cache shared by several users: entries get the permissions the umask allows, and another
user's entry this user cannot read or replace is reported once, never half-moved."""

import os
import stat
import subprocess
import sys

import numpy as np

from engine.artifacts import Blob
from engine.cache import Cache

WRITE = """
import os, sys
os.umask(int(sys.argv[2], 8))
from engine.cache import Cache
from engine.artifacts import Blob
import numpy as np
Cache(sys.argv[1]).put("ab" + "0" * 62, Blob(data={"depth": np.zeros(3)}), {"step": "s"})
"""


def _modes(root):
    entry = os.path.join(root, "ab", "ab" + "0" * 62)
    out = {}
    for r, dirs, files in os.walk(entry):
        for name in dirs + files:
            p = os.path.join(r, name)
            out[os.path.relpath(p, entry)] = stat.S_IMODE(os.stat(p).st_mode)
    out["."] = stat.S_IMODE(os.stat(entry).st_mode)
    return out


def test_entries_take_the_umask(tmp_path):
    for umask, folder, file in (("002", 0o775, 0o664), ("077", 0o700, 0o600)):
        root = tmp_path / umask
        subprocess.run([sys.executable, "-c", WRITE, str(root), umask], check=True)
        modes = _modes(root)
        folders = {k: v for k, v in modes.items() if os.path.isdir(os.path.join(root, "ab", "ab" + "0" * 62, k))}
        files = {k: v for k, v in modes.items() if k not in folders}
        assert set(folders.values()) == {folder}, (umask, modes)
        assert set(files.values()) == {file}, (umask, modes)


def test_an_entry_this_user_cannot_read_is_reported_once_and_left_whole(tmp_path, monkeypatch, capsys):
    """Two entries another user wrote with mode 700: opening them fails with EACCES, and so does
    moving them aside (simulated: the tests may run as root, whom permission bits do not stop)."""
    import engine.cache

    cache = Cache(str(tmp_path / "cache"))
    keys = ["cd" + "1" * 62, "cd" + "2" * 62]
    for key in keys:
        cache.put(key, Blob(data={"v": np.ones(2)}), {"step": "theirs"})
    theirs = {cache.path(k) for k in keys}
    real_open, real_rename = open, os.rename

    def denied(path):
        return any(str(path).startswith(p) for p in theirs)

    def fake_open(path, *a, **kw):
        if denied(path):
            raise PermissionError(13, "Permission denied", str(path))
        return real_open(path, *a, **kw)

    def fake_rename(src, dst):
        if denied(src):
            raise PermissionError(13, "Permission denied", str(src))
        return real_rename(src, dst)

    monkeypatch.setattr(engine.cache, "open", fake_open, raising=False)
    monkeypatch.setattr(engine.cache.os, "rename", fake_rename)
    mine = Cache(str(tmp_path / "cache"))
    assert not mine.has(keys[0]) and not mine.has(keys[1])  # a miss: computed again
    for key in keys:
        mine.put(key, Blob(data={"v": np.zeros(2)}), {"step": "mine"})  # cannot replace theirs
    monkeypatch.undo()
    warnings = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("warning:")]
    assert len(warnings) == 2  # one per kind (unreadable, not replaceable), not one per entry
    assert "is not readable here" in warnings[0] and "chmod -R g+rX" in warnings[0]
    assert "cannot be replaced here" in warnings[1]
    for key in keys:  # their entries are whole and theirs
        assert np.array_equal(Cache(str(tmp_path / "cache")).get(key).data["v"], np.ones(2))
    assert os.listdir(tmp_path / "cache" / "tmp") == []  # no half-moved or empty old-* folders
