"""The tour on a real-data layout: the ZInD fixture (two rooms, two panoramas in one of them),
its floorplan predicted from HorizonNet-format layouts written for it. Panoramas of one room are
linked directly, every capture is a node, none is ever inside clutter."""

import json

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from engine.runner import run_flow
from plugins.loaders import ZindConfig
from plugins.loaders.testing.fixtures import write_zind
from plugins.loaders.zind import ZindSource
from plugins.panodepth.testing.layout_fixtures import write_scene_predictions


def compose(overrides):
    from hydra import compose as hydra_compose
    from hydra import initialize_config_module

    from engine.registry import registry

    registry().register_configs()
    with initialize_config_module(config_module="conf", version_base="1.3"):
        return hydra_compose(config_name="config", overrides=["flow=panofloor", *overrides])


@pytest.fixture(scope="module")
def zind_home(tmp_path_factory):
    root = tmp_path_factory.mktemp("zind_tour")
    info = write_zind(str(root / "zind" / "0000"), height=64)
    scene = ZindSource(ZindConfig(path=info["path"])).load()
    preds = write_scene_predictions(scene, str(root / "pred"), width=128)
    return info, preds


def test_the_tour_links_one_rooms_panoramas_directly_and_keeps_every_capture(zind_home, tmp_path):
    info, preds = zind_home
    cfg = compose([
        "scene_source=zind", f"scene_source.path={info['path']}", "panofloor.homes.seeds=[]",
        "panofloor.homes.set=null", "pano_depth=layout_json", f"pano_depth.path={preds}",
        "pano_semantics=layout_json", f"pano_semantics.path={preds}",
        "openings.doors_from_labels=true", "density_map.size=128",
        "panofloor.tour.video.width=128", "panofloor.tour.video.speed=6",
        "panofloor.tour.stereo.slice_deg=120", "path_planner.maxfun=40",
        "path_planner.disocclusion_views=1", f"cache_dir={tmp_path / 'cache'}", "quiet=true"])
    out = tmp_path / "run"
    result = run_flow(cfg, str(out))
    assert result["status"] == "ok", result
    doc = json.load(open(out / "export_tour" / "tour" / "tour.json"))
    names = {n["panorama"]: n for n in doc["nodes"]}
    assert len(doc["nodes"]) == 3  # every capture is a node
    a = names["floor_01_complete_room_0_partial_room_0_pano_0"]["id"]
    b = names["floor_01_complete_room_0_partial_room_0_pano_1"]["id"]
    assert names["floor_01_complete_room_0_partial_room_0_pano_0"]["room"] == \
        names["floor_01_complete_room_0_partial_room_0_pano_1"]["room"]
    arcs = {(x["source"], x["target"]): x for x in doc["arcs"]}
    assert (a, b) in arcs and (b, a) in arcs and arcs[(a, b)]["door"] == -1  # linked directly
    np.testing.assert_allclose(arcs[(b, a)]["path"], arcs[(a, b)]["path"][::-1], atol=1e-6)  # the way back
    assert not any("clutter" in u and "node" in u for u in doc["unreachable"])
    clutter = [Polygon(c) for c in doc["floorplan"]["clutter"] if len(c) >= 3]
    for n in doc["nodes"]:
        assert not any(p.buffer(0).contains(Point(n["position"][:2])) for p in clutter)
    assert result["metrics"]["tour/nodes"] == 3 and result["metrics"]["tour/reachable_nodes"] == 3
    # the floorplan from the exact layouts: both rooms
    assert result["metrics"]["floorplan/room_f1"] == pytest.approx(1.0)
