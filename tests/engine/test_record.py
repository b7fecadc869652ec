import os
import signal
import subprocess
import sys
import textwrap

import numpy as np

from engine.artifacts import Metrics
from engine.record import Recorder, summarize
from engine.testing import samples


def test_recorder_writes_foxglove_schemas(tmp_path):
    path = str(tmp_path / "run.mcap")
    with Recorder(path) as rec:
        rec.metadata("run", {"flow": "test", "versions": {"numpy": np.__version__}})
        f = samples.frame(64, 48)
        rec.log_frame("/views/0", f)
        rec.log_poses("/track", [f.pose, f.pose])
        rec.log_points("/cloud", np.random.default_rng(0).normal(size=(100, 3)), np.ones((100, 3)))
        rec.log_floorplan("/plan", samples.nav_graph().floorplan)
        rec.log_metrics("/eval/metrics", Metrics({"psnr": 30.0}))
        rec.log_json("/gate", {"frame": 3, "passed": False, "reason": "reprojection 1.4 px"})
    s = summarize(path)
    assert s["complete"]
    schemas = {t: v["schema"] for t, v in s["topics"].items()}
    assert schemas["/views/0/image"] == "foxglove.CompressedImage"
    assert schemas["/views/0/depth"] == "foxglove.RawImage"
    assert schemas["/views/0/camera"] == "foxglove.CameraCalibration"
    assert schemas["/tf"] == "foxglove.FrameTransform"
    assert schemas["/track"] == "foxglove.PosesInFrame"
    assert schemas["/cloud"] == "foxglove.PointCloud"
    assert schemas["/plan"] == "foxglove.SceneUpdate"
    assert schemas["/gate"] == "doorway.Record" and schemas["/eval/metrics"] == "doorway.Record"
    assert s["metrics"]["/eval/metrics"]["values"] == {"psnr": 30.0}
    assert s["metadata"]["run"]["flow"] == "test"


def test_images_can_be_left_out_or_downscaled(tmp_path):
    small, none = str(tmp_path / "small.mcap"), str(tmp_path / "none.mcap")
    with Recorder(small, downscale=4) as rec:
        rec.log_depth("/d", np.ones((48, 64), np.float32))
    with Recorder(none, images=False) as rec:
        rec.log_frame("/v", samples.frame())
    from mcap.reader import make_reader

    with open(small, "rb") as f:
        (_, _, msg), = list(make_reader(f).iter_messages())
    assert len(msg.data) < 48 * 64 * 4 / 8  # 12x16 floats plus the header
    assert "/v/image" not in summarize(none)["topics"]


def test_a_killed_writer_leaves_a_readable_file(tmp_path):
    path = tmp_path / "killed.mcap"
    script = textwrap.dedent(f"""
        import time, numpy as np
        from engine.record import Recorder
        rec = Recorder({str(path)!r}, chunk_size=4096)
        for i in range(20):
            rec.log_json("/progress", {{"i": i}})
            rec.log_image("/img", np.full((48, 64, 3), i / 20, np.float32))
            rec.flush()
        print("ready", flush=True)
        time.sleep(60)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    s = summarize(str(path))
    assert not s["complete"] and "interrupted" in s["note"]
    assert s["topics"]["/progress"]["count"] == 20 and s["topics"]["/img"]["count"] == 20
