"""Two identical runs started in the same second get distinct run folders and complete MCAP files."""

import os
import subprocess
import sys

from engine.record import summarize

BATCH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "batch")


def test_two_runs_started_together_do_not_share_a_folder(tmp_path):
    (tmp_path / "a").write_text("alpha")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([BATCH, os.environ.get("PYTHONPATH", "")]),
           "DOORWAY_CACHE": str(tmp_path / "cache")}
    cmd = [sys.executable, "-m", "engine.cli", "run",
           f"hydra.searchpath=[file://{os.path.join(BATCH, 'batchconf')}]", "flow=batch",
           f"batch.files=[{tmp_path / 'a'}]", "quiet=true",
           # minutes instead of the default's seconds: without the run id the folders collide
           "hydra.run.dir=outputs/batch/${now:%Y-%m-%d_%H-%M}-${doorway_run_id:}"]
    procs = [subprocess.Popen(cmd, cwd=tmp_path, env=env) for _ in range(2)]
    assert [p.wait(timeout=300) for p in procs] == [0, 0]
    runs = sorted(os.listdir(tmp_path / "outputs" / "batch"))
    assert len(runs) == 2
    summaries = [summarize(str(tmp_path / "outputs" / "batch" / r / "run.mcap")) for r in runs]
    assert all(s["complete"] for s in summaries)
    counts = [sum(t["count"] for t in s["topics"].values()) for s in summaries]
    assert counts[0] == counts[1] and all("/run/summary" in s["topics"] for s in summaries)


def test_the_default_run_folder_names_the_process():
    """The folder pattern above (minutes, so the two runs surely collide without the run id)
    keeps the default's run id part."""
    import yaml

    with open(os.path.join(os.path.dirname(BATCH), "..", "..", "conf", "config.yaml")) as f:
        hydra = yaml.safe_load(f)["hydra"]
    assert hydra["run"]["dir"].endswith("${now:%Y-%m-%d_%H-%M-%S}-${doorway_run_id:}")


def test_runs_of_one_process_do_not_share_a_folder(tmp_path, batch_run):
    """The Python API (or a notebook) running twice in the same minute: each run its own folder
    (PID, then PID-N)."""
    (tmp_path / "a").write_text("alpha")
    stamp = "hydra.run.dir=outputs/batch/${now:%Y-%m-%d_%H-%M}-${doorway_run_id:}"
    first = batch_run([tmp_path / "a"], stamp)
    second = batch_run([tmp_path / "a"], stamp)
    assert first[0] == second[0] == 0 and first[1] is not None and second[1] is not None
    runs = sorted(os.listdir(tmp_path / "outputs" / "batch"))
    assert len(runs) == 2
    ids = [r.split(f"-{os.getpid()}", 1)[1] for r in runs]  # "" for a first run, "-N" after
    assert len(set(ids)) == 2 and all(i == "" or i[1:].isdigit() for i in ids)


def test_the_sweep_folder_names_the_process_too():
    import yaml

    with open(os.path.join(os.path.dirname(BATCH), "..", "..", "conf", "config.yaml")) as f:
        hydra = yaml.safe_load(f)["hydra"]
    assert hydra["sweep"]["dir"].endswith("-${doorway_run_id:}")
