"""The engine bench without Prefect installed, and Prefect's temporary server at exit."""

import os
import subprocess
import sys
import textwrap

import pytest

from engine.cli import main

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_engine_bench_skips_the_prefect_rows_on_a_core_install(capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "prefect", None)  # `import prefect` fails as if not installed
    assert main(["bench", "engine", "--quick"]) == 0
    out = capsys.readouterr().out
    notes = [line for line in out.splitlines() if "prefect is not installed" in line]
    assert len(notes) == 1 and "pip install 'doorway[prefect]'" in notes[0]
    assert "Prefect start-up" not in out and "over raw Prefect" not in out
    assert "local executor overhead" in out and "cache hit" in out


@pytest.mark.prefect
@pytest.mark.slow
def test_prefect_runs_exit_without_server_tracebacks(tmp_path):
    """A process that ran Prefect flows (the executor's and a benchmark's raw one) waits at exit
    until the temporary server has recorded every task run, so stopping the server interrupts
    no write (and prints no traceback)."""
    pytest.importorskip("prefect")
    script = textwrap.dedent(f"""
        import tempfile
        from engine.prefect_backend import PrefectExecutor, _FINISHED
        from flows.bench.engine import executor_overhead, raw_prefect
        root = tempfile.mkdtemp(dir={str(tmp_path)!r})
        for n in (5, 120):
            executor_overhead(PrefectExecutor(workers=2), n, root)
        raw_prefect(40)  # a plain Prefect flow the bench runs beside the executor's
        print("finished", sum(_FINISHED.values()))
    """)
    env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_")}
    env["PREFECT_API_DATABASE_CONNECTION_URL"] = f"sqlite+aiosqlite:///{tmp_path}/prefect.db"
    env["PREFECT_HOME"] = str(tmp_path / "home")
    proc = subprocess.run([sys.executable, "-c", script], cwd=REPO, env=env, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "finished 165" in proc.stdout
    assert "Traceback" not in proc.stderr and "Error flushing" not in proc.stderr, proc.stderr[-2000:]

    # and the server recorded all of them before it stopped
    check = textwrap.dedent("""
        from engine.prefect_backend import _quiet_prefect, _recorded
        _quiet_prefect()
        from prefect.client.orchestration import get_client
        with get_client(sync_client=True) as client:
            runs = client.request("POST", "/flow_runs/filter", json={}).json()
            print("recorded", _recorded(client, [r["id"] for r in runs]))
    """)
    proc = subprocess.run([sys.executable, "-c", check], cwd=REPO, env=env, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "recorded 165" in proc.stdout
