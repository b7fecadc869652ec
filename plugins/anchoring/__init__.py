"""Anchoring-policy plugins (stage `anchoring_policy`): specs here (light imports only),
implementations in submodules."""

from dataclasses import dataclass

from engine.ranges import ranged
from engine.registry import PluginSpec


@dataclass
class BidirectionalConfig:
    """TranSpace's Progressive Anchoring passes: forward from the front keyframe and backward
    from the rear one to the middle, the closing iteration once they are near
    (plugins/anchoring/policies.py)."""

    meet_distance: float = ranged(0.6, "[0, inf)")
    """Metres between the two passes' last anchors that starts the closing iteration."""
    closing: bool = True
    """Close near passes (the middle frame against both anchors, then the two last segments);
    false: re-generate over the gap until the passes meet."""


@dataclass
class ForwardOnlyConfig:
    """One forward pass from the front keyframe over every frame, the rear keyframe's image
    included; no backward pass, no closing (the baselines flow's `forward_only` method)."""


SPECS = [
    PluginSpec("bidirectional", "anchoring_policy", BidirectionalConfig,
               "plugins.anchoring.policies.Bidirectional",
               "forward and backward passes to the middle, closing when they are near (TranSpace)"),
    PluginSpec("forward_only", "anchoring_policy", ForwardOnlyConfig,
               "plugins.anchoring.policies.ForwardOnly",
               "one forward pass over every frame, no closing (a baseline)"),
]
