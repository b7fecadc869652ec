"""Prefect as an execution backend: each step (and each map element) is a Prefect task inside one
Prefect flow run, so retries, the Prefect UI and Prefect's task runners work.

Doorway's own cache stays the source of truth (Prefect caching is off and tasks return nothing
heavy): large arrays as Prefect results are slow, and the content-addressed cache is shared with the
local executor, so switching executors never recomputes anything. Without PREFECT_API_URL Prefect
starts a temporary server in this process (5-15 s); point PREFECT_API_URL at a long-running
`prefect server start` to share one server between runs and multirun jobs (see docs/architecture.md).
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass

from engine.errors import ConfigError
from engine.execute import Executor, RunState


def _quiet_prefect() -> None:
    os.environ.setdefault("PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS", "90")
    os.environ.setdefault("PREFECT_LOGGING_LEVEL", "WARNING")
    os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
    for name in ("httpx", "prefect", "prefect.server", "uvicorn"):
        logging.getLogger(name).setLevel(logging.WARNING)


@dataclass
class PrefectExecutor(Executor):
    task_runner: str = "thread"
    workers: int = 4
    retries: int = 0
    retry_delay_s: float = 0.0
    dask_address: str | None = None
    name = "prefect"

    def _runner(self):
        if self.task_runner == "thread":
            from prefect.task_runners import ThreadPoolTaskRunner

            return ThreadPoolTaskRunner(max_workers=self.workers)
        if self.task_runner == "dask":
            try:
                from prefect_dask import DaskTaskRunner
            except ImportError as err:
                raise ConfigError("executor.task_runner=dask needs prefect-dask: "
                                  "pip install 'doorway[prefect]'") from err
            if self.dask_address:
                return DaskTaskRunner(address=self.dask_address)
            # Threads, not processes: steps share this process's run state and recorder.
            return DaskTaskRunner(cluster_kwargs={"n_workers": 1, "threads_per_worker": self.workers,
                                                  "processes": False})
        raise ConfigError(f"executor.task_runner={self.task_runner!r}; use thread or dask")

    def run(self, state: RunState, targets: list[str] | None = None) -> None:
        _quiet_prefect()
        try:
            from prefect import flow, task
            from prefect.cache_policies import NONE
        except ImportError as err:
            raise ConfigError("executor=prefect needs prefect: pip install 'doorway[prefect]'") from err

        plan = state.plan(targets)
        planned = {s.name for s in plan}
        options = dict(cache_policy=NONE, persist_result=False, retries=self.retries,
                       retry_delay_seconds=self.retry_delay_s)

        @task(**options)
        def step_task(name: str) -> str:
            state.run_step(state.flow.steps[name])
            return name

        outputs: dict[str, dict[int, object]] = {}  # map step -> element index -> output

        @task(**options)
        def element_task(name: str, index: int, key: str) -> str:
            step = state.flow.steps[name]
            outputs[name][index] = state.run_element(step, index, state.value(step.over)[index], key)
            return key

        @flow(name=f"doorway-{state.flow.name}", task_runner=self._runner(), log_prints=False,
              validate_parameters=False)
        def prefect_flow() -> None:
            futures: dict[str, list] = {}
            for step in plan:
                wait = [f for up in step.upstream if up in planned for f in futures[up]]
                if not step.is_map:
                    futures[step.name] = [step_task.with_options(name=step.name).submit(
                        step.name, wait_for=wait)]
                    continue
                for fut in wait:  # the element count is known once the list exists
                    fut.wait()
                if any(state.reports[u].status == "failed" for u in step.upstream):
                    state.reports[step.name].status = "skipped"
                    futures[step.name] = []
                    continue
                t0 = time.perf_counter()
                items = state.map_items(step)
                outputs[step.name] = {}
                efuts = [element_task.with_options(name=f"{step.name}[{i}]").submit(
                    step.name, i, key) for i, _, key in items]
                for fut in efuts:
                    fut.wait()
                if all(f.state.is_completed() for f in efuts):
                    got = outputs.pop(step.name)
                    state.finish_map(step, [k for *_, k in items], [got[i] for i in range(len(items))],
                                     time.perf_counter() - t0)
                futures[step.name] = efuts
            for futs in futures.values():
                for fut in futs:
                    fut.wait()

        prefect_flow(return_state=True)
        for step in plan:  # a step Prefect never started (upstream failed) is reported as skipped
            if state.reports[step.name].status == "pending":
                state.reports[step.name].status = "skipped"
        error = state.first_error()
        if error is not None:
            raise error
