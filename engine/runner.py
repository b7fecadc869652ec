"""One flow run from a composed config: build the DAG, execute it, write the run directory.

A run directory holds `config.yaml` (resolved), `metrics.json` (flow metrics, per-step status and
timings, error if any), `run.mcap` and whatever the flow's export steps write. This function is
what `doorway run` calls per Hydra job, and what tests and notebooks can call directly.
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.metadata
import json
import os
import platform
import subprocess
import sys
import time
from typing import Any

from engine.cache import Cache
from engine.dag import build_flow
from engine.errors import ConfigError, DoorwayError
from engine.execute import Executor, LocalExecutor, RunState
from engine.progress import Progress

PACKAGES = ("doorway", "numpy", "open3d-cpu", "open3d", "opencv-python-headless", "pycolmap",
            "hydra-core", "omegaconf", "prefect", "foxglove-sdk", "torch")


def make_executor(cfg) -> Executor:
    name = cfg.executor.name
    if name == "local":
        return LocalExecutor(workers=int(cfg.executor.get("workers", 2)))
    if name == "prefect":
        from engine.prefect_backend import PrefectExecutor

        ex = cfg.executor
        return PrefectExecutor(task_runner=ex.get("task_runner", "thread"),
                               workers=int(ex.get("workers", 4)), retries=int(ex.get("retries", 0)),
                               retry_delay_s=float(ex.get("retry_delay_s", 0)),
                               dask_address=ex.get("dask_address"))
    raise ConfigError(f"executor.name={name!r} is not an executor; use local or prefect")


@contextlib.contextmanager
def blas_thread_limit(threads: int | None):
    """BLAS threads of this process limited to `threads` inside the block (0/None: unchanged).
    Process-wide (threadpoolctl sets the library's global count), so it wraps a whole run."""
    if not threads:
        yield
        return
    if int(threads) < 0:
        raise ConfigError(f"blas_threads={threads} is negative; use 0 (library default) or a "
                          "thread count such as 1")
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=int(threads), user_api="blas"):
        yield


def run_flow(cfg, out_dir: str) -> dict[str, Any]:
    """Run the configured flow into `out_dir`; returns the metrics.json content. Raises
    DoorwayError after writing metrics.json (status failed) when a step fails.

    metrics.json says `running` (with the pid and host) while the run goes on, then `ok`,
    `partial` (some items of a batch failed; each is listed under `failures`), `failed` or
    `interrupted`; a run killed outright keeps `running`, which `run_status` reads as interrupted."""
    from omegaconf import OmegaConf

    from engine.config_check import check_config

    check_config(cfg)  # a bad setting stops the run before its folder or any step
    try:
        os.makedirs(out_dir, exist_ok=True)
        with open(os.path.join(out_dir, "config.yaml"), "w") as f:
            f.write(OmegaConf.to_yaml(cfg, resolve=True))
    except OSError as err:
        raise ConfigError(f"cannot write the run folder {out_dir}: {err.strerror or err}",
                          hint="run from a folder you can write, or set hydra.run.dir=DIR") from None
    t0 = time.perf_counter()
    flow = build_flow(cfg)
    cache = Cache.from_config(cfg)
    _write_json(os.path.join(out_dir, "metrics.json"),
                {"flow": flow.name, "status": "running", "pid": os.getpid(),
                 "host": platform.node(), "started": time.time()})
    recorder = None
    if cfg.record.enabled:
        from engine.record import Recorder

        recorder = Recorder(os.path.join(out_dir, "run.mcap"), images=bool(cfg.record.images),
                            downscale=int(cfg.record.downscale))
        recorder.metadata("run", run_metadata(cfg))
        recorder.metadata("config", {"yaml": OmegaConf.to_yaml(cfg, resolve=True)})
    result: dict[str, Any] = {"flow": flow.name, "status": "ok"}
    state = RunState(flow, cache, recorder, out_dir, seed=int(cfg.seed),
                     progress=Progress(enabled=not cfg.quiet),
                     record_cached=bool(cfg.record.get("cached", True)))
    try:
        with state.progress, blas_thread_limit(cfg.get("blas_threads", 0)):
            make_executor(cfg).run(state)
        state.record_cached_steps()
        failures = state.item_failures()
        if failures:
            result["failures"] = failures
            result["status"] = "failed" if len(failures) >= state.batch_size() else "partial"
    except DoorwayError as err:
        result.update(status="failed", error=str(err))
        raise
    except BaseException as err:  # Ctrl-C, a killed worker: say so, keep what finished
        result.update(status="interrupted", error=f"{type(err).__name__}: {err}")
        raise
    finally:
        try:
            metrics = state.metrics()
        except DoorwayError as err:  # a broken metrics step must not hide the first error
            from engine.artifacts import Metrics

            metrics = Metrics()
            result.setdefault("error", str(err))
        result["metrics"] = metrics.values
        result["unavailable"] = metrics.unavailable
        result["steps"] = {n: {"status": r.status, "seconds": round(r.seconds, 4),
                               **({"elements": r.elements, "cached_elements": r.cached_elements}
                                  if r.elements else {}), **({"error": r.error} if r.error else {})}
                           for n, r in state.reports.items()}
        result["wall_s"] = round(time.perf_counter() - t0, 3)
        _write_json(os.path.join(out_dir, "metrics.json"), result)
        if recorder is not None:
            recorder.log_json("/run/summary", result)
            recorder.close()
    return result


def _write_json(path: str, content: dict) -> None:
    """Replace `path` whole: a reader sees the old file or the new one, never half of it."""
    tmp = f"{path}.{os.getpid()}.tmp"
    with open(tmp, "w") as f:
        json.dump(content, f, indent=2, default=float)
    os.replace(tmp, path)


def run_status(result: dict[str, Any]) -> str:
    """A run folder's status from its metrics.json content: `running` only while its process
    lives (same host); a run killed outright is `interrupted`."""
    status = str(result.get("status", "?"))
    if status != "running":
        return status
    if result.get("host") == platform.node() and not _alive(int(result.get("pid", 0) or 0)):
        return "interrupted"
    return status


def _alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def run_metadata(cfg) -> dict[str, str]:
    versions = {}
    for pkg in PACKAGES:
        with contextlib.suppress(importlib.metadata.PackageNotFoundError):
            versions[pkg] = importlib.metadata.version(pkg)
    return {"flow": str(cfg.flow.name), "python": sys.version.split()[0],
            "platform": platform.platform(), "git_commit": git_commit(),
            "versions": json.dumps(versions), "argv": json.dumps(sys.argv)}


def git_commit() -> str:
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        out = subprocess.run(["git", "-C", here, "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=5)
        if out.returncode == 0:
            dirty = subprocess.run(["git", "-C", here, "status", "--porcelain", "-uno"],
                                   capture_output=True, text=True, timeout=5).stdout.strip()
            return out.stdout.strip() + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return "unknown"
