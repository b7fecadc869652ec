"""Every capture loader on both slots of the transition flow, end to end, shrunk: RGB-D folders
(TUM, ScanNet), nerfstudio with depth, COLMAP with MVS depth maps, a y-up PLY mesh; each pair is
two known box rooms (plugins.loaders.testing.room_captures) in arbitrary capture worlds."""

import numpy as np
import pytest

from engine.record import summarize
from engine.registry import registry
from engine.runner import run_flow
from plugins.loaders.testing import room_captures as rc

SMALL = ["anchoring.frames=8", "selection.candidates=2", "export.flythrough_frames=2",
         "quiet=true"]
ROOM_B = {"lo": (0.0, 0.0, 0.0), "hi": (3.5, 3.2, 2.6)}


def _slot(slot: str, fmt: str, root, seed: int, room) -> list[str]:
    render = dict(n=24, width=128, height=96, fx=80.0, seed=seed, room=room)
    truth = rc.WRITERS[fmt](str(root / f"{slot}_{fmt}"), **({} if fmt == "mesh" else render))
    over = [f"scene_source@{slot}={rc.SOURCE_OF[fmt]}"]
    for k, v in truth["config"].items():
        over.append(f"{slot}.{k}=" + (f"[{','.join(str(x) for x in v)}]" if isinstance(v, list)
                                      else str(v)))
    if fmt == "colmap":
        over.append(f"capture_{slot[-1]}.camera_height=1.45")
    if fmt == "mesh":
        over.append(f"capture_{slot[-1]}.up=y")
    return over


# each loader once as A and once as B
PAIRS = [("tum", "colmap"), ("colmap", "nerfstudio"), ("nerfstudio", "mesh"), ("mesh", "scannet")]


@pytest.mark.slow
@pytest.mark.parametrize("fmt_a,fmt_b", PAIRS, ids=[f"{a}-{b}" for a, b in PAIRS])
def test_captured_rooms_connect(fmt_a, fmt_b, tmp_path):
    from hydra import compose, initialize_config_module

    registry().register_configs()
    over = _slot("scene_a", fmt_a, tmp_path, 0, rc.ROOM) + _slot("scene_b", fmt_b, tmp_path, 3, ROOM_B)
    with initialize_config_module(config_module="conf", version_base="1.3"):
        cfg = compose("config", overrides=SMALL + over + [f"cache_dir={tmp_path / 'cache'}"])
    result = run_flow(cfg, str(tmp_path / "run"))
    assert result["status"] == "ok", result.get("error")
    m = result["metrics"]
    assert m["localized_fraction"] >= 0.9
    assert m["pnp_reproj_px"] < 1.0
    assert m["rot_err_med_deg"] < 1.0 and m["trans_err_med_m"] < 0.05
    assert np.isfinite(m["psnr"])
    topics = summarize(str(tmp_path / "run" / "run.mcap"))["topics"]
    assert "/capture_a/alignment" in topics and "/capture_b/alignment" in topics
