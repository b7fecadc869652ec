"""Running a flow: planning against the cache, running steps, and the in-process executor.

Planning walks back from the flow's outputs: a step whose key is cached is loaded (only if someone
needs its value), anything else runs and needs its inputs. So a re-run after an interruption
resumes where it stopped, and a sweep over a downstream parameter recomputes only what is below it.
The same `RunState` serves the local executor here and the Prefect backend (engine.prefect_backend).
"""

from __future__ import annotations

import concurrent.futures as cf
import functools
import inspect
import os
import queue
import threading
import time
import typing
from dataclasses import dataclass, field
from typing import Any

from engine.artifacts import Blob, ItemFailure, Metrics, contains_failure, failure_of
from engine.cache import Cache, digest
from engine.dag import Flow, Step, StepContext, compute_keys, element_key
from engine.errors import ConfigError, DoorwayError, StepError
from engine.progress import Progress
from engine.registry import instantiate


@dataclass
class StepReport:
    status: str = "pending"  # pending | ran | cached | failed | skipped
    seconds: float = 0.0
    elements: int = 0
    cached_elements: int = 0
    error: str = ""
    exception: StepError | None = None


class RunState:
    """Everything one flow run shares between its steps (thread-safe)."""

    def __init__(self, flow: Flow, cache: Cache, recorder=None, out_dir: str = ".", seed: int = 0,
                 progress: Progress | None = None, record_cached: bool = True):
        compute_keys(flow, cache.fingerprint)
        self.flow = flow
        self.cache = cache
        self.recorder = recorder
        self.out_dir = out_dir
        self.seed = seed
        self.progress = progress or Progress(enabled=False)
        self.record_cached = record_cached
        self.values: dict[str, Any] = {}
        self.element_keys: dict[str, list[str]] = {}
        self.element_outputs: dict[str, dict[int, Any]] = {}  # map step -> index -> output
        self.reports: dict[str, StepReport] = {s: StepReport() for s in flow.steps}
        self._plugins: dict[str, Any] = {}
        self.tainted: set[str] = set()  # steps whose output holds or derives from a failed item
        self.tainted_elements: set[tuple[str, int]] = set()  # (map step, index) of those elements
        self.failures: list[dict[str, Any]] = []  # failed items: {item, step, index, error}
        self._lock = threading.RLock()
        self._step_locks = {s: threading.Lock() for s in flow.steps}

    # planning ------------------------------------------------------------------------------
    def plan(self, targets: list[str] | None = None) -> list[Step]:
        """The steps that must run, in order; cached steps are marked and loaded lazily."""
        flow = self.flow
        wanted = set(targets or [])
        if not targets:
            consumed = {up for s in flow.order() for up in s.upstream}
            wanted = {s.name for s in flow.order() if s.name not in consumed or s.metrics}
            if self.recorder is not None and self.record_cached:
                wanted |= {s.name for s in flow.order() if s.record is not None}
        to_run: set[str] = set()

        def need(name: str) -> None:
            step = flow.steps[name]
            if name in to_run or self.reports[name].status == "cached":
                return
            if step.cache and self.cache.has(step.key):
                self.reports[name].status = "cached"
                return
            to_run.add(name)
            for up in step.upstream:
                need(up)

        for name in wanted:
            need(name)
        for name, report in self.reports.items():
            if report.status == "pending" and name not in to_run:
                report.status = "unused"  # cached upstream of a cached step: never loaded
        return [s for s in flow.order() if s.name in to_run]

    # values --------------------------------------------------------------------------------
    def value(self, name: str) -> Any:
        with self._step_locks[name]:
            if name not in self.values:
                step = self.flow.steps[name]
                status = self.reports[name].status
                if status in ("cached", "unused") and not self._stored_whole(step):
                    # planned as cached (or not needed) but gone since: removed by a concurrent
                    # `doorway cache prune`, or never stored upstream of a cached step
                    self._compute_here(step)
                    return self.values[name]
                # "ran" without a value: it ran in another process (a Dask worker) and wrote
                # its result to the cache
                if status not in ("cached", "ran", "unused") or not self.cache.exists(step.key):
                    raise DoorwayError(f"internal: value of '{name}' requested before it ran")
                t0 = time.perf_counter()
                stored = self.cache.get(step.key)
                if step.is_map:
                    keys = stored.data["elements"]
                    self.element_keys[name] = keys
                    stored = [self.cache.get(k) for k in keys]
                self.values[name] = stored
                self.reports[name].seconds = time.perf_counter() - t0
                self._record(step, stored)
        return self.values[name]

    def _stored_whole(self, step: Step) -> bool:
        """Whether the step's entry (and, for a map, every element's) is in the cache."""
        if not (step.cache and self.cache.usable(step.key)):
            return False
        if not step.is_map:
            return True
        try:
            keys = self.cache.get(step.key).data["elements"]
        except DoorwayError:
            return False
        return all(self.cache.usable(k) for k in keys)

    def _compute_here(self, step: Step) -> None:
        """Run a step on the calling thread (its inputs are loaded or computed the same way);
        elements of a map that are still cached are loaded, not recomputed."""
        if not step.is_map:
            self.run_step(step)
            return
        t0 = time.perf_counter()
        items = self.map_items(step)
        outputs = [self.run_element(step, i, item, key) for i, item, key in items]
        self.finish_map(step, [key for *_, key in items], outputs, time.perf_counter() - t0)

    def item_keys(self, name: str) -> list[str]:
        """Keys of the elements of a list-valued step (its own element keys for a map)."""
        if name not in self.element_keys:
            n = len(self.value(name))
            self.element_keys[name] = [digest(self.flow.steps[name].key, i) for i in range(n)]
        return self.element_keys[name]

    def plugin(self, slot: str) -> Any:
        with self._lock:
            if slot not in self._plugins:
                from omegaconf import OmegaConf

                self._plugins[slot] = instantiate(OmegaConf.select(self.flow.cfg, slot), slot=slot)
            return self._plugins[slot]

    # running -------------------------------------------------------------------------------
    def _call(self, step: Step, extra: dict[str, Any], index: int | None) -> Any:
        kwargs = {p: self.value(s) for p, s in step.inputs.items()}
        kwargs.update(extra)
        kwargs.update({p: self.plugin(slot) for p, slot in step.plugins.items()})
        params = _parameters(step.fn)
        if "params" in params:
            kwargs["params"] = _params(step.params)
        if "ctx" in params:
            kwargs["ctx"] = StepContext(step.name, self.seed, self.recorder,
                                        os.path.join(self.out_dir, step.name), index)
        out = step.fn(**kwargs)
        _check_output(step, out)
        return out

    def run_step(self, step: Step) -> None:
        """Run a plain step (not a map) and store its output."""
        report = self.reports[step.name]
        t0 = time.perf_counter()
        self.progress.start(step.name)
        try:
            out = self._call(step, {}, None)
            failed = self._taint(step, out)
            if step.cache:
                self.cache.put(step.key, out, {"step": step.name}, failure=failed)
        except BaseException as err:
            self._fail(step, err, t0)
            raise
        with self._lock:
            self.values[step.name] = out
        report.status, report.seconds = "ran", time.perf_counter() - t0
        self._record(step, out)
        self.progress.done(step.name, report.seconds)

    def map_items(self, step: Step) -> list[tuple[int, Any, str]]:
        over = self.value(step.over)
        keys = self.item_keys(step.over)
        self.reports[step.name].elements = len(over)
        self.progress.start(step.name, total=len(over))
        return [(i, x, element_key(step.key, i, keys[i])) for i, x in enumerate(over)]

    def run_element(self, step: Step, index: int, item: Any, key: str) -> Any:
        t0 = time.perf_counter()
        try:
            if step.cache and self.cache.has(key):
                out = self.cache.get(key)
                self.reports[step.name].cached_elements += 1
            else:
                out = self._failed_before(step, item, index) or self._call_isolated(step, item, index)
                failed = self._taint(step, out, item, index)
                if step.cache:
                    self.cache.put(key, out, {"step": step.name, "index": index}, failure=failed)
        except BaseException as err:
            self._fail(step, err, t0, index)
            raise
        self.progress.advance(step.name)
        return out

    def _failed_before(self, step: Step, item: Any, index: int) -> ItemFailure | None:
        """In a flow with item failures: the failure this item already is (its item, or its
        element of an input mapped over the same batch), passed on instead of running."""
        if not self.flow.item_failures:
            return None
        if isinstance(item, ItemFailure):
            return item
        for pname in step.aligned(self.flow):
            element = self.value(step.inputs[pname])[index]
            if isinstance(element, ItemFailure):
                return element
        return None

    def _call_isolated(self, step: Step, item: Any, index: int) -> Any:
        """Run one element; in a flow with item failures, an item's bad input (a DoorwayError
        that is not a ConfigError: those concern the whole run) becomes its ItemFailure."""
        try:
            return self._call(step, {step.item: item}, index)
        except ConfigError:
            raise
        except DoorwayError as err:
            if not self.flow.item_failures:
                raise
            # named after the batch's own item (a home), whichever step it failed at
            name = getattr(self.value(step.batch)[index], "name", "") or f"{step.batch}[{index}]"
            return ItemFailure(str(name), step.name, " ".join(str(err).split()))

    def finish_map(self, step: Step, keys: list[str], outputs: list[Any], seconds: float) -> None:
        if contains_failure(outputs):
            with self._lock:
                self.tainted.add(step.name)
        if step.cache:
            self.cache.put(step.key, Blob(data={"elements": keys}), {"step": step.name, "map": True},
                           failure=self._inputs_failed(step) or step.name in self.tainted)
        with self._lock:
            self.values[step.name] = outputs
            self.element_keys[step.name] = keys
        report = self.reports[step.name]
        report.status, report.seconds = "ran", seconds
        self._record(step, outputs)
        self.progress.done(step.name, seconds)

    def _inputs_failed(self, step: Step, index: int | None = None) -> bool:
        """Whether an input of `step` holds or derives from a failed item. For element `index`
        of a flow with item failures, an input mapped over the same batch counts by its own
        element i only: a healthy item beside a failed one is cached as usual."""
        aligned = set(step.aligned(self.flow)) if index is not None and self.flow.item_failures else set()
        for pname, up in step.inputs.items():
            if pname not in aligned:
                if up in self.tainted or contains_failure(self.values.get(up)):
                    return True
                continue
            values = self.values.get(up)
            element = values[index] if isinstance(values, list) and index < len(values) else None
            if (up, index) in self.tainted_elements or failure_of(element):
                return True
        return False

    def _taint(self, step: Step, out: Any, item: Any = None, index: int | None = None) -> bool:
        """Whether `out` must not be served from the cache: it is a failed item, or it was
        computed from one (its item or an input). A failure that starts here is listed."""
        error = failure_of(out)
        derived = bool(failure_of(item)) or self._inputs_failed(step, index) or \
            (index is not None and (step.over, index) in self.tainted_elements)
        if error or derived:
            with self._lock:
                self.tainted.add(step.name)
                if index is not None:
                    self.tainted_elements.add((step.name, index))
                if error and not derived:
                    self.failures.append({"item": out.name, "step": step.name, "index": index,
                                          "error": error})
        return bool(error or derived)

    def item_failures(self) -> list[dict[str, Any]]:
        """Failed items, one per item (the earliest step it failed at), in flow order."""
        order = {name: i for i, name in enumerate(self.flow.steps)}
        seen: dict[str, dict[str, Any]] = {}
        for f in sorted(self.failures, key=lambda f: (order[f["step"]], f["index"] or 0)):
            seen.setdefault(f["item"], f)
        return list(seen.values())

    def batch_size(self) -> int:
        """How many items the flow's batch holds: the list the first map step runs over (1 for
        a flow without maps)."""
        first = next((s for s in self.flow.order() if s.is_map), None)
        if first is None:
            return 1
        try:
            return len(self.item_keys(first.over))
        except DoorwayError:
            return 1

    def _fail(self, step: Step, err: BaseException, t0: float, index: int | None = None) -> None:
        report = self.reports[step.name]
        report.status, report.seconds = "failed", time.perf_counter() - t0
        where = step.name if index is None else f"{step.name}[{index}]"
        report.exception = StepError(where, err)
        report.error = str(report.exception)
        self.progress.fail(step.name)
        if self.recorder is not None:
            self.recorder.log_json(f"/{step.name}/error", {"step": where, "error": report.error})

    def _record(self, step: Step, out: Any) -> None:
        if self.recorder is None:
            return
        try:
            if step.record is not None:
                step.record(self.recorder, f"/{step.name}", out)
            elif isinstance(out, Metrics):
                self.recorder.log_metrics(f"/{step.name}/metrics", out)
            self.recorder.flush()
        except Exception as err:  # noqa: BLE001 - recording never costs a result
            self.recorder.log_json("/recorder/error", {"step": step.name, "error": repr(err)})

    def record_cached_steps(self) -> None:
        """Record steps served from the cache (their record hooks), so a cached re-run still
        writes a complete run file."""
        if self.recorder is None or not self.record_cached:
            return
        for step in self.flow.order():
            if step.record is not None and self.reports[step.name].status == "cached":
                self.value(step.name)

    # results -------------------------------------------------------------------------------
    def metrics(self) -> Metrics:
        out = Metrics()
        for step in self.flow.order():
            if step.metrics and self.reports[step.name].status in ("ran", "cached"):
                value = self.value(step.name)
                values = value if isinstance(value, list) else [value]
                for v in values:
                    if isinstance(v, Metrics):
                        out = out.merged(v)
        return out

    def first_error(self) -> StepError | None:
        for rep in self.reports.values():
            if rep.exception is not None:
                return rep.exception
        return None


@functools.cache
def _parameters(fn) -> frozenset[str]:
    return frozenset(inspect.signature(fn).parameters)


def _params(params: Any) -> Any:
    try:
        from omegaconf import DictConfig, ListConfig, OmegaConf

        if isinstance(params, (DictConfig, ListConfig)):
            return OmegaConf.to_object(params)
    except ImportError:  # pragma: no cover
        pass
    return params


def _check_output(step: Step, out: Any) -> None:
    expected = step.output_type
    if step.is_map:
        expected = typing.get_args(expected)[0] if typing.get_args(expected) else Any
    origin = typing.get_origin(expected) or expected
    if isinstance(origin, type) and origin is not typing.Any and not isinstance(out, origin):
        raise DoorwayError(f"{step.fn.__name__}() returned {type(out).__name__}, "
                           f"its annotation says {getattr(origin, '__name__', origin)}")


class Executor:
    """Runs a plan; subclasses decide where steps execute."""

    name = "base"

    def run(self, state: RunState, targets: list[str] | None = None) -> None:
        raise NotImplementedError


@dataclass
class LocalExecutor(Executor):
    """In-process thread pool, no server: independent steps and map elements run concurrently."""

    workers: int = field(default_factory=lambda: os.cpu_count() or 2)
    name = "local"

    def run(self, state: RunState, targets: list[str] | None = None) -> None:
        plan = state.plan(targets)
        planned = {s.name for s in plan}
        # dependency counting: a step is submitted when its last planned input finishes
        waiting = {s.name: {u for u in s.upstream if u in planned} for s in plan}
        dependents: dict[str, list[Step]] = {s.name: [] for s in plan}
        for step in plan:
            for up in waiting[step.name]:
                dependents[up].append(step)
        futures: dict[cf.Future, tuple[Step, int | None]] = {}
        completed: queue.SimpleQueue[cf.Future] = queue.SimpleQueue()  # O(1) per finished task
        map_parts: dict[str, dict] = {}

        with cf.ThreadPoolExecutor(max_workers=max(1, self.workers)) as pool:

            def launch(fn, *args, tag) -> None:
                fut = pool.submit(fn, *args)
                futures[fut] = tag
                fut.add_done_callback(completed.put)

            def submit(step: Step) -> None:
                if not step.is_map:
                    launch(state.run_step, step, tag=(step, None))
                    return
                try:
                    items = state.map_items(step)
                except BaseException as err:  # noqa: BLE001 - e.g. a corrupt cache entry
                    state._fail(step, err, time.perf_counter())
                    fail(step)
                    return
                map_parts[step.name] = {"t0": time.perf_counter(), "keys": [k for *_, k in items],
                                        "out": [None] * len(items), "left": len(items)}
                if not items:
                    state.finish_map(step, [], [], 0.0)
                    finish(step)
                for i, item, key in items:
                    launch(state.run_element, step, i, item, key, tag=(step, i))

            def finish(step: Step) -> None:
                for down in dependents[step.name]:
                    waiting[down.name].discard(step.name)
                    if not waiting[down.name] and state.reports[down.name].status == "pending":
                        submit(down)

            def fail(step: Step) -> None:
                for down in dependents[step.name]:
                    if state.reports[down.name].status == "pending":
                        state.reports[down.name].status = "skipped"
                        fail(down)

            for step in plan:
                if not waiting[step.name]:
                    submit(step)
            while futures:
                fut = completed.get()
                step, index = futures.pop(fut)
                if fut.exception() is not None:
                    if step.name in map_parts:
                        map_parts[step.name]["left"] = -1  # never finishes
                    fail(step)
                    continue
                if index is None:
                    finish(step)
                    continue
                part = map_parts[step.name]
                part["out"][index] = fut.result()
                part["left"] -= 1
                if part["left"] == 0:
                    state.finish_map(step, part["keys"], part["out"], time.perf_counter() - part["t0"])
                    finish(step)
        error = state.first_error()
        if error is not None:
            raise error
