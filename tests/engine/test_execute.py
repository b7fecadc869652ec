
import numpy as np
import pytest
from omegaconf import OmegaConf

import toyplugins
from engine.artifacts import Frame, InpaintRequest, Metrics
from engine.cache import Cache
from engine.dag import Flow, StepContext
from engine.errors import InputError, StepError
from engine.execute import LocalExecutor, RunState
from engine.stages import Inpainter
from engine.testing import samples
from engine.testing.contracts import _same

CALLS = {"views": 0}
FAIL: set[int] = set()  # element indices that fail, like a transient crash (not part of any key)


def views(params: dict) -> list[Frame]:
    CALLS["views"] += 1
    return [samples.frame(seed=i) for i in range(params["n"])]


def fill(view: Frame, inpainter: Inpainter, ctx: StepContext) -> Frame:
    if ctx.index in FAIL:
        raise InputError(f"element {ctx.index} fails on purpose")
    return inpainter.inpaint(InpaintRequest(view=view, candidates=1))[0]


def score(views: list[Frame], filled: list[Frame], params: dict) -> Metrics:
    err = np.mean([np.abs(f.image - v.image).mean() for v, f in zip(views, filled, strict=True)])
    return Metrics({"err": float(err) * params["gain"]})


def make_flow(n=4, gain=1.0, level=0.5):
    toyplugins.register()
    cfg = OmegaConf.create({"inpainter": {"_target_": "toyplugins.MeanFill", "level": level}})
    flow = Flow("exec", cfg)
    v = flow.step("views", views, params={"n": n})
    f = flow.map("fill", fill, over=v, item="view", plugins={"inpainter": "inpainter"})
    flow.step("score", score, inputs={"views": v, "filled": f}, params={"gain": gain}, metrics=True)
    return flow


def run(flow, root, mode="on", executor=None):
    state = RunState(flow, Cache(str(root), mode), out_dir=str(root / "out"))
    (executor or LocalExecutor(2)).run(state)
    return state


def test_runs_and_caches(tmp_path):
    before = toyplugins.CALLS["inpaint"]
    s1 = run(make_flow(), tmp_path)
    assert {k: r.status for k, r in s1.reports.items()} == {"views": "ran", "fill": "ran", "score": "ran"}
    assert toyplugins.CALLS["inpaint"] - before == 4
    s2 = run(make_flow(), tmp_path)
    assert s2.reports["score"].status == "cached" and s2.metrics().values == s1.metrics().values
    assert toyplugins.CALLS["inpaint"] - before == 4  # nothing recomputed


def test_downstream_sweep_does_not_recompute_upstream(tmp_path):
    run(make_flow(gain=1.0), tmp_path)
    calls = (CALLS["views"], toyplugins.CALLS["inpaint"])
    s = run(make_flow(gain=3.0), tmp_path)
    assert (CALLS["views"], toyplugins.CALLS["inpaint"]) == calls
    assert s.reports["score"].status == "ran" and s.reports["fill"].status == "cached"
    assert np.isclose(s.metrics().values["err"], 3 * run(make_flow(gain=1.0), tmp_path).metrics().values["err"])


def test_failure_keeps_finished_work_and_resumes(tmp_path):
    FAIL.add(2)
    try:
        with pytest.raises(StepError, match=r"fill\[2\].*fails on purpose"):
            run(make_flow(), tmp_path)
    finally:
        FAIL.clear()
    before, views_before = toyplugins.CALLS["inpaint"], CALLS["views"]
    s = run(make_flow(), tmp_path)
    assert s.reports["views"].status == "cached" and CALLS["views"] == views_before
    assert s.reports["fill"].cached_elements == 3 and toyplugins.CALLS["inpaint"] - before == 1


def test_interrupted_map_resumes_from_cached_elements(tmp_path):
    flow = make_flow()
    state = RunState(flow, Cache(str(tmp_path)), out_dir=str(tmp_path))
    state.plan()
    state.run_step(flow.steps["views"])
    items = state.map_items(flow.steps["fill"])
    for i, item, key in items[:3]:  # three of four elements finish, then the run "dies"
        state.run_element(flow.steps["fill"], i, item, key)
    before = toyplugins.CALLS["inpaint"]
    s = run(make_flow(), tmp_path)
    assert s.reports["fill"].cached_elements == 3 and toyplugins.CALLS["inpaint"] - before == 1


def test_refresh_and_off(tmp_path):
    run(make_flow(), tmp_path)
    before = toyplugins.CALLS["inpaint"]
    s = run(make_flow(), tmp_path, mode="refresh")
    assert s.reports["fill"].status == "ran" and toyplugins.CALLS["inpaint"] - before == 4
    off_root = tmp_path / "off"
    s = run(make_flow(), off_root, mode="off")
    assert s.reports["score"].status == "ran" and not off_root.exists()


def test_failure_skips_dependents_but_not_independent_steps(tmp_path):
    toyplugins.register()
    cfg = OmegaConf.create({})
    flow = Flow("branches", cfg)

    def boom() -> Metrics:
        raise RuntimeError("kaput")

    def fine() -> Metrics:
        return Metrics({"ok": 1.0})

    def after(m: Metrics) -> Metrics:
        return m

    b = flow.step("boom", boom)
    flow.step("after", after, inputs={"m": b})
    flow.step("fine", fine, metrics=True)
    state = RunState(flow, Cache(str(tmp_path)), out_dir=str(tmp_path))
    with pytest.raises(StepError, match="step 'boom' failed: RuntimeError: kaput"):
        LocalExecutor(2).run(state)
    assert state.reports["after"].status == "skipped" and state.reports["fine"].status == "ran"
    assert Cache(str(tmp_path)).has(flow.steps["fine"].key)


@pytest.mark.prefect
@pytest.mark.parametrize("runner", ["thread", "dask"])
def test_prefect_gives_identical_results(tmp_path, runner):
    from engine.prefect_backend import PrefectExecutor

    if runner == "dask":
        pytest.importorskip("prefect_dask")
    local = run(make_flow(n=3), tmp_path / "a")
    pref = run(make_flow(n=3), tmp_path / "b", executor=PrefectExecutor(task_runner=runner, workers=2))
    assert pref.reports["fill"].status == "ran" and pref.reports["fill"].elements == 3
    assert _same(local.values["fill"], pref.values["fill"])
    assert local.metrics().values == pref.metrics().values
    # and Prefect reads what the local executor cached
    again = run(make_flow(n=3), tmp_path / "a", executor=PrefectExecutor(task_runner=runner, workers=2))
    assert again.reports["score"].status == "cached"


@pytest.mark.prefect
def test_prefect_reports_a_failing_element(tmp_path):
    from engine.prefect_backend import PrefectExecutor

    FAIL.add(1)
    try:
        with pytest.raises(StepError, match=r"fill\[1\].*fails on purpose"):
            run(make_flow(n=3), tmp_path, executor=PrefectExecutor(workers=2))
    finally:
        FAIL.clear()
    s = run(make_flow(n=3), tmp_path, executor=PrefectExecutor(workers=2))
    assert s.reports["fill"].cached_elements == 2


def _entry_of(state, name):
    return state.flow.steps[name].key


def test_a_map_element_pruned_from_the_cache_is_recomputed_alone(tmp_path):
    import shutil

    s1 = run(make_flow(), tmp_path)
    cache = Cache(str(tmp_path))
    elements = cache.get(_entry_of(s1, "fill")).data["elements"]
    shutil.rmtree(cache.path(elements[2]))  # as `doorway cache prune` would, minus the map entry
    shutil.rmtree(cache.path(_entry_of(s1, "score")))
    before = toyplugins.CALLS["inpaint"]
    s2 = run(make_flow(), tmp_path)
    assert toyplugins.CALLS["inpaint"] - before == 1
    assert s2.metrics().values == s1.metrics().values and cache.exists(elements[2])


def test_an_entry_removed_after_planning_is_computed_when_needed(tmp_path, monkeypatch):
    import shutil

    s1 = run(make_flow(), tmp_path)
    cache = Cache(str(tmp_path))
    gone = _entry_of(s1, "views")
    shutil.rmtree(cache.path(gone))
    shutil.rmtree(cache.path(_entry_of(s1, "score")))
    real_has = Cache.has
    # the planner saw the entry (it was removed between planning and loading)
    monkeypatch.setattr(Cache, "has", lambda self, key: key == gone or real_has(self, key))
    before = CALLS["views"]
    s2 = run(make_flow(), tmp_path)
    assert CALLS["views"] - before == 1 and s2.reports["views"].status == "ran"
    assert s2.metrics().values == s1.metrics().values
