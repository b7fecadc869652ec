"""A small rendered sequence in a synthetic room (frames with exact depth and poses)."""

from __future__ import annotations

import numpy as np
import pytest

from engine.artifacts import FrameSequence, PinholeCamera
from engine.geometry import look_at
from engine.registry import registry


def plugin(stage: str, name: str, **overrides):
    return registry().build(stage, name, overrides)


@pytest.fixture(scope="session")
def room_sequence():
    return make_room_sequence()


def make_room_sequence():
    """10 frames at 160x120 sliding 9 cm sideways per frame while looking at one point of the far
    wall of a cluttered synthetic apartment room (enough parallax for SfM's initial pair);
    returns (sequence with GT poses, GT poses)."""
    data = plugin("scene_source", "synthetic", seed=1, style="apartment", clutter=6, posters=3,
                  sequences={"count": 0}, panoramas={"per_room": 0}).load()
    scene = data.scene
    renderer = plugin("renderer", "raycast", max_texels=200_000)
    v = np.asarray(scene.mesh.vertices)
    lo, hi = v.min(0), v.max(0)
    centre = 0.5 * (lo + hi)
    w, h, f = 160, 120, 0.5 * 160 / np.tan(np.radians(35.0))
    cam = PinholeCamera(np.array([[f, 0, w / 2], [0, f, h / 2], [0, 0, 1.0]]), w, h)
    frames, poses = [], []
    for i in range(10):
        eye = np.array([lo[0] + 0.8, centre[1] - 0.4 + 0.09 * i, 1.5])
        target = np.array([hi[0] - 0.3, centre[1], 1.0])
        T = look_at(eye, target)
        fr = renderer.render(scene, cam, T)
        fr.name = f"f{i}"
        frames.append(fr)
        poses.append(T)
    return FrameSequence(frames, fps=10.0, name="room"), poses
