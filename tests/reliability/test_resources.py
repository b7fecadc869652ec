"""Folders a run cannot write end in one `error:` line naming the path and the fix, exit 2,
before anything runs."""

import os

import pytest

from engine.cli import main

BATCH_CONF = os.path.join(os.path.dirname(os.path.abspath(__file__)), "batch", "batchconf")


def _run(capsys, *args):
    code = main(["run", f"hydra.searchpath=[file://{BATCH_CONF}]", "flow=batch", "batch.files=[]",
                 "quiet=true", *args])
    err = capsys.readouterr().err
    return code, [ln for ln in err.splitlines() if ln.strip()]


def test_cache_pointing_at_a_regular_file(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "cachefile").write_text("")
    monkeypatch.setenv("DOORWAY_CACHE", str(tmp_path / "cachefile"))
    code, lines = _run(capsys)
    assert code == 2 and lines == [
        f"error: the cache folder {tmp_path / 'cachefile'} is a file, not a folder; set "
        "DOORWAY_CACHE (or cache_dir=DIR) to a folder you can write, or run with cache=off"]
    assert not (tmp_path / "outputs").exists()
    code, _ = _run(capsys, "cache=off")  # the way out the message names
    assert code == 0


def test_run_dir_below_a_regular_file(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "f").write_text("")
    code, lines = _run(capsys, f"hydra.run.dir={tmp_path / 'f' / 'run'}")
    assert code == 2 and lines == [
        f"error: the run folder {tmp_path / 'f' / 'run'} lies below {tmp_path / 'f'}, which is a "
        "file, not a folder; run from a folder you can write, or set hydra.run.dir=DIR"]


def _deny_writes_under(monkeypatch, folder):
    """This process may not write `folder` (as a read-only mount or another user's folder; the
    tests may run as root, which permission bits do not stop)."""
    import engine.writable

    real = os.access

    def access(path, mode, *a, **kw):
        if mode & os.W_OK and os.path.abspath(path).startswith(str(folder)):
            return False
        return real(path, mode, *a, **kw)

    monkeypatch.setattr(engine.writable.os, "access", access)


def test_read_only_cache_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    cache = tmp_path / "shared"
    cache.mkdir()
    monkeypatch.setenv("DOORWAY_CACHE", str(cache))
    _deny_writes_under(monkeypatch, cache)
    code, lines = _run(capsys)
    assert code == 2 and lines == [
        f"error: the cache folder {cache} is not writable; set DOORWAY_CACHE (or cache_dir=DIR) "
        "to a folder you can write, or run with cache=off"]


def test_current_folder_where_outputs_cannot_be_written(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    _deny_writes_under(monkeypatch, tmp_path)
    monkeypatch.setenv("DOORWAY_CACHE", "/tmp/doorway-test-never-used")
    code, lines = _run(capsys, "cache=off")
    assert code == 2 and len(lines) == 1
    assert lines[0].startswith(f"error: the run folder {tmp_path}/outputs/batch/")
    assert lines[0].endswith(f"cannot be created: {tmp_path} is not writable; run from a folder "
                             "you can write, or set hydra.run.dir=DIR")


@pytest.mark.parametrize("setting", ["cache=sometimes", "cache.fingerprint=sha1"])
def test_bad_cache_settings(tmp_path, monkeypatch, capsys, setting):
    monkeypatch.chdir(tmp_path)
    code, lines = _run(capsys, setting)
    assert code == 2 and len(lines) == 1 and lines[0].startswith("error:")
