"""`doorway eval floorplan DIR` on the ZInD fixture with exact HorizonNet-format layouts written
for it: both runs (all panoramas, one per room), the table, and one clear line for a folder
that is no ZInD home or an override of what the command sets."""

import os

import pytest

from engine.cli import main
from plugins.loaders import ZindConfig
from plugins.loaders.testing.fixtures import write_zind
from plugins.loaders.zind import ZindSource
from plugins.panodepth.testing.layout_fixtures import write_scene_predictions


def test_the_eval_command_scores_all_panoramas_and_one_per_room(tmp_path, capsys):
    info = write_zind(str(tmp_path / "zind" / "0000"), height=64)
    preds = write_scene_predictions(ZindSource(ZindConfig(path=info["path"])).load(),
                                    str(tmp_path / "pred"), width=128)
    out = tmp_path / "eval"
    code = main(["eval", "floorplan", info["path"], "--route", "horizonnet", f"pano_depth.path={preds}",
                 "density_map.size=128", f"cache_dir={tmp_path / 'cache'}", "--out", str(out)])
    assert code == 0
    text = capsys.readouterr().out
    assert "| panoramas | Room F1 | Corner F1 | Angle F1 | Door F1 | Window F1 | wall error (m) |" in text
    rows = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]]
            for line in text.splitlines() if line.startswith("| all") or line.startswith("| one")}
    assert set(rows) == {"all panoramas (3)", "one per room (2)"}
    for cells in rows.values():
        room, corner, angle, door, window, wall = (float(c) for c in cells[:6])
        assert room == pytest.approx(1.0) and door == pytest.approx(1.0) and window == pytest.approx(1.0)
        assert 0.0 <= wall < 0.1  # exact layouts: the outlines within a few pixels of the truth
    assert "holding a camera" in text and "all panoramas 2 of 2 (1.000), one per room 2 of 2 (1.000)" in text
    assert os.path.isfile(out / "all" / "metrics.json") and os.path.isfile(out / "one_per_room" / "metrics.json")
    assert open(out / "eval.md").read().strip() == text.strip()


def test_a_folder_without_zind_data_is_one_error_line(tmp_path, capsys):
    assert main(["eval", "floorplan", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "no zind_data.json" in err[0]


@pytest.mark.parametrize("override", ["panofloor.input.per_room=2", "scene_source.path=/elsewhere"])
def test_a_setting_the_command_owns_is_one_error_line_before_any_run(tmp_path, capsys, override):
    """Both rows' panorama selection and the folder are the command's: overriding them would
    score other panoramas than the table's labels say."""
    info = write_zind(str(tmp_path / "zind" / "0000"), height=64)
    out = tmp_path / "eval"
    assert main(["eval", "floorplan", info["path"], override, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and override in err[0]
    assert not out.exists()


def test_each_floor_and_each_tour_of_a_folder_is_one_home(tmp_path, capsys):
    """A folder of ZInD tours, one of them with two floors with a metric scale: three homes in
    one batch, each scored and exported under its own name, the panorama counts over all."""
    import json

    root = tmp_path / "zind"
    two = write_zind(str(root / "0000"), height=64, second_floor=True)
    one = write_zind(str(root / "0001"), height=64)
    preds = str(tmp_path / "pred")
    for path, floor in ((two["path"], "floor_01"), (two["path"], "floor_02"), (one["path"], None)):
        write_scene_predictions(ZindSource(ZindConfig(path=path, floor=floor)).load(), preds, width=128)
    out = tmp_path / "eval"
    code = main(["eval", "floorplan", str(root), "--route", "horizonnet", f"pano_depth.path={preds}",
                 "density_map.size=128", f"cache_dir={tmp_path / 'cache'}", "--out", str(out)])
    assert code == 0
    text = capsys.readouterr().out
    assert "| all panoramas (9) |" in text and "| one per room (6) |" in text
    per_home = [line for line in text.splitlines() if line.startswith("| 000")]
    assert [line.split("|")[1].strip() for line in per_home] == ["0000_floor_01", "0000_floor_02", "0001"]
    assert all(float(line.split("|")[2]) == pytest.approx(1.0) for line in per_home)
    metrics = json.load(open(out / "all" / "metrics.json"))["metrics"]
    assert metrics["homes"] == 3 and metrics["homes_failed"] == 0
    for home in ("0000_floor_01", "0000_floor_02", "0001"):
        assert metrics[f"home/{home}/room_f1"] == pytest.approx(1.0)
        assert os.path.isfile(out / "all" / "export" / f"{home}_floorplan.json")


def test_a_room_photographed_from_its_doorway_bounds_the_room_f1():
    """A closet whose only camera stands in its doorway, outside its outline, cannot be found by
    a route that outlines the room around each camera: 1 of 2 rooms, room F1 at most 2/3."""
    import numpy as np

    from engine.artifacts import Floorplan, Panorama, Room, SceneData
    from flows.eval import Selection

    def pano(x, y):
        pose = np.eye(4)
        pose[:2, 3] = x, y
        return Panorama(image=np.zeros((4, 8, 3), np.float32), pose=pose)

    rooms = [Room(np.array([[0, 0], [4, 0], [4, 3], [0, 3]], float), room_id=0),
             Room(np.array([[4, 0], [5, 0], [5, 1], [4, 1]], float), room_id=1)]  # the closet
    scene = SceneData(name="home", panoramas=[pano(2, 1.5), pano(3.9, 0.5)],  # the doorway: outside it
                      floorplan=Floorplan(rooms=rooms))
    sel = Selection()
    sel.add(scene)
    assert (sel.panoramas, sel.rooms_held, sel.rooms) == (2, 1, 2)
    assert sel.room_f1_bound() == pytest.approx(2 / 3)
