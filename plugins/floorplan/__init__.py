"""Floorplan segmenters and the floorplan evaluator: specs here (light imports only),
implementations in submodules."""

from dataclasses import dataclass, field
from typing import Any

from engine.ranges import ranged
from engine.registry import PluginSpec


@dataclass
class ClassicalSegmenterConfig:
    """Walls as dense ridges, rooms by a marker watershed of free space, corners from fitted wall
    lines, doors as weak wall runs between rooms, windows as ridges widened behind the wall face."""

    wall_contrast: float = ranged(3.0, "(0, inf)")
    """A pixel is wall where its density exceeds this multiple of the local floor level (the
    median of a `floor_window_px` window): walls stack many points per pixel, floors one layer,
    whatever the sampling density."""
    floor_window_px: int = ranged(9, "[1, inf)")
    """Window (pixels) of the local floor level."""
    wall_min: float = ranged(0.05, "[0, inf)")
    """Walls also need at least this fraction of the map's 99.5th-percentile density."""
    wall_speck_px: int = ranged(48, "[1, inf)")
    """Wall-pixel clusters (pixels one apart join) smaller than this are left out of the clearance
    map that splits rooms, but still count as wall in merges; 1 = keep every piece."""
    room_dynamic: float = ranged(0.3, "[0, inf)")
    """Metres a room's clearance peak must rise above the neck (door) joining it to a neighbour
    for the two to be separate rooms (h-maxima of the distance-to-wall map)."""
    merge_wall_fraction: float = ranged(0.6, "[0, 1]")
    """Neighbouring regions are merged when less than this fraction of their shared boundary is
    wall (a split through open floor or along furniture, not a wall with a door in it)."""
    merge_tolerance_px: int = ranged(1, "[0, inf)")
    """Boundary pixels within this many pixels (8-neighbourhood) of a wall pixel count as wall in
    the merge test; 0 = the wall pixels only."""
    min_room_area: float = ranged(3.0, "[0, inf)")
    """Rooms smaller than this (square metres) are merged into a neighbour (pieces cut off by
    furniture)."""
    simplify_px: float = ranged(3.0, "[0, inf)")
    """Douglas-Peucker tolerance (pixels) of the room outlines."""
    min_edge_px: float = ranged(9.0, "[0, inf)")
    """Outline edges shorter than this (pixels) are removed: their vertices merge into the
    intersection of the neighbouring walls (door notches, jagged corners)."""
    collinear_deg: float = ranged(12.0, "[0, 180]")
    """Vertices whose outline turns by less than this (degrees) are dropped (straight walls)."""
    min_corners: int = ranged(4, "[3, inf)")
    """Outlines with fewer vertices get the midpoints of their longest edges added (a triangular
    room): the RoomFormer/HEAT evaluator, like RoomFormer's post-processing, drops predicted rooms
    with fewer than 4 corners, so a triangle found exactly would count as missed."""
    outlines: bool = True
    """When the depth stage outlines each panorama's room (a layout estimator such as pano_depth
    `layout`), take the rooms from those outlines (the `layouts` segmenter,
    plugins/floorplan/layouts.py) instead of the map; False = the map alone."""
    outline_settings: dict[str, Any] = field(default_factory=dict)
    """Settings of the `layouts` segmenter used with `outlines`."""
    line_fit: bool = True
    """Move outline vertices to the intersections of wall lines fitted (weighted least squares)
    to the density ridge along each edge, instead of keeping the simplified contour's vertices."""
    ridge_inward_px: float = ranged(4.0, "[0, inf)")
    """How far inside the outline (pixels) the ridge search reaches."""
    ridge_outward_px: float = ranged(1.5, "[0, inf)")
    """How far outside the outline (pixels) the ridge search reaches."""
    line_fit_min_iou: float = ranged(0.85, "[0, 1]")
    """A room keeps its fitted outline only when it overlaps the contour outline by at least this
    IoU (a jagged outline whose edges are not walls would be reshaped, not refined)."""
    line_band_px: float = ranged(3.0, "[0, inf)")
    """The ridge is sampled along an edge except this many pixels at either end (the corners
    belong to two walls)."""
    line_max_shift_px: float = ranged(6.0, "[0, inf)")
    """A corner moves to its wall-line intersection only when that is within this many pixels."""
    corner_min_turn_deg: float = ranged(30.0, "[0, 180]")
    """After the line fit, vertices whose fitted walls turn by less than this are dropped and the
    walls refitted (bumps along a straight wall; the synthetic homes' corners turn >= 45 deg)."""
    fitted_tolerance_px: float = ranged(5.0, "[0, inf)")
    """After the line fit, vertices within this many pixels of the line through their kept
    neighbours are dropped and the walls refitted (notches and wiggles along a wall); 0 = off."""
    spike_turn_deg: float = ranged(180.0, "[0, 180]")
    """Last, vertices where the outline turns back by more than this (degrees) are dropped, the
    sharpest first, down to `min_corners` (slivers of spill beyond a broken wall ridge); 180 = off."""
    snap_deg: float = ranged(8.0, "[0, 90]")
    """After the line fit, edges within this many degrees of a map axis are made axis-aligned
    through the ridge along them (classical_regular); 0 = off."""
    snap_align_deg: float = ranged(2.0, "[0, 90]")
    """Snapping only applies when the home is drawn along the map axes: if its walls within
    `snap_deg` of an axis turn from it by more than this on average (length-weighted), the
    home is rotated in its map (not the case for the synthetic homes' RoomFormer/HEAT maps) and
    no edge is snapped; 90 = always snap."""
    support_snap_ratio: float = ranged(0.0, "[0, inf)")
    """After the axis snap, an edge further than `snap_deg` from the axes is made axis-aligned when
    the best axis-aligned line across its span runs along at least this many times its ridge
    density (`snap_supported` in classical_regular); 0 = off."""
    corner_cut_px: float = ranged(0.0, "[0, inf)")
    """After the snaps, a slanted edge shorter than this (pixels) between two axis-aligned walls
    at right angles is closed into their intersection (`cut_corner_cuts`); 0 = off."""
    corner_cut_edges: int = ranged(1, "[1, inf)")
    """The longest chain of slanted edges (together shorter than `corner_cut_px`) closed as one
    corner cut."""
    pair_snap_deg: float = ranged(0.0, "[0, 90]")
    """Edges up to this far (degrees) from a map axis are decided by the neighbouring rooms
    (`pair_snap_flags` in classical_regular): such an edge keeps its slant when another room's
    fitted outline runs along it (within `pair_px`) with the same slant (within `pair_agree_deg`),
    the other face of one wall; otherwise it is made axis-aligned. Edges closer than
    `pair_keep_deg` to an axis are left to `snap_deg` (snapped, when `pair_keep_deg` is below
    it), and those kept are left alone by the support snap. 0 = off (only `snap_deg` decides)."""
    pair_keep_deg: float = ranged(6.0, "[0, 90]")
    """Edges closer than this (degrees) to an axis are left to `snap_deg`, even when a
    neighbour agrees on their slant."""
    pair_shift_px: float = ranged(25.0, "[0, inf)")
    """How far (pixels) the axis snap may move the vertices of an edge the pair rule snaps; an
    edge that cannot move both stays as fitted."""
    pair_px: float = ranged(8.0, "[0, inf)")
    """How far (pixels) the other room's edge may lie from an edge's midpoint."""
    pair_agree_deg: float = ranged(3.0, "[0, 90]")
    """How closely (degrees) the other room's edge must share the slant, on the same side."""
    clash_fallback_single: bool = False
    """A room whose regularised outline overlaps a neighbour's (the evaluator's test) falls back
    to a less regularised outline (before the support snap and corner cuts, then the fitted one,
    then the contour). False: every room in a clash steps down together. True: of a clashing
    pair only the room whose step removes more clashes steps down, both when neither alone
    helps (`resolve_clashes`); the other keeps its snaps. `classical_walls` sets it."""
    wall_window_px: int = ranged(2, "[0, inf)")
    """Half size (pixels) of the window that measures wall evidence across a boundary."""
    wall_reach: float = ranged(1.5, "(0, inf)")
    """Radius (metres) along the boundary over which the typical wall level is the median."""
    max_opening_width_px: float = ranged(4.0, "(0, inf)")
    """Runs wider than this across the wall (pixels) are blobs, not openings."""
    door_ratio: float = ranged(0.8, "(0, inf)")
    """Boundary pixels between two rooms whose wall evidence is below this fraction of the typical
    wall level are door candidates."""
    window_shift_px: float = ranged(0.35, "[0, inf)")
    """Windows are runs along outer walls where the density ridge's centre of mass lies this many
    pixels behind its median along that wall (the pane stands behind the wall face)..."""
    window_widening_px: float = ranged(0.2, "[0, inf)")
    """...and where the ridge is on average this many pixels wider (at half its peak) than its
    median along that wall."""
    door_min: float = ranged(0.6, "[0, inf)")
    """Shortest accepted door, metres."""
    door_max: float = ranged(2.2, "(0, inf)")
    """Longest accepted door, metres."""
    window_min: float = ranged(0.6, "[0, inf)")
    """Shortest accepted window, metres."""
    window_max: float = ranged(2.5, "(0, inf)")
    """Longest accepted window, metres."""


@dataclass
class FloorplanMetricConfig:
    """RoomFormer/HEAT floorplan metrics on the density-map pixel grid (see docs/panofloor.md)."""

    size: int = ranged(256, "[1, inf)")
    """Raster size (pixels) of the room masks."""
    room_iou: float = ranged(0.5, "[0, 1)")
    """A GT room matches the best prediction whose IoU exceeds this."""
    corner_px: float = ranged(10.0, "(0, inf)")
    """Corner match radius in pixels (RoomFormer: 10; the seed authors' earlier evaluator: 20)."""
    angle_deg: float = ranged(5.0, "(0, 180]")
    """Angle match tolerance in degrees."""
    opening_px: float = ranged(10.0, "(0, inf)")
    """Each opening endpoint must lie closer than this (pixels)."""
    overlap_kernel: int = ranged(5, "[1, inf)")
    """Predictions whose masks, eroded by this square kernel, share a pixel are both rejected."""
    ignore_kernel: int = ranged(5, "[1, inf)")
    """GT rooms are dilated by this kernel before being cut from the outer-wall ignore region."""
    wall_px: float = ranged(3.0, "[0, inf)")
    """Width (pixels) of the outer-wall band around the GT rooms (the ignore region) when the GT
    floorplan gives no wall thickness."""
    min_room_corners: int = ranged(4, "[0, inf)")
    """Predicted rooms with fewer corners are dropped (RoomFormer post-processing)."""
    min_room_area_px: float = ranged(100.0, "[0, inf)")
    """Predicted rooms smaller than this (pixels^2) are dropped (RoomFormer post-processing)."""


@dataclass
class LayoutSegmenterConfig:
    """Rooms from the per-panorama room outlines of a layout estimator (pano_depth `layout`),
    fused across panoramas (plugins/floorplan/layouts.py); without outlines, `classical`."""

    inside_margin: float = ranged(0.1, "[0, inf)")
    """Metres: two panoramas are one room when each camera lies this far inside the other's
    outline."""
    min_iou: float = ranged(0.3, "[0, 1]")
    """Two panoramas' outlines must also overlap by this intersection over union to be one
    room."""
    min_area: float = ranged(0.3, "[0, inf)")
    """Square metres: smaller outlines and rooms are dropped."""
    neck: float = ranged(0.3, "[0, inf)")
    """Metres: an outline is opened (eroded and dilated) by this radius and only the part
    around its camera kept, cutting off what was seen through a door or a window."""
    cell: float = ranged(0.02, "(0, inf)")
    """Metres per raster cell of the fusion."""
    simplify: float = ranged(0.1, "[0, inf)")
    """Douglas-Peucker tolerance (metres) of the fused outlines."""
    directions: int = ranged(4, "[4, 8]")
    """Wall directions of the home, multiples of 360 / directions from its main axis (4: as the
    `layout` plugin's Manhattan walls)."""
    snap_deg: float = ranged(45.0, "[0, 90]")
    """Edges within this many degrees of one of those directions are turned onto it (45 with
    4 directions: every edge, the occlusion edges along a camera ray and the cuts where two
    rooms' claims meet included)."""
    min_edge: float = ranged(0.15, "[0, inf)")
    """Metres: shorter outline edges are dropped (their neighbours' lines meet instead)."""


SPECS = [
    PluginSpec(name="layouts", stage="segmenter", config=LayoutSegmenterConfig,
               target="plugins.floorplan.layouts.LayoutSegmenter",
               description="rooms from per-panorama layout outlines fused across panoramas "
                           "(pano_depth=layout); doors between neighbouring outlines"),
    PluginSpec(name="classical", stage="segmenter", config=ClassicalSegmenterConfig,
               target="plugins.floorplan.classical.ClassicalSegmenter",
               description="wall ridges + watershed rooms, corners from fitted wall lines, doors as "
                           "weak wall runs, windows from the wall ridge's shape"),
    PluginSpec(name="floorplan", stage="metric", config=FloorplanMetricConfig,
               target="plugins.floorplan.evaluate.FloorplanMetric",
               description="RoomFormer/HEAT room, corner, angle and opening P/R/F1"),
]
