"""nerfstudio / Blender `transforms.json` (the format ScanNet++ DSLR data ships in).

Conversions: `transform_matrix` is camera-to-world with OpenGL camera axes (x right, y up,
z back); Doorway uses OpenCV axes, so the camera's y and z columns are negated. The world frame
is the file's own (nerfstudio worlds are often z-up after its own orientation step, Blender's are
z-up; nothing is rotated) unless `undo_applied_transform` maps poses back through the inverse of
`applied_transform`. nerfstudio's pixel centres sit at +0.5 like COLMAP's, so cx, cy move by
-0.5 px. Intrinsics: fl_x/fl_y/cx/cy/w/h at the top level, overridable per frame; Blender's
`camera_angle_x` is accepted. Distortion (k1..k4, p1, p2) is applied only with `undistort`
(OpenCV's pinhole and fisheye models, K kept); otherwise frames with non-zero distortion are
counted in meta['distorted_frames']. Depth: `depth_file_path` integer PNGs times
`depth_scale` (mm by default) or .npy metres, taken as z-depth.
"""

from __future__ import annotations

import os

import numpy as np

from engine.artifacts import Frame, FrameSequence, PinholeCamera, SceneData
from engine.errors import InputError
from engine.stages import SceneSource
from plugins.loaders import NerfstudioConfig
from plugins.loaders.files import (
    check_settings,
    count,
    matrix,
    number,
    positive,
    read_depth,
    read_json,
    read_rgb,
    relative_path,
    rigid_pose,
)

OPENGL_TO_OPENCV = np.diag([1.0, -1.0, -1.0, 1.0])
DISTORTION_KEYS = ("k1", "k2", "k3", "k4", "p1", "p2")


def transforms_path(path: str, name: str) -> str:
    if os.path.isfile(path):
        return path
    if not path or not os.path.isdir(path):
        raise InputError(f"nerfstudio: folder '{path}' does not exist; set path=<folder with "
                         f"{name}>")
    return os.path.join(path, name)


def _intrinsics(entry: dict, top: dict, image_shape, where: str, tpath: str):
    """PinholeCamera from the frame's or the file's fields, each checked where it was found."""
    def get(key):
        if key in entry:
            return entry[key], f"{where} {key}"
        return top.get(key), f"nerfstudio: {tpath} {key}"

    def value(key, check, **kw):
        v, field = get(key)
        return None if v is None else check(v, field, **kw)

    h_img, w_img = image_shape
    w = value("w", count) or w_img
    h = value("h", count) or h_img
    if (h, w) != (h_img, w_img):
        raise InputError(f"{where}: image is {w_img}x{h_img} but the file says w={w}, h={h}")
    fx, fy = value("fl_x", positive), value("fl_y", positive)
    if fx is None and get("camera_angle_x")[0] is not None:  # Blender synthetic format
        angle = value("camera_angle_x", positive)
        if angle >= np.pi:
            raise InputError(f"{get('camera_angle_x')[1]} = {angle!r}: a pinhole field of view "
                             "is below pi radians")
        fx = 0.5 * w / np.tan(0.5 * angle)
    if fx is None:
        raise InputError(f"{where}: no focal length (fl_x or camera_angle_x)")
    fy = fx if fy is None else fy
    cx = value("cx", number)
    cy = value("cy", number)
    cx = w / 2.0 if cx is None else cx
    cy = h / 2.0 if cy is None else cy
    K = np.array([[fx, 0.0, cx - 0.5], [0.0, fy, cy - 0.5], [0.0, 0.0, 1.0]])
    distorted = any(abs(value(k, number) or 0.0) > 0 for k in DISTORTION_KEYS)
    return PinholeCamera(K, w, h), distorted


def _undistort_maps(model: str, camera: PinholeCamera, get, where: str):
    """cv2.remap maps that undistort an image of `camera` onto the same K, or None (the
    coefficients were checked finite by _intrinsics)."""
    import cv2

    def coeff(k):
        return float(get(k) or 0.0)

    K, size = camera.K, (camera.width, camera.height)
    if model == "OPENCV_FISHEYE":
        D = np.array([coeff("k1"), coeff("k2"), coeff("k3"), coeff("k4")])
        if not D.any():
            return None
        return cv2.fisheye.initUndistortRectifyMap(K, D, np.eye(3), K, size, cv2.CV_32FC1)
    if model in ("OPENCV", "PINHOLE", ""):
        D = np.array([coeff("k1"), coeff("k2"), coeff("p1"), coeff("p2"), coeff("k3")])
        if not D.any():
            return None
        return cv2.initUndistortRectifyMap(K, D, None, K, size, cv2.CV_32FC1)
    raise InputError(f"{where}: undistort supports camera_model OPENCV and OPENCV_FISHEYE, "
                     f"not {model}")


def _image_path(root: str, file_path, where: str) -> str:
    path = os.path.join(root, relative_path(file_path, f"{where} file_path"))
    if os.path.isfile(path):
        return path
    for ext in (".png", ".jpg", ".JPG", ".jpeg"):  # Blender files name frames without extension
        if os.path.isfile(path + ext):
            return path + ext
    raise InputError(f"{where}: missing file '{path}'")


def _remap(a: np.ndarray, maps, linear: bool) -> np.ndarray:
    """Resample through undistortion maps; pixels mapped from outside the image become 0."""
    import cv2

    interp = cv2.INTER_LINEAR if linear else cv2.INTER_NEAREST  # depth: never blend edges
    out = cv2.remap(a, maps[0], maps[1], interp, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return np.clip(out, 0, None).astype(np.float32)


class NerfstudioSource(SceneSource):
    """SceneData with the `frames` sequence (and `test_frames` as sequence 'test'); meta keeps
    the applied_transform, camera model and distortion count."""

    Config = NerfstudioConfig

    def load(self) -> SceneData:
        c = self.config
        check_settings(c, "nerfstudio")
        tpath = transforms_path(c.path, c.transforms)
        doc = read_json(tpath, "nerfstudio")
        if not isinstance(doc, dict) or not isinstance(doc.get("frames"), list):
            raise InputError(f"nerfstudio: '{tpath}' has no 'frames' list")
        root = os.path.dirname(os.path.abspath(tpath))
        applied = None
        if "applied_transform" in doc:
            A = matrix(doc["applied_transform"], (3, 4), f"nerfstudio: {tpath} applied_transform")
            applied = np.vstack([A, [0, 0, 0, 1]])
        to_world = np.linalg.inv(applied) if (c.undo_applied_transform and applied is not None) \
            else np.eye(4)
        if c.undo_applied_transform and applied is None:
            raise InputError(f"nerfstudio: undo_applied_transform=true but '{tpath}' has no "
                             "applied_transform")
        sequences, distorted = [], 0
        groups = [("frames", doc["frames"])]
        if c.include_test_frames and isinstance(doc.get("test_frames"), list):
            groups.append(("test", doc["test_frames"]))
        for label, entries in groups:
            if c.max_frames > 0:
                entries = entries[: c.max_frames]
            frames = []
            for i, e in enumerate(entries):
                where = f"nerfstudio: {tpath} {label}[{i}]"
                if not isinstance(e, dict) or "file_path" not in e or "transform_matrix" not in e:
                    raise InputError(f"{where}: needs 'file_path' and 'transform_matrix'")
                T_gl = rigid_pose(e["transform_matrix"], f"{where} transform_matrix")
                image = read_rgb(_image_path(root, e["file_path"], where), where, "file_path")
                camera, dist = _intrinsics(e, doc, image.shape[:2], where, tpath)
                maps = None
                if c.undistort and dist:
                    model = str(e.get("camera_model", doc.get("camera_model", "")))
                    maps = _undistort_maps(model, camera, lambda k, e=e: e.get(k, doc.get(k)), where)
                    image = _remap(image, maps, linear=True)
                distorted += dist and maps is None
                depth = None
                if e.get("depth_file_path"):
                    dpath = relative_path(e["depth_file_path"], f"{where} depth_file_path")
                    depth = read_depth(os.path.join(root, dpath), c.depth_scale, where,
                                       "depth_file_path")
                    if depth.shape != image.shape[:2]:
                        raise InputError(f"{where}: depth {depth.shape} and image "
                                         f"{image.shape[:2]} differ in size")
                    if maps is not None:
                        depth = _remap(depth, maps, linear=False)
                frames.append(Frame(image=image, camera=camera,
                                    pose=to_world @ T_gl @ OPENGL_TO_OPENCV, depth=depth,
                                    name=e["file_path"], timestamp=float(i)))
            sequences.append(FrameSequence(frames, name=label))
        name = c.name or os.path.basename(root)
        meta = {"format": "nerfstudio", "transforms": tpath,
                "camera_model": str(doc.get("camera_model", "")),
                "distorted_frames": int(distorted), "undistorted": bool(c.undistort),
                "world": "original (applied_transform undone)" if c.undo_applied_transform
                else "file"}
        if applied is not None:
            meta["applied_transform"] = applied.tolist()
        return SceneData(name=name, sequences=sequences, meta=meta)
