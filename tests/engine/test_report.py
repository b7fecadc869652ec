import csv
import json

import pytest

from engine.cli import main
from engine.errors import InputError
from flows.report import find_runs, group_runs, varying_keys


def write_run(root, name, method, region, metrics, status="ok", error="", series=None):
    d = root / name
    d.mkdir(parents=True)
    (d / "config.yaml").write_text(f"method: {method}\nseed: {region}\nscene_a:\n  seed: {region}\n")
    (d / "metrics.json").write_text(json.dumps({"status": status, "error": error, "metrics": metrics,
                                                "unavailable": {"lpips": "no local weights"}}))
    if series:
        (d / "evaluate").mkdir()
        (d / "evaluate" / "series.json").write_text(json.dumps(series))


@pytest.fixture
def runs_dir(tmp_path):
    write_run(tmp_path, "0", "anchoring", 0, {"psnr": 30.0, "rot": 0.2},
              series={"rotation_error_deg": [0.1, 0.2], "inliers": [80, 90], "reprojection_error": [0.5, 0.6]})
    write_run(tmp_path, "1", "anchoring", 1, {"psnr": 32.0, "rot": 0.4})
    write_run(tmp_path, "2", "colmap", 0, {"psnr": 25.0})
    write_run(tmp_path, "3", "colmap", 1, {}, status="failed", error="step 'poses' failed: timed out")
    return tmp_path


def test_groups_by_the_varying_key_and_averages(runs_dir):
    runs = find_runs([str(runs_dir)])
    assert varying_keys(runs) == ["method"]  # seeds and scene choices are averaged over
    groups = {g.label: g for g in group_runs(runs, ["method"])}
    mean, std, n = groups["method=anchoring"].stat("psnr")
    assert (mean, n) == (31.0, 2) and std == pytest.approx(2 ** 0.5)
    assert groups["method=colmap"].stat("rot")[2] == 0 and len(groups["method=colmap"].failures) == 1


def test_report_command_writes_tables_and_plots(runs_dir, capsys):
    assert main(["report", str(runs_dir), "--by", "method"]) == 0
    md = (runs_dir / "report.md").read_text()
    assert "| method=anchoring | 31 ± 1.4 | 0.3 ± 0.14 | 2 | 0 |" in md
    assert "| method=colmap | 25 (1/2) | — | 2 | 1 |" in md  # missing cells marked, not zero
    assert "timed out" in md and "lpips` unavailable: no local weights" in md
    rows = list(csv.DictReader(open(runs_dir / "report.csv")))
    assert rows[0]["group"] == "method=anchoring" and float(rows[0]["psnr_mean"]) == 31.0
    for png in ("report_psnr.png", "report_rot.png", "report_series_rotation_error_deg.png",
                "report_inliers_reprojection.png"):
        assert (runs_dir / png).stat().st_size > 1000


def test_report_on_an_empty_folder_is_one_clear_error(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "no runs" in capsys.readouterr().err
    with pytest.raises(InputError, match="no such directory"):
        find_runs([str(tmp_path / "nope")])
