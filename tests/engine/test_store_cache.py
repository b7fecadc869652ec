import json
import multiprocessing as mp
import os

import numpy as np
import pytest

from engine import store
from engine.artifacts import Metrics, artifact
from engine.cache import Cache, digest
from engine.errors import ConfigError, InputError
from engine.testing import samples
from engine.testing.contracts import _same


def test_artifacts_round_trip_without_pickles(tmp_path):
    value = {"scene": samples.box_room_scene(), "frames": [samples.frame(), samples.frame(seed=1)],
             "pano": samples.panorama(), "m": Metrics({"a": 1.0}, {"lpips": "no weights"})}
    store.save(value, str(tmp_path))
    back = store.load(str(tmp_path))
    assert _same(back["scene"], value["scene"]) and _same(back["frames"], value["frames"])
    assert back["m"].unavailable == {"lpips": "no weights"}
    files = list((tmp_path / "arrays").glob("*.npy"))
    assert len(files) > 5
    for f in files:  # would raise on pickled object arrays
        np.load(f, allow_pickle=False)
    json.loads((tmp_path / "artifact.json").read_text())


def test_unregistered_types_are_refused(tmp_path):
    class Plain:
        pass

    with pytest.raises(TypeError, match="cannot store"):
        store.save(Plain(), str(tmp_path))
    with pytest.raises(TypeError, match="object arrays"):
        store.save(np.array([object()]), str(tmp_path))


def test_corrupt_entry_names_the_folder(tmp_path):
    (tmp_path / "artifact.json").write_text("{not json")
    with pytest.raises(InputError, match=str(tmp_path)):
        store.load(str(tmp_path))


def test_cache_modes(tmp_path):
    key = digest("x")
    on = Cache(str(tmp_path), "on")
    on.put(key, Metrics({"v": 1.0}))
    assert on.has(key) and on.get(key).values == {"v": 1.0}
    assert not Cache(str(tmp_path), "refresh").has(key)  # refresh never reads...
    Cache(str(tmp_path), "refresh").put(key, Metrics({"v": 2.0}))  # ...but overwrites
    assert on.get(key).values == {"v": 2.0}
    off = Cache(str(tmp_path / "off"), "off")
    off.put(key, Metrics())
    assert not off.has(key) and not os.path.exists(tmp_path / "off")
    with pytest.raises(ConfigError, match="refresh"):
        Cache(str(tmp_path), "sometimes")


def _writer(root, key, value, barrier):
    barrier.wait()
    Cache(root).put(key, Metrics({"v": float(value)}, {}))


def test_concurrent_writers_leave_one_complete_entry(tmp_path):
    key = digest("race")
    barrier = mp.Barrier(4)
    procs = [mp.Process(target=_writer, args=(str(tmp_path), key, i, barrier)) for i in range(4)]
    for p in procs:
        p.start()
    for p in procs:
        p.join()
    entry = Cache(str(tmp_path)).get(key)
    assert entry.values["v"] in {0.0, 1.0, 2.0, 3.0}
    assert os.listdir(tmp_path / "tmp") == []  # no leftovers


def test_failed_write_leaves_nothing(tmp_path):
    @artifact
    class Holder:
        thing: object

    cache = Cache(str(tmp_path))
    with pytest.raises(TypeError):
        cache.put(digest("bad"), Holder(object()))
    assert not cache.has(digest("bad")) and os.listdir(tmp_path / "tmp") == []
