"""TSDF fusion reconstructor (open3d VoxelBlockGrid); see tsdf_grid for the volume handling."""

from __future__ import annotations

from engine.artifacts import Frame, Scene
from engine.errors import InputError
from engine.stages import Reconstructor
from plugins.recon import TsdfConfig
from engine.tsdf import (extract_mesh, grid_to_volume, integrate_frame, new_grid,
                                     volume_to_grid)


class TsdfReconstructor(Reconstructor):
    """Fuses posed RGB-D frames into a TSDF and returns Scene(mesh=extracted mesh, tsdf=volume).

    With `base` (a scene holding a TsdfVolume of the same voxel size) the integration continues
    that volume; the base scene's materials, lighting and floorplan are kept."""

    Config = TsdfConfig

    def reconstruct(self, frames: list[Frame], base: Scene | None = None) -> Scene:
        c = self.config
        if base is not None and base.tsdf is None:
            raise InputError(f"tsdf: base scene '{base.name}' has no TsdfVolume to continue; "
                             "pass base=None or a scene this reconstructor returned")
        if base is not None:
            if abs(base.tsdf.voxel_size - c.voxel_size) > 1e-9:
                raise InputError(
                    f"tsdf: base scene '{base.name}' has voxel size {base.tsdf.voxel_size} m but "
                    f"voxel_size={c.voxel_size}; set voxel_size to the base volume's")
            grid = volume_to_grid(base.tsdf, c.block_count)
            block_resolution = base.tsdf.block_resolution
        else:
            grid = new_grid(c.voxel_size, c.block_resolution, c.block_count)
            block_resolution = c.block_resolution
        if not frames and base is None:
            raise InputError("tsdf: no frames to integrate and no base scene to continue")
        for frame in frames:
            integrate_frame(grid, frame, voxel_size=c.voxel_size, depth_max=c.depth_max,
                            trunc_voxels=c.trunc_voxels)
        volume = grid_to_volume(grid, c.voxel_size, block_resolution)
        mesh = extract_mesh(grid, volume, c.weight_threshold)
        if base is not None:
            return Scene(name=c.name, mesh=mesh, tsdf=volume, materials=base.materials,
                         lighting=base.lighting, floorplan=base.floorplan, style=base.style,
                         seed=base.seed)
        return Scene(name=c.name, mesh=mesh, tsdf=volume)

    # plain functions for flows (via the plugin instance)
    @staticmethod
    def volume_to_grid(volume, block_count=None):
        return volume_to_grid(volume, block_count)

    @staticmethod
    def grid_to_volume(grid, voxel_size, block_resolution):
        return grid_to_volume(grid, voxel_size, block_resolution)
