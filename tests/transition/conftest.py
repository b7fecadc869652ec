"""Shared fixtures: two small synthetic rooms and their composite (built once per session)."""

from __future__ import annotations

import numpy as np
import pytest

from engine.registry import registry

ROOM = {"clutter": 6, "posters": 3, "sequences": {"count": 0}, "panoramas": {"per_room": 0}}
STRUCTURE = {"kind": "wing_wall", "depth": 0.5, "opening_width": 1.8, "opening_offset": 0.0,
             "width": None, "height": None, "base_thickness": 0.1, "prompt": None}
KEYFRAMES = {"width": 320, "height": 240, "hfov_deg": 70.0, "camera_height": 1.5, "standoff": 1.6,
             "standoff_search": [1.2, 2.0], "lateral_offset": 0.3, "lateral_search": [0.0, 0.7],
             "arc_clearance": 0.2, "target_height": 0.7, "target_inset": 0.5, "base_height": 2.2,
             "base_y": None, "min_mask": 0.06, "min_anchor": 0.05, "min_clearance": 0.5}


def plugin(stage: str, name: str, **overrides):
    cls = registry().get(stage, name).load_class()
    return cls(cls.Config(**overrides))


@pytest.fixture(scope="session")
def renderer():
    return plugin("renderer", "raycast", max_texels=400_000)


@pytest.fixture(scope="session")
def rooms():
    a = plugin("scene_source", "synthetic", seed=1, style="apartment", **ROOM).load()
    b = plugin("scene_source", "synthetic", seed=2, style="office", **ROOM).load()
    return a, b


@pytest.fixture(scope="session")
def composite(rooms):
    from flows.transition.composition import compose_scene

    return compose_scene(rooms[0], rooms[1], {"structure": dict(STRUCTURE), "layout": {}})


def labelled_room(scene_data):
    """A synthetic room whose faces are labelled A (x below the middle) or B (above)."""
    import dataclasses

    scene = scene_data.scene
    v = np.asarray(scene.mesh.vertices)[scene.mesh.faces].mean(axis=1)
    mid = 0.5 * (v[:, 0].min() + v[:, 0].max())
    mesh = dataclasses.replace(scene.mesh, face_space=np.where(v[:, 0] < mid, 1, 2).astype(np.uint8))
    return dataclasses.replace(scene, mesh=mesh)


@pytest.fixture(scope="session")
def make_plugin():
    return plugin


@pytest.fixture(scope="session")
def label_room():
    return labelled_room


@pytest.fixture(scope="session")
def keyframes_params():
    return dict(KEYFRAMES)


@pytest.fixture(scope="session")
def structure_params():
    return dict(STRUCTURE)
