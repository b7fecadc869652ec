"""`doorway compare`: paired bootstrap of two runs' per-scene metrics."""

import json

import numpy as np
import pytest

from engine.errors import InputError
from flows.compare import compare, main, per_scene, statistics


def _run(p, r, extra=None, prefix="home"):
    """Flat metrics of a run: per-scene room precision/recall (and extras), like the panofloor flow."""
    m = {}
    for i, (pi, ri) in enumerate(zip(p, r, strict=True)):
        m[f"{prefix}/h{i}/room_precision"] = float(pi)
        m[f"{prefix}/h{i}/room_recall"] = float(ri)
        m[f"{prefix}/h{i}/room_f1"] = 2 * pi * ri / (pi + ri)
        for k, v in (extra or {}).items():
            m[f"{prefix}/h{i}/{k}"] = float(v[i])
    m["floorplan/room_f1"] = 0.5  # flow-level keys are not per-scene and are ignored
    return m


def test_statistics_pair_precision_and_recall_into_an_f1_and_average_the_rest():
    stats = statistics({"room_precision", "room_recall", "room_f1", "mae", "corner_f1"})
    assert stats == {"room_f1": ("room_precision", "room_recall"), "corner_f1": ("corner_f1",),
                     "mae": ("mae",)}


def test_f1_of_means_and_a_clear_gain_is_flagged():
    rng = np.random.default_rng(1)
    p = rng.uniform(0.5, 0.7, 40)
    r = rng.uniform(0.5, 0.7, 40)
    a, b = _run(p, r), _run(p + 0.2, r + 0.2)
    (row,) = compare(a, b, resamples=500)
    f1 = lambda p, r: 2 * p.mean() * r.mean() / (p.mean() + r.mean())  # noqa: E731
    assert row.statistic == "room_f1" and row.scenes == 40
    assert row.a == pytest.approx(f1(p, r)) and row.b == pytest.approx(f1(p + 0.2, r + 0.2))
    assert row.low > 0 and row.significant and row.b_better_share == 1.0


def test_noise_without_a_shift_is_not_flagged_and_identical_runs_differ_by_zero():
    rng = np.random.default_rng(2)
    p, r = rng.uniform(0.3, 1.0, 30), rng.uniform(0.3, 1.0, 30)
    q, s = rng.permutation(p), rng.permutation(r)  # same spread, scenes shuffled
    (row,) = compare(_run(p, r), _run(q, s), resamples=2000)
    assert row.low < 0 < row.high and not row.significant
    (same,) = compare(_run(p, r), _run(p, r), resamples=200)
    assert same.difference == 0 and same.low == 0 and same.high == 0


def test_only_shared_scenes_are_paired_and_means_for_plain_metrics():
    a = _run([0.5] * 4, [0.5] * 4, extra={"mae": [1, 2, 3, 4]})
    b = _run([0.5] * 3, [0.5] * 3, extra={"mae": [1, 1, 1]})  # scene h3 missing in b
    rows = {r.statistic: r for r in compare(a, b, resamples=200)}
    assert rows["mae"].scenes == 3 and rows["mae"].a == pytest.approx(2.0)
    assert (rows["mae"].only_a, rows["mae"].only_b) == (1, 0)
    assert rows["mae"].b == pytest.approx(1.0) and rows["mae"].difference == pytest.approx(-1.0)


def test_runs_without_shared_scenes_or_metrics_file_are_one_clear_error(tmp_path):
    with pytest.raises(InputError, match="share no per-scene metrics"):
        compare(_run([0.5], [0.5], prefix="home"), _run([0.5], [0.5], prefix="pair"))
    with pytest.raises(InputError, match="no metrics.json"):
        main([str(tmp_path / "nowhere"), str(tmp_path)])
    (tmp_path / "metrics.json").write_text("{not json")
    with pytest.raises(InputError, match="not a readable metrics file"):
        main([str(tmp_path), str(tmp_path)])


def test_cli_reads_run_directories_and_prints_json(tmp_path, capsys):
    rng = np.random.default_rng(3)
    p, r = rng.uniform(0.4, 0.6, 20), rng.uniform(0.4, 0.6, 20)
    for name, shift in (("a", 0.0), ("b", 0.3)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "metrics.json").write_text(
            json.dumps({"status": "ok", "metrics": _run(p + shift, r + shift)}))
    assert main([str(tmp_path / "a"), str(tmp_path / "b"), "--json", "--resamples", "300"]) == 0
    (row,) = json.loads(capsys.readouterr().out)
    assert row["statistic"] == "room_f1" and row["significant"] and row["difference"] > 0.25
    assert per_scene({"home/h0/x": 1.0, "a/b": 2.0, "home/h1/y": float("nan")}) == {"home/h0": {"x": 1.0}}


def test_tour_runs_compare_their_homes_not_their_planners():
    """A tour run also has path/planner/* and path/baseline/* keys (two planners, not scenes):
    they neither join the homes' pairing nor empty it."""
    a = _run([0.5, 0.6], [0.5, 0.6])
    b = _run([0.7, 0.8], [0.7, 0.8])
    for m, arcs in ((a, 70.0), (b, 72.0)):
        m.update({"path/planner/arcs": arcs, "path/baseline/arcs": arcs,
                  "path/planner/length": 3.0, "path/baseline/length": 4.0})
    rows = {r.statistic: r for r in compare(a, b, resamples=200)}
    assert set(rows) == {"room_f1"} and rows["room_f1"].scenes == 2
    (paths,) = [r for r in compare(a, b, resamples=200, group="path") if r.statistic == "arcs"]
    assert paths.scenes == 2 and paths.difference == pytest.approx(2.0)


def test_scenes_that_share_no_metric_are_one_clear_error():
    a = {"home/h0/room_f1": 0.5, "home/h1/mae": 1.0}
    with pytest.raises(InputError, match="share no metric"):
        compare(a, dict(a), resamples=200)
