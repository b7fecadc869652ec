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


def test_track_points_follows_a_subpixel_shift_and_drops_larger_moves():
    import cv2

    from engine.matching import track_points

    rng = np.random.default_rng(0)
    img = cv2.GaussianBlur((rng.random((120, 160)) * 255).astype(np.uint8), (0, 0), 2.0)
    shift = np.array([0.4, -0.3])
    warp = np.float32([[1, 0, shift[0]], [0, 1, shift[1]]])
    moved_img = cv2.warpAffine(img, warp, (160, 120), flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REFLECT)
    u, v = np.meshgrid(np.arange(30, 130, 10.25), np.arange(30, 90, 10.5))
    pts = np.stack([u.ravel(), v.ravel()], 1)
    out, found = track_points(img, moved_img, pts, window=15, levels=1, max_shift=2.0)
    assert found.mean() > 0.95
    np.testing.assert_allclose(np.median(out[found] - pts[found], axis=0), shift, atol=0.05)
    _, found = track_points(img, moved_img, pts, window=15, levels=1, max_shift=0.1)
    assert not found.any()  # every point moved ~0.3-0.4 px > 0.1 px
    out, found = track_points(img, moved_img, np.zeros((0, 2)), window=15, levels=1, max_shift=2.0)
    assert out.shape == (0, 2) and found.shape == (0,)


@pytest.fixture(scope="module")
def derived_views(room_views, renderer):
    """A generated frame at the true pose p0 (lighting 5 % darker) and the anchor blended from
    it: the scene rendered at an estimate of p0 that is 0.3 deg and 1 cm off (6x the loop's
    median error)."""
    from engine.artifacts import Frame
    from engine.geometry import make_pose

    scene, cam, true_view, query = room_views
    c, s = np.cos(np.radians(0.3)), np.sin(np.radians(0.3))
    R = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    est = true_view.pose @ make_pose(R, np.array([0.01, 0.0, 0.0]))
    frame = Frame(true_view.image * 0.95, cam, np.full((4, 4), np.nan), name="frame")
    return scene, frame, renderer.render(scene, cam, est), query


def test_a_derived_anchor_carries_the_frame_features_onto_its_own_geometry(derived_views, make_plugin):
    from engine.matching import to_gray_u8, track_points

    _, frame, anchor, query = derived_views
    q = type(query)(query.image, query.camera, np.eye(4))
    settings = dict(min_balance=0.0, cap_ratio=100.0)
    loc = make_plugin("localizer", "sift_pnp", carry_features=True, **settings)
    pf, df = loc.features(frame.image)  # the loop localized the frame first: extracted once
    loc.derived_anchor(frame, anchor)
    assert loc.cache.misses == 1 and len(loc.carried) == 1
    pa, da = loc.features(anchor.image)
    c = loc.config
    moved, found = track_points(to_gray_u8(frame.image), to_gray_u8(anchor.image), pf,
                                window=c.carry_window, levels=c.carry_levels, max_shift=c.carry_max_shift)
    np.testing.assert_array_equal(pa, moved[found])
    np.testing.assert_array_equal(da, df[found])  # descriptors as extracted on the frame
    assert found.mean() > 0.9
    shift = np.linalg.norm(pa - pf[found], axis=1)
    assert 1.0 < np.median(shift) < 3.0  # the estimate's error, as the frame's points see it
    carried = loc.localize(q, anchor)
    assert loc.cache.misses == 2  # only the query was extracted
    assert carried.success, carried.reason
    rot, trans = pose_error(carried.pose, query.pose)
    assert rot < 0.1 and trans < 0.0075  # the anchor's render geometry, not the estimate's error

    # the frame's points left where the frame saw them read the render's depth at the wrong
    # place: the estimate's error (0.3 deg, 1 cm) passes on to the query
    naive = make_plugin("localizer", "sift_pnp", carry_features=False, **settings)
    naive.cache.get(to_gray_u8(anchor.image), lambda gray: (pf, df))
    rot_n, trans_n = pose_error(naive.localize(q, anchor).pose, query.pose)
    assert rot_n > 2 * rot and trans_n > 2 * trans

    # with the cache off the carried features are the same: they are not cache entries
    plain = make_plugin("localizer", "sift_pnp", carry_features=True, feature_cache=0, **settings)
    plain.derived_anchor(frame, anchor)
    np.testing.assert_array_equal(plain.localize(q, anchor).pose, carried.pose)
    off = make_plugin("localizer", "sift_pnp", **settings)  # the default: every anchor extracted
    off.derived_anchor(frame, anchor)
    assert len(off.carried) == 0


def test_carried_features_live_as_long_as_their_anchor(derived_views, make_plugin):
    import gc

    from engine.matching import to_gray_u8

    _, frame, anchor, _ = derived_views
    loc = make_plugin("localizer", "sift_pnp", carry_features=True)
    first = type(anchor)(anchor.image.copy(), anchor.camera, anchor.pose, depth=anchor.depth)
    second = type(anchor)(anchor.image.copy(), anchor.camera, anchor.pose, depth=anchor.depth)
    loc.derived_anchor(frame, first)
    loc.derived_anchor(frame, second)  # the same content: one entry, two owners
    assert len(loc.carried) == 1
    del first
    gc.collect()
    assert len(loc.carried) == 1 and loc.carried.get(to_gray_u8(anchor.image)) is not None
    del second
    gc.collect()
    assert len(loc.carried) == 0


def test_an_unblended_anchor_needs_no_carrying(derived_views, make_plugin):
    _, frame, anchor, _ = derived_views
    loc = make_plugin("localizer", "sift_pnp", carry_features=True)
    same = type(anchor)(frame.image, anchor.camera, anchor.pose, depth=anchor.depth, space=anchor.space)
    loc.derived_anchor(frame, same)
    assert len(loc.carried) == 0  # the content is the frame's: the cache already serves it
