"""Per-item failure in a batch flow (engine.dag.Flow(item_failures=True)): an item whose step
raises an InputError fails alone, later maps over the same batch pass it on without running,
and a rerun retries it."""

import pytest

from engine.artifacts import ItemFailure, Metrics, artifact, failure_of, succeeded
from engine.cache import Cache
from engine.dag import Flow
from engine.errors import ConfigError, InputError, StepError
from engine.execute import LocalExecutor, RunState

BAD: set[str] = set()  # item names whose loading fails
CALLS: list[tuple[str, str]] = []  # (step, item) of every call that ran


@artifact
class Item:
    name: str
    value: int = 0


def items(params: dict) -> list[Item]:
    return [Item(n) for n in params["names"]]


def load(item: Item) -> Item:
    CALLS.append(("load", item.name))
    if item.name in BAD:
        raise InputError(f"{item.name}: unreadable\non two lines")
    if item.name == "config":
        raise ConfigError("a wrong key is the whole run's problem")
    return Item(item.name, len(item.name))


def double(item: Item, loaded: list[Item], ctx) -> Item:
    CALLS.append(("double", item.name))
    return Item(item.name, 2 * loaded[ctx.index].value)


def side(item: Item) -> Item:
    CALLS.append(("side", item.name))
    return item


def total(items: list[Item]) -> Metrics:
    return Metrics({"total": float(sum(i.value for i in succeeded(items)))},
                   {f"item/{i.name}": failure_of(i) for i in items if failure_of(i)})


def build(names, item_failures=True) -> Flow:
    flow = Flow("batch", None, item_failures=item_failures)
    spec = flow.step("items", items, params={"names": list(names)})
    loaded = flow.map("load", load, over=spec, item="item")
    # `side` maps over the batch's own list, `double` takes `load` beside it: both are aligned
    sides = flow.map("side", side, over=spec, item="item")
    doubled = flow.map("double", double, over=sides, item="item", inputs={"loaded": loaded})
    flow.step("total", total, inputs={"items": doubled}, metrics=True)
    return flow


def run(flow, root):
    state = RunState(flow, Cache(str(root), "on"), out_dir=str(root / "out"))
    LocalExecutor(2).run(state)
    return state


@pytest.fixture(autouse=True)
def _clean():
    BAD.clear()
    CALLS.clear()


def test_an_item_fails_alone_and_later_steps_pass_it_on(tmp_path):
    BAD.add("bb")
    state = run(build(["a", "bb", "ccc"]), tmp_path)
    out = state.value("double")
    assert [type(x) for x in out] == [Item, ItemFailure, Item]
    assert out[1] == ItemFailure("bb", "load", "bb: unreadable on two lines")  # one line
    assert ("double", "bb") not in CALLS  # its `load` element failed: never run
    assert ("side", "bb") in CALLS  # `side` does not take `load`: it runs
    m = state.metrics()
    assert m.values["total"] == 2 * (1 + 3) and m.unavailable["item/bb"].startswith("bb: unreadable")
    assert [(f["item"], f["step"]) for f in state.item_failures()] == [("bb", "load")]


def test_a_failed_item_is_retried_and_the_others_come_from_the_cache(tmp_path):
    BAD.add("bb")
    run(build(["a", "bb"]), tmp_path)
    BAD.clear()
    CALLS.clear()
    state = run(build(["a", "bb"]), tmp_path)
    assert ("load", "bb") in CALLS and ("double", "bb") in CALLS
    # "a" came through beside the failure: its elements were cached, `double`'s too (its
    # `loaded` input held the failure, but at bb's index, not a's)
    assert ("load", "a") not in CALLS and ("double", "a") not in CALLS
    assert state.metrics().values["total"] == 2 * (1 + 2) and not state.item_failures()


def test_a_config_error_fails_the_run(tmp_path):
    with pytest.raises(StepError, match="whole run"):
        run(build(["a", "config"]), tmp_path)


def test_without_item_failures_an_input_error_fails_the_step(tmp_path):
    BAD.add("bb")
    with pytest.raises(StepError, match="unreadable"):
        run(build(["a", "bb"], item_failures=False), tmp_path)


def test_aligned_inputs_are_maps_over_the_same_batch():
    flow = build(["a"])
    assert flow.steps["double"].batch == "items" and flow.steps["double"].aligned(flow) == ["loaded"]
    assert flow.steps["total"].aligned(flow) == []  # a reduce step gets whole lists
