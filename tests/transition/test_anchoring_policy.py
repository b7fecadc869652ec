"""The anchoring policies' decisions (stage `anchoring_policy`): which frames each pass takes
and what follows a video's passes."""

from engine.artifacts import AnchoringProgress
from plugins.anchoring import BidirectionalConfig, ForwardOnlyConfig
from plugins.anchoring.policies import Bidirectional, ForwardOnly


def progress(remaining: int, gap_m: float) -> AnchoringProgress:
    return AnchoringProgress(1, 16, 3, 4 + remaining, remaining, gap_m)


def test_bidirectional_passes_meet_in_the_middle_and_close_when_near():
    p = Bidirectional(BidirectionalConfig())
    assert p.passes(16) == [(list(range(1, 8)), "forward"), (list(range(14, 7, -1)), "backward")]
    assert p.next_step(progress(0, 3.0)) == "done"
    assert p.next_step(progress(5, 0.6)) == "close"  # within meet_distance
    assert p.next_step(progress(5, 0.61)) == "densify"
    assert Bidirectional(BidirectionalConfig(meet_distance=1.0)).next_step(progress(5, 0.9)) == "close"
    assert Bidirectional(BidirectionalConfig(closing=False)).next_step(progress(5, 0.1)) == "densify"


def test_forward_only_takes_every_frame_and_never_closes():
    p = ForwardOnly(ForwardOnlyConfig())
    assert p.passes(16) == [(list(range(1, 16)), "forward")]  # the rear keyframe's image too
    assert p.next_step(progress(5, 0.0)) == "densify" and p.next_step(progress(0, 0.0)) == "done"
