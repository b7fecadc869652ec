import os
import shutil
import sys
from pathlib import Path

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)  # the viewer_fixture_tour and viewer_browser test helpers

ARTIFACTS = Path(__file__).parent / "artifacts"  # screenshots for people to look at (not in git)


@pytest.fixture(scope="module")
def fixture_tour(tmp_path_factory):
    from viewer_fixture_tour import write_fixture_tour

    return write_fixture_tour(tmp_path_factory.mktemp("run"))


@pytest.fixture(scope="module")
def keep_artifact(tmp_path_factory):
    """Save bytes under the pytest tmp dir and copy them to tests/viewer/artifacts/."""
    shots = tmp_path_factory.mktemp("screenshots")

    def keep(name: str, data: bytes) -> Path:
        path = shots / name
        path.write_bytes(data)
        ARTIFACTS.mkdir(exist_ok=True)
        shutil.copyfile(path, ARTIFACTS / name)
        return path

    return keep
