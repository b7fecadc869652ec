"""COLMAP incremental SfM (pycolmap) as a sequence pose estimator (the seed's COLMAP baseline).

The frames go to a temporary image folder with one shared PINHOLE camera at the known
intrinsics; SIFT extraction, sequential or exhaustive matching and incremental mapping follow.
COLMAP's reconstruction lives in its own frame and scale, so it is aligned with a similarity
transform fixed by the two keyframes the flow knows: the rotation and position of frame 0 are
set to the front keyframe's pose, and the scale makes the distance between the first and last
camera centres equal the distance between the front and rear keyframes. The rear keyframe's
orientation is not used, so End-Gap at the far keyframe still measures drift (rotation, and the
position's direction). Frames COLMAP leaves out (or that land in a smaller model) are returned
unregistered; when frame 0 or the last frame is unregistered nothing can be aligned and every
frame is unregistered."""

from __future__ import annotations

import os
import tempfile

import cv2
import numpy as np

from engine.artifacts import Frame, FrameSequence, Localization, PoseTrack
from engine.errors import ConfigError, InputError
from engine.geometry import invert_pose
from engine.stages import SequencePoseEstimator
from plugins.pose import ColmapConfig


def cam_from_world_matrix(image) -> np.ndarray:
    """4x4 world-to-camera of a pycolmap Image (its quaternion is xyzw; matrix() avoids it)."""
    rigid = image.cam_from_world() if callable(image.cam_from_world) else image.cam_from_world
    m = np.asarray(rigid.matrix(), np.float64)
    return np.vstack([m[:3], [0.0, 0.0, 0.0, 1.0]])


def align_to_keyframes(poses: dict[int, np.ndarray], last: int, start: np.ndarray,
                       end: np.ndarray) -> dict[int, np.ndarray]:
    """Sim(3) mapping own-frame T_own_cam so frame 0 becomes `start` and the 0 -> last centre
    distance becomes the start -> end distance."""
    own0 = poses[0]
    d_own = np.linalg.norm(poses[last][:3, 3] - own0[:3, 3])
    d_gt = np.linalg.norm(end[:3, 3] - start[:3, 3])
    if d_own < 1e-9:
        raise InputError("colmap: first and last cameras coincide in the reconstruction; no scale")
    s = d_gt / d_own
    inv0 = invert_pose(own0)
    out = {}
    for i, T in poses.items():
        rel = inv0 @ T  # pose relative to frame 0, own units
        rel[:3, 3] *= s
        out[i] = start @ rel
    return out


class ColmapEstimator(SequencePoseEstimator):
    """See plugins.pose.ColmapConfig."""

    Config = ColmapConfig

    def estimate(self, sequence: FrameSequence, start: Frame, end: Frame) -> PoseTrack:
        import pycolmap

        c = self.config
        if c.matching not in ("sequential", "exhaustive"):
            raise ConfigError(f"colmap.matching={c.matching!r}: use sequential or exhaustive")
        frames = sequence.frames
        n = len(frames)
        if n < 2:
            raise InputError("colmap: needs at least two frames")
        K = np.asarray(start.camera.K, np.float64)
        h, w = frames[0].image.shape[:2]
        with tempfile.TemporaryDirectory(prefix="doorway_colmap_") as tmp:
            img_dir = os.path.join(tmp, "images")
            os.makedirs(img_dir)
            names = [f"{i:05d}.png" for i in range(n)]
            for name, f in zip(names, frames, strict=True):
                u8 = (np.clip(f.image, 0, 1) * 255 + 0.5).astype(np.uint8)
                cv2.imwrite(os.path.join(img_dir, name), cv2.cvtColor(u8, cv2.COLOR_RGB2BGR))
            db = os.path.join(tmp, "database.db")
            reader = pycolmap.ImageReaderOptions()
            reader.camera_model = "PINHOLE"
            reader.camera_params = ",".join(str(v) for v in (K[0, 0], K[1, 1], K[0, 2], K[1, 2]))
            extraction = pycolmap.FeatureExtractionOptions()
            extraction.num_threads = int(c.num_threads)
            extraction.sift.max_num_features = int(c.max_features)
            extraction.sift.peak_threshold = float(c.peak_threshold)
            pycolmap.extract_features(db, img_dir, image_names=names,
                                      camera_mode=pycolmap.CameraMode.SINGLE,
                                      reader_options=reader, extraction_options=extraction,
                                      device=pycolmap.Device.cpu)
            if c.matching == "sequential":
                pairing = pycolmap.SequentialPairingOptions()
                pairing.overlap = int(c.overlap)
                pycolmap.match_sequential(db, pairing_options=pairing, device=pycolmap.Device.cpu)
            else:
                pycolmap.match_exhaustive(db, device=pycolmap.Device.cpu)
            opts = pycolmap.IncrementalPipelineOptions()
            opts.num_threads = int(c.num_threads)
            opts.random_seed = int(c.seed)
            opts.min_model_size = 2
            opts.min_num_matches = int(c.min_num_matches)
            opts.mapper.init_min_num_inliers = int(c.init_min_num_inliers)
            opts.mapper.init_min_tri_angle = float(c.init_min_tri_angle)
            opts.mapper.abs_pose_min_num_inliers = int(c.abs_pose_min_num_inliers)
            opts.mapper.abs_pose_refine_focal_length = False
            opts.mapper.abs_pose_refine_extra_params = False
            # the intrinsics are known: keep them fixed
            opts.ba_refine_focal_length = False
            opts.ba_refine_principal_point = False
            opts.ba_refine_extra_params = False
            out_dir = os.path.join(tmp, "sparse")
            os.makedirs(out_dir)
            models = pycolmap.incremental_mapping(db, img_dir, out_dir, options=opts)
            own: dict[int, np.ndarray] = {}
            if models:  # the largest model; frames in other models count as unregistered
                rec = max(models.values(), key=lambda r: r.num_reg_images())
                index = {name: i for i, name in enumerate(names)}
                for image in rec.images.values():
                    has = image.has_pose if isinstance(image.has_pose, bool) else image.has_pose()
                    if has and image.name in index:
                        own[index[image.name]] = invert_pose(cam_from_world_matrix(image))
        registered = [False] * n
        poses = [np.full((4, 4), np.nan) for _ in range(n)]
        reason = ""
        if 0 not in own or (n - 1) not in own:
            reason = "first or last frame not registered: no keyframe alignment possible"
        else:
            aligned = align_to_keyframes(own, n - 1, np.asarray(start.pose, np.float64),
                                         np.asarray(end.pose, np.float64))
            for i, T in aligned.items():
                poses[i], registered[i] = T, True
        stats = [Localization(poses[i] if registered[i] else None, registered[i],
                              "registered" if registered[i] else (reason or "not registered by COLMAP"))
                 for i in range(n)]
        return PoseTrack(poses, registered, stats, method=f"colmap/{c.matching}", frame="world")


