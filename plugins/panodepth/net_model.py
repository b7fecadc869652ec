"""The `net` depth network: the gravity-aware U-Net of engine/gravity_net.py (k x 1 then 1 x k
convolutions, circular in longitude, the latitude as an input channel, column and row context at
the bottleneck) with its range head, at the architecture `DEFAULT_ARCH` (a weights file carries
its own). Imported only once torch is known to exist."""

from __future__ import annotations

from engine.gravity_net import GravityUNet

DEFAULT_ARCH = {"channels": [16, 24, 32, 48], "kernels": [3, 3, 5, 5], "init_range": 2.5}


def new_network(arch: dict | None = None) -> GravityUNet:
    """The depth network at `DEFAULT_ARCH` with `arch` over it, freshly initialised."""
    return GravityUNet(**{**DEFAULT_ARCH, **(arch or {})})
