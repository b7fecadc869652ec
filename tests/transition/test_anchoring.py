"""Progressive Anchoring on small synthetic videos; bad-input messages of the flow's steps."""

import numpy as np
import pytest

from engine.artifacts import Frame, FrameSequence
from engine.errors import InputError
from engine.stages import Inpainter, VideoGenerator
from flows.transition.anchoring import anchor_region, pair_keyframes
from flows.transition.composition import compose_scene
from flows.transition.keyframes import plan_side_views, render_view
from flows.transition.selection import select_keyframe

SELECTION = {"candidates": 2, "max_mae": 0.25, "choose": {}, "levels": 5, "seed": 0}
ANCHORING = {"frames": 12, "iterative": True, "blending": True, "max_iterations": 3,
             "heldout_every": 4, "levels": 5, "seed": 0}


@pytest.fixture(scope="module")
def region_task(composite, renderer, make_plugin, keyframes_params):
    """The LEFT region's blended front and rear keyframes."""
    views = [v for v in plan_side_views(composite, renderer, keyframes_params) if v.region == "LEFT"]
    inp, dep = make_plugin("inpainter", "blueprint"), make_plugin("depth", "oracle")
    sel = [select_keyframe(render_view(v, composite, renderer), composite, inp, dep, SELECTION)
           for v in views]
    return pair_keyframes(sel, views, composite, keyframes_params)[0]


def test_anchoring_meets_in_the_middle_on_a_consistent_video(region_task, composite, renderer, make_plugin):
    video = make_plugin("video", "blueprint", jitter_m=0.0, jitter_deg=0.0, drift_m=0.0, drift_deg=0.0,
                        lighting_shift=0.0, blob_rate=0.0, broken_rate=0.0)
    res = anchor_region(region_task, composite, video, make_plugin("localizer", "sift_pnp"),
                        make_plugin("depth", "oracle"), renderer, make_plugin("anchoring_policy", "bidirectional"),
                        ANCHORING)
    assert res.met and res.unlocalized == 0
    directions = {lf.direction for lf in res.localized}
    assert {"forward", "backward"} <= directions  # both passes contributed
    assert len(res.localized) >= 10  # every inner frame (closing may add segment frames)
    errs = [np.degrees(np.arccos(np.clip((np.trace(lf.anchor.pose[:3, :3].T @ lf.gt_pose[:3, :3]) - 1) / 2, -1, 1)))
            for lf in res.localized]
    assert np.median(errs) < 0.5
    assert len(res.decisions) == res.attempted and all("reason" in d for d in res.decisions)
    assert [h.index for h in res.heldout] == [2, 6, 10]


def test_concurrent_passes_record_what_sequential_passes_record(region_task, composite, renderer,
                                                                make_plugin):
    """The forward and backward passes run on two threads; the loop's record (decisions, anchors,
    poses, their order) is the one the sequential loop writes."""
    from flows.transition.anchoring import _Loop

    video, depth = make_plugin("video", "blueprint"), make_plugin("depth", "oracle")
    frames, gt = _Loop(region_task, composite, video, None, depth, renderer, None, ANCHORING, None).generate(
        region_task.front.blended, region_task.rear.blended, 8)
    records = []
    for concurrent in (False, True):
        loop = _Loop(region_task, composite, video, make_plugin("localizer", "sift_pnp"), depth, renderer,
                     make_plugin("anchoring_policy", "bidirectional"),
                     {**ANCHORING, "concurrent_passes": concurrent}, None)
        ends = loop.policy_passes(frames, gt, region_task.front.blended, region_task.rear.blended, 0)
        records.append((ends[2:], loop.decisions, [(lf.index, lf.direction, lf.anchor.pose) for lf in loop.localized]))
    (ends_s, dec_s, loc_s), (ends_c, dec_c, loc_c) = records
    assert ends_s == ends_c and dec_s == dec_c and len(dec_s) >= 2
    assert {d["direction"] for d in dec_s} == {"forward", "backward"}
    assert [x[:2] for x in loc_s] == [x[:2] for x in loc_c]
    for (_, _, a), (_, _, b) in zip(loc_s, loc_c, strict=True):
        np.testing.assert_array_equal(a, b)


def test_the_loop_extracts_one_image_per_generated_frame(region_task, composite, renderer, make_plugin):
    """Each localized frame's blended anchor carries the frame's SIFT features (sift_pnp
    carry_features): the loop extracts the two keyframes and each attempted frame once; with
    carrying off, every anchor is extracted again."""
    from flows.transition.anchoring import _Loop

    video, depth = make_plugin("video", "blueprint"), make_plugin("depth", "oracle")
    frames, gt = _Loop(region_task, composite, video, None, depth, renderer, None, ANCHORING, None).generate(
        region_task.front.blended, region_task.rear.blended, 10)
    counts = {}
    for carry in (True, False):
        loc = make_plugin("localizer", "sift_pnp", carry_features=carry)
        loop = _Loop(region_task, composite, video, loc, depth, renderer,
                     make_plugin("anchoring_policy", "bidirectional"), ANCHORING, None)
        loop.policy_passes(frames, gt, region_task.front.blended, region_task.rear.blended, 0)
        assert len(loop.localized) >= 4
        keyframes = {region_task.front.blended.name, region_task.rear.blended.name}
        used = len({d["anchor"] for d in loop.decisions} - keyframes)  # blended anchors localized against
        counts[carry] = (loc.cache.misses, loop.attempted, len(loop.localized), len(loc.carried), used)
    misses, attempted, accepted, carried, used = counts[True]
    assert misses == attempted + 2 and carried == accepted and used >= 3
    misses, attempted, accepted, carried, used = counts[False]
    assert misses == attempted + 2 + used and carried == 0


class NoiseVideo(VideoGenerator):
    """A 'video' of pure noise between the keyframes: nothing can localize."""

    def generate(self, request):
        rng = np.random.default_rng(0)
        frames = [request.start] + [
            Frame(rng.random(request.start.image.shape).astype(np.float32), request.start.camera,
                  np.eye(4), depth=np.ones(request.start.image.shape[:2], np.float32))
            for _ in range(request.frames - 2)] + [request.end]
        return FrameSequence(frames, poses_known=False)


def test_a_video_that_never_localizes_ends_with_a_clear_error(region_task, composite, renderer, make_plugin):
    with pytest.raises(InputError, match="no generated frame of region LEFT localized"):
        anchor_region(region_task, composite, NoiseVideo(), make_plugin("localizer", "sift_pnp"),
                      make_plugin("depth", "oracle"), renderer, make_plugin("anchoring_policy", "bidirectional"),
                      {**ANCHORING, "max_iterations": 2})


class EmptyInpainter(Inpainter):
    def inpaint(self, request):
        return []


def test_an_empty_candidate_set_is_named(composite, renderer, make_plugin, keyframes_params):
    view = plan_side_views(composite, renderer, keyframes_params)[0]
    frame = render_view(view, composite, renderer)
    with pytest.raises(InputError, match="empty candidate set for keyframe LEFT/front"):
        select_keyframe(frame, composite, EmptyInpainter(), make_plugin("depth", "oracle"), SELECTION)


def test_all_candidates_rejected_is_named(composite, renderer, make_plugin, keyframes_params):
    view = plan_side_views(composite, renderer, keyframes_params)[0]
    frame = render_view(view, composite, renderer)
    with pytest.raises(InputError, match="every inpainting candidate .* was rejected"):
        select_keyframe(frame, composite, make_plugin("inpainter", "blueprint", implausible_every=1),
                        make_plugin("depth", "oracle"), SELECTION)


def test_a_box_cutting_into_an_anchor_is_named(rooms, structure_params):
    with pytest.raises(InputError, match="intersects the kept geometry of anchor"):
        compose_scene(rooms[0], rooms[1], {"structure": dict(structure_params), "layout": {"offset_a": 0.4}})


def test_a_box_outside_both_scenes_is_named(rooms, structure_params):
    with pytest.raises(InputError, match="outside both anchor scenes"):
        compose_scene(rooms[0], rooms[1], {"structure": dict(structure_params),
                                           "layout": {"offset": [0.0, 0.0, 30.0]}})


def test_composition_labels_and_subregions(composite):
    mesh = composite.scene.mesh
    assert set(np.unique(mesh.face_space)) == {1, 2, 3}
    assert [r.name for r in composite.regions] == ["BASE", "LEFT", "RIGHT"]
    a = mesh.vertices[np.unique(mesh.faces[mesh.face_space == 1])]
    b = mesh.vertices[np.unique(mesh.faces[mesh.face_space == 2])]
    assert a[:, 0].max() <= -composite.depth / 2 + 1e-6 and b[:, 0].min() >= composite.depth / 2 - 1e-6
    left, right = composite.region("LEFT"), composite.region("RIGHT")
    assert left.lo[1] == pytest.approx(composite.opening[1]) and right.hi[1] == pytest.approx(composite.opening[0])


@pytest.mark.parametrize("kind,extra,boxes", [("pony_wall", {"wall_height": 1.0}, 1),
                                               ("internal_window", {"sill_height": 0.9, "head_height": 2.0}, 2)])
def test_structure_presets_have_editable_dimensions(rooms, kind, extra, boxes, structure_params):
    st = {**structure_params, "kind": kind, **extra}
    comp = compose_scene(rooms[0], rooms[1], {"structure": st, "layout": {}})
    left = comp.region("LEFT")
    assert len(left.boxes) == boxes
    if kind == "pony_wall":
        assert left.hi[2] == pytest.approx(1.0)
    else:
        assert left.boxes[0][1][2] == pytest.approx(0.9) and left.boxes[1][0][2] == pytest.approx(2.0)


