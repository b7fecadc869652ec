"""Keyframe candidate selection on a BASE view that sees nothing but floor outside M."""

import numpy as np

from flows.transition.composition import compose_scene
from flows.transition.keyframes import plan_base_view, render_view
from flows.transition.selection import select_keyframe

SELECTION = {"candidates": 3, "max_mae": 0.25, "choose": {}, "levels": 5, "seed": 0}


def test_base_keyframe_of_empty_rooms_accepts_the_plausible_candidates(make_plugin, renderer,
                                                                        structure_params,
                                                                        keyframes_params):
    """Regression (suite pair 0): without furniture near the passage the downward BASE view sees
    one constant floor depth outside M; every candidate used to be rejected (MAE 0.28 m)."""
    empty = {"clutter": 0, "posters": 0, "sequences": {"count": 0}, "panoramas": {"per_room": 0}}
    a = make_plugin("scene_source", "synthetic", seed=1, style="apartment", **empty).load()
    b = make_plugin("scene_source", "synthetic", seed=2, style="office", **empty).load()
    comp = compose_scene(a, b, {"structure": dict(structure_params), "layout": {}})
    view = render_view(plan_base_view(comp, keyframes_params), comp, renderer)
    outside = ~view.mask & (view.depth > 0)
    assert np.ptp(view.depth[outside]) < 0.01  # the degenerate case itself
    sel = select_keyframe(view, comp, make_plugin("inpainter", "blueprint"), make_plugin("depth", "oracle"),
                          SELECTION)
    # every 3rd candidate leaves the blueprint (the floor rises): only it is rejected
    assert [s.name.endswith("-implausible") for s in sel.scores] == [False, False, True]
    assert [s.accepted for s in sel.scores] == [True, True, False]
    assert max(s.mae for s in sel.scores[:2]) < 0.05 and sel.scores[2].mae > 0.25
    assert sel.chosen in (0, 1)
