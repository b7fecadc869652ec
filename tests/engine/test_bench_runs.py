"""`doorway bench runs`: both default flows, shrunk, in fresh processes; rows for wall time, CPU
time and peak memory of each (no timing is asserted: figures come from the benchmark itself)."""

import pytest

from flows.bench import runs


@pytest.mark.slow
def test_bench_runs_reports_time_cpu_and_memory_of_both_default_runs():
    result = runs.run([], quick=True)
    rows = {r.what: r for r in result.rows}
    for label in ("`doorway run` (transition)", "`doorway run flow=panofloor`"):
        wall = rows[f"{label}, end to end"]
        cpu = rows[f"{label}, CPU time"]
        peak = rows[f"{label}, peak resident memory"]
        assert wall.unit == "s" and wall.value > 0 and cpu.value > 0
        assert peak.unit == "MB" and 100 < peak.value < 24 * 1024  # a Python process with numpy, open3d
    assert rows["`doorway run flow=panofloor`, end to end"].target == "< 60 s"


def test_a_failed_run_is_an_error_naming_it(tmp_path):
    from engine.errors import DoorwayError

    with pytest.raises(DoorwayError, match=r"`doorway run keyframes.width=-1` exited 2: error: "):
        runs.timed_run(["keyframes.width=-1"], str(tmp_path))
