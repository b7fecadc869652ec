"""Capture-to-scene plugins (stage `capture`): specs here (light imports only), implementations in
submodules. `fusion` turns RGB-D / dense-depth captures into a TSDF mesh and aligns any capture
(mesh files too) to Doorway's world; `as_is` passes a scene that is already in it."""

from dataclasses import dataclass
from typing import Any, Optional

from engine.ranges import plugin_settings, ranged
from engine.registry import PluginSpec


@dataclass
class FusionConfig:
    align: str = "auto"
    """'auto': align scenes a loader read from disk (meta 'format' set) and leave generated scenes
    (already z up, metres, floor at 0) as they are; 'always'; 'never'."""
    up: str = "auto"
    """Up prior: 'auto' (the cameras' mean up vector; without cameras the capture's z) or an axis
    of the capture frame (x, y, z, -x, -y, -z); the floor plane's normal refines it."""
    yaw: str = "manhattan"
    """'manhattan': turn the walls onto the world x / y axes; 'keep': the capture's own azimuth."""
    scale: Optional[float] = ranged(None, "(0, inf)")
    """Metres per capture unit; default: 1 for metric depth (RGB-D sensors, meshes), from
    camera_height for SfM units (COLMAP)."""
    camera_height: Optional[float] = ranged(None, "(0, inf)")
    """Metres the cameras were held above the floor (median): sets the scale of SfM-unit captures."""
    min_floor_area: float = ranged(0.5, "(0, inf)")
    """Square metres of floor the capture must show; less is 'no floor found'."""
    floor_share: float = ranged(0.25, "(0, 1]")
    """The floor is the lowest height bin of up-facing area holding this share of the largest
    bin's area (a table top can out-weigh the visible floor)."""
    sequence: str = ""
    """Name of the frame sequence to fuse; default: the first one with depth."""
    frame_stride: int = ranged(1, "[1, inf)")
    """Fuse every n-th frame."""
    max_frames: int = ranged(0, "[0, inf)")
    """Fuse at most this many frames (evenly spread); 0 = all."""
    align_frames: int = ranged(60, "[1, inf)")
    """Frames (evenly spread) whose depth samples estimate up, floor and scale."""
    voxel_size: float = ranged(0.02, "(0, inf)")
    """TSDF voxel edge in metres (after scaling)."""
    depth_max: float = ranged(4.0, "(0, inf)")
    """Depth beyond this (metres) is not fused (sensor noise grows with depth squared)."""
    trunc_voxels: float = ranged(4.0, "(0, inf)")
    """TSDF truncation in voxels."""
    weight_threshold: float = ranged(1.0, "[0, inf)")
    """Voxels seen by fewer frames are left out of the mesh."""
    min_component_faces: int = ranged(200, "[0, inf)")
    """Connected mesh pieces with fewer faces are dropped (TSDF floaters); 0 keeps all."""
    max_faces: int = ranged(0, "[0, inf)")
    """Decimate the mesh to at most this many faces (quadric error, colours kept): a room fused
    at 2 cm has millions of faces; 0 keeps all."""
    block_count: int = ranged(20000, "[1, inf)")
    """Initial capacity of the TSDF block hash map (it grows when needed)."""
    depth: str = ""
    """Monocular depth plugin (stage `depth`, e.g. `depth_anything` with local weights) for a
    capture whose frames carry no depth (a sparse COLMAP model): each frame's estimate is scaled
    to the SfM points it sees, then fused. Empty: such a capture is refused with the ways forward."""
    depth_settings: dict[str, Any] = plugin_settings("depth", "depth")
    """Its settings (`+capture_a.depth_settings.model=DIR`)."""
    min_points: int = ranged(30, "[1, inf)")
    """SfM points a frame must see for its depth estimate's scale fit; frames with fewer are
    left out."""
    views: int = ranged(32, "[0, inf)")
    """Fused frames (evenly spread) kept with the scene as photographs for the image-based
    renderer (renderer=captured_views: anchors in the captured images' detail, not the TSDF's
    voxel-blurred colours); 0 keeps none."""
    view_width: int = ranged(320, "[16, inf)")
    """Width in pixels the kept views are stored at (aspect kept; at most their own width)."""


@dataclass
class AsIsConfig:
    """This plugin has no settings."""


SPECS = [
    PluginSpec("fusion", "capture", FusionConfig, "plugins.capture.fusion.FusionCapture",
               "capture -> scene: TSDF fusion of RGB-D / COLMAP-MVS frames, meshes as they are; "
               "up, floor (z = 0), Manhattan yaw and metric scale estimated",
               test_overrides={"voxel_size": 0.05}),
    PluginSpec("as_is", "capture", AsIsConfig, "plugins.capture.fusion.AsIsCapture",
               "a scene already in Doorway's world (z up, metres, floor at 0), passed unchanged"),
]
