"""Structured3D loader: layout polygons, openings, and panorama rays/depth against the geometry."""

import json
import shutil

import numpy as np
import pytest
from shapely.geometry import Polygon

from engine.errors import InputError
from engine.geometry import backproject_equirect, equirect_rays
from engine.registry import registry
from plugins.loaders.testing.fixtures import write_structured3d


def load(**cfg):
    cls = registry().get("scene_source", "structured3d").load_class()
    return cls(cls.Config(**cfg)).load()


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    return write_structured3d(str(tmp_path_factory.mktemp("s3d")))


def test_rooms_doors_windows(scene):
    fp = load(path=scene["path"]).floorplan
    assert [(r.room_id, r.label) for r in fp.rooms] == [(10, "living room"), (11, "bedroom")]
    for r in fp.rooms:
        assert Polygon(r.polygon).exterior.is_ccw
        assert Polygon(r.polygon).symmetric_difference(Polygon(scene["rooms"][r.room_id])).area \
            < 1e-9
    door = next(o for o in fp.openings if o.kind == "door")
    window = next(o for o in fp.openings if o.kind == "window")
    for got, want in ((door, scene["door"]), (window, scene["window"])):
        np.testing.assert_allclose(sorted(map(tuple, got.segment)), sorted(map(tuple, want)),
                                   atol=1e-9)
    assert door.rooms == [10, 11] and window.rooms == [10]
    np.testing.assert_allclose(door.height_range, [0.0, 2.0])
    np.testing.assert_allclose(window.height_range, [0.9, 2.0])


def test_panorama_depth_back_projects_onto_the_room_box(scene):
    data = load(path=scene["path"])
    assert [p.room_id for p in data.panoramas] == [10, 11]
    for pano, (_room, cam) in zip(data.panoramas, sorted(scene["cameras"].items()), strict=True):
        np.testing.assert_allclose(pano.pose[:3, 3], cam["position"])
        pts, idx = backproject_equirect(pano.depth, pano.pose)
        assert len(idx) == pano.depth.size  # every pixel hits a wall, floor or ceiling
        lo, hi = cam["lo"], cam["hi"]
        off = np.minimum(np.abs(pts - lo), np.abs(pts - hi)).min(axis=1)  # to the nearest face
        assert off.max() < 1.5e-3  # millimetre depth quantisation
        inside = np.all((pts > lo - 2e-3) & (pts < hi + 2e-3), axis=1)
        assert inside.all()
        # colours encode Structured3D's own ray directions: they match Doorway's rays
        h, w = pano.depth.shape
        world = equirect_rays(w, h) @ pano.pose[:3, :3].T
        decoded = pano.image * 2 - 1
        assert np.abs(decoded - world).max() < 2.5 / 255 * 2


def test_missing_and_malformed_files_are_named(scene, tmp_path):
    copy = tmp_path / "scene"
    shutil.copytree(scene["path"], copy)
    (copy / "2D_rendering" / "11" / "panorama" / "full" / "depth.png").unlink()
    with pytest.raises(InputError, match=r"room 11: missing file '.*11/panorama/full/depth\.png'"):
        load(path=str(copy))
    (copy / "2D_rendering" / "11" / "panorama" / "camera_xyz.txt").write_text("12 13\n")
    with pytest.raises(InputError, match=r"camera_xyz\.txt' is not 'x y z'"):
        load(path=str(copy))
    doc = json.load(open(copy / "annotation_3d.json"))
    del doc["lineJunctionMatrix"]
    (copy / "annotation_3d.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"annotation_3d\.json' lacks 'lineJunctionMatrix'"):
        load(path=str(copy))
    (copy / "annotation_3d.json").unlink()
    with pytest.raises(InputError, match=r"missing file '.*annotation_3d\.json'"):
        load(path=str(copy))


def test_a_folder_of_scenes_gives_one_part_per_scene_and_loading_it_whole_is_one_line(tmp_path):
    write_structured3d(str(tmp_path / "a"))
    cls = registry().get("scene_source", "structured3d").load_class()
    scene = str(tmp_path / "a" / "scene_00000")
    assert cls(cls.Config(path=scene)).parts() == []
    assert cls(cls.Config(path=str(tmp_path / "a"))).parts() == [
        ("scene_00000", {"path": scene, "name": "scene_00000"})]
    with pytest.raises(InputError, match="folder of 1 scenes, not one scene"):
        load(path=str(tmp_path / "a"))
