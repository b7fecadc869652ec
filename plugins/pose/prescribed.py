"""The prompt's camera path taken as the poses (the `prescribed` baseline): what a
camera-conditioned video model's user assumes. The flow hands the requested trajectory in the
frames' `pose` fields of a sequence with `poses_known=False` (a prior, not a measurement); this
estimator returns it unchanged, every frame registered."""

from __future__ import annotations

import numpy as np

from engine.artifacts import Frame, FrameSequence, Localization, PoseTrack
from engine.errors import InputError
from engine.stages import SequencePoseEstimator
from plugins.pose import PrescribedConfig


class PrescribedPoses(SequencePoseEstimator):
    """See plugins.pose.PrescribedConfig."""

    Config = PrescribedConfig

    def estimate(self, sequence: FrameSequence, start: Frame, end: Frame) -> PoseTrack:
        poses = [np.asarray(f.pose, np.float64).copy() for f in sequence.frames]
        bad = [i for i, p in enumerate(poses) if p.shape != (4, 4) or not np.isfinite(p).all()]
        if bad:
            raise InputError(f"prescribed: frames {bad[:5]} carry no requested pose; the flow must "
                             "put the prompt's trajectory in the sequence's frame poses")
        stats = [Localization(p, True, "prescribed") for p in poses]
        return PoseTrack(poses, [True] * len(poses), stats, method="prescribed", frame="world")
