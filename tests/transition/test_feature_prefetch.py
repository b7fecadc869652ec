"""sift_pnp prefetch: queries' SIFT extracted on a background thread into the feature cache,
waited for (never extracted twice) and giving the same localization as without it."""

import threading
import time

import numpy as np
import pytest

from engine.artifacts import PinholeCamera
from engine.geometry import intrinsics_from_fov, look_at
from plugins.pose.sift_pnp import FeatureCache


@pytest.fixture(scope="module")
def views(rooms, renderer, label_room):
    scene = label_room(rooms[0])
    lo, hi = scene.mesh.vertices.min(0), scene.mesh.vertices.max(0)
    c = 0.5 * (lo + hi)
    cam = PinholeCamera(intrinsics_from_fov(320, 240, np.radians(70)), 320, 240)
    target = np.array([hi[0] - 0.3, c[1], 0.8])
    eye = np.array([lo[0] + 0.8, c[1] - 0.3, 1.5])
    anchor = renderer.render(scene, cam, look_at(eye, target))
    queries = [renderer.render(scene, cam, look_at(eye + np.array([0.04 * k, 0.03 * k, 0.0]), target))
               for k in (1, 2, 3)]
    return anchor, [type(q)(q.image, q.camera, np.eye(4)) for q in queries]


def test_prefetched_queries_are_hits_and_results_unchanged(views, make_plugin):
    anchor, queries = views
    settings = dict(min_balance=0.0, cap_ratio=100.0)
    plain = make_plugin("localizer", "sift_pnp", prefetch=False, **settings)
    want = [plain.localize(q, anchor) for q in queries]
    loc = make_plugin("localizer", "sift_pnp", **settings)
    loc.prefetch(queries)
    got = [loc.localize(q, anchor) for q in queries]
    assert loc.cache.misses == len(queries) + 1  # each query once (prefetch) + the anchor
    assert loc.cache.hits == len(queries) + len(queries) - 1
    for a, b in zip(got, want):
        assert a.success and a.inliers == b.inliers
        np.testing.assert_array_equal(a.pose, b.pose)


def test_prefetch_is_skipped_without_room_in_the_cache(views, make_plugin):
    anchor, queries = views
    loc = make_plugin("localizer", "sift_pnp", feature_cache=2)
    loc.prefetch(queries)  # 3 queries would not fit: nothing is started
    assert loc._prefetcher is None and loc.cache.misses == 0


def test_cache_waits_for_an_extraction_in_progress():
    cache = FeatureCache(4)
    gray = np.zeros((8, 8), np.uint8)
    calls, started = [], threading.Event()

    def slow(img):
        calls.append(1)
        started.set()
        time.sleep(0.2)
        return "features"

    t = threading.Thread(target=lambda: cache.get(gray, slow))
    t.start()
    started.wait(5)
    assert cache.get(gray, slow) == "features"  # waited on the other thread's result
    t.join()
    assert len(calls) == 1 and (cache.hits, cache.misses) == (1, 1)


def test_a_failed_extraction_is_retried():
    cache = FeatureCache(4)
    gray = np.zeros((8, 8), np.uint8)

    def broken(img):
        raise RuntimeError("boom")

    with pytest.raises(RuntimeError):
        cache.get(gray, broken)
    assert cache.get(gray, lambda img: "ok") == "ok"
