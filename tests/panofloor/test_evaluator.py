"""The floorplan metric: each RoomFormer/HEAT rule on constructed pixel-frame floorplans."""

import numpy as np
import pytest

from engine.artifacts import Floorplan, Opening, Room
from plugins.floorplan import FloorplanMetricConfig
from plugins.floorplan.evaluate import FloorplanMetric, interior_angles

A = np.array([[20.0, 20.0], [120.0, 20.0], [120.0, 100.0], [20.0, 100.0]])
B = np.array([[130.0, 20.0], [230.0, 20.0], [230.0, 100.0], [130.0, 100.0]])
DOOR = Opening(np.array([[120.0, 50.0], [120.0, 70.0]]), "door", [0, 1])
WINDOW = Opening(np.array([[50.0, 20.0], [80.0, 20.0]]), "window", [0])


def gt():
    return Floorplan([Room(A, 0), Room(B, 1)], [DOOR, WINDOW])


def metric(**kw):
    return FloorplanMetric(FloorplanMetricConfig(**kw))


def test_perfect_prediction_scores_one_everywhere():
    m = metric().compute(gt(), gt())
    for group in ("room", "corner", "angle", "opening"):
        for k in ("precision", "recall", "f1"):
            assert m.values[f"{group}_{k}"] == pytest.approx(1.0), f"{group}_{k}"


def test_corner_shifted_by_11px_is_a_miss_and_by_9px_a_hit():
    for shift, hit in ((11.0, False), (9.0, True)):
        moved = A.copy()
        moved[2] += [shift, 0.0]  # IoU stays > 0.5; only that corner moves
        s = metric().scene_scores(Floorplan([Room(moved, 0), Room(B, 1)]), gt())
        assert s["room_recall"] == 1.0
        assert s["corner_recall"] == pytest.approx((8 if hit else 7) / 8)
    # the seed authors' older 20 px threshold accepts the 11 px shift
    moved = A.copy()
    moved[2] += [11.0, 0.0]
    assert metric(corner_px=20).scene_scores(Floorplan([Room(moved, 0), Room(B, 1)]), gt())["corner_recall"] == 1.0


def test_overlapping_predictions_are_not_both_true_positives():
    wide = np.array([[20.0, 20.0], [140.0, 20.0], [140.0, 100.0], [20.0, 100.0]])  # eats into B
    s = metric().scene_scores(Floorplan([Room(wide, 0), Room(B, 1)]), gt())
    assert s["room_precision"] == 0.0 and s["room_recall"] == 0.0
    # touching (shared edge) predictions are fine: the 5x5 erosion separates them
    s = metric().scene_scores(Floorplan([Room(A, 0), Room(B - [10.0, 0.0], 1)]), gt())
    assert s["room_precision"] == 1.0


def test_room_needs_iou_above_half_and_extra_predictions_cost_precision():
    half = A.copy()
    half[1:3, 0] = 60.0  # covers ~40 % of A
    s = metric().scene_scores(Floorplan([Room(half, 0), Room(B, 1)]), gt())
    assert s["room_recall"] == 0.5 and s["room_precision"] == 0.5
    far = np.array([[20.0, 150.0], [100.0, 150.0], [100.0, 230.0], [20.0, 230.0]])
    s = metric().scene_scores(Floorplan([Room(A, 0), Room(B, 1), Room(far, 2)]), gt())
    assert s["room_recall"] == 1.0 and s["room_precision"] == pytest.approx(2 / 3)


def test_roomformer_post_processing_drops_triangles_and_tiny_rooms():
    tri = np.array([[20.0, 150.0], [100.0, 150.0], [20.0, 230.0]])
    tiny = np.array([[200.0, 200.0], [205.0, 200.0], [205.0, 205.0], [200.0, 205.0]])
    s = metric().scene_scores(Floorplan([Room(A, 0), Room(B, 1), Room(tri, 2), Room(tiny, 3)]), gt())
    assert s["room_precision"] == 1.0  # both ignored, not counted as false positives


def test_angle_off_by_more_than_5_degrees_is_a_miss_while_the_corner_still_hits():
    bent = A.copy()
    bent[2] = [120.0 + 9.0, 100.0]  # 9 px: the corner hits; angles at vertices 1 and 2 change ~6 deg
    s = metric().scene_scores(Floorplan([Room(bent, 0), Room(B + [10.0, 0.0], 1)]), gt())
    assert s["corner_recall"] == 1.0
    assert s["angle_recall"] == pytest.approx(6 / 8)


def test_interior_angles_ignore_vertex_order_and_see_reflex_corners():
    l_shape = np.array([[0, 0], [4, 0], [4, 2], [2, 2], [2, 4], [0, 4]], float)
    np.testing.assert_allclose(interior_angles(l_shape), [90, 90, 90, 270, 90, 90])
    np.testing.assert_allclose(interior_angles(l_shape[::-1]), [90, 90, 270, 90, 90, 90])


def test_openings_match_by_endpoints_type_and_either_order():
    pred = [Opening(DOOR.segment[::-1] + 3.0, "door"), Opening(WINDOW.segment + [0, 9.0], "window")]
    s = metric().scene_scores(Floorplan([Room(A, 0), Room(B, 1)], pred), gt())
    assert s["opening_recall"] == 1.0 and s["opening_precision"] == 1.0
    wrong_type = [Opening(DOOR.segment, "window"), Opening(WINDOW.segment, "window")]
    s = metric().scene_scores(Floorplan([Room(A, 0), Room(B, 1)], wrong_type), gt())
    assert s["opening_recall"] == 0.5
    too_far = [Opening(DOOR.segment + [0, 10.0], "door"), Opening(WINDOW.segment, "window")]
    s = metric().scene_scores(Floorplan([Room(A, 0), Room(B, 1)], too_far), gt())
    assert s["opening_recall"] == 0.5 and s["opening_precision"] == 0.5


def test_precision_and_recall_are_averaged_over_scenes_before_f1():
    half = Floorplan([Room(A, 0)])  # scene 1: P = 1, R = 0.5
    extra = Floorplan([Room(A, 0), Room(B, 1), Room(np.array([[20.0, 150.0], [100.0, 150.0],
                                                                [100.0, 230.0], [20.0, 230.0]]), 2)])
    m = metric().compute([half, extra], [gt(), gt()])  # scene 2: P = 2/3, R = 1
    p, r = (1 + 2 / 3) / 2, (0.5 + 1) / 2
    assert m.values["room_precision"] == pytest.approx(p)
    assert m.values["room_recall"] == pytest.approx(r)
    assert m.values["room_f1"] == pytest.approx(2 * p * r / (p + r))
    assert m.values["scenes"] == 2.0


def test_no_ground_truth_openings_makes_opening_metrics_unavailable():
    ref = Floorplan([Room(A, 0), Room(B, 1)])
    m = metric().compute(ref, ref)
    assert "opening_f1" not in m.values and "opening_f1" in m.unavailable
