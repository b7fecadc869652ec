"""Blueprint video generator: the composite scene, its transition dressed in the keyframes'
colours, rendered along a hidden trajectory through a video-diffusion inconsistency model."""

from __future__ import annotations

import functools
import zlib

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from engine import scene_ops
from engine.artifacts import SEM, SPACE_T, Frame, FrameSequence, Material, Scene, VideoRequest
from engine.errors import InputError
from engine.registry import registry
from engine.geometry import (backproject_depth, compose, interpolate_poses, invert_pose, make_pose,
                             project, transform_points)
from engine.stages import VideoGenerator
from plugins.video import BlueprintVideoConfig

PLACEHOLDER = "placeholder"


def smooth_noise(rng: np.random.Generator, n: int, dims: int, knots: int = 4) -> np.ndarray:
    """n x dims smooth random curves (unit std at the knots), zero at both ends."""
    t = np.linspace(0, 1, n)
    k = np.linspace(0, 1, knots + 2)
    vals = rng.standard_normal((knots + 2, dims))
    vals[0] = vals[-1] = 0.0
    return np.stack([np.interp(t, k, vals[:, d]) for d in range(dims)], axis=1)


def keyframe_colour(frame: Frame) -> np.ndarray:
    """Mean colour of a keyframe's transition pixels (the video 'conditions' on it)."""
    m = frame.space == SPACE_T if frame.space is not None else None
    if m is None or not m.any():
        return np.asarray(frame.image.reshape(-1, 3).mean(0), np.float64)
    return np.asarray(frame.image[m].mean(0), np.float64)


def dressed_transition(context: Scene, colour: np.ndarray, rng: np.random.Generator) -> Scene:
    """The placeholder boxes alone as a structure with a material of the keyframes' colour."""
    mesh = context.mesh
    mat = scene_ops.face_labels(mesh, "face_material")
    parts = []
    wall = Material("plaster", np.clip(colour, 0.05, 0.95).tolist(), np.clip(colour * 0.8, 0.05, 0.95).tolist(),
                    1.0, int(rng.integers(1 << 30)), {"period": 1.0, "texel": 0.01})
    for i, m in enumerate(context.materials):
        if PLACEHOLDER not in m.params:
            continue
        faces = mesh.faces[mat == i]
        if not len(faces):
            continue
        v = np.asarray(mesh.vertices)[np.unique(faces.reshape(-1))]
        parts.append((scene_ops.box_scene(v.min(0), v.max(0), SEM["wall"], SPACE_T, wall), SPACE_T))
    if not parts:
        return None
    scene = scene_ops.compose(parts, name="video-transition")
    scene.lighting = context.lighting
    return scene


def sample_keyframe(frame: Frame, points: np.ndarray, tol: float = 0.05):
    """Colours of world points seen by a keyframe, and whether it sees them (depth test)."""
    cam = transform_points(invert_pose(frame.pose), points)
    uv, z = project(frame.camera.K, cam)
    h, w = frame.depth.shape
    ok = np.isfinite(uv).all(1) & (z > 0)
    ui = np.clip(np.rint(np.nan_to_num(uv[:, 0])).astype(int), 0, w - 1)
    vi = np.clip(np.rint(np.nan_to_num(uv[:, 1])).astype(int), 0, h - 1)
    ok &= (uv[:, 0] >= 0) & (uv[:, 0] <= w - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= h - 1)
    d = frame.depth[vi, ui]
    ok &= (d > 0) & (np.abs(d - z) < tol * np.maximum(z, 1.0))
    colour = np.zeros((len(points), 3), np.float32)
    if ok.any():
        colour[ok] = cv2.remap(frame.image.astype(np.float32), uv[ok, 0:1].astype(np.float32),
                               uv[ok, 1:2].astype(np.float32), cv2.INTER_LINEAR).reshape(-1, 3)
    return colour, ok


def carried_colour(world: Frame, pixels: np.ndarray, delta: np.ndarray, a: Frame, b: Frame,
                   t: float, fallback: np.ndarray) -> np.ndarray:
    """Colours of the `pixels` of a rendered view taken from keyframes a and b (weights 1-t, t)."""
    depth = np.where(pixels, world.depth, 0).astype(np.float32)
    pts, _ = backproject_depth(world.camera.K, depth, world.pose)
    pts = transform_points(delta, pts)
    ca, oa = sample_keyframe(a, pts)
    cb, ob = sample_keyframe(b, pts)
    wa = np.where(oa, 1.0 - t, 0.0)[:, None]
    wb = np.where(ob, t, 0.0)[:, None]
    norm = wa + wb
    out = fallback[pixels].astype(np.float32).copy()
    seen = norm[:, 0] > 0
    out[seen] = ((ca * wa + cb * wb)[seen] / norm[seen]).astype(np.float32)
    return out


class BlueprintVideo(VideoGenerator):
    """See plugins.video.BlueprintVideoConfig."""

    Config = BlueprintVideoConfig

    @functools.cached_property
    def renderer(self):
        """The renderer plugin named in the config, built on first use."""
        return registry().build("renderer", self.config.renderer)

    def generate(self, request: VideoRequest) -> FrameSequence:
        c = self.config
        if request.context is None or request.context.mesh is None:
            raise InputError("video/blueprint needs the composite scene as request.context")
        a, b = request.start, request.end
        n = max(2, int(request.frames))
        nominal = list(request.trajectory) if len(request.trajectory) == n else \
            interpolate_poses(a.pose, b.pose, np.linspace(0, 1, n))
        rng = np.random.default_rng([int(request.seed), int(c.seed),
                                     zlib.crc32(request.prompt.encode()), n])
        colour = 0.5 * (keyframe_colour(a) + keyframe_colour(b))
        structure = dressed_transition(request.context, colour, rng)
        pos_noise = smooth_noise(rng, n, 3) * c.jitter_m
        rot_noise = smooth_noise(rng, n, 3) * np.radians(c.jitter_deg)
        gains = 1.0 + smooth_noise(rng, n, 3, knots=3) * c.lighting_shift
        drift_dir = rng.standard_normal(3)
        drift_dir /= np.linalg.norm(drift_dir)
        drift_axis = rng.standard_normal(3)
        drift_axis /= np.linalg.norm(drift_axis)
        frames = []
        renderer = self.renderer
        for i in range(n):
            t = i / (n - 1)
            if i in (0, n - 1):
                src = a if i == 0 else b
                frames.append(Frame(src.image.copy(), src.camera, src.pose.copy(),
                                    depth=None if src.depth is None else src.depth.copy(),
                                    name=f"blueprint{i}", timestamp=t))
                continue
            pose = compose(nominal[i], make_pose(Rotation.from_rotvec(rot_noise[i]).as_matrix(), np.zeros(3)))
            pose[:3, 3] += pos_noise[i]
            world = renderer.render(request.context, a.camera, pose)
            image, depth = world.image.copy(), world.depth.copy()
            placeholder = (world.space == SPACE_T) & (world.semantic == SEM["transition"])
            if placeholder.any():
                # the generated region: the keyframes' content carried on the blueprint surfaces
                # (the video 'conditions' on both ends), seen through a drift that grows away
                # from the keyframes; what neither keyframe saw gets the dressed structure
                env = 2.0 * min(t, 1.0 - t)
                delta = make_pose(Rotation.from_rotvec(drift_axis * np.radians(c.drift_deg) * env).as_matrix(),
                                  drift_dir * c.drift_m * env)
                fill = renderer.render(structure, a.camera, pose).image if structure is not None \
                    else np.full_like(image, 0.5)
                image[placeholder] = carried_colour(world, placeholder, delta, a, b, t, fill)
            image = image * gains[i][None, None, :]
            image = self._blobs(image, world.space, rng)
            if rng.random() < c.broken_rate:
                image = self._broken(image, rng)
            frames.append(Frame(np.clip(image, 0, 1).astype(np.float32), a.camera, pose,
                                depth=depth.astype(np.float32), name=f"blueprint{i}", timestamp=t))
        return FrameSequence(frames, fps=10.0, poses_known=False, name="blueprint")

    def _blobs(self, image: np.ndarray, space: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        c = self.config
        h, w = space.shape
        count = rng.poisson(c.blob_rate)
        if not count:
            return image
        image = image.astype(np.float32).copy()
        for _ in range(count):
            # half the blobs land in T, half anywhere the scene is (anchor regions included)
            where = np.argwhere(space == SPACE_T) if rng.random() < 0.5 else np.argwhere(space > 0)
            if not len(where):
                continue
            y, x = where[int(rng.integers(len(where)))]
            r = max(2.0, rng.uniform(0.5, 1.5) * c.blob_radius_px * w / 320.0)
            layer = np.zeros((h, w), np.float32)
            cv2.ellipse(layer, (int(x), int(y)), (int(r), int(r * rng.uniform(0.5, 1.0))),
                        float(rng.uniform(0, 180)), 0, 360, 1.0, -1)
            layer = cv2.GaussianBlur(layer, (0, 0), r / 3)[..., None]
            colour = rng.uniform(0, 1, 3).astype(np.float32)
            image = image * (1 - layer) + colour * layer
        return image

    @staticmethod
    def _broken(image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """A 'melted' frame: a strong random warp, smear and colour shift."""
        h, w = image.shape[:2]
        gy, gx = np.mgrid[0:h, 0:w].astype(np.float32)
        amp = rng.uniform(6, 14)
        fx, fy = rng.uniform(0.01, 0.04, 2)
        map_x = gx + amp * np.sin(gy * fy * 2 * np.pi + rng.uniform(0, 6))
        map_y = gy + amp * np.cos(gx * fx * 2 * np.pi + rng.uniform(0, 6))
        out = cv2.remap(image.astype(np.float32), map_x.astype(np.float32), map_y.astype(np.float32),
                        cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        out = cv2.GaussianBlur(out, (0, 0), rng.uniform(1.5, 3.0))
        return out * rng.uniform(0.7, 1.3, 3).astype(np.float32)
