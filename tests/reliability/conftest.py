import glob
import json
import os
import sys

import pytest

BATCH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "batch")
BATCH_CONF = os.path.join(BATCH, "batchconf")
if BATCH not in sys.path:
    sys.path.insert(0, BATCH)


@pytest.fixture
def batch_run(tmp_path, monkeypatch, capsys):
    """Run the batch flow in-process over item files; returns (exit code, metrics.json, stderr)."""
    from engine.cli import main

    monkeypatch.chdir(tmp_path)

    def run(files, *extra):
        before = set(glob.glob("outputs/batch/*"))
        code = main(["run", f"hydra.searchpath=[file://{BATCH_CONF}]", "flow=batch",
                     f"batch.files=[{','.join(str(f) for f in files)}]", "quiet=true",
                     "record.enabled=false", *extra])
        err = capsys.readouterr().err
        made = sorted(set(glob.glob("outputs/batch/*")) - before)
        result = None
        if made:
            with open(os.path.join(made[-1], "metrics.json")) as f:
                result = json.load(f)
        return code, result, err

    return run
