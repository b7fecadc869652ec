"""`doorway bench engine`: executor overhead, cache cost, MCAP throughput.

- executor overhead: a flow of N independent tiny steps (cache off, so only scheduling, context
  and bookkeeping are measured), wall time / N; Prefect start-up (first flow run in a fresh
  process, ephemeral server included) is reported separately from its warm per-task overhead;
- cache: storing (miss) and loading (hit) one 640x480 RGB-D Frame;
- recording: one 640x480 image as JPEG CompressedImage, and a 640x480 depth as RawImage.
"""

from __future__ import annotations

import os
import shutil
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
        try:
            from engine.prefect_backend import PrefectExecutor

            t0 = time.perf_counter()
            executor_overhead(PrefectExecutor(workers=2), 1, root)
            result.add("Prefect start-up (first flow run, ephemeral server)",
                       time.perf_counter() - t0, "s", note="once per process; 0 with PREFECT_API_URL")
            warm = [executor_overhead(PrefectExecutor(workers=2), n, root) for _ in range(max(1, repeats // 2))]
            per_task = float(np.median(warm)) * 1e3
            result.add(f"Prefect warm overhead ({n} tasks)", per_task, "ms/task", "<= 10 ms", per_task <= 10.0)
        except ImportError:
            result.add("Prefect", float("nan"), "", note="prefect not installed")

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
