"""Capture -> scene for each anchor (stage `capture`, slots capture_a / capture_b).

What a scene source gave becomes a mesh scene in Doorway's world (metres, z up, floor at z = 0);
the capture plugin records how in meta['capture'] (the similarity T_world_capture, the up and
floor estimates, the scale and their sources), which the `record=` hook writes to MCAP."""

from __future__ import annotations

import numpy as np

from engine.artifacts import SceneData
from engine.errors import InputError
from engine.stages import CaptureBuilder


def build_capture(data: SceneData, builder: CaptureBuilder, ctx=None) -> SceneData:
    """Step: the anchor's capture as a renderable mesh scene."""
    out = builder.build(data)
    if out.scene is None or out.scene.mesh is None or not len(out.scene.mesh.faces):
        raise InputError(f"capture plugin gave '{data.name}' without a mesh scene; the transition "
                         "flow connects two mesh scenes (capture_a/capture_b=fusion reconstructs "
                         "RGB-D and COLMAP-MVS captures)")
    return out


def record_capture(recorder, topic: str, data: SceneData) -> None:
    """MCAP: the alignment as JSON, its rigid part as a transform, the aligned mesh's floor."""
    info = data.meta.get("capture")
    if not info:
        return
    recorder.log_json(f"{topic}/alignment", info)
    A = np.asarray(info["T_world_capture"], np.float64)
    s = float(info.get("scale", 1.0))
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = A[:3, :3] / s, A[:3, 3]
    recorder.log_transform(T, child=f"{data.name}/capture")
