"""`doorway run flow=panofloor` through the tour half on a closed-form grid home (shrunken)."""

import io
import json
import os

import av
import pytest

from engine.registry import PluginSpec, registry
from engine.runner import run_flow
from synthhome import GridHomeConfig

SPEC = PluginSpec("testgrid_tour", "scene_source", GridHomeConfig, "synthhome.GridHomeSource",
                  "closed-form grid homes (tour tests)")


@pytest.fixture
def grid_source():
    registry().add(SPEC)
    yield
    registry().remove("scene_source", "testgrid_tour")


def compose(overrides):
    from hydra import compose as hydra_compose
    from hydra import initialize_config_module

    registry().register_configs()
    with initialize_config_module(config_module="conf", version_base="1.3"):
        return hydra_compose(config_name="config", overrides=["flow=panofloor", *overrides])


def test_the_flow_exports_a_tour_with_videos_and_stereo(grid_source, tmp_path):
    cfg = compose(["scene_source=testgrid_tour", "scene_source.width=128", "panofloor.homes.seeds=[0]",
                   "panofloor.homes.set=null", "panofloor.tour.floorplan=reference",
                   "panofloor.tour.video.width=256", "panofloor.tour.video.speed=6",
                   "path_planner.maxfun=40", "path_planner.disocclusion_views=2",
                   f"cache_dir={tmp_path / 'cache'}", "quiet=true"])
    out = tmp_path / "run"
    result = run_flow(cfg, str(out))
    assert result["status"] == "ok"
    tour = out / "export_tour" / "tour"
    doc = json.load(open(tour / "tour.json"))
    # grid seed 0: two rooms, one interior door -> one arc each way
    assert sorted((a["source"], a["target"]) for a in doc["arcs"]) == [(0, 1), (1, 0)]
    assert doc["unreachable"] == [] and doc["start"] == 0
    assert (tour / "index.html").is_file() and (tour / "viewer" / "app.js").is_file()  # viewer in
    for node in doc["nodes"]:
        assert os.path.getsize(tour / node["stereo"]) > 0 and os.path.getsize(tour / node["mono"]) > 0
    arc = doc["arcs"][0]
    door = doc["floorplan"]["openings"][arc["door"]]
    assert door["kind"] == "door" and sorted(door["rooms"]) == [0, 1]
    with av.open(io.BytesIO(open(tour / arc["video"], "rb").read())) as c:
        s = c.streams.video[0]
        frames = sum(1 for _ in c.decode(video=0))
        assert s.codec_context.name == "h264" and (s.width, s.height) == (256, 128)
    assert frames == pytest.approx(arc["duration_s"] * 30, abs=0.5)
    nodes = {n["id"]: n for n in doc["nodes"]}
    assert arc["path"][0] == pytest.approx(nodes[arc["source"]]["position"], abs=1e-3)
    assert arc["path"][-1] == pytest.approx(nodes[arc["target"]]["position"], abs=1e-3)
    m = result["metrics"]
    assert m["path/planner/arcs"] == 2 and m["path/baseline/arcs"] == 2
    assert m["path/planner/crosses_wall"] == 0
    assert "synth/seed0" in result["unavailable"]  # no scene to render ground truth from
