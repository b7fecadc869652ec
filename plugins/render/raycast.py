"""CPU renderer on open3d's RaycastingScene (Embree): pinhole and equirectangular cameras.

Rays come from engine.geometry (pinhole rays have unit camera z, so the hit distance *is* the
z-depth; panorama rays are unit vectors, so it is the range). Shading, one compiled loop per ray
(plugins.render.kernels): albedo (baked procedural texture, interpolated vertex colour, or grey)
x (ambient + Lambert directional + point lights with 1/(1 + (d/r)^2) falloff); emissive
materials (windows) skip lighting. The Embree scene, face label tables and texture atlas of a
Scene are built once and cached (keyed by the Scene object).
"""

from __future__ import annotations

import collections
import threading
import weakref

import numpy as np

from engine.artifacts import Frame, Panorama, PinholeCamera, Scene
from engine.errors import InputError
from engine.geometry import check_equirect_shape, equirect_rays, pixel_grid, pixels_to_rays
from engine.stages import Renderer
from plugins.render import RaycastConfig
from plugins.render import kernels
from plugins.render.prepared import PreparedScene, in_chunks, prepare


SCRATCH_RAYS = 1 << 20  # world rays kept between calls per thread (24 MB)


class RaycastRenderer(Renderer):
    """See plugins.render.RaycastConfig for the settings."""

    Config = RaycastConfig

    def __init__(self, config=None, **fields):
        super().__init__(config, **fields)
        self._scenes: collections.OrderedDict[int, tuple[weakref.ref, object, PreparedScene]] = \
            collections.OrderedDict()
        self._rays: dict[tuple, np.ndarray] = {}
        self._lock = threading.Lock()
        self._scratch = threading.local()  # this thread's world-ray buffer, kept between calls

    # -- public API ---------------------------------------------------------------------------

    def render(self, scene: Scene, camera: PinholeCamera, pose: np.ndarray) -> Frame:
        pose = _check_pose(pose)
        prep = self.prepared(scene)
        rays_cam = self._pinhole_rays(camera)
        out = self._trace(prep, scene, rays_cam, pose, unit_z=True)
        h, w = camera.height, camera.width
        return Frame(
            image=out["image"].reshape(h, w, 3), camera=camera, pose=pose.copy(),
            depth=out["t"].reshape(h, w), normals=out["normals"].reshape(h, w, 3),
            semantic=out["semantic"].reshape(h, w), space=out["space"].reshape(h, w),
            mask=~out["hit"].reshape(h, w), name=scene.name,
        )

    def render_panorama(self, scene: Scene, width: int, pose: np.ndarray) -> Panorama:
        width = int(width)
        if width < 2 or width % 2:
            raise InputError(f"render_panorama: width must be an even number >= 2, got {width}")
        height = width // 2
        check_equirect_shape(height, width)
        pose = _check_pose(pose)
        prep = self.prepared(scene)
        key = ("equirect", width)
        if key not in self._rays:
            self._rays[key] = np.ascontiguousarray(
                equirect_rays(width, height).reshape(-1, 3).T.astype(np.float32))
        out = self._trace(prep, scene, self._rays[key], pose)
        return Panorama(
            image=out["image"].reshape(height, width, 3), pose=pose.copy(),
            depth=out["t"].reshape(height, width), semantic=out["semantic"].reshape(height, width),
            space=out["space"].reshape(height, width), mask=~out["hit"].reshape(height, width),
            name=scene.name,
        )

    def prepared(self, scene: Scene) -> PreparedScene:
        """The cached ray-casting structures of `scene` (built on first use)."""
        if scene.mesh is None and scene.tsdf is None:
            raise InputError(f"scene '{scene.name}' has neither a mesh nor a TSDF to render")
        key = id(scene)
        geometry = scene.mesh if scene.mesh is not None else scene.tsdf
        with self._lock:
            hit = self._scenes.get(key)
            if hit is not None and hit[0]() is scene and hit[1] is geometry:
                self._scenes.move_to_end(key)
                return hit[2]
        prep = prepare(scene, max_texels=self.config.max_texels)
        with self._lock:
            self._scenes[key] = (weakref.ref(scene), geometry, prep)
            while len(self._scenes) > max(1, self.config.cache_size):
                self._scenes.popitem(last=False)
        return prep

    # -- internals ----------------------------------------------------------------------------

    def _pinhole_rays(self, camera: PinholeCamera) -> np.ndarray:
        K = np.asarray(camera.K, np.float64)
        key = ("pinhole", camera.width, camera.height, K.tobytes())
        rays = self._rays.get(key)
        if rays is None:
            u, v = pixel_grid(camera.width, camera.height)
            rays = np.ascontiguousarray(
                pixels_to_rays(K, np.stack([u, v], axis=-1)).reshape(-1, 3).T.astype(np.float32))
            if len(self._rays) > 16:
                self._rays.clear()
            self._rays[key] = rays
        return rays

    def _trace(self, prep: PreparedScene, scene: Scene, rays_cam: np.ndarray, pose: np.ndarray,
               unit_z: bool = False):
        """Cast camera-frame rays (3 x N, float32) from `pose`; shade; gather labels. Everything
        but the Embree cast (which threads itself) runs in ray chunks on two threads. `unit_z`:
        every ray's z is exactly 1 (pinhole rays)."""
        import open3d as o3d

        R = np.ascontiguousarray(pose[:3, :3], np.float32)
        origin = np.ascontiguousarray(pose[:3, 3], np.float32)
        n = rays_cam.shape[1]
        # A fresh 7-13 MB buffer per call goes back to the OS when freed (glibc trims it) and
        # page-faults in again on the next call, a few ms per frame: keep one per thread (up to
        # SCRATCH_RAYS rays; larger casts allocate their own)
        rays = getattr(self._scratch, "rays", None)
        if rays is None or len(rays) != n:
            rays = np.empty((n, 6), np.float32)
            if n <= SCRATCH_RAYS:
                self._scratch.rays = rays

        in_chunks(n, lambda a, b: kernels.world_rays(rays_cam, R, origin, unit_z, rays, a, b))
        result = prep.raycaster.cast_rays(o3d.core.Tensor.from_numpy(rays),
                                          nthreads=self.config.threads)
        # the cast's own range and normal buffers become the frame's (the arrays keep open3d's
        # memory alive): two fewer fresh arrays to page in per frame
        normals = result["primitive_normals"].numpy()
        out = {"t": result["t_hit"].numpy(), "hit": np.empty(n, bool),
               "image": np.empty((n, 3), np.float32), "normals": normals,
               "semantic": np.empty(n, np.uint8), "space": np.empty(n, np.uint8)}
        prep.shade_into(scene.lighting, self.config, pose, rays_cam, rays,
                        result["primitive_ids"].numpy(), normals,
                        result["primitive_uvs"].numpy(), out,
                        np.asarray(self.config.background, np.float32))
        return out


def _check_pose(pose) -> np.ndarray:
    pose = np.asarray(pose, np.float64)
    if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
        raise InputError(f"pose must be a finite 4x4 T_world_cam matrix, got shape {pose.shape}")
    return pose
