"""Reconstructor plugins: specs here (light imports only), implementations in submodules."""

from dataclasses import dataclass

from engine.ranges import ranged
from engine.registry import PluginSpec


@dataclass
class TsdfConfig:
    voxel_size: float = ranged(0.02, "(0, inf)")
    """Voxel edge length in metres."""
    depth_max: float = ranged(6.0, "(0, inf)")
    """Depth beyond this (metres) is ignored."""
    trunc_voxels: float = ranged(4.0, "(0, inf)")
    """Truncation distance in voxels (the signed distance is clipped to +-trunc_voxels*voxel_size)."""
    block_resolution: int = ranged(8, "[1, inf)")
    """Voxels per block edge of the VoxelBlockGrid."""
    block_count: int = ranged(4000, "[1, inf)")
    """Initial capacity of the block hash map; it grows when needed (memory is allocated up
    front: 16 kB per block at resolution 8 with colour and labels)."""
    weight_threshold: float = ranged(1.0, "[0, inf)")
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
