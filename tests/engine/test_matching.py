"""engine.matching: the BLAS ratio-test matcher equals OpenCV's BFMatcher + Lowe's test."""

import cv2
import numpy as np

from engine.matching import ratio_test_matches


def opencv_ratio_matches(dq, da, ratio):
    qi, ai, score = [], [], []
    for pair in cv2.BFMatcher(cv2.NORM_L2).knnMatch(dq, da, k=2):
        if len(pair) == 2 and pair[0].distance < ratio * pair[1].distance:
            qi.append(pair[0].queryIdx)
            ai.append(pair[0].trainIdx)
            score.append(pair[0].distance / max(pair[1].distance, 1e-9))
    return np.array(qi, int), np.array(ai, int), np.array(score)


def textured_pair(seed=0):
    rng = np.random.default_rng(seed)
    img = cv2.GaussianBlur((rng.random((240, 320)) * 255).astype(np.uint8), (0, 0), 1.5)
    for _ in range(40):  # blobs and bars give SIFT stable keypoints
        x, y = rng.integers(10, 310), rng.integers(10, 230)
        cv2.circle(img, (int(x), int(y)), int(rng.integers(3, 12)), int(rng.integers(0, 255)), -1)
    M = cv2.getRotationMatrix2D((160, 120), 7.0, 1.05)
    return img, cv2.warpAffine(img, M, (320, 240), borderMode=cv2.BORDER_REFLECT)


def test_equals_bfmatcher_on_sift_descriptors():
    a, b = textured_pair()
    sift = cv2.SIFT_create(nfeatures=1000, contrastThreshold=0.01)
    _, dq = sift.detectAndCompute(a, None)
    _, da = sift.detectAndCompute(b, None)
    assert len(dq) > 200 and len(da) > 200
    for ratio in (0.6, 0.75, 0.9):
        got = ratio_test_matches(dq, da, ratio)
        want = opencv_ratio_matches(dq, da, ratio)
        assert len(want[0]) > 20
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])
        np.testing.assert_allclose(got[2], want[2], rtol=0, atol=1e-6)


def test_nearest_neighbour_and_ratio_on_constructed_descriptors():
    train = np.array([[0, 0], [10, 0], [0, 10], [10, 10]], np.float32)
    query = np.array([[1, 0], [5, 0], [9, 9]], np.float32)  # clear, ambiguous, clear
    qi, ti, score = ratio_test_matches(query, train, 0.75)
    np.testing.assert_array_equal(qi, [0, 2])
    np.testing.assert_array_equal(ti, [0, 3])
    np.testing.assert_allclose(score, [1 / 9, np.sqrt(2) / np.sqrt(82)], rtol=1e-6)


def test_degenerate_inputs_give_no_matches():
    d = np.ones((5, 128), np.float32)
    for q, t in ((None, d), (d, None), (d[:0], d), (d, d[:1])):
        qi, ti, score = ratio_test_matches(q, t, 0.75)
        assert len(qi) == len(ti) == len(score) == 0
    qi, _, _ = ratio_test_matches(d, d, 0.75)  # every distance ties: nothing is distinctive
    assert len(qi) == 0


def test_bench_rows_time_both_matchers_side_by_side():
    from flows.bench import BenchResult
    from flows.bench.transition import matching_rows

    out = BenchResult("transition")
    matching_rows(out, repeats=1)
    ours, theirs = out.rows
    assert "engine.matching" in ours.what and "BFMatcher" in theirs.what
    assert ours.value > 0 and theirs.value > 0 and "x the time of engine.matching" in theirs.note
