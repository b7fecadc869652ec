"""`spike_turn_deg`: outline spikes (slivers of spill beyond a broken wall ridge) are dropped."""

import numpy as np

from plugins.floorplan.classical import drop_spikes


def test_a_spike_is_dropped_and_a_rooms_corners_are_kept():
    square = np.array([[0.0, 0.0], [40.0, 0.0], [40.0, 40.0], [0.0, 40.0]])
    # a one-pixel-wide sliver out of the top edge: the outline turns back by ~177 deg at its tip
    spiked = np.array([[0.0, 0.0], [40.0, 0.0], [40.0, 40.0], [21.0, 40.0], [20.0, 60.0],
                       [19.0, 40.0], [0.0, 40.0]])
    out = drop_spikes(spiked, np.radians(150), 4)
    assert len(out) == 6 and not any(np.allclose(p, [20.0, 60.0]) for p in out)
    assert np.array_equal(drop_spikes(square, np.radians(150), 4), square)  # 90-deg turns stay
    # never below the evaluator's 4 corners
    kite = np.array([[0.0, 0.0], [10.0, 1.0], [0.0, 2.0], [-10.0, 1.0]])
    assert len(drop_spikes(kite, np.radians(150), 4)) == 4
