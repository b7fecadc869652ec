"""Keyframe inpainting and depth-based candidate selection (TranSpace section 4.2).

Each rendered view V = (I, D, M) is inpainted into several candidates; a depth plugin estimates
the depth of each; eq. 4 aligns it to D over not-M; candidates whose MAE inside M exceeds the
threshold are rejected; the best remaining one (or the configured index) is volumetrically
blended into the keyframe that the rest of the flow uses."""

from __future__ import annotations

from dataclasses import field

from engine.artifacts import Frame, InpaintRequest, artifact
from engine.errors import ConfigError, InputError
from engine.settings import as_settings
from engine.stages import DepthEstimator, Inpainter
from flows.transition.alignment import align_depth, masked_mae
from flows.transition.blending import volumetric_blend
from flows.transition.composition import Composite
from flows.transition.settings import SelectionSettings


@artifact
class CandidateScore:
    index: int
    name: str
    mae: float
    scale: float
    shift: float
    accepted: bool
    reason: str = ""


@artifact
class SelectedKeyframe:
    """The chosen candidate of one keyframe view, blended, with every candidate's score."""

    region: str
    role: str
    view: Frame  # rendered (I, D, M)
    candidate: Frame  # the chosen inpainted image (raw)
    blended: Frame  # volumetric blend: the keyframe anchor
    chosen: int
    scores: list[CandidateScore] = field(default_factory=list)
    candidates: list[Frame] = field(default_factory=list)


def score_candidates(view: Frame, candidates: list[Frame], depth, max_mae: float):
    """(scores, estimated depths): eq. 4 alignment over not-M and MAE inside M per candidate."""
    M = view.mask
    scores, estimates = [], []
    for k, cand in enumerate(candidates):
        est = depth.estimate(cand)
        try:
            al = align_depth(est, view.depth, M | (view.depth <= 0))
        except InputError as err:
            scores.append(CandidateScore(k, cand.name, float("inf"), 1.0, 0.0, False, str(err)))
            estimates.append(est)
            continue
        mae = masked_mae(al.apply(est), view.depth, M)
        ok = mae <= max_mae
        scores.append(CandidateScore(k, cand.name, mae, al.scale, al.shift, ok,
                                     "ok" if ok else f"MAE {mae:.3f} m > {max_mae} m"))
        estimates.append(est)
    return scores, estimates


def choose(scores: list[CandidateScore], key: str, pick) -> int:
    """Best accepted candidate, or the configured index (the seed lets the user choose)."""
    accepted = [s for s in scores if s.accepted]
    if pick is not None:
        k = int(pick)
        if not 0 <= k < len(scores):
            raise ConfigError(f"transition.selection.choose[{key}]={k} but there are only "
                              f"{len(scores)} candidates")
        if not scores[k].accepted:
            raise InputError(f"transition.selection.choose[{key}]={k} picks a rejected candidate "
                             f"({scores[k].reason}); choose one of {[s.index for s in accepted]}")
        return k
    if not accepted:
        detail = ", ".join(f"#{s.index} {s.mae:.2f} m" for s in scores)
        raise InputError(f"every inpainting candidate for keyframe {key} was rejected by depth "
                         f"alignment (MAE inside the mask: {detail}; threshold selection.max_mae); "
                         "raise it (selection.max_mae=0.35) or ask for more candidates "
                         "(selection.candidates=6)")
    return min(accepted, key=lambda s: s.mae).index


def select_keyframe(view: Frame, composite: Composite, inpainter: Inpainter,
                    depth: DepthEstimator, params) -> SelectedKeyframe:
    """Step: inpaint one keyframe view, score the candidates, pick and blend one (`params`: the
    `selection` section)."""
    settings = as_settings(params, SelectionSettings)
    region, _, role = view.name.partition("/")
    if view.mask is None or not view.mask.any():
        raise InputError(f"keyframe {view.name} sees no transition pixels; move the keyframe camera "
                         "(transition.keyframes.*) so it looks at the structure")
    request = InpaintRequest(view=view, prompt=composite.prompt, candidates=settings.candidates,
                             seed=settings.seed, context=composite.scene, region=view.name)
    candidates = inpainter.inpaint(request)
    if not candidates:
        raise InputError(f"the inpainter returned an empty candidate set for keyframe {view.name}; "
                         "check transition.selection.candidates (>= 1) and the inpainter")
    scores, estimates = score_candidates(view, candidates, depth, settings.max_mae)
    pick = settings.choose.get(view.name.replace("/", "_"))
    k = choose(scores, view.name, pick)
    blended = volumetric_blend(candidates[k].image, estimates[k], view, composite.boxes,
                               levels=settings.levels, transition=view.mask)
    blended.name = view.name
    return SelectedKeyframe(region, role, view, candidates[k], blended, k, scores,
                            candidates if settings.keep_candidates else [])


def record_selection(recorder, topic: str, out) -> None:
    items = out if isinstance(out, list) else [out]
    for sel in items:
        t = f"{topic}/{sel.region}_{sel.role}"
        recorder.log_json(f"{t}/scores", {"chosen": sel.chosen, "candidates": [
            {"index": s.index, "name": s.name, "mae_m": s.mae, "scale": s.scale, "shift": s.shift,
             "accepted": s.accepted, "reason": s.reason} for s in sel.scores]})
        recorder.log_frame(f"{t}/view", sel.view)
        for cand in sel.candidates:
            recorder.log_image(f"{t}/candidates", cand.image)
        recorder.log_frame(f"{t}/blended", sel.blended)


