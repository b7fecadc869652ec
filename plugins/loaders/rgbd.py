"""Plain RGB-D folders in the layouts real RGB-D datasets ship (formats: docs/loaders.md).

layout `tum` (TUM RGB-D): rgb.txt / depth.txt ("timestamp filename" lines), groundtruth.txt
  ("timestamp tx ty tz qx qy qz qw", the colour camera's optical frame in the world). Colour and
  depth are associated by nearest timestamp (`max_dt`); the pose is interpolated at the colour
  timestamp (translation linear, rotation slerp); frames without a pose within `max_dt` are left
  out. Depth PNG units: 1/5000 m. Intrinsics: `intrinsics`, else the freiburg1/2/3 calibration
  named by the folder (rgbd_dataset_freiburgN_*), else an error.
layout `redwood` (Redwood / Open3D reconstruction system): color/ (or rgb/, image/) and depth/
  sorted by name, a trajectory .log ("i j n" then a 4x4 camera-to-world per frame), intrinsics
  from camera_intrinsic.json (Open3D's PinholeCameraIntrinsic, column-major matrix) or
  `intrinsics`. Depth PNG units: mm.
layout `scannet` (ScanNet SensReader export): color/N.jpg, depth/N.png, pose/N.txt (4x4
  camera-to-world), intrinsic/intrinsic_depth.txt (4x4). Colour is resized to the depth size
  (ScanNet's colour is 1296x968, its depth 640x480) and uses the depth intrinsics; poses with
  inf/NaN (tracking lost) are left out. Depth PNG units: mm.
`auto` picks the layout from the files present. Poses use OpenCV camera axes in all three
datasets (Doorway's), so only the world frame is arbitrary: the capture stage aligns it.
"""

from __future__ import annotations

import glob
import os
import re

import numpy as np

from engine.artifacts import Frame, FrameSequence, PinholeCamera, SceneData
from engine.errors import InputError
from engine.geometry import intrinsics as make_K
from engine.stages import SceneSource
from plugins.loaders import RgbdConfig
from plugins.loaders.files import read_depth, read_json, read_rgb, require_dir, require_file

LAYOUTS = ("tum", "redwood", "scannet")
DEPTH_SCALE = {"tum": 1.0 / 5000.0, "redwood": 0.001, "scannet": 0.001}
# TUM RGB-D colour calibrations (vision.in.tum.de, "file formats": ROS default for freiburg3)
TUM_INTRINSICS = {"1": (517.3, 516.5, 318.6, 255.3), "2": (520.9, 521.0, 325.1, 249.7),
                  "3": (535.4, 539.2, 320.1, 247.6)}
COLOR_DIRS = ("color", "rgb", "image")


def detect_layout(root: str) -> str:
    if os.path.isfile(os.path.join(root, "rgb.txt")) and \
            os.path.isfile(os.path.join(root, "depth.txt")):
        return "tum"
    if os.path.isdir(os.path.join(root, "pose")) and os.path.isdir(os.path.join(root, "depth")):
        return "scannet"
    if glob.glob(os.path.join(root, "*.log")) and os.path.isdir(os.path.join(root, "depth")):
        return "redwood"
    raise InputError(f"rgbd: '{root}' matches no RGB-D layout (tum: rgb.txt + depth.txt + "
                     "groundtruth.txt; redwood: color/ + depth/ + a trajectory .log; scannet: "
                     "color/ + depth/ + pose/ + intrinsic/); set layout or check the folder")


def _read_table(path: str, columns: int, what: str) -> list[list[str]]:
    require_file(path, what)
    rows = []
    with open(path, encoding="utf-8") as fh:
        for n, line in enumerate(fh, 1):
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            parts = line.split()
            if len(parts) < columns:
                raise InputError(f"{what}: {path} line {n} has {len(parts)} fields, expected "
                                 f"{columns}")
            rows.append(parts[:columns])
    if not rows:
        raise InputError(f"{what}: {path} lists nothing")
    return rows


def _stamps(rows, what):
    try:
        return np.array([float(r[0]) for r in rows])
    except ValueError as err:
        raise InputError(f"{what}: a timestamp is not a number ({err})") from err


def _nearest(t_query: np.ndarray, t_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index of the nearest reference timestamp (t_ref sorted) and its distance."""
    pos = np.clip(np.searchsorted(t_ref, t_query), 1, len(t_ref) - 1) if len(t_ref) > 1 \
        else np.zeros(len(t_query), int)
    if len(t_ref) == 1:
        return pos, np.abs(t_ref[0] - t_query)
    left, right = pos - 1, pos
    pick = np.where(np.abs(t_ref[left] - t_query) <= np.abs(t_ref[right] - t_query), left, right)
    return pick, np.abs(t_ref[pick] - t_query)


def _tum_poses(path: str, times: np.ndarray, max_dt: float) -> list[np.ndarray | None]:
    from scipy.spatial.transform import Rotation, Slerp

    rows = _read_table(path, 8, "rgbd tum groundtruth")
    try:
        data = np.array([[float(v) for v in r] for r in rows])
    except ValueError as err:
        raise InputError(f"rgbd tum groundtruth: {path} holds a non-number ({err})") from err
    data = data[np.argsort(data[:, 0])]
    t, xyz, quat = data[:, 0], data[:, 1:4], data[:, 4:8]  # quaternions are x y z w (scipy's)
    if np.any(np.abs(np.linalg.norm(quat, axis=1) - 1) > 1e-2):
        raise InputError(f"rgbd tum groundtruth: {path} has quaternions that are not unit length")
    rots = Rotation.from_quat(quat)
    slerp = Slerp(t, rots) if len(t) > 1 else None
    out = []
    for q in times:
        i = np.searchsorted(t, q)
        if 0 < i < len(t) and min(q - t[i - 1], t[i] - q) <= max_dt and t[i] - t[i - 1] <= 4 * max_dt:
            a = (q - t[i - 1]) / (t[i] - t[i - 1])
            p = (1 - a) * xyz[i - 1] + a * xyz[i]
            R = slerp([q]).as_matrix()[0]
        else:
            j, d = _nearest(np.array([q]), t)
            if d[0] > max_dt:
                out.append(None)
                continue
            p, R = xyz[j[0]], rots[j[0]].as_matrix()
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, p
        out.append(T)
    return out


def _intrinsics_setting(values, what) -> np.ndarray | None:
    if values is None:
        return None
    v = [float(x) for x in values]
    if len(v) != 4 or min(v[:2]) <= 0:
        raise InputError(f"rgbd: intrinsics={list(values)} must be [fx, fy, cx, cy] with fx, fy > 0"
                         f" ({what})")
    return make_K(*v)


class RgbdSource(SceneSource):
    """SceneData with one FrameSequence of posed RGB-D frames (z-depth metres, T_world_cam in
    the dataset's own world); meta names the layout and the frames left out."""

    Config = RgbdConfig

    def load(self) -> SceneData:
        c = self.config
        root = require_dir(c.path, "rgbd")
        layout = detect_layout(root) if c.layout == "auto" else c.layout
        if layout not in LAYOUTS:
            raise InputError(f"rgbd: layout={c.layout!r} is not one of auto, {', '.join(LAYOUTS)}")
        scale = float(c.depth_scale) if c.depth_scale else DEPTH_SCALE[layout]
        entries, K, skipped = getattr(self, f"_{layout}")(root)
        if c.stride > 1:
            entries = entries[:: c.stride]
        if c.max_frames > 0:
            entries = entries[: c.max_frames]
        if not entries:
            raise InputError(f"rgbd: '{root}' ({layout}) has no frame with colour, depth and pose")
        frames = []
        for i, (name, color_path, depth_path, pose, K_frame) in enumerate(entries):
            where = f"rgbd {layout} frame '{name}'"
            image = read_rgb(color_path, where)
            depth = read_depth(depth_path, scale, where)
            if c.depth_max > 0:
                depth[depth > c.depth_max] = 0.0
            Kf = K_frame if K_frame is not None else K
            if image.shape[:2] != depth.shape:
                if layout != "scannet":
                    raise InputError(f"{where}: colour {image.shape[1]}x{image.shape[0]} and depth "
                                     f"{depth.shape[1]}x{depth.shape[0]} differ in size")
                import cv2

                image = np.clip(cv2.resize(image, (depth.shape[1], depth.shape[0]),
                                           interpolation=cv2.INTER_AREA), 0, 1).astype(np.float32)
            h, w = depth.shape
            frames.append(Frame(image=image, camera=PinholeCamera(Kf, w, h), pose=pose,
                                depth=depth, name=name, timestamp=float(i)))
        name = c.name or os.path.basename(os.path.normpath(root))
        return SceneData(name=name, sequences=[FrameSequence(frames, name=name)],
                         meta={"format": "rgbd", "layout": layout, "depth_scale": scale,
                               "depth": "metric", "frames_without_pose": skipped})

    # -- layouts: each returns ([(name, colour path, depth path, pose, K or None)], K, skipped)

    def _tum(self, root):
        c = self.config
        rgb = _read_table(os.path.join(root, "rgb.txt"), 2, "rgbd tum rgb.txt")
        dep = _read_table(os.path.join(root, "depth.txt"), 2, "rgbd tum depth.txt")
        t_rgb, t_dep = _stamps(rgb, "rgbd tum rgb.txt"), _stamps(dep, "rgbd tum depth.txt")
        order = np.argsort(t_dep)
        t_dep_sorted = t_dep[order]
        K = _intrinsics_setting(c.intrinsics, "tum")
        if K is None:
            m = re.search(r"freiburg(\d)", os.path.abspath(root))
            if not m or m.group(1) not in TUM_INTRINSICS:
                raise InputError(f"rgbd: '{root}' is a TUM folder whose name does not say which "
                                 "freiburg camera took it; set intrinsics=[fx, fy, cx, cy]")
            K = make_K(*TUM_INTRINSICS[m.group(1)])
        poses = _tum_poses(os.path.join(root, "groundtruth.txt"), t_rgb, c.max_dt)
        j, dt = _nearest(t_rgb, t_dep_sorted)
        entries, skipped = [], 0
        for k, row in enumerate(rgb):
            if dt[k] > c.max_dt or poses[k] is None:
                skipped += 1
                continue
            d = dep[order[j[k]]]
            entries.append((row[1], os.path.join(root, row[1]), os.path.join(root, d[1]),
                            poses[k], None))
        return entries, K, skipped

    def _redwood(self, root):
        c = self.config
        color_dir = next((os.path.join(root, d) for d in COLOR_DIRS
                          if os.path.isdir(os.path.join(root, d))), None)
        if color_dir is None:
            raise InputError(f"rgbd redwood: '{root}' has no colour folder "
                             f"({', '.join(COLOR_DIRS)})")
        images = sorted(p for p in glob.glob(os.path.join(color_dir, "*"))
                        if p.lower().endswith((".png", ".jpg", ".jpeg")))
        depths = sorted(glob.glob(os.path.join(root, "depth", "*.png")))
        if len(images) != len(depths):
            raise InputError(f"rgbd redwood: {len(images)} colour images in {color_dir} but "
                             f"{len(depths)} depth PNGs in {root}/depth; they pair up by order")
        logs = sorted(glob.glob(os.path.join(root, "*.log")))
        if c.trajectory:
            logs = [os.path.join(root, c.trajectory)]
        poses = read_log(logs[0])
        if len(poses) != len(images):
            raise InputError(f"rgbd redwood: {logs[0]} has {len(poses)} poses for {len(images)} "
                             "frames; set trajectory to the log of this sequence")
        K = _intrinsics_setting(c.intrinsics, "redwood")
        if K is None:
            path = os.path.join(root, "camera_intrinsic.json")
            if not os.path.isfile(path):
                raise InputError(f"rgbd redwood: no {path}; set intrinsics=[fx, fy, cx, cy] "
                                 "(Redwood's PrimeSense: [525, 525, 319.5, 239.5])")
            doc = read_json(path, "rgbd redwood intrinsics")
            try:
                K = np.asarray(doc["intrinsic_matrix"], np.float64).reshape(3, 3).T
            except (KeyError, TypeError, ValueError) as err:
                raise InputError(f"rgbd redwood: {path} needs 'intrinsic_matrix' (9 numbers, "
                                 "column-major)") from err
        entries = [(os.path.relpath(im, root), im, d, T, None)
                   for im, d, T in zip(images, depths, poses, strict=True)]
        return entries, K, 0

    def _scannet(self, root):
        c = self.config
        K = _intrinsics_setting(c.intrinsics, "scannet")
        if K is None:
            path = os.path.join(root, "intrinsic", "intrinsic_depth.txt")
            require_file(path, "rgbd scannet intrinsics")
            K = _read_matrix(path, "rgbd scannet intrinsics")[:3, :3]
        ids = sorted(int(os.path.splitext(os.path.basename(p))[0])
                     for p in glob.glob(os.path.join(root, "pose", "*.txt"))
                     if os.path.splitext(os.path.basename(p))[0].isdigit())
        entries, skipped = [], 0
        for i in ids:
            T = _read_matrix(os.path.join(root, "pose", f"{i}.txt"), "rgbd scannet pose")
            if not np.all(np.isfinite(T)):
                skipped += 1
                continue
            color = next((p for p in (os.path.join(root, "color", f"{i}{e}") for e in
                                      (".jpg", ".png")) if os.path.isfile(p)),
                         os.path.join(root, "color", f"{i}.jpg"))
            entries.append((f"color/{os.path.basename(color)}", color,
                            os.path.join(root, "depth", f"{i}.png"), T, None))
        return entries, K, skipped


def _read_matrix(path: str, what: str) -> np.ndarray:
    require_file(path, what)
    try:
        m = np.loadtxt(path, dtype=np.float64)
    except ValueError as err:
        raise InputError(f"{what}: {path} is not a 4x4 matrix of numbers ({err})") from err
    if m.shape != (4, 4):
        raise InputError(f"{what}: {path} holds shape {m.shape}, expected 4x4")
    return m


def read_log(path: str) -> list[np.ndarray]:
    """Poses of a Redwood / Open3D trajectory .log: blocks of one "i j n" line and four rows."""
    require_file(path, "rgbd redwood trajectory")
    with open(path, encoding="utf-8") as fh:
        lines = [ln.split() for ln in fh if ln.strip()]
    if len(lines) % 5:
        raise InputError(f"rgbd redwood trajectory: {path} has {len(lines)} non-empty lines; a "
                         ".log holds blocks of 5 (an 'i j n' line and a 4x4 matrix)")
    poses = []
    for b in range(0, len(lines), 5):
        try:
            T = np.array([[float(v) for v in row] for row in lines[b + 1: b + 5]])
        except ValueError as err:
            raise InputError(f"rgbd redwood trajectory: {path} block {b // 5}: {err}") from err
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise InputError(f"rgbd redwood trajectory: {path} block {b // 5} is not a finite 4x4")
        poses.append(T)
    return poses


def write_log(path: str, poses) -> None:
    """The inverse of read_log (fixtures, exports)."""
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    with open(path, "w", encoding="utf-8") as fh:
        for i, T in enumerate(poses):
            fh.write(f"{i} {i} {i + 1}\n")
            for row in np.asarray(T):
                fh.write(" ".join(f"{v:.9f}" for v in row) + "\n")
