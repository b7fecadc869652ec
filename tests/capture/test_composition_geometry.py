"""Composition on captured rooms (layout.placement): the transition goes where the mesh shows
free floor in front of a wall, the anchors' floors land at z = 0, extents come from the floor."""

import dataclasses

import numpy as np
import pytest

from engine.artifacts import SEM, SPACE_A, SPACE_B
from engine.errors import InputError
from flows.transition.composition import compose_scene, free_floor_side
from plugins.capture.fusion import FusionCapture
from plugins.loaders.testing import room_captures as rc
from plugins.loaders.rgbd import RgbdSource

STRUCTURE = {"kind": "wing_wall", "depth": 0.5, "opening_width": 1.2, "opening_offset": 0.0,
             "width": None, "height": None, "base_thickness": 0.1, "prompt": None}


@pytest.fixture(scope="module")
def captured(tmp_path_factory):
    root = tmp_path_factory.mktemp("rooms")
    t = rc.write_room_redwood(str(root / "a"), n=24, width=96, height=72)
    data = RgbdSource(RgbdSource.Config(**t["config"])).load()
    return FusionCapture(FusionCapture.Config(voxel_size=0.04)).build(data), t


def test_the_wall_without_the_table_in_front_is_chosen(captured):
    out, truth = captured
    yaw, cut, sides = free_floor_side(out.scene, "negative", strip=2.0, inset=0.3)
    assert len(sides) == 4
    # the table stands in the room's +x +y quarter: the walls whose strips hold it score less
    assert min(s["free_floor_m2"] for s in sides) < max(s["free_floor_m2"] for s in sides) - 0.2
    A = np.asarray(out.meta["capture"]["T_world_capture"])
    M = A @ truth["T_capture_room"]
    a = np.radians(yaw)
    Rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    table = 0.5 * (np.asarray(truth["table"]["lo"]) + np.asarray(truth["table"]["hi"]))
    room_c = 0.5 * (np.asarray(truth["room"]["lo"]) + np.asarray(truth["room"]["hi"]))
    t_w, c_w = Rz @ (M[:3, :3] @ table + M[:3, 3]), Rz @ (M[:3, :3] @ room_c + M[:3, 3])
    # the chosen wall faces +x after the turn: the table must not stand in front of it
    assert t_w[0] < c_w[0] + 0.2, (yaw, t_w, c_w, sides)
    # and the cut lies `inset` inside that wall
    floor = out.scene.mesh.face_semantic == SEM["floor"]
    v = out.scene.mesh.vertices[out.scene.mesh.faces[floor]].mean(axis=1) @ Rz.T
    assert cut == pytest.approx(np.percentile(v[:, 0], 99) - 0.3, abs=1e-6)


def test_captured_rooms_compose_on_the_floor(captured):
    out, _ = captured
    b = dataclasses.replace(out, name="b")
    comp = compose_scene(out, b, {"structure": dict(STRUCTURE), "layout": {}})
    assert comp.placement["A"]["placement"] == "geometry"
    mesh = comp.scene.mesh
    v = mesh.vertices[mesh.faces].mean(axis=1)
    for label in (SPACE_A, SPACE_B):
        part = (mesh.face_space == label) & (mesh.face_semantic == SEM["floor"])
        assert part.sum() > 50
        assert abs(np.median(v[part, 2])) < 0.02  # the floor at z = 0
    a = v[mesh.face_space == SPACE_A]
    b_ = v[mesh.face_space == SPACE_B]
    assert a[:, 0].max() <= -0.25 + 1e-6 and b_[:, 0].min() >= 0.25 - 1e-6


def test_explicit_geometry_on_a_scene_without_floor_is_refused(captured):
    out, _ = captured
    mesh = dataclasses.replace(out.scene.mesh,
                               face_semantic=np.full(len(out.scene.mesh.faces), SEM["wall"], np.uint8))
    bare = dataclasses.replace(out, scene=dataclasses.replace(out.scene, mesh=mesh))
    with pytest.raises(InputError, match="no floor faces"):
        compose_scene(bare, bare, {"structure": dict(STRUCTURE), "layout": {"placement": "geometry"}})
