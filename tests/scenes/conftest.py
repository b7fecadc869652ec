"""Shared, session-scoped scenes: generating and baking them is the slow part of these tests."""

import numpy as np
import pytest

from engine.artifacts import PinholeCamera
from engine.geometry import intrinsics_from_fov
from engine.registry import registry
from scenekit_helpers import synthetic


@pytest.fixture(scope="session")
def renderer():
    cls = registry().get("renderer", "raycast").load_class()
    return cls(cls.Config())


@pytest.fixture(scope="session")
def home():
    """A 3-room home with two short sequences and one small panorama per room."""
    return synthetic(seed=7, kind="home", rooms=3, clutter=4, posters=2,
                     sequences={"count": 2, "frames": 4, "width": 96, "height": 72},
                     panoramas={"per_room": 1, "width": 128}).load()


@pytest.fixture(scope="session")
def room_scene():
    scene, _ = synthetic(seed=3, clutter=0, posters=0, sequences={"count": 0},
                         panoramas={"per_room": 0}).build_scene()
    return scene


@pytest.fixture
def camera_320():
    return PinholeCamera(intrinsics_from_fov(320, 240, np.radians(60)), 320, 240)
