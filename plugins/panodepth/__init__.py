"""Panoramic (equirectangular) depth estimators: specs here (light imports only), implementations
in submodules."""

from dataclasses import dataclass, field
from typing import Any, Optional

from engine.ranges import plugin_settings, ranged
from engine.registry import PluginSpec, TrainerSpec
from plugins.panodepth.train_settings import DepthTrainConfig, WallsTrainConfig


@dataclass
class OracleConfig:
    """Ground-truth range through an error model that mimics monocular prediction."""

    seed: int = ranged(0, "[0, inf)")
    """Seed of the random parts (per panorama it is combined with the panorama's name)."""
    scale_bias: float = ranged(0.03, "(-1, inf)")
    """Global relative scale error: predicted = (1 + scale_bias) * true (monocular scale drift)."""
    scale_jitter: float = ranged(0.02, "[0, inf)")
    """Standard deviation of an extra per-panorama relative scale error."""
    noise: float = ranged(0.01, "[0, inf)")
    """Standard deviation of a smooth relative noise field (low-frequency wobble of the surface)."""
    noise_cells: int = ranged(16, "[1, inf)")
    """Number of noise cells along the panorama height (larger = finer wobble)."""
    edge_blur_px: float = ranged(3.0, "[0, inf)")
    """Gaussian sigma (pixels) of the smoothing applied across depth discontinuities; 0 disables."""
    edge_threshold: float = ranged(0.1, "(0, inf)")
    """Relative range jump between neighbours that counts as a depth edge."""
    max_range: float = ranged(8.0, "[0, inf)")
    """Range beyond which the prediction is missing (set to 0); 0 keeps everything."""


@dataclass
class LayoutJsonConfig:
    """Room layouts predicted by another model (HorizonNet's JSON: the floor boundary per column
    and/or the corners, one file per panorama) as per-pixel range: floor, walls at the predicted
    distance, ceiling (plugins/panodepth/layout_json.py)."""

    path: str = ""
    """Folder of the prediction files, `<panorama name>.json` each (ZInD names match without
    their `complete_room_<n>_` part)."""
    floor_z: float = ranged(0.0, "any")
    """World z of the floor plane (metres): camera height = pose z - floor_z."""
    boundary: str = "auto"
    """Wall distances from `floor_boundary` (per column), `corners` (the polygon of the floor
    corners) or `auto` (the boundary when the file has one)."""
    ceiling_height: float = ranged(2.5, "(0, inf)")
    """Metres above the floor of the ceiling when the file has no ceiling corners."""
    max_distance: float = ranged(20.0, "(0, inf)")
    """Metres: farthest wall (a boundary at or above the horizon is put there)."""


@dataclass
class CubemapConfig:
    """Any pinhole `depth` plugin on the six 90-degree cube faces, stitched back to equirect range."""

    depth: str = "oracle"
    """Name of the pinhole `depth` plugin run on each face (`doorway plugins` lists them)."""
    depth_settings: dict[str, Any] = field(default_factory=dict)
    """Settings of that plugin (its config fields); on the command line add them with a plus:
    `+pano_depth.depth_settings.scale_bias=1.0`."""
    face_size: int = ranged(0, "[0, inf)")
    """Cube face size in pixels; 0 = panorama height / 2 (about the panorama's resolution)."""


@dataclass
class NetConfig:
    """The project's own gravity-aware depth network (asymmetric k x 1 / 1 x k convolutions,
    circular in longitude), trained by `doorway train depth` on the synthetic homes."""

    weights: Optional[str] = None
    """Weights file written by `doorway train depth` (DIR/net.pt); None = the file shipped in the
    package (plugins/panodepth/weights/net.pt, with its card net.json)."""
    device: str = "auto"
    """auto (cuda when available, else cpu) | cpu | cuda."""
    width: int = ranged(0, "[0, inf)")
    """Working width the panorama is resized to (height = width / 2); 0 = the width the weights
    were trained at. The range is upsampled back to the panorama's size."""
    threads: int = ranged(1, "[0, inf)")
    """CPU threads torch uses while this plugin infers (0: torch's setting as it is); one avoids
    OpenMP hand-offs, which cost this small network more than they save."""
    layout: bool = True
    """Gravity-aware wall snapping (plugins/panodepth/net_layout.py): each column's wall pixels
    become a vertical wall at D = h / tan(-lat) of its floor-wall boundary, h the camera height;
    clutter nearer than the wall and what lies beyond it keep the prediction."""
    floor_z: Optional[float] = ranged(0.0, "any")
    """World z of the floor plane (metres) for `layout`: camera height = pose z - floor_z.
    None = the camera height from the predicted floor (median height of the points seen
    steeply downwards); use it when poses carry no metric height."""
    floor_tolerance: float = ranged(0.2, "[0, inf)")
    """Metres above the predicted floor level at which a column's floor ends (the boundary)."""
    wall_margin: float = ranged(0.24, "[0, inf)")
    """Band (fraction of the wall distance, at least 0.2 m) within which a predicted point above
    the boundary counts as the wall and is snapped."""
    edge_window_deg: float = ranged(3.0, "[0, inf)")
    """Refine each column's floor boundary to the strongest colour edge of the full-resolution
    image within this many DEGREES of latitude of the depth boundary (the wall foot then sits on
    the floor at that edge); 0 = the depth boundary only."""
    median_columns: int = ranged(2, "[0, inf)")
    """Half window (columns) of a median filter on the per-column wall distances (isolated
    edge misses); 0 = none."""
    layout_fit: str = "polygon"
    """How `layout` sets each column's wall distance: `polygon` fits straight walls to the columns'
    wall feet (plugins/panodepth/net_polygon.py) and intersects each ray with its wall;
    `columns` uses each column's own floor boundary."""
    fit_tolerance: float = ranged(0.06, "(0, inf)")
    """`polygon`: metres a column's wall-foot point may lie off a wall line and still support it."""
    fit_min_columns: int = ranged(8, "[2, inf)")
    """`polygon`: columns of support a wall needs (at 512 columns, 8 are 5.6 degrees)."""
    vote_band: float = ranged(0.15, "[0, inf)")
    """`polygon`: a column's foot votes only if, between 1.2 and 2.2 m above the floor (above
    most furniture), the predicted points lie within this fraction of D of its wall distance D
    in at least `vote_min_fraction` of the rows (a foot hidden by furniture reads the
    furniture's front, the wall above it is farther); 0 = every column with a floor boundary
    votes."""
    vote_min_fraction: float = ranged(0.7, "[0, 1]")
    """`polygon`: fraction of those rows that must agree (see `vote_band`)."""
    wall_head: bool = False
    """Correct each column's wall distance with the wall head (net_walls_model.py, trained by
    `doorway train walls`) before snapping, where the floor-boundary geometry misses (a foot
    hidden by furniture, a door)."""
    wall_weights: Optional[str] = None
    """Wall-head weights (DIR/walls.pt of `doorway train walls`); None = the file shipped in the
    package (plugins/panodepth/weights/walls.pt, with its card walls.json). It must have been
    trained on the depth `weights` in use."""
    drop_beyond: float = ranged(0.0, "[0, inf)")
    """Drop (range 0) the points above a column's wall foot farther than (1 + drop_beyond) x its
    wall distance (the next room seen through an opening); 0 = keep them."""
    flatten_floor: bool = False
    """Put each column's floor run (below the wall's foot) on the floor plane (range
    h / sin(-lat)), so the floor ends at the wall."""


@dataclass
class LayoutConfig:
    """A classical single-panorama room layout from the photograph, its gravity-aligned pose and
    the camera height (no learned weights): plugins/panodepth/layout.py; docs/panofloor.md,
    "Real photographs", says which data chose each value."""

    floor_z: float = ranged(0.0, "any")
    """World z of the floor plane (metres): camera height = pose z - floor_z."""
    width: int = ranged(1024, "[0, inf)")
    """Working width the evidence is read at (height = width / 2; 0 or wider than the image =
    the image's width)."""
    columns: int = ranged(512, "[16, inf)")
    """Columns of the wall chain (each sees one wall); a working width they do not divide is
    averaged into them by area."""
    directions: int = ranged(4, "[4, 8]")
    """Wall normals: 4 = the room's Manhattan axes, 8 = with the diagonals."""
    yaw: str = "lines"
    """Yaw of the room axes: `lines` (vanishing directions of the image's line segments) or
    `pose` (the world frame's axes, for captures drawn along the walls)."""
    ceiling: bool = True
    """Also read the ceiling-wall boundary (its height found from the image); False = the floor
    boundary alone, the ceiling at `fallback_ratio`."""
    min_ratio: float = ranged(0.2, "(0, inf)")
    """Smallest (ceiling height - camera height) / camera height searched."""
    max_ratio: float = ranged(1.5, "(0, inf)")
    """Largest ratio searched."""
    ratio_candidates: int = ranged(3, "[0, inf)")
    """Ceiling ratios tried besides the one read along the floor-only walls (the best peaks of
    the two boundaries' per-column agreement); the wall chain is solved with each and the best
    score kept."""
    ratio_refine: float = ranged(0.05, "[0, inf)")
    """The chosen ratio is re-read along its walls within this much of it."""
    fallback_ratio: float = ranged(0.7, "(0, inf)")
    """Ceiling ratio used with `ceiling: false`."""
    sigma_lon_deg: float = ranged(0.6, "(0, inf)")
    """Gaussian blur along longitude (DEGREES) before the vertical colour change is read."""
    sigma_lat_deg: float = ranged(0.2, "(0, inf)")
    """Gaussian blur along latitude (DEGREES)."""
    step_deg: float = ranged(3.0, "[0, inf)")
    """Height (DEGREES) of the bands above and below a row whose mean colours must differ too
    (a material boundary, not a row of a texture's pattern); 0 = the fine change alone."""
    pole_cut_deg: float = ranged(20.0, "[0, 90)")
    """No evidence is read within this many DEGREES of the zenith and the nadir (a real capture
    shows its tripod and shadow there, and the lamp above): the floor boundary of walls nearer
    than h / tan(90 - cut) is then read from the ceiling boundary only."""
    support_band_deg: float = ranged(10.0, "[0, inf)")
    """A boundary counts in proportion to how much of what lies between it and this band next
    to the pole cut (DEGREES tall) looks like the band: floor from the feet to a wall's foot,
    ceiling from above down to its top (a boundary seen through a window or at a piece of
    furniture has other things between); 0 = boundary evidence alone."""
    support: str = "both"
    """Where the support weighs the boundary evidence: both, floor, ceiling."""
    support_sigma: float = ranged(6.0, "(0, inf)")
    """Smallest width (Lab units) of the likeness to the band's median colour."""
    support_lightness: float = ranged(0.3, "[0, inf)")
    """Weight of Lab lightness in that likeness (sunlight and shade on one floor)."""
    support_power: float = ranged(1.0, "[0, inf)")
    """Exponent on the support fraction (0 = ignore it)."""
    min_distance: float = ranged(0.25, "(0, inf)")
    """Nearest wall offset searched (metres)."""
    max_distance: float = ranged(15.0, "(0, inf)")
    """Farthest wall offset searched (metres)."""
    map_distance: float = ranged(10.0, "(0, inf)")
    """Metres: columns whose wall lies farther are left out of the density map (a wall seen
    through a window or at a grazing angle; the map's extent, and so its pixel size, follows
    the points it holds). Their range still counts in the depth metrics."""
    distance_step: float = ranged(0.02, "(0, 1)")
    """Relative spacing of the searched wall offsets."""
    door_closure: float = ranged(0.5, "[0, 1)")
    """A wall's foot at distance D also counts this fraction of the clearest floor boundary
    farther along the column: the floor seen through a door ends at the next room's wall, and
    the wall chain then closes the door (as layouts are drawn) rather than running through it
    into the next room; 0 = off."""
    fusion: bool = True
    """Multi-view: each panorama's evidence is joined by what the home's other panoramas see at
    the same world place, and the home's ceiling height is found from all of them
    (plugins/panodepth/layout_fusion.py); False = every panorama on its own."""
    fusion_weight: float = ranged(0.5, "[0, inf)")
    """Weight of the other panoramas' evidence against the panorama's own."""
    fusion_saturation: float = ranged(2.0, "(0, inf)")
    """Evidence (summed over the other panoramas) at which their vote saturates at
    `fusion_weight`: about this many clear views of a boundary."""
    fusion_cell: float = ranged(0.05, "(0, inf)")
    """Metres per cell of the world grid the evidence meets on."""
    corner_cost_deg: float = ranged(2.0, "[0, inf)")
    """Cost of a corner, in degrees of longitude of full boundary evidence."""
    jump_cost_deg: float = ranged(6.0, "[0, inf)")
    """Cost of an occlusion jump (a wall hidden behind another), in the same unit."""


@dataclass
class BySourceDepthConfig:
    """The depth plugin chosen by what the scene source provides (plugins/panodepth/by_source.py):
    the panofloor flow's default."""

    with_depth: str = "oracle"
    """For panoramas that carry a ground-truth range (synthetic homes, Structured3D)."""
    with_depth_settings: dict[str, Any] = plugin_settings("pano_depth", "with_depth")
    """Its settings (`+pano_depth.with_depth_settings.noise=0`)."""
    photos: str = "layout"
    """For photographs alone (ZInD, captures): the real-photo route, no learned weights."""
    photos_settings: dict[str, Any] = plugin_settings("pano_depth", "photos")
    """Its settings (`+pano_depth.photos_settings.width=512`)."""


SPECS = [
    PluginSpec(
        name="layout_json", stage="pano_depth", config=LayoutJsonConfig,
        target="plugins.panodepth.layout_json.LayoutJsonDepth",
        description="layouts from another model (HorizonNet JSON per panorama) as floor / wall / ceiling range",
        fixture="plugins.panodepth.testing.layout_fixtures.horizonnet_fixture", path_settings=("path",),
    ),
    PluginSpec(
        name="oracle", stage="pano_depth", config=OracleConfig,
        target="plugins.panodepth.oracle.OraclePanoramaDepth",
        description="GT range with scale bias, edge blur and missing far regions (monocular-like)",
        test_overrides={"noise_cells": 4},
    ),
    PluginSpec(
        name="cubemap", stage="pano_depth", config=CubemapConfig,
        target="plugins.panodepth.cubemap.CubemapPanoramaDepth",
        description="runs a pinhole depth plugin on 6 cube faces and stitches range to equirect",
        test_overrides={"depth_settings": {"edge_blur_px": 0.0, "noise": 0.0}},
    ),
    PluginSpec(
        name="net", stage="pano_depth", config=NetConfig,
        target="plugins.panodepth.net.NetPanoramaDepth",
        description="small gravity-aware U-Net (asymmetric convs), trained by `doorway train depth`",
        data_files=("weights/net.pt", "weights/walls.pt"), path_settings=("weights", "wall_weights"),
        test_overrides={"device": "cpu"},
        trainers=(TrainerSpec("depth", DepthTrainConfig, "the depth network (BerHu - SSIM + "
                              "density-map loss) on the homes", data="homes"),
                  TrainerSpec("walls", WallsTrainConfig, "the wall head on the frozen depth "
                              "network's features", data="homes")),
    ),
    PluginSpec(
        name="by_source", stage="pano_depth", config=BySourceDepthConfig,
        target="plugins.panodepth.by_source.BySourceDepth",
        description="picks the depth plugin by what the source gives: oracle with ground-truth "
                    "range, layout for photographs alone",
        test_overrides={"photos_settings": {"width": 256, "columns": 128}},
    ),
    PluginSpec(
        name="layout", stage="pano_depth", config=LayoutConfig,
        target="plugins.panodepth.layout.LayoutPanoramaDepth",
        description="classical room layout from the photo (boundaries, Manhattan DP), no weights",
        test_overrides={"width": 256, "columns": 128},
    ),
]
