"""COLMAP sparse models (3.x and 4.x, binary or text) read through pycolmap.

Conversions: COLMAP stores `cam_from_world` (OpenCV camera axes, as Doorway); poses become its
inverse T_world_cam. COLMAP puts the centre of the top-left pixel at (0.5, 0.5), Doorway at
(0, 0): the principal point moves by -0.5 px. Distortion parameters are not applied (images are
used as they are); cameras with distortion are listed in meta['distorted_cameras'].

Dense depth (COLMAP MVS, `patch_match_stereo` after `image_undistorter`): stereo/depth_maps/
<image name>.geometric.bin (or .photometric.bin) next to the undistorted model. The file is an
ASCII header "width&height&channels&" followed by float32 values, x fastest, then y (COLMAP's
Mat layout); values are z-depth in the model's units (the SfM scale, not metres), <= 0 invalid.
A map of another size than its image is resized to it (nearest: depth values are never blended).
"""

from __future__ import annotations

import os

import numpy as np

from engine.artifacts import Frame, FrameSequence, PinholeCamera, PointCloud, SceneData
from engine.errors import InputError
from engine.geometry import invert_pose
from engine.stages import SceneSource
from plugins.loaders import ColmapConfig
from plugins.loaders.files import read_rgb, require_dir

REQUIRED = ("cameras", "images", "points3D")
OPTIONAL_4X = ("rigs", "frames")
# Models whose parameters start with the focal length(s) and principal point; the rest
# (distortion) is ignored. Fisheye models too: their K is right only near the centre.
PERSPECTIVE = {"SIMPLE_PINHOLE", "PINHOLE", "SIMPLE_RADIAL", "RADIAL", "OPENCV", "FULL_OPENCV",
               "OPENCV_FISHEYE", "SIMPLE_RADIAL_FISHEYE", "RADIAL_FISHEYE", "THIN_PRISM_FISHEYE",
               "RAD_TAN_THIN_PRISM_FISHEYE", "FOV"}
UNDISTORTED = {"SIMPLE_PINHOLE", "PINHOLE"}


def model_format(path: str) -> str:
    """'bin' or 'txt' from the files present; a partial model names the missing file."""
    require_dir(path, "colmap")
    for ext in ("bin", "txt"):
        present = [n for n in REQUIRED if os.path.isfile(os.path.join(path, f"{n}.{ext}"))]
        if not present:
            continue
        missing = [f"{n}.{ext}" for n in REQUIRED if n not in present]
        if missing:
            raise InputError(f"colmap: model '{path}' lacks {', '.join(missing)} "
                             f"(a model needs cameras, images and points3D .{ext})")
        extra = [n for n in OPTIONAL_4X if os.path.isfile(os.path.join(path, f"{n}.{ext}"))]
        if len(extra) == 1:
            other = [n for n in OPTIONAL_4X if n not in extra][0]
            raise InputError(f"colmap: model '{path}' has {extra[0]}.{ext} but no {other}.{ext} "
                             "(COLMAP 4.x writes both; remove both for a 3.x model)")
        return ext
    raise InputError(f"colmap: '{path}' holds no COLMAP model (cameras/images/points3D .bin or "
                     ".txt); point path at e.g. sparse/0")


def read_reconstruction(path: str):
    import pycolmap

    ext = model_format(path)
    try:
        return pycolmap.Reconstruction(path)
    except Exception as err:  # noqa: BLE001 - pycolmap raises ValueError/RuntimeError with checks
        raise InputError(f"colmap: malformed model file {path}/{_culprit(str(err))}.{ext}: "
                         f"{str(err).splitlines()[0]}") from err


def _culprit(message: str) -> str:
    """The model file a pycolmap check failure is about (its first mention wins)."""
    text = message.lower()
    hits = {name: text.find(key) for name, key in
            (("cameras", "camera"), ("images", "image"), ("points3D", "point"),
             ("frames", "frame"), ("rigs", "rig")) if key in text}
    return min(hits, key=hits.get) if hits else "{cameras,images,points3D,rigs,frames}"


def camera_intrinsics(camera) -> tuple[np.ndarray, bool]:
    """(K in Doorway's pixel convention, whether the model has distortion)."""
    model = camera.model_name
    if model not in PERSPECTIVE:
        raise InputError(f"colmap: camera {camera.camera_id} uses model {model}; supported: "
                         f"{', '.join(sorted(PERSPECTIVE))}")
    K = np.asarray(camera.calibration_matrix(), dtype=np.float64).copy()
    K[0, 2] -= 0.5
    K[1, 2] -= 0.5
    distorted = model not in UNDISTORTED and bool(np.any(np.abs(_extra(camera)) > 0))
    return K, distorted


def _extra(camera) -> np.ndarray:
    params = np.asarray(camera.params, dtype=np.float64)
    idx = list(camera.extra_params_idxs())
    return params[idx] if idx else np.zeros(0)


def find_images_dir(model: str, images_dir: str | None) -> str:
    if images_dir:
        return require_dir(images_dir, "colmap images_dir")
    candidates = [os.path.join(model, "images"), os.path.join(model, "..", "images"),
                  os.path.join(model, "..", "..", "images")]
    for c in candidates:
        if os.path.isdir(c):
            return os.path.normpath(c)
    raise InputError(f"colmap: no images folder next to model '{model}' (looked for "
                     f"{', '.join(os.path.normpath(c) for c in candidates)}); set images_dir")


def read_depth_map(path: str) -> np.ndarray:
    """HxW float32 depth of one COLMAP MVS depth map (invalid and non-finite values: 0)."""
    with open(path, "rb") as fh:
        raw = fh.read()
    head, fields = 0, []
    for _ in range(3):
        end = raw.find(b"&", head)
        if end < 0 or end - head > 12:
            raise InputError(f"colmap: depth map '{path}' has no 'width&height&channels&' header")
        fields.append(raw[head:end])
        head = end + 1
    try:
        w, h, ch = (int(f) for f in fields)
    except ValueError as err:
        raise InputError(f"colmap: depth map '{path}' header {b'&'.join(fields)!r} is not three "
                         "integers") from err
    data = np.frombuffer(raw, dtype="<f4", offset=head)
    if w <= 0 or h <= 0 or ch != 1 or data.size != w * h:
        raise InputError(f"colmap: depth map '{path}' says {w}x{h}x{ch} but holds {data.size} "
                         "values (a depth map has one channel)")
    depth = data.reshape(h, w).astype(np.float32)
    depth[~np.isfinite(depth) | (depth < 0)] = 0.0
    return depth


def write_depth_map(path: str, depth: np.ndarray) -> None:
    """The inverse of read_depth_map (fixtures; COLMAP reads it back)."""
    d = np.ascontiguousarray(depth, dtype="<f4")
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    with open(path, "wb") as fh:
        fh.write(f"{d.shape[1]}&{d.shape[0]}&1&".encode())
        fh.write(d.tobytes())


def find_depth_maps(model: str, setting: str | None) -> str | None:
    if setting is None or setting == "":
        return None
    if setting != "auto":
        return require_dir(setting, "colmap depth_maps")
    for c in (os.path.join(model, "stereo", "depth_maps"),
              os.path.join(model, "..", "stereo", "depth_maps")):
        if os.path.isdir(c):
            return os.path.normpath(c)
    return None


class ColmapSource(SceneSource):
    """SceneData with one FrameSequence (registered images sorted by name) and the model's 3D
    points (colours in [0, 1]); meta holds counts and the cameras with ignored distortion."""

    Config = ColmapConfig

    def load(self) -> SceneData:
        c = self.config
        rec = read_reconstruction(c.path)
        images_dir = find_images_dir(c.path, c.images_dir)
        cameras, distorted = {}, []
        for cam_id, cam in rec.cameras.items():
            K, dist = camera_intrinsics(cam)
            cameras[cam_id] = PinholeCamera(K, int(cam.width), int(cam.height))
            if dist:
                distorted.append(int(cam_id))
        if c.depth_type not in ("geometric", "photometric"):
            raise InputError(f"colmap: depth_type={c.depth_type!r}; use 'geometric' or "
                             "'photometric'")
        depth_dir = find_depth_maps(c.path, c.depth_maps)
        registered = sorted((im for im in rec.images.values() if im.has_pose),
                            key=lambda im: im.name)
        skipped = rec.num_images() - len(registered)
        if c.max_images > 0:
            registered = registered[: c.max_images]
        frames = []
        for i, im in enumerate(registered):
            camera = cameras[im.camera_id]
            T_cam_world = np.eye(4)
            T_cam_world[:3] = np.asarray(im.cam_from_world().matrix(), dtype=np.float64)
            path = os.path.join(images_dir, im.name)
            image = read_rgb(path, f"colmap image {im.image_id}")
            if image.shape[:2] != (camera.height, camera.width):
                raise InputError(f"colmap: image '{path}' is {image.shape[1]}x{image.shape[0]} "
                                 f"but camera {im.camera_id} is {camera.width}x{camera.height}")
            depth = None
            if depth_dir is not None:
                dpath = os.path.join(depth_dir, f"{im.name}.{c.depth_type}.bin")
                if not os.path.isfile(dpath):
                    raise InputError(f"colmap: image '{im.name}' has no depth map '{dpath}' "
                                     "(run patch_match_stereo on every image, or set "
                                     "depth_maps=null)")
                depth = read_depth_map(dpath)
                if depth.shape != image.shape[:2]:
                    import cv2

                    depth = cv2.resize(depth, (image.shape[1], image.shape[0]),
                                       interpolation=cv2.INTER_NEAREST)
            frames.append(Frame(image=image, camera=camera, pose=invert_pose(T_cam_world),
                                depth=depth, name=im.name, timestamp=float(i)))
        points = None
        if rec.num_points3D() > 0:
            pts = list(rec.points3D.values())
            points = PointCloud(np.array([p.xyz for p in pts], dtype=np.float64),
                                np.array([p.color for p in pts], dtype=np.float32) / 255.0)
        name = c.name or os.path.basename(os.path.normpath(c.path))
        return SceneData(
            name=name, sequences=[FrameSequence(frames, name=name)], points=points,
            meta={"format": "colmap", "images_dir": images_dir, "unregistered_images": skipped,
                  "distorted_cameras": distorted, "num_rigs": int(rec.num_rigs()),
                  "num_frames": int(rec.num_frames()), "depth_maps": depth_dir,
                  "depth": "model units" if depth_dir else "none"})
