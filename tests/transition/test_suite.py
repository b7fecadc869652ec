"""The transition suite runner reads its pairs as package data (works from an installed wheel)."""

import importlib.util
import sys

from flows.transition.suite import STRUCTURES, load_pairs, overrides_for


def test_pairs_are_the_suite_entries_with_the_base_settings():
    pairs = load_pairs()
    assert len(pairs) == 12 == len(STRUCTURES)
    assert pairs[0]["name"] == "same-apartment-0"
    assert pairs[0]["a"]["seed"] == 1101 and pairs[0]["b"]["seed"] == 1102
    assert pairs[1]["a"]["room_size"] == [4.0, 6.0] and pairs[1]["b"]["room_size"] == [3.5, 5.5]
    assert all(p["a"]["kind"] == "room" and p["b"]["clutter"] == 6 for p in pairs)
    ov = overrides_for(pairs[1], "wing_wall")
    assert "scene_a.room_size=[4.0,6.0]" in ov and "scene_b.seed=1104" in ov


def test_pairs_come_from_the_conf_package_not_the_checkout(tmp_path, monkeypatch):
    """An installed `conf` package elsewhere (as from a wheel) is what the runner reads."""
    pkg = tmp_path / "conf"
    (pkg / "suite").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "suite" / "transition_pairs.yaml").write_text(
        "base: {kind: room}\npairs:\n  - {name: only-pair, a: {seed: 5}, b: {seed: 6, kind: home}}\n")
    spec = importlib.util.spec_from_file_location("conf", pkg / "__init__.py",
                                                  submodule_search_locations=[str(pkg)])
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    monkeypatch.setitem(sys.modules, "conf", module)
    assert load_pairs() == [{"name": "only-pair", "a": {"kind": "room", "seed": 5},
                             "b": {"kind": "home", "seed": 6}}]


def test_seed_inliers_and_reproj_pool_over_frames_and_inliers():
    from flows.transition.suite import _pooled_geo

    # (inliers per frame, frames scored, reprojection px per inlier, inliers) of two regions
    per_frame, per_inlier = _pooled_geo([(10.0, 2, 1.0, 20), (40.0, 1, 0.5, 40)])
    assert per_frame == [20.0]  # (10 * 2 + 40 * 1) / 3 frames
    assert per_inlier == [(1.0 * 20 + 0.5 * 40) / 60]
    assert _pooled_geo([]) == ([], [])


def test_the_development_pairs_share_no_scene_seed_with_the_reported_suite():
    dev, reported = load_pairs("transition_dev"), load_pairs()
    seeds = {p[s]["seed"] for p in reported for s in ("a", "b")}
    assert len(dev) == 6 and not seeds & {p[s]["seed"] for p in dev for s in ("a", "b")}


def test_a_development_run_or_one_with_overrides_never_writes_the_results_page(tmp_path, monkeypatch):
    """Only the reported suite with every variant and no override writes docs/results.md; a
    wrong variant name is one error line before any run."""
    import pytest

    import flows.transition.suite as suite

    written, runs = [], []
    monkeypatch.setattr(suite, "write_section", written.append)
    monkeypatch.setattr(suite, "run_variant", lambda overrides, out: runs.append(overrides) or
                        (_ for _ in ()).throw(RuntimeError("not run in this test")))
    assert suite.main(["--pairs", "1", "--suite", "transition_dev", "--out", str(tmp_path)]) == 0
    assert suite.main(["--pairs", "1", "--out", str(tmp_path), "localizer.max_features=500"]) == 0
    assert "localizer.max_features=500" in runs[-1]
    assert suite.main(["--pairs", "1", "--variants", "full", "--out", str(tmp_path)]) == 0
    assert written == []
    assert suite.main(["--pairs", "1", "--out", str(tmp_path)]) == 0  # the reported suite, every variant
    assert len(written) == 1
    with pytest.raises(SystemExit, match="--variants ful"):
        suite.main(["--variants", "ful"])
