"""`doorway bench colmap`: its inputs, and one quick side-by-side run."""

import cv2
import numpy as np
import pytest

from engine.cli import main
from engine.errors import InputError
from flows.bench.colmap import run


def test_an_images_folder_without_intrinsics_is_refused(tmp_path):
    for i in range(3):
        cv2.imwrite(str(tmp_path / f"{i}.png"), np.zeros((8, 8, 3), np.uint8))
    with pytest.raises(InputError, match="K.txt"):
        run(["--images", str(tmp_path)])
    (tmp_path / "K.txt").write_text("1 0 0\n0 1 0\n")
    with pytest.raises(InputError, match="3x3"):
        run(["--images", str(tmp_path)])
    with pytest.raises(InputError, match="not a folder"):
        run(["--images", str(tmp_path / "missing")])


@pytest.mark.slow
def test_quick_colmap_bench_times_both_on_the_same_frames(capsys):
    assert main(["bench", "colmap", "--quick"]) == 0
    out = capsys.readouterr().out
    rows = {line.split("|")[1].strip(): line for line in out.splitlines() if line.startswith("| ")}
    assert "`colmap` plugin / plain pycolmap" in rows
    # both register every synthetic frame: the same reconstruction problem, solved the same way
    assert "10 registered" in rows["plain pycolmap (extract, match sequential, map)"]
    assert "10 registered" in rows["`colmap` pose plugin, same images and options"]
