"""sift_pnp: known poses recovered on rendered textured geometry; gates; balance capping."""

import numpy as np
import pytest

from engine.artifacts import SPACE_A, SPACE_B, SPACE_T
from engine.geometry import intrinsics_from_fov, look_at, pose_error
from engine.artifacts import PinholeCamera
from plugins.pose.gated_pnp import balance_ratio, cap_dominant


@pytest.fixture(scope="module")
def room_views(rooms, renderer, label_room):
    scene = label_room(rooms[0])
    lo = scene.mesh.vertices.min(0)
    hi = scene.mesh.vertices.max(0)
    c = 0.5 * (lo + hi)
    cam = PinholeCamera(intrinsics_from_fov(320, 240, np.radians(70)), 320, 240)
    target = np.array([hi[0] - 0.3, c[1], 0.8])  # looking at the far wall, across the A/B split
    eye0 = np.array([lo[0] + 0.8, c[1] - 0.3, 1.5])
    p0 = look_at(eye0, target)
    p1 = look_at(eye0 + np.array([0.12, 0.08, -0.03]), target + np.array([0.0, 0.2, 0.0]))
    return scene, cam, renderer.render(scene, cam, p0), renderer.render(scene, cam, p1)


def test_sift_pnp_recovers_a_known_pose(room_views, make_plugin):
    _, _, anchor, query = room_views
    loc = make_plugin("localizer", "sift_pnp", min_balance=0.0, cap_ratio=100.0)  # pose only
    q = type(query)(query.image, query.camera, np.eye(4))  # the query's pose is not given
    res = loc.localize(q, anchor)
    assert res.success, res.reason
    rot, trans = pose_error(res.pose, query.pose)
    assert rot < 0.1 and trans < 0.005
    assert res.reprojection_error < 1.0 and res.inliers >= 25


def test_sift_pnp_fails_the_gates_on_a_mismatched_image(room_views, rooms, renderer, make_plugin):
    _, cam, anchor, _ = room_views
    other = renderer.render(rooms[1].scene, cam, anchor.pose)  # another room at the same pose
    res = make_plugin("localizer", "sift_pnp").localize(other, anchor)
    assert not res.success
    assert res.reason != "ok"


def test_balance_gate_rejects_one_sided_matches(room_views, make_plugin):
    _, _, anchor, query = room_views
    one_sided = type(anchor)(anchor.image, anchor.camera, anchor.pose, depth=anchor.depth,
                             space=np.full_like(anchor.space, SPACE_A))
    res = make_plugin("localizer", "sift_pnp").localize(query, one_sided)
    assert not res.success and res.reason.startswith("balance")


def test_cap_dominant_space():
    labels = np.array([SPACE_A] * 100 + [SPACE_B] * 10 + [SPACE_T] * 5)
    scores = np.concatenate([np.linspace(0, 1, 100), np.full(10, 0.5), np.full(5, 0.5)])
    keep = cap_dominant(labels, scores, cap_ratio=3.0, cap_floor=20)
    kept = labels[keep]
    assert (kept == SPACE_A).sum() == 30 and (kept == SPACE_B).sum() == 10 and (kept == SPACE_T).sum() == 5
    assert set(keep[kept == SPACE_A]) == set(range(30))  # the 30 best (lowest ratio) A matches
    keep = cap_dominant(labels, scores, cap_ratio=3.0, cap_floor=60)
    assert (labels[keep] == SPACE_A).sum() == 60
    assert balance_ratio(np.array([SPACE_A] * 10 + [SPACE_B] * 2)) == pytest.approx(0.2)
    assert balance_ratio(np.array([SPACE_A] * 10)) == 0.0


def test_feature_cache_is_exact_and_skips_repeated_extractions(room_views, make_plugin):
    _, _, anchor, query = room_views
    q = type(query)(query.image, query.camera, np.eye(4))
    settings = dict(min_balance=0.0, cap_ratio=100.0)
    cached = make_plugin("localizer", "sift_pnp", **settings)
    first = cached.localize(q, anchor)
    assert (cached.cache.hits, cached.cache.misses) == (0, 2)
    again = cached.localize(q, anchor)  # both images seen before: nothing extracted
    assert (cached.cache.hits, cached.cache.misses) == (2, 2)
    plain = make_plugin("localizer", "sift_pnp", feature_cache=0, **settings).localize(q, anchor)
    for res in (again, plain):
        assert res.success and res.inliers == first.inliers
        np.testing.assert_array_equal(res.pose, first.pose)
    changed = type(query)(np.ascontiguousarray(query.image[:, ::-1]), query.camera, np.eye(4))
    cached.localize(changed, anchor)  # new content is a miss, the anchor a hit
    assert (cached.cache.hits, cached.cache.misses) == (3, 3)
