import os
import sys

import pytest

PANOFLOOR_TESTS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "panofloor")
if PANOFLOOR_TESTS not in sys.path:
    sys.path.insert(0, PANOFLOOR_TESTS)  # the `synthhome` closed-form test homes

torch = pytest.importorskip("torch")


@pytest.fixture
def tiny_weights(tmp_path):
    """A randomly initialised ldm weights file (the format `doorway train density` writes)."""
    from plugins.density import ldm, ldm_nets

    torch.manual_seed(0)
    path = str(tmp_path / "tiny_ldm.pt")
    ldm.save_weights(path, ldm_nets.GatedAutoencoder(width=8), ldm_nets.LatentUNet(width=8),
                     ldm_nets.NoiseSchedule(50), (1.0, 1.0), {"command": "test"})
    return path
