"""`doorway bench engine`: executor overhead, cache cost, MCAP throughput.

- executor overhead: a flow of N independent tiny steps (cache off, so only scheduling, context
  and bookkeeping are measured), wall time / N; Prefect start-up (first flow run in a fresh
  process, ephemeral server included) is reported separately from its warm per-task overhead,
  and that overhead is divided by the cost of N empty raw Prefect tasks (same task runner and
  workers, same task options) run alternately with it in this process: the engine's share of
  what Prefect costs. Without PREFECT_API_URL the temporary server gets a fresh database of its
  own, so the figures do not depend on how many runs ~/.prefect/prefect.db holds. On an install
  without the `prefect` extra the Prefect rows are skipped with a one-line note;
- cache: storing (miss) and loading (hit) one 640x480 RGB-D Frame;
- recording: one 640x480 image as JPEG CompressedImage, and a 640x480 depth as RawImage.
"""

from __future__ import annotations

import atexit
import importlib.util
import os
import shutil
import statistics
import tempfile
import time

import numpy as np
from omegaconf import OmegaConf

from engine.artifacts import Metrics
from engine.cache import Cache, digest
from engine.dag import Flow
from engine.execute import LocalExecutor, RunState
from engine.testing import samples
from flows.bench import BenchResult, median_time


def tiny(params: dict) -> Metrics:
    return Metrics({"i": float(params["i"])})


def tiny_flow(n: int) -> Flow:
    flow = Flow("bench-engine", OmegaConf.create({}))
    for i in range(n):
        flow.step(f"s{i}", tiny, params={"i": i})
    return flow


def executor_overhead(executor, n: int, root: str) -> float:
    state = RunState(tiny_flow(n), Cache(root, "off"), out_dir=root)
    t0 = time.perf_counter()
    executor.run(state)
    return (time.perf_counter() - t0) / n


def _empty() -> None:
    return None


def raw_prefect(n: int, workers: int = 2) -> float:
    """Seconds per task of a Prefect flow that submits `n` empty tasks and waits for them (the
    engine's task runner and task options, no engine)."""
    from prefect import flow, task
    from prefect.cache_policies import NONE
    from prefect.task_runners import ThreadPoolTaskRunner

    from engine.prefect_backend import expect_task_runs

    empty = task(_empty, cache_policy=NONE, persist_result=False)

    def body() -> None:
        for future in [empty.submit() for _ in range(n)]:
            future.wait()

    raw = flow(body, name="bench-raw-prefect", task_runner=ThreadPoolTaskRunner(max_workers=workers),
               validate_parameters=False)
    t0 = time.perf_counter()
    final = raw(return_state=True)
    seconds = (time.perf_counter() - t0) / n
    expect_task_runs(final.state_details.flow_run_id, n)  # the exit wait covers these too
    return seconds


def _private_server_database() -> None:
    """Point the temporary server Prefect starts (no PREFECT_API_URL) at a fresh database. It is
    removed at exit after the server stops: registered before the server starts, the removal
    runs after Prefect's own exit handler stops it."""
    if os.environ.get("PREFECT_API_URL") or os.environ.get("PREFECT_API_DATABASE_CONNECTION_URL"):
        return
    folder = tempfile.mkdtemp(prefix="doorway-bench-prefect-")
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    os.environ["PREFECT_API_DATABASE_CONNECTION_URL"] = \
        "sqlite+aiosqlite:///" + os.path.join(folder, "prefect.db")


def _prefect_rows(result: BenchResult, n: int, pairs: int, root: str) -> None:
    from engine.prefect_backend import PrefectExecutor, wait_for_server

    _private_server_database()
    t0 = time.perf_counter()
    executor_overhead(PrefectExecutor(workers=2), 1, root)
    result.add("Prefect start-up (first flow run, ephemeral server)",
               time.perf_counter() - t0, "s", note="once per process; 0 with PREFECT_API_URL")
    raw_prefect(n)  # warm both paths before timing
    executor_overhead(PrefectExecutor(workers=2), n, root)
    engine, raw, ratios, cpu = [], [], [], {"engine": [], "raw": []}

    def timed(which: str) -> float:
        c0 = time.process_time()
        seconds = raw_prefect(n) if which == "raw" else \
            executor_overhead(PrefectExecutor(workers=2), n, root)
        cpu[which].append((time.process_time() - c0) / n)
        return seconds

    for i in range(pairs):  # alternate the order so drift in the machine's load cancels
        order = ("raw", "engine") if i % 2 == 0 else ("engine", "raw")
        times = {which: timed(which) for which in order}
        engine.append(times["engine"])
        raw.append(times["raw"])
        ratios.append(times["engine"] / times["raw"])
    recorded = wait_for_server()  # before the server stops at exit, not inside a timing
    per_task = statistics.median(engine) * 1e3
    per_raw = statistics.median(raw) * 1e3
    ratio = statistics.median(ratios)
    result.add(f"Prefect warm overhead ({n} tasks)", per_task, "ms/task", "<= 10 ms", per_task <= 10.0)
    result.add(f"raw Prefect, {n} empty tasks", per_raw, "ms/task",
               note="thread runner, 2 workers, submit + wait, no caching or result persistence")
    result.add("Prefect overhead over raw Prefect", ratio, "x", "<= 1.2", ratio <= 1.2,
               note=f"median of {pairs} back-to-back pairs (engine / raw), "
                    f"range {min(ratios):.2f}-{max(ratios):.2f}; this process's CPU per task "
                    f"{statistics.median(cpu['engine']) * 1e3:.1f} / "
                    f"{statistics.median(cpu['raw']) * 1e3:.1f} ms (server excluded)"
                    + ("" if recorded else "; the server was still recording task runs"))


def run(args: list[str], quick: bool = False) -> BenchResult:
    root = tempfile.mkdtemp(prefix="doorway-bench-")
    try:
        return _measure(args, quick, root)
    finally:  # caches, run records and an MCAP file: tens of MB per run
        shutil.rmtree(root, ignore_errors=True)


def _measure(args: list[str], quick: bool, root: str) -> BenchResult:
    result = BenchResult("engine")
    n = 200 if quick else 1000
    repeats = 3 if quick else 5

    local = [executor_overhead(LocalExecutor(workers=2), n, root) for _ in range(repeats)]
    per_step = float(np.median(local)) * 1e3
    result.add(f"local executor overhead ({n} steps)", per_step, "ms/step", "<= 1 ms", per_step <= 1.0)

    if "--no-prefect" not in args:
        if importlib.util.find_spec("prefect") is None:
            print("note: Prefect rows skipped: prefect is not installed (pip install 'doorway[prefect]')")
        else:
            _prefect_rows(result, 50 if quick else 200, 3 if quick else 9, root)

    cache = Cache(os.path.join(root, "cache"))
    frame = samples.frame(640, 480)
    # A textured frame like a render (white noise would be JPEG's worst case, not a render's).
    frame.image = samples.textured_image(640, 480)
    keys = iter(digest(i) for i in range(10_000))
    miss = median_time(lambda: cache.put(next(keys), frame), repeats=repeats * 2)
    key = digest("hit")
    cache.put(key, frame)
    hit = median_time(lambda: cache.has(key) and cache.get(key), repeats=repeats * 4)
    result.add("cache miss: store a 640x480 RGB-D frame", miss * 1e3, "ms")
    result.add("cache hit: load a 640x480 RGB-D frame", hit * 1e3, "ms", "<= 10 ms", hit * 1e3 <= 10.0)

    from engine.record import Recorder

    rec = Recorder(os.path.join(root, "bench.mcap"))
    image = frame.image
    jpeg = median_time(lambda: rec.log_image("/bench/image", image), repeats=repeats * 10)
    depth = median_time(lambda: rec.log_depth("/bench/depth", frame.depth), repeats=repeats * 10)
    rec.close()
    result.add("record a 640x480 image (JPEG CompressedImage)", jpeg * 1e3, "ms", "<= 5 ms", jpeg * 1e3 <= 5.0,
               note=f"{1 / jpeg:.0f} images/s")
    result.add("record a 640x480 depth (RawImage 32FC1)", depth * 1e3, "ms")
    return result
