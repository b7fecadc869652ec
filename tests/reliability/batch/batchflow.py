"""A batch flow for the reliability tests: a list of item files -> load each (an item that
raises an InputError fails alone, as panofloor's homes do) -> a summary. Importable as `batchflow` with this folder on
sys.path; its preset is batchconf/flow/batch.yaml."""

from __future__ import annotations

import time

from engine.artifacts import ItemFailure, Metrics, artifact, succeeded
from engine.dag import Flow
from engine.errors import InputError


@artifact
class BatchItem:
    name: str
    path: str = ""
    text: str = ""


def list_items(params: dict) -> list[BatchItem]:
    return [BatchItem(name=p.rsplit("/", 1)[-1], path=p) for p in params["files"]]


def load_item(item: BatchItem, params: dict) -> BatchItem:
    time.sleep(float(params.get("sleep_s", 0)))
    try:
        with open(item.path) as f:
            text = f.read()
    except OSError as err:
        raise InputError(f"{item.path}: {err.strerror}") from err
    if text.startswith("corrupt"):
        raise InputError(f"{item.path} is not a readable item")
    return BatchItem(item.name, item.path, text=text)


def upper(item: BatchItem) -> BatchItem:
    return BatchItem(item.name, item.path, text=item.text.upper())


def summary(items: list[BatchItem]) -> Metrics:
    ok = succeeded(items)
    return Metrics({"items_ok": float(len(ok)), "chars": float(sum(len(i.text) for i in ok))},
                   unavailable={f"item/{i.name}": i.error for i in items if isinstance(i, ItemFailure)})


def build(cfg) -> Flow:
    flow = Flow("batch", cfg, item_failures=True)
    items = flow.step("items", list_items, params=cfg.batch)
    loaded = flow.map("load", load_item, over=items, item="item", params=cfg.batch)
    shouted = flow.map("upper", upper, over=loaded, item="item")
    flow.step("summary", summary, inputs={"items": shouted}, metrics=True)
    return flow
