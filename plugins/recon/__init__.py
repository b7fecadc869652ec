"""Reconstructor plugins: specs here (light imports only), implementations in submodules."""

from dataclasses import dataclass

from engine.registry import PluginSpec


@dataclass
class TsdfConfig:
    voxel_size: float = 0.02
    """Voxel edge length in metres."""
    depth_max: float = 6.0
    """Depth beyond this (metres) is ignored."""
    trunc_voxels: float = 4.0
    """Truncation distance in voxels (the signed distance is clipped to +-trunc_voxels*voxel_size)."""
    block_resolution: int = 8
    """Voxels per block edge of the VoxelBlockGrid."""
    block_count: int = 4000
    """Initial capacity of the block hash map; it grows when needed (memory is allocated up
    front: 16 kB per block at resolution 8 with colour and labels)."""
    weight_threshold: float = 1.0
    """Voxels with less accumulated weight are left out of the extracted mesh."""
    name: str = "tsdf"
    """Name of the returned scene."""


SPECS = [
    PluginSpec(
        name="tsdf",
        stage="reconstructor",
        config=TsdfConfig,
        target="plugins.recon.tsdf.TsdfReconstructor",
        description="TSDF fusion of posed RGB-D frames (open3d VoxelBlockGrid) with colour and "
                    "majority-vote space labels; continues a base scene's volume",
        test_overrides={"voxel_size": 0.05, "block_count": 2000},
    ),
]
