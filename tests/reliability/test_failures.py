"""A failed item is never served from the cache, and a run says what failed: exit codes,
metrics.json status and one summary line per failed item."""

import json
import os
import signal
import subprocess
import sys
import time

BATCH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "batch")
BATCH_CONF = os.path.join(BATCH, "batchconf")


def _items(tmp_path, **texts):
    paths = []
    for name, text in texts.items():
        (tmp_path / name).write_text(text)
        paths.append(tmp_path / name)
    return paths


def test_a_failed_item_is_retried_after_its_file_is_mended(tmp_path, batch_run):
    a, b = _items(tmp_path, a="alpha", b="corrupt bytes")
    code, result, err = batch_run([a, b])
    assert code == 0 and result["status"] == "partial"
    assert result["failures"] == [{"item": "b", "step": "load", "index": 1,
                                   "error": f"{b} is not a readable item"}]
    assert f"failed: b at step load: {b} is not a readable item" in err.splitlines()[-1]
    b.write_text("beta")  # the same path, mended
    code, result, err = batch_run([a, b])
    assert code == 0 and result["status"] == "ok" and "failures" not in result
    assert result["metrics"]["items_ok"] == 2.0 and result["metrics"]["chars"] == 9.0
    assert result["steps"]["load"]["cached_elements"] == 1  # a came from the cache, b was retried
    code, result, _ = batch_run([a, b])  # and now everything is a cache hit
    assert result["status"] == "ok" and result["steps"]["summary"]["status"] == "cached"


def test_every_item_failed_exits_1(tmp_path, batch_run):
    (a,) = _items(tmp_path, a="corrupt")
    code, result, err = batch_run([a])
    assert code == 1 and result["status"] == "failed"
    assert [ln for ln in err.splitlines() if ln.startswith("error:")] == [
        f"error: every item failed: 1 of the run's items failed (run dir: {_run_dir(result, err)})"]


def _run_dir(result, err):
    return err.rsplit("(run dir: ", 1)[1].rstrip(")\n")


def test_strict_makes_a_partial_run_exit_1(tmp_path, batch_run):
    a, b = _items(tmp_path, a="alpha", b="corrupt")
    code, result, _ = batch_run([a, b], "strict=true")
    assert code == 1 and result["status"] == "partial"


def test_a_killed_run_reads_as_interrupted(tmp_path):
    from flows.report import find_runs

    (tmp_path / "a").write_text("alpha")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([BATCH, os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen(
        [sys.executable, "-m", "engine.cli", "run", f"hydra.searchpath=[file://{BATCH_CONF}]",
         "flow=batch", f"batch.files=[{tmp_path / 'a'}]", "batch.sleep_s=60", "quiet=true"],
        cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 120
        found = []
        while time.time() < deadline and not found:
            time.sleep(0.5)
            found = [os.path.join(r, "metrics.json") for r, _, files in os.walk(tmp_path / "outputs")
                     if "metrics.json" in files]
        assert found, "the run wrote no metrics.json while running"
        with open(found[0]) as f:
            assert json.load(f)["status"] == "running"
        (run,) = find_runs([str(tmp_path / "outputs")])
        assert run.status == "running"  # its process is alive
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    (run,) = find_runs([str(tmp_path / "outputs")])
    assert run.status == "interrupted"


def test_a_restored_zind_panorama_is_read_again(tmp_path, monkeypatch, capsys):
    """The issue's case: one corrupt panorama fails its home (the error names the file); after
    the file is restored at the same path, the rerun reads it instead of the cached failure."""
    from engine.cli import main
    from plugins.loaders.testing.fixtures import zind_fixture

    monkeypatch.chdir(tmp_path)
    home = zind_fixture(str(tmp_path))["path"]
    pano = os.path.join(home, "panos", sorted(os.listdir(os.path.join(home, "panos")))[0])
    good = open(pano, "rb").read()
    args = ["run", "flow=panofloor", "scene_source=zind", f"scene_source.path={home}",
            "panofloor.tour.enabled=false", "record.enabled=false", "quiet=true"]
    with open(pano, "wb") as f:
        f.write(b"not a jpeg")
    assert main(args) == 1  # the only home failed
    first = capsys.readouterr().err
    (line,) = [ln for ln in first.splitlines() if ln.startswith("failed:")]
    assert line.startswith("failed: home at step scene:") and pano in line
    with open(pano, "wb") as f:
        f.write(good)
    main(args)
    again = capsys.readouterr().err
    assert "at step scene" not in again and pano not in again
