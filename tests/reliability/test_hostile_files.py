"""Scene-source loaders on hostile files: each is a valid fixture with one file corrupted, and
each must fail as one InputError (ConfigError for a setting) naming the file and the field."""

import json
import math
import shutil
import struct
import zlib

import numpy as np
import pytest

from engine.errors import ConfigError, InputError
from engine.registry import registry
from plugins.loaders.testing.fixtures import (
    write_mesh_scene,
    write_nerfstudio,
    write_structured3d,
    write_zind,
)


def load(source, **cfg):
    cls = registry().get("scene_source", source).load_class()
    return cls(cls.Config(**cfg)).load()


def refused(source, names, error=InputError, **cfg):
    """Load and expect `error` whose message contains every string in `names`."""
    with pytest.raises(error) as info:
        load(source, **cfg)
    message = str(info.value)
    for name in names:
        assert name in message, f"{name!r} not in: {message}"
    assert "\n" not in message
    return message


# -- valid fixtures, written once and copied per test --------------------------------------------


@pytest.fixture(scope="module")
def originals(tmp_path_factory):
    base = tmp_path_factory.mktemp("valid")
    return {"nerfstudio": write_nerfstudio(str(base / "nerfstudio"))["path"],
            "mesh": write_mesh_scene(str(base / "mesh")),
            "zind": write_zind(str(base / "zind"))["path"],
            "structured3d": write_structured3d(str(base / "s3d"))["path"]}


@pytest.fixture
def ns(originals, tmp_path):
    return shutil.copytree(originals["nerfstudio"], tmp_path / "ns")


@pytest.fixture
def mesh(originals, tmp_path):
    root = shutil.copytree(originals["mesh"]["poses"].rsplit("/", 1)[0], tmp_path / "mesh")
    return {"root": root, "mesh": root / "room.ply", "poses": root / "poses.json",
            "vertices": originals["mesh"]["vertices"], "faces": originals["mesh"]["faces"]}


@pytest.fixture
def zind(originals, tmp_path):
    return shutil.copytree(originals["zind"], tmp_path / "zind")


@pytest.fixture
def s3d(originals, tmp_path):
    return shutil.copytree(originals["structured3d"], tmp_path / "s3d")


def read_json(path):
    with open(path) as fh:
        return json.load(fh)


def edit_json(path, change):
    doc = read_json(path)
    change(doc)
    with open(path, "w") as fh:
        json.dump(doc, fh)  # allow_nan: NaN/Infinity are written as Python's json reads them


# -- hostile file builders -----------------------------------------------------------------------


def png_claiming(path, width, height):
    """Rewrite a PNG's IHDR to claim width x height (with a valid CRC, so only the size lies)."""
    b = bytearray(path.read_bytes())
    assert b[12:16] == b"IHDR"
    b[16:24] = struct.pack(">II", width, height)
    b[29:33] = struct.pack(">I", zlib.crc32(bytes(b[12:29])))
    path.write_bytes(bytes(b))


def jpeg_claiming(path, width, height):
    b = bytearray(path.read_bytes())
    sof = b.find(b"\xff\xc0")
    assert sof > 0
    b[sof + 5:sof + 9] = struct.pack(">HH", height, width)
    path.write_bytes(bytes(b))


def ply_text(vertices, faces, vertex_count=None):
    n = len(vertices) if vertex_count is None else vertex_count
    head = (f"ply\nformat ascii 1.0\nelement vertex {n}\nproperty float x\nproperty float y\n"
            f"property float z\nelement face {len(faces)}\nproperty list uchar int vertex_indices\n"
            "end_header\n")
    rows = [" ".join(str(float(v)) for v in p) for p in vertices]
    rows += ["3 " + " ".join(str(int(i)) for i in f) for f in faces]
    return head + "\n".join(rows) + "\n"


def ns_frame(root, i=0):
    return read_json(root / "transforms.json")["frames"][i]


# -- the valid fixtures still load ---------------------------------------------------------------


def test_valid_fixtures_still_load(ns, mesh, zind, s3d):
    assert len(load("nerfstudio", path=str(ns)).sequences[0].frames) == 3
    data = load("mesh", path=str(mesh["mesh"]), poses=str(mesh["poses"]))
    assert len(data.scene.mesh.faces) == len(mesh["faces"]) and len(data.sequences[0].frames) == 2
    assert len(load("zind", path=str(zind)).floorplan.rooms) == 2
    data = load("structured3d", path=str(s3d))
    assert len(data.floorplan.rooms) == 2 and len(data.panoramas) == 2


# -- images: absurd header sizes are refused before decoding -------------------------------------


def test_png_header_claiming_ten_gigapixels(ns):
    image = ns / ns_frame(ns)["file_path"]
    png_claiming(image, 100000, 100000)
    refused("nerfstudio", [image.name, "file_path", "pixels"], path=str(ns))


def test_png_header_under_opencvs_cap_but_over_the_loader_limit(s3d):
    image = s3d / "2D_rendering" / "10" / "panorama" / "full" / "rgb_rawlight.png"
    png_claiming(image, 40000, 20000)  # 8e8 pixels: OpenCV would allocate 2.4 GB, then fail
    refused("structured3d", [image.name, "panorama image", "pixels"], path=str(s3d))


def test_jpeg_header_claiming_four_gigapixels(zind):
    doc = read_json(zind / "zind_data.json")
    path = doc["merger"]["floor_01"]["complete_room_0"]["partial_room_0"]["pano_0"]["image_path"]
    jpeg_claiming(zind / path, 65000, 65000)
    refused("zind", ["pano_0.jpg", "image_path", "pixels"], path=str(zind))


def test_depth_png_header_claiming_ten_gigapixels(s3d):
    depth = s3d / "2D_rendering" / "11" / "panorama" / "full" / "depth.png"
    png_claiming(depth, 100000, 100000)
    refused("structured3d", [str(depth), "depth", "pixels"], path=str(s3d))


def test_truncated_png(ns):
    image = ns / ns_frame(ns, 1)["file_path"]
    image.write_bytes(image.read_bytes()[:60])
    refused("nerfstudio", [image.name, "frames[1]", "file_path", "not a readable image"],
            path=str(ns))


def test_float_image_with_nan_pixels(ns):
    import cv2

    frame = ns_frame(ns)
    tiff = ns / "images" / "nan.tiff"
    cv2.imwrite(str(tiff), np.full((30, 40, 3), np.nan, np.float32))
    edit_json(ns / "transforms.json", lambda d: d["frames"][0].update(file_path="images/nan.tiff"))
    assert frame["file_path"] != "images/nan.tiff"
    refused("nerfstudio", ["nan.tiff", "file_path", "float32"], path=str(ns))


# -- depth arrays --------------------------------------------------------------------------------


def ns_depth_npy(root, array=None, raw=None):
    """Point frame 0's depth at depth/0.npy holding `array` (or the bytes `raw`)."""
    path = root / "depth" / "0.npy"
    if raw is not None:
        path.write_bytes(raw)
    else:
        np.save(path, array, allow_pickle=True)
    edit_json(root / "transforms.json",
              lambda d: d["frames"][0].update(depth_file_path="depth/0.npy"))
    return path


def test_object_dtype_npy_is_refused_unpickled(ns, monkeypatch):
    ns_depth_npy(ns, np.array([[{"a": 1}, None]], dtype=object))
    monkeypatch.setattr("pickle.loads", lambda *a, **k: pytest.fail("unpickled a depth file"))
    refused("nerfstudio", ["0.npy", "depth_file_path", "object"], path=str(ns))


def test_string_dtype_npy(ns):
    ns_depth_npy(ns, np.full((30, 40), "deep"))
    refused("nerfstudio", ["0.npy", "depth_file_path", "<U4"], path=str(ns))


def test_npy_whose_header_claims_more_data_than_the_file(ns):
    np.save(ns / "depth" / "0.npy", np.zeros((4, 4), np.float32))
    raw = (ns / "depth" / "0.npy").read_bytes()
    end = raw.index(b"\n")
    lie = raw[:end].replace(b"'shape': (4, 4), ", b"'shape': (99999, 99999), ")
    ns_depth_npy(ns, raw=lie[:end] + raw[end:])  # same header length: padding absorbed it
    refused("nerfstudio", ["0.npy", "depth_file_path"], path=str(ns))


def test_npy_that_is_not_an_array_file(ns):
    ns_depth_npy(ns, raw=b"this is no numpy file, just text")
    refused("nerfstudio", ["0.npy", "depth_file_path", "not a readable .npy"], path=str(ns))


def test_colour_npy_where_depth_is_expected(ns):
    ns_depth_npy(ns, np.ones((30, 40, 3), np.float32))
    refused("nerfstudio", ["0.npy", "depth_file_path", "(30, 40, 3)"], path=str(ns))


# -- settings outside their declared ranges (loaders built directly, without `doorway run`) -----

SETTINGS = [("nerfstudio", "depth_scale", -0.001), ("nerfstudio", "depth_scale", 0.0),
            ("nerfstudio", "depth_scale", math.nan), ("mesh", "depth_scale", -0.001),
            ("zind", "camera_height", -1.5), ("zind", "camera_height", math.nan),
            ("zind", "pano_height", 0), ("structured3d", "door_room_distance", math.nan)]


@pytest.mark.parametrize("source,key,value", SETTINGS, ids=lambda v: str(v))
def test_setting_outside_its_range(originals, source, key, value):
    path = originals[source]["mesh"] if source == "mesh" else originals[source]
    refused(source, [f"{source}.{key}={value!r}", "out of range"], error=ConfigError,
            path=str(path), **{key: value})


# -- depth scales in files -----------------------------------------------------------------------


@pytest.mark.parametrize("scale", [-0.001, 0.0, math.nan, "mm"])
def test_mesh_poses_depth_scale(mesh, scale):
    edit_json(mesh["poses"], lambda d: d.update(depth_scale=scale))
    refused("mesh", ["poses.json", "depth_scale"], path=str(mesh["mesh"]), poses=str(mesh["poses"]))


# -- ZInD ----------------------------------------------------------------------------------------


def _pano0(doc):
    return doc["merger"]["floor_01"]["complete_room_0"]["partial_room_0"]["pano_0"]


def _set(keys, value):
    def change(doc):
        target = _pano0(doc)
        for k in keys[:-1]:
            target = target[k]
        target[keys[-1]] = value
    return change


@pytest.mark.parametrize("value", [math.nan, -2.5, 0.0, "2.5m", math.inf], ids=str)
def test_zind_scale_meters_per_coordinate(zind, value):
    edit_json(zind / "zind_data.json",
              lambda d: d["scale_meters_per_coordinate"].update(floor_01=value))
    refused("zind", ["zind_data.json", "scale_meters_per_coordinate.floor_01"], path=str(zind))


ZIND_FIELDS = {
    "translation_nan": (("floor_plan_transformation", "translation"), [math.nan, 0.0],
                        "floor_plan_transformation.translation"),
    "rotation_nan": (("floor_plan_transformation", "rotation"), math.nan,
                     "floor_plan_transformation.rotation"),
    "scale_negative": (("floor_plan_transformation", "scale"), -0.6,
                       "floor_plan_transformation.scale"),
    "scale_zero": (("floor_plan_transformation", "scale"), 0.0, "floor_plan_transformation.scale"),
    "camera_height_nan": (("camera_height",), math.nan, "camera_height"),
    "camera_height_negative": (("camera_height",), -1.0, "camera_height"),
    "ceiling_height_inf": (("ceiling_height",), math.inf, "ceiling_height"),
    "vertices_nan": (("layout_complete", "vertices"), [[0, 0], [1, math.nan], [1, 1]],
                     "layout_complete.vertices"),
    "vertices_text": (("layout_complete", "vertices"), ["a", "b", "c"],
                      "layout_complete.vertices"),
    "vertices_ragged": (("layout_complete", "vertices"), [[0, 0], [1], [1, 1]],
                        "layout_complete.vertices"),
    "door_heights_nan": (("layout_complete", "doors"), [[0, 0], [1, 0], [math.nan, 0.3]],
                         "layout_complete.doors"),
    "image_path_number": (("image_path",), 7, "image_path"),
}


@pytest.mark.parametrize("case", sorted(ZIND_FIELDS))
def test_zind_pano_field(zind, case):
    keys, value, field = ZIND_FIELDS[case]
    edit_json(zind / "zind_data.json", _set(keys, value))
    refused("zind", ["zind_data.json", "pano_0", field], path=str(zind))


# -- Structured3D --------------------------------------------------------------------------------


@pytest.mark.parametrize("text", ["nan nan nan\n", "1500 1200 inf\n"])
def test_structured3d_camera_xyz_not_finite(s3d, text):
    cam = s3d / "2D_rendering" / "11" / "panorama" / "camera_xyz.txt"
    cam.write_text(text)
    refused("structured3d", [str(cam), "camera_xyz"], path=str(s3d))


def test_structured3d_junction_not_finite(s3d):
    edit_json(s3d / "annotation_3d.json",
              lambda d: d["junctions"][2].update(coordinate=[4000.0, math.nan, 0.0]))
    refused("structured3d", ["annotation_3d.json", "junctions[2]"], path=str(s3d))


def test_structured3d_junction_wrong_length(s3d):
    edit_json(s3d / "annotation_3d.json",
              lambda d: d["junctions"][2].update(coordinate=[4000.0, 3000.0]))
    refused("structured3d", ["annotation_3d.json", "junctions[2].coordinate"], path=str(s3d))


def test_structured3d_plane_id_not_an_integer(s3d):
    edit_json(s3d / "annotation_3d.json", lambda d: d["semantics"][0].update(planeID=["floor"]))
    refused("structured3d", ["annotation_3d.json", "semantics[0].planeID"], path=str(s3d))


def test_structured3d_semantic_not_an_object(s3d):
    edit_json(s3d / "annotation_3d.json", lambda d: d["semantics"].insert(0, "bedroom"))
    refused("structured3d", ["annotation_3d.json", "semantics[0]"], path=str(s3d))


# -- nerfstudio ----------------------------------------------------------------------------------


NS_FIELDS = {
    "fl_x_nan": ({"fl_x": math.nan}, "fl_x"),
    "fl_x_negative": ({"fl_x": -33.0}, "fl_x"),
    "fl_y_text": ({"fl_y": "34"}, "fl_y"),
    "cx_inf": ({"cx": math.inf}, "cx"),
    "w_text": ({"w": "forty"}, "w"),
    "h_fraction": ({"h": 30.5}, "h"),  # int() would have made it match the image
    "k1_nan": ({"k1": math.nan}, "k1"),
    "camera_angle_x_nan": ({"fl_x": None, "fl_y": None, "camera_angle_x": math.nan},
                           "camera_angle_x"),
}


@pytest.mark.parametrize("case", sorted(NS_FIELDS))
def test_nerfstudio_intrinsics(ns, case):
    values, field = NS_FIELDS[case]

    def change(doc):
        for k, v in values.items():
            if v is None:
                doc.pop(k, None)
            else:
                doc[k] = v
    edit_json(ns / "transforms.json", change)
    refused("nerfstudio", ["transforms.json", f"{field} = "], path=str(ns))


@pytest.mark.parametrize("bad", ["bottom_row", "scaled_rotation", "reflection"])
def test_nerfstudio_pose_not_rigid(ns, bad):
    def change(doc):
        T = np.array(doc["frames"][1]["transform_matrix"])
        if bad == "bottom_row":
            T[3] = [0.0, 0.0, 1.0, 1.0]
        elif bad == "scaled_rotation":
            T[:3, :3] *= 2.0
        else:
            T[:3, 0] *= -1.0
        doc["frames"][1]["transform_matrix"] = T.tolist()
    edit_json(ns / "transforms.json", change)
    refused("nerfstudio", ["transforms.json", "frames[1]", "transform_matrix"], path=str(ns))


def test_nerfstudio_file_path_not_text(ns):
    edit_json(ns / "transforms.json", lambda d: d["frames"][2].update(file_path=12))
    refused("nerfstudio", ["transforms.json", "frames[2]", "file_path"], path=str(ns))


# -- mesh + posed images -------------------------------------------------------------------------


def test_mesh_vertex_not_finite(mesh):
    v = np.array(mesh["vertices"], float)
    v[3, 1] = np.nan
    bad = mesh["root"] / "nan.ply"
    bad.write_text(ply_text(v, mesh["faces"]))
    refused("mesh", ["nan.ply", "vertices"], path=str(bad))


def test_mesh_face_index_out_of_range(mesh):
    f = np.array(mesh["faces"])
    f[5, 2] = len(mesh["vertices"]) + 40
    bad = mesh["root"] / "faces.ply"
    bad.write_text(ply_text(mesh["vertices"], f))
    refused("mesh", ["faces.ply", "faces", str(len(mesh["vertices"]) + 40)], path=str(bad))


def test_ply_header_claiming_two_billion_vertices(mesh):
    bad = mesh["root"] / "claims.ply"
    bad.write_text(ply_text(mesh["vertices"], mesh["faces"], vertex_count=2_000_000_000))
    refused("mesh", ["claims.ply", "vertex", "2000000000"], path=str(bad))


POSES_FIELDS = {
    "K_negative_focal": (lambda d: d.update(K=[[-30, 0, 15.5], [0, 30, 11.5], [0, 0, 1]]), "K"),
    "K_bottom_row": (lambda d: d.update(K=[[30, 0, 15.5], [0, 30, 11.5], [0, 1, 1]]), "K"),
    "T_scaled": (lambda d: d["frames"][1].update(
        T_world_cam=(np.array(d["frames"][1]["T_world_cam"]) * [[3], [3], [3], [1]]).tolist()),
        "T_world_cam"),
    "width_text": (lambda d: d.update(width="32px"), "width"),
    "image_not_text": (lambda d: d["frames"][1].update(image=["images/001.png"]), "image"),
}


@pytest.mark.parametrize("case", sorted(POSES_FIELDS))
def test_mesh_poses_field(mesh, case):
    change, field = POSES_FIELDS[case]
    edit_json(mesh["poses"], change)
    refused("mesh", ["poses.json", field], path=str(mesh["mesh"]), poses=str(mesh["poses"]))


def test_mesh_depth_png_header_claiming_ten_gigapixels(mesh):
    depth = mesh["root"] / "depth" / "000.png"
    png_claiming(depth, 100000, 100000)
    refused("mesh", ["000.png", "depth", "pixels"], path=str(mesh["mesh"]),
            poses=str(mesh["poses"]))
