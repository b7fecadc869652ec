"""Scene sources that read datasets researchers have on disk (formats: docs/loaders.md).

Each spec's `fixture` names a function in plugins.loaders.testing.fixtures that writes a tiny valid
dataset in the exact on-disk format and returns the config overrides pointing at it."""

import os
from dataclasses import dataclass
from typing import Optional

from engine.ranges import ranged
from engine.registry import PluginSpec


@dataclass
class ColmapConfig:
    path: str = ""
    """COLMAP model folder (cameras/images/points3D as .bin or .txt, plus rigs/frames for 4.x)."""
    images_dir: Optional[str] = None
    """Folder the image names are relative to; default: the first of <path>/images,
    <path>/../images, <path>/../../images that exists."""
    max_images: int = ranged(0, "[0, inf)")
    """Load at most this many registered images (sorted by name); 0 = all."""
    depth_maps: Optional[str] = "auto"
    """COLMAP MVS depth maps (<image name>.<depth_type>.bin): a folder, 'auto' (the first of
    <path>/stereo/depth_maps, <path>/../stereo/depth_maps that exists; none: frames without
    depth) or null (never read). Depth is in the model's units, like its poses."""
    depth_type: str = "geometric"
    """Which MVS depth maps: 'geometric' (consistency-filtered) or 'photometric'."""
    name: str = ""
    """Scene name; default: the model folder's name."""


@dataclass
class NerfstudioConfig:
    path: str = ""
    """Folder holding the transforms file (or the path of the file itself)."""
    transforms: str = "transforms.json"
    """File name of the transforms file inside `path`."""
    depth_scale: float = ranged(0.001, "(0, inf)")
    """Metres per unit of integer depth PNGs (0.001: millimetres, as ScanNet++ ships them)."""
    undo_applied_transform: bool = False
    """Map poses back through the inverse of the file's `applied_transform` (the original data
    frame, e.g. COLMAP's); default keeps the file's own world frame."""
    include_test_frames: bool = True
    """Also load `test_frames` (ScanNet++ DSLR) as a second sequence named 'test'."""
    undistort: bool = False
    """Undistort images (bilinear) and depth (nearest) with OpenCV for camera_model OPENCV
    (k1, k2, p1, p2, k3) and OPENCV_FISHEYE (k1..k4), keeping K; default: use them as they are."""
    max_frames: int = ranged(0, "[0, inf)")
    """Load at most this many frames per sequence; 0 = all."""
    name: str = ""
    """Scene name; default: the folder's name."""


@dataclass
class MeshSourceConfig:
    path: str = ""
    """PLY or OBJ triangle mesh (vertex colours are kept)."""
    poses: Optional[str] = None
    """Optional poses JSON (format in docs/loaders.md): images with K and T_world_cam."""
    depth_scale: float = ranged(0.001, "(0, inf)")
    """Metres per unit of integer depth PNGs named in the poses file."""
    name: str = ""
    """Scene name; default: the mesh file's stem."""


@dataclass
class ZindConfig:
    path: str = ""
    """ZInD home folder holding zind_data.json and panos/."""
    floor: Optional[str] = None
    """Floor key (e.g. 'floor_01'); default: the first floor with a metric scale."""
    layout: str = "complete"
    """Room polygons from 'complete' layouts (one room per complete room) or 'raw' layouts (one
    per partial room)."""
    openings_as: str = "door"
    """ZInD 'openings' (passages without a door leaf) become 'door' openings, or 'skip'."""
    camera_height: Optional[float] = ranged(None, "(0, inf)")
    """Camera height in metres; default: ZInD's camera_height (1.0 in layout units) in metres."""
    pano_height: Optional[int] = ranged(None, "[1, inf)")
    """Resize panoramas to this height (width 2x); default: keep the file's size."""
    load_images: bool = True
    """Read the panorama images (False: black images of pano_height or 64 rows)."""
    name: str = ""
    """Scene name; default: the folder's name."""


@dataclass
class Structured3dConfig:
    path: str = ""
    """Structured3D scene folder (scene_XXXXX) holding annotation_3d.json and 2D_rendering/."""
    variant: str = "full"
    """Panorama furniture variant: 'full', 'simple' or 'empty'."""
    lighting: str = "raw"
    """Panorama lighting: 'raw', 'cold' or 'warm' (file rgb_<lighting>light.png)."""
    door_room_distance: float = ranged(0.35, "[0, inf)")
    """A door/window belongs to the rooms whose outline lies within this distance (metres)."""
    name: str = ""
    """Scene name; default: the folder's name."""


# What each loader reads, for the cache keys (engine.versioning.path_fingerprint): a loader step
# recomputes when any of these files is edited, added or removed.
def colmap_inputs(settings) -> list[str]:
    """The model folder, the image folder and the MVS depth maps (the configured ones or the
    defaults the loader finds)."""
    from plugins.loaders.colmap import find_images_dir

    path = settings.get("path")
    if not path:
        return []
    depth = settings.get("depth_maps")
    depth_dirs = [depth] if depth and depth != "auto" else [
        d for d in (os.path.join(path, "stereo", "depth_maps"),
                    os.path.join(path, "..", "stereo", "depth_maps")) if depth and os.path.isdir(d)]
    return [path, find_images_dir(path, settings.get("images_dir")), *depth_dirs]


def nerfstudio_inputs(settings) -> list[str]:
    """The capture folder (images and depth are named relative to the transforms file)."""
    path = settings.get("path")
    return [path if os.path.isdir(path) else os.path.dirname(os.path.abspath(path))] if path else []


def mesh_inputs(settings) -> list[str]:
    """The folder of the poses file (its images and depth maps are named relative to it)."""
    poses = settings.get("poses")
    return [os.path.dirname(os.path.abspath(poses))] if poses else []


@dataclass
class RgbdConfig:
    path: str = ""
    """RGB-D sequence folder (TUM, Redwood or ScanNet-export layout; docs/loaders.md)."""
    layout: str = "auto"
    """'tum', 'redwood', 'scannet', or 'auto' (from the files present)."""
    intrinsics: Optional[list] = None
    """[fx, fy, cx, cy] in pixels (pixel centres at integers); default: the dataset's own file
    (Redwood camera_intrinsic.json, ScanNet intrinsic_depth.txt) or TUM's freiburg calibration."""
    depth_scale: float = ranged(0.0, "[0, inf)")
    """Metres per depth PNG unit; 0: the layout's own (TUM 1/5000, Redwood and ScanNet 1/1000)."""
    depth_max: float = ranged(0.0, "[0, inf)")
    """Depth beyond this (metres) becomes invalid; 0 keeps all."""
    trajectory: Optional[str] = None
    """Redwood: the .log file name inside path; default: the first *.log."""
    max_dt: float = ranged(0.02, "(0, inf)")
    """TUM: seconds within which colour, depth and pose timestamps are associated."""
    stride: int = ranged(1, "[1, inf)")
    """Keep every stride-th frame."""
    max_frames: int = ranged(0, "[0, inf)")
    """Load at most this many frames (after the stride); 0 = all."""
    name: str = ""
    """Scene name; default: the folder's name."""


SPECS = [
    PluginSpec("colmap", "scene_source", ColmapConfig, "plugins.loaders.colmap.ColmapSource",
               "COLMAP model (bin/txt, 4.x rigs/frames) via pycolmap, with its images and points",
               fixture="plugins.loaders.testing.fixtures.colmap_fixture",
               inputs="plugins.loaders.colmap_inputs"),
    PluginSpec("nerfstudio", "scene_source", NerfstudioConfig,
               "plugins.loaders.nerfstudio.NerfstudioSource",
               "nerfstudio/Blender transforms.json (ScanNet++ DSLR) with optional depth",
               fixture="plugins.loaders.testing.fixtures.nerfstudio_fixture",
               inputs="plugins.loaders.nerfstudio_inputs"),
    PluginSpec("mesh", "scene_source", MeshSourceConfig, "plugins.loaders.mesh.MeshSource",
               "PLY/OBJ mesh with vertex colours plus optional posed images",
               fixture="plugins.loaders.testing.fixtures.mesh_fixture", path_settings=("path",),
               inputs="plugins.loaders.mesh_inputs"),
    PluginSpec("zind", "scene_source", ZindConfig, "plugins.loaders.zind.ZindSource",
               "Zillow Indoor Dataset home: panoramas + rooms/doors/windows in metres",
               fixture="plugins.loaders.testing.fixtures.zind_fixture", path_settings=("path",)),
    PluginSpec("structured3d", "scene_source", Structured3dConfig,
               "plugins.loaders.structured3d.Structured3dSource",
               "Structured3D scene: panoramas (RGB, range depth) + room/door/window layout",
               fixture="plugins.loaders.testing.fixtures.structured3d_fixture", path_settings=("path",)),
    PluginSpec("rgbd", "scene_source", RgbdConfig, "plugins.loaders.rgbd.RgbdSource",
               "RGB-D sequence folder (TUM, Redwood or ScanNet-export layout) with poses",
               fixture="plugins.loaders.testing.fixtures.rgbd_fixture", path_settings=("path",)),
]
