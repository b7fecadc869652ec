"""Mesh + posed images loader on written PLY/OBJ fixtures."""

import json

import numpy as np
import pytest

from engine.errors import InputError
from engine.registry import registry
from plugins.loaders.testing.fixtures import write_mesh_scene


def load(**cfg):
    cls = registry().get("scene_source", "mesh").load_class()
    return cls(cls.Config(**cfg)).load()


def _canon(vertices, faces):
    tri = np.round(vertices[faces].reshape(len(faces), -1), 6)
    return tri[np.lexsort(tri.T[::-1])]


@pytest.mark.parametrize("ext", ["ply", "obj"])
def test_mesh_colours_and_posed_images(tmp_path, ext):
    t = write_mesh_scene(str(tmp_path), ext=ext)
    data = load(path=t["mesh"], poses=t["poses"])
    mesh = data.scene.mesh
    np.testing.assert_allclose(_canon(mesh.vertices, mesh.faces), _canon(t["vertices"], t["faces"]))
    assert mesh.vertex_colors is not None
    # colour of each loaded vertex equals the written colour of the same position
    for v, col in zip(mesh.vertices, mesh.vertex_colors, strict=True):
        j = np.flatnonzero(np.all(np.isclose(t["vertices"], v), axis=1))[0]
        np.testing.assert_allclose(col, t["colors"][j], atol=1 / 255 + 1e-6)
    frames = data.sequences[0].frames
    for f, tf in zip(frames, t["frames"], strict=True):
        np.testing.assert_allclose(f.pose, tf["pose"])
        np.testing.assert_allclose(f.camera.K, tf["K"])
        assert np.abs(f.image - tf["image"]).max() <= 0.5 / 255 + 1e-6
    assert frames[0].depth is not None and np.allclose(frames[0].depth, 2.0)
    assert frames[1].depth is None


def test_mesh_errors_name_the_file(tmp_path):
    t = write_mesh_scene(str(tmp_path))
    with pytest.raises(InputError, match=r"missing file '.*gone\.ply'"):
        load(path=str(tmp_path / "gone.ply"))
    broken = tmp_path / "broken.ply"
    broken.write_text("ply\nformat ascii 1.0\nend_header\n")
    with pytest.raises(InputError, match=r"broken\.ply' has no triangles"):
        load(path=str(broken))
    doc = json.load(open(t["poses"]))
    del doc["frames"][1]["T_world_cam"]
    (tmp_path / "poses.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"frames\[1\]: needs 'image' and 'T_world_cam'"):
        load(path=t["mesh"], poses=t["poses"])
    doc["frames"][1]["T_world_cam"] = np.eye(3).tolist()
    (tmp_path / "poses.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"T_world_cam: expected a finite \(4, 4\) matrix"):
        load(path=t["mesh"], poses=t["poses"])
