"""Prefect as an execution backend: each step (and each map element) is a Prefect task inside one
Prefect flow run, so retries, the Prefect UI and Prefect's task runners work.

Doorway's own cache stays the source of truth (Prefect caching is off and tasks return only keys):
large arrays as Prefect results are slow, and the content-addressed cache is shared with the local
executor, so switching executors never recomputes anything. Tasks are module-level functions of
(run id, config, step): in this process they find the live run state; in a Dask worker process
they rebuild the flow from the config and exchange results through the (shared) cache, so the
Dask task runner works with a threaded local cluster and with a remote scheduler alike.

Without PREFECT_API_URL Prefect starts a temporary server in this process (5-15 s); point
PREFECT_API_URL at a long-running `prefect server start` to share one server between runs and
multirun jobs (docs/architecture.md). That temporary server records task runs from the events the
tasks emit, behind them; it is told to write them in batches, and at exit the process waits until
it has recorded every task run before Prefect stops it (stopped mid-write it loses the last states
and prints tracebacks).
"""

from __future__ import annotations

import atexit
import logging
import os
import threading
import time
import uuid
from dataclasses import dataclass

from engine.errors import ConfigError, DoorwayError, StepError
from engine.execute import Executor, RunState

_LIVE: dict[str, RunState] = {}  # run id -> state, for tasks that run in this process
_LIVE_LOCK = threading.Lock()
_FINISHED: dict[str, int] = {}  # flow run id -> its task runs that ended in a final state (exit wait)
_TERMINAL = ["COMPLETED", "FAILED", "CRASHED", "CANCELLED"]
_EXIT_WAIT_REGISTERED = False
EXIT_STALL_S = 10.0
"""At exit, stop waiting for the temporary server once it has recorded nothing new for this long."""


def _quiet_prefect() -> None:
    os.environ.setdefault("PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS", "90")
    os.environ.setdefault("PREFECT_LOGGING_LEVEL", "WARNING")
    os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
    # The temporary server inherits these. Its defaults write one row per task-run event (3 per
    # task) and fall minutes behind a flow of a few hundred small tasks while taking CPU from them;
    # batches of 100 keep it within a second or two of the tasks.
    os.environ.setdefault("PREFECT_SERVER_SERVICES_TASK_RUN_RECORDER_BATCH_SIZE", "100")
    os.environ.setdefault("PREFECT_SERVER_SERVICES_TASK_RUN_RECORDER_FLUSH_INTERVAL", "1")
    for name in ("httpx", "prefect", "prefect.server", "uvicorn", "distributed"):
        logging.getLogger(name).setLevel(logging.WARNING)


def _uses_temporary_server() -> bool:
    from prefect.settings import get_current_settings

    return not get_current_settings().api.url


def _recorded(client, flow_run_ids: list[str]) -> int:
    """Task runs of these flow runs that the server has recorded in a final state."""
    response = client.request("POST", "/task_runs/count", json={
        "flow_runs": {"id": {"any_": flow_run_ids}},
        "task_runs": {"state": {"type": {"any_": _TERMINAL}}}})
    response.raise_for_status()
    return int(response.json())


def expect_task_runs(flow_run_id, count: int) -> None:
    """Count `count` finished task runs of a Prefect flow run this process ran outside the
    executor (a benchmark's raw flows) in the exit wait."""
    _FINISHED[str(flow_run_id)] = _FINISHED.get(str(flow_run_id), 0) + int(count)
    _register_exit_wait()


def wait_for_server(stall_s: float = EXIT_STALL_S) -> bool:
    """Wait until Prefect's server has recorded every task run this process finished, as long
    as it keeps recording (at most `stall_s` seconds without progress). True when it has."""
    if not _FINISHED:
        return True
    expected = sum(_FINISHED.values())
    try:
        from prefect.client.orchestration import get_client

        with get_client(sync_client=True) as client:
            last, last_change = -1, time.monotonic()
            while True:
                done = _recorded(client, list(_FINISHED))
                if done >= expected:
                    _FINISHED.clear()
                    return True
                now = time.monotonic()
                if done != last:
                    last, last_change = done, now
                elif now - last_change > stall_s:
                    return False
                time.sleep(0.1)
    except Exception:  # noqa: BLE001 - a server that is already gone has nothing left to record
        return False


def _register_exit_wait() -> None:
    """Registered after the first flow run, that is after Prefect registered the stop of its
    temporary server, so it runs first (atexit runs last-registered first)."""
    global _EXIT_WAIT_REGISTERED
    if not _EXIT_WAIT_REGISTERED and _uses_temporary_server():
        atexit.register(wait_for_server)
        _EXIT_WAIT_REGISTERED = True


def _state(run_id: str, cfg, cache_dir: str, cache_mode: str, seed: int) -> RunState:
    with _LIVE_LOCK:
        state = _LIVE.get(run_id)
        if state is None:  # a worker in another process: same flow, same keys, shared cache
            from engine.cache import Cache, settings
            from engine.dag import build_flow

            if cache_mode == "off":
                raise ConfigError("steps on remote Dask workers exchange results through the "
                                  "cache: run with cache=on or refresh, on a shared file system")
            from omegaconf import OmegaConf

            config = OmegaConf.create(cfg)
            cache = Cache(cache_dir, cache_mode, settings(config.get("cache", "on"))[1])
            state = RunState(build_flow(config), cache, seed=seed)
            state.plan()
            _LIVE[run_id] = state
        return state


# The task functions reach module state through an import inside the body: Prefect's Dask path
# may pickle them by value, and a by-value function must not capture the locks held at module level.
def _run_step(run_id, cfg, cache_dir, cache_mode, seed, name: str) -> str:
    from engine import prefect_backend as backend

    state = backend._state(run_id, cfg, cache_dir, cache_mode, seed)
    state.run_step(state.flow.steps[name])
    return state.flow.steps[name].key


def _run_element(run_id, cfg, cache_dir, cache_mode, seed, name: str, index: int, key: str) -> str:
    from engine import prefect_backend as backend

    state = backend._state(run_id, cfg, cache_dir, cache_mode, seed)
    step = state.flow.steps[name]
    out = state.run_element(step, index, state.value(step.over)[index], key)
    state.element_outputs.setdefault(name, {})[index] = out
    return key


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
            return DaskTaskRunner(cluster_kwargs={"n_workers": 1, "threads_per_worker": self.workers,
                                                  "processes": False, "dashboard_address": None})
        raise ConfigError(f"executor.task_runner={self.task_runner!r}; use thread or dask")

    def run(self, state: RunState, targets: list[str] | None = None) -> None:
        _quiet_prefect()
        try:
            from prefect import flow, task
            from prefect.cache_policies import NONE
        except ImportError as err:
            raise ConfigError("executor=prefect needs prefect: pip install 'doorway[prefect]'") from err
        from omegaconf import OmegaConf

        run_id = uuid.uuid4().hex
        # plain values only: the config travels as YAML text
        cfg_yaml = OmegaConf.to_yaml(state.flow.cfg) if state.flow.cfg is not None else "{}"
        options = dict(cache_policy=NONE, persist_result=False, retries=self.retries,
                       retry_delay_seconds=self.retry_delay_s)
        _RUNS[run_id] = _PrefectRun(state, state.plan(targets),
                                    (run_id, cfg_yaml, state.cache.root, state.cache.mode, state.seed),
                                    # run names come from the parameters: no Task copy per submission
                                    task(_run_step, task_run_name="{name}", **options),
                                    task(_run_element, task_run_name="{name}[{index}]", **options))
        with _LIVE_LOCK:
            _LIVE[run_id] = state
        # The flow body is a module-level function of the run id: Prefect serialises the flow run
        # context for Dask, and a closure over the run state (locks, recorder) would not pickle.
        prefect_flow = flow(_flow_body, name=f"doorway-{state.flow.name}", task_runner=self._runner(),
                            log_prints=False, validate_parameters=False)
        try:
            final = prefect_flow(run_id, return_state=True)
            flow_run_id = getattr(getattr(final, "state_details", None), "flow_run_id", None)
            if flow_run_id is not None:
                _FINISHED[str(flow_run_id)] = _RUNS[run_id].finished
            _register_exit_wait()
        finally:
            _RUNS.pop(run_id, None)
            with _LIVE_LOCK:
                _LIVE.pop(run_id, None)
        error = state.first_error()
        if error is not None:
            raise error


@dataclass
class _PrefectRun:
    state: RunState
    plan: list
    args: tuple
    step_task: object
    element_task: object
    finished: int = 0
    """Task runs that ended in a final state (what the server will record)."""

    def settle(self, step, futures) -> bool:
        """Wait for a step's futures; record a failure Prefect saw in another process."""
        state = self.state
        if any(state.reports[u].status in ("failed", "skipped") for u in step.upstream):
            for fut in futures:
                fut.wait()
            state.reports[step.name].status = "skipped"
            return False
        ok = True
        for fut in futures:
            fut.wait()
            if not fut.state.is_completed():
                ok = False
                report = state.reports[step.name]
                if report.exception is None:
                    err = fut.state.result(raise_on_failure=False)
                    report.status = "failed"
                    report.exception = StepError(
                        step.name, err if isinstance(err, BaseException) else DoorwayError(str(err)))
                    report.error = str(report.exception)
        if ok and state.reports[step.name].status == "pending":
            state.reports[step.name].status = "ran"  # it ran in a worker process
        return ok

    def execute(self) -> None:
        state, planned = self.state, {s.name for s in self.plan}
        futures: dict[str, list] = {}
        for step in self.plan:
            upstream = [u for u in step.upstream if u in planned]
            wait = [f for up in upstream for f in futures[up]]
            if not step.is_map:
                futures[step.name] = [self.step_task.submit(*self.args, step.name, wait_for=wait)]
                continue
            for up in upstream:  # the element count is known once the list exists
                self.settle(state.flow.steps[up], futures[up])
            if any(state.reports[u].status in ("failed", "skipped") for u in upstream):
                state.reports[step.name].status = "skipped"
                futures[step.name] = []
                continue
            t0 = time.perf_counter()
            items = state.map_items(step)
            efuts = [self.element_task.submit(*self.args, step.name, i, key) for i, _, key in items]
            if self.settle(step, efuts):
                done = state.element_outputs.pop(step.name, {})
                outputs = [done[i] if i in done else state.cache.get(key) for i, _, key in items]
                state.finish_map(step, [k for *_, k in items], outputs, time.perf_counter() - t0)
            futures[step.name] = efuts
        for step in self.plan:
            self.settle(step, futures[step.name])
        self.finished = sum(bool(f.state.is_final()) for fs in futures.values() for f in fs)


_RUNS: dict[str, _PrefectRun] = {}


def _flow_body(run_id: str) -> None:
    from engine import prefect_backend as backend

    backend._RUNS[run_id].execute()
