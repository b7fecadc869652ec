"""ZInD loader: floor plans and panorama poses in metres from a home written in ZInD's schema."""

import json
import shutil

import numpy as np
import pytest
from shapely.geometry import Polygon

from engine.errors import InputError
from engine.geometry import equirect_rays
from engine.registry import registry
from plugins.loaders.testing.fixtures import write_zind


def load(**cfg):
    cls = registry().get("scene_source", "zind").load_class()
    return cls(cls.Config(**cfg)).load()


@pytest.fixture(scope="module")
def home(tmp_path_factory):
    return write_zind(str(tmp_path_factory.mktemp("zind")))


def test_rooms_and_openings_in_metres(home):
    data = load(path=home["path"])
    fp = data.floorplan
    assert [r.label for r in fp.rooms] == ["room_a", "room_b"]
    for room, key in zip(fp.rooms, ("room_a", "room_b"), strict=True):
        got, want = Polygon(room.polygon), Polygon(home["rooms"][key])
        assert got.exterior.is_ccw
        assert got.symmetric_difference(want).area < 1e-9
    kinds = sorted((o.kind, tuple(o.rooms)) for o in fp.openings)
    assert kinds == [("door", (0, 1)), ("door", (1,)), ("window", (0,))]
    door = next(o for o in fp.openings if o.rooms == [0, 1])
    np.testing.assert_allclose(sorted(map(tuple, door.segment)), sorted(map(tuple, home["door"])),
                               atol=1e-9)
    np.testing.assert_allclose(door.height_range, [0.0, 2.0], atol=1e-9)
    window = next(o for o in fp.openings if o.kind == "window")
    np.testing.assert_allclose(window.height_range, [0.9, 2.0], atol=1e-9)
    assert data.meta["panoramas"][0]["ceiling_height_m"] == pytest.approx(2.6)


def test_panorama_poses_match_the_pixels(home):
    data = load(path=home["path"])
    assert [p.name for p in data.panoramas] == [t["name"] for t in home["panos"]]
    assert [p.room_id for p in data.panoramas] == [0, 0, 1]
    for pano, t in zip(data.panoramas, home["panos"], strict=True):
        np.testing.assert_allclose(pano.pose[:3, 3], t["position"], atol=1e-9)
        np.testing.assert_allclose(pano.pose[:3, 2], [0, 0, 1], atol=1e-12)  # gravity aligned
        h, w = pano.image.shape[:2]
        world = equirect_rays(w, h) @ pano.pose[:3, :3].T
        az = np.arctan2(world[..., 1], world[..., 0])
        encoded = pano.image[..., 0] * 2 * np.pi - np.pi
        diff = np.angle(np.exp(1j * (az - encoded)))
        # JPEG blurs the encoding where it wraps from 1 to 0 (azimuth +-pi): skip those columns.
        # Elsewhere 8-bit JPEG noise and the half-pixel grid offset stay within 2 pixels.
        away = np.abs(az) < np.pi - 0.3
        assert away.mean() > 0.85
        assert np.abs(diff[away]).max() < 2 * (2 * np.pi / w)
        elev = np.arcsin(np.clip(world[..., 2], -1, 1))
        enc_elev = pano.image[..., 1] * np.pi - np.pi / 2
        assert np.abs(elev - enc_elev)[away].max() < 2 * np.pi / h


def test_floor_choice_and_errors(home, tmp_path):
    with pytest.raises(InputError, match=r"scale_meters_per_coordinate\.floor_02 is null"):
        load(path=home["path"], floor="floor_02")
    with pytest.raises(InputError, match="no floor 'floor_09'"):
        load(path=home["path"], floor="floor_09")
    with pytest.raises(InputError, match=r"missing file '.*zind_data\.json'"):
        load(path=str(tmp_path))
    copy = tmp_path / "copy"
    shutil.copytree(home["path"], copy)
    (copy / "panos" / "floor_01_partial_room_1_pano_2.jpg").unlink()
    with pytest.raises(InputError, match=r"pano_2: missing file '.*pano_2\.jpg'"):
        load(path=str(copy))
    doc = json.load(open(copy / "zind_data.json"))
    del doc["merger"]["floor_01"]["complete_room_0"]["partial_room_0"]["pano_0"][
        "floor_plan_transformation"]["scale"]
    (copy / "zind_data.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"pano_0\.floor_plan_transformation: needs"):
        load(path=str(copy))
    del doc["merger"]
    (copy / "zind_data.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match="lacks the 'merger' object"):
        load(path=str(copy))


def test_camera_height_override_and_resize(home):
    data = load(path=home["path"], camera_height=1.6, pano_height=16)
    assert data.panoramas[0].pose[2, 3] == pytest.approx(1.6)
    assert data.panoramas[0].image.shape == (16, 32, 3)


def test_raw_layouts_and_skipping_openings(home):
    data = load(path=home["path"], layout="raw", openings_as="skip", load_images=False)
    assert len(data.floorplan.rooms) == 2  # one per primary pano
    assert sorted(o.kind for o in data.floorplan.openings) == ["door", "window"]
    assert data.panoramas[0].image.shape == (64, 128, 3) and data.panoramas[0].image.max() == 0


def source(**cfg):
    cls = registry().get("scene_source", "zind").load_class()
    return cls(cls.Config(**cfg))


def test_each_scaled_floor_of_a_tour_and_each_tour_of_a_folder_is_a_part(tmp_path):
    two = write_zind(str(tmp_path / "tours" / "0000"), second_floor=True)["path"]
    one = write_zind(str(tmp_path / "tours" / "0001"))["path"]
    assert source(path=one).parts() == []  # one floor with a scale: the tour as configured
    assert source(path=two).parts() == [
        ("0000_floor_01", {"floor": "floor_01", "name": "0000_floor_01"}),
        ("0000_floor_02", {"floor": "floor_02", "name": "0000_floor_02"})]
    assert source(path=two, floor="floor_02").parts() == []  # a chosen floor is one home
    folder = source(path=str(tmp_path / "tours")).parts()
    assert [(name, o["path"], o["floor"]) for name, o in folder] == [
        ("0000_floor_01", two, "floor_01"), ("0000_floor_02", two, "floor_02"), ("0001", one, "floor_01")]
    second = source(**{k: v for k, v in folder[1][1].items()}).load()
    assert second.name == "0000_floor_02" and second.meta["floor"] == "floor_02"
    assert all(p.name.startswith("floor_02_") for p in second.panoramas)
    assert source(path=str(tmp_path / "nothing")).parts() == []  # load() names what is wrong


def test_loading_a_folder_of_tours_is_one_line_naming_a_tour(tmp_path):
    write_zind(str(tmp_path / "tours" / "0000"))
    with pytest.raises(InputError, match=r"folder of 1 tours, not one tour.*0000"):
        load(path=str(tmp_path / "tours"))


def test_the_floors_of_a_tour_are_one_capture_for_the_tours_media(tmp_path):
    """`panofloor.tour.max_homes` counts captures: the default 1 gives both floors of a
    two-floor tour their stereo and videos, and one tour of a folder of tours all its floors."""
    from hydra import compose, initialize_config_module

    import flows.panofloor as panofloor
    from flows.panofloor.inputs import list_homes, media_limit

    two = write_zind(str(tmp_path / "tours" / "0000"), second_floor=True)["path"]
    write_zind(str(tmp_path / "tours" / "0001"))
    registry().register_configs()

    def stereo_limit(path, *overrides):
        with initialize_config_module(config_module="conf", version_base="1.3"):
            cfg = compose("config", overrides=["flow=panofloor", "scene_source=zind",
                                               f"scene_source.path={path}", *overrides])
        flow = panofloor.build(cfg)
        homes = list_homes(flow.steps["homes"].params)
        return [h.name for h in homes], flow.steps["stereo"].params["max_homes"]

    names, limit = stereo_limit(two)
    assert names == ["0000_floor_01", "0000_floor_02"] and limit == 2
    names, limit = stereo_limit(str(tmp_path / "tours"))
    assert len(names) == 3 and limit == 2  # the first tour's two floors, not the second tour
    assert stereo_limit(str(tmp_path / "tours"), "panofloor.tour.max_homes=2")[1] == 3
    assert stereo_limit(two, "panofloor.tour.stereo.max_homes=0")[1] == 0
    assert stereo_limit(two, "panofloor.tour.max_homes=null")[1] is None
    # homes of a suite or a seed list are each their own capture
    seeds = list_homes({"seeds": [1, 2, 3]})
    assert media_limit(seeds, 1) == 1 and media_limit(seeds, 5) == 3
