"""The exact range as the maps of a perfect depth see it: what a perfect denoiser would give.

`doorway train density` takes its GT maps from here, and the panofloor flow's density step uses
them for `panofloor.density.source: exact`, the denoiser ablation's ceiling (docs/panofloor.md,
"Density map"). Both count the exact range on the predicted map's grid (`DensityMapper.on_grid`:
same bounds and metres per pixel, so only the values differ, as with a denoiser) and can drop
what lies beyond the true walls, as `pano_depth.drop_beyond` drops it from `net` depth.
"""

from __future__ import annotations

import numpy as np

from engine.geometry import equirect_to_lonlat


def column_distances(polygon: np.ndarray, pose: np.ndarray, width: int) -> np.ndarray:
    """Distance (metres) from the camera of `pose` (T_world_pano) along the horizontal direction
    of each of `width` equirect columns to the nearest crossing of `polygon`'s outline (Kx2,
    metres); NaN where the ray crosses none (a camera outside its room)."""
    a = np.asarray(polygon, np.float64)
    edge = np.roll(a, -1, axis=0) - a  # K x 2
    lon = equirect_to_lonlat(np.arange(width), 0, width, 2)[0]
    rays = np.stack([np.cos(lon), np.sin(lon), np.zeros(width)], 1) @ np.asarray(pose)[:3, :3].T
    d = rays[:, None, :2]  # W x 1 x 2
    rel = (a - np.asarray(pose)[:2, 3])[None]  # 1 x K x 2: edge start relative to the camera
    # camera + t d = start + s edge, by Cramer's rule
    den = d[..., 1] * edge[None, :, 0] - d[..., 0] * edge[None, :, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (rel[..., 1] * edge[None, :, 0] - rel[..., 0] * edge[None, :, 1]) / den
        s = (d[..., 0] * rel[..., 1] - d[..., 1] * rel[..., 0]) / den
    hit = (np.abs(den) > 1e-12) & (t > 1e-9) & (s >= 0.0) & (s <= 1.0)
    t = np.where(hit, t, np.inf).min(axis=1)
    return np.where(np.isfinite(t), t, np.nan)


def camera_room(floorplan, pose: np.ndarray):
    """The polygon of the room of `floorplan` (metres) that contains the camera of `pose` (None
    if none does)."""
    from shapely.geometry import Point, Polygon

    cam = Point(*np.asarray(pose)[:2, 3])
    for room in floorplan.rooms if floorplan is not None else []:
        if len(room.polygon) >= 3 and Polygon(room.polygon).contains(cam):
            return room.polygon
    return None


def beyond_walls_dropped(floorplan, ranges, poses, drop_beyond: float) -> list[np.ndarray]:
    """The exact `ranges` with the points above each column's wall foot that lie beyond (1 +
    `drop_beyond`) x the true distance to the wall of the camera's room set to 0: the GT map the
    flow would build from perfect depth with `pano_depth.drop_beyond` (the floor at z = 0, as in
    the synthetic homes). Panoramas outside every room, and `drop_beyond` <= 0, keep all."""
    if drop_beyond <= 0:
        return list(ranges)
    out = []
    for rng_map, pose in zip(ranges, poses, strict=True):
        room = camera_room(floorplan, pose)
        if room is None:
            out.append(rng_map)
            continue
        h, w = np.shape(rng_map)
        wall = column_distances(room, pose, w)
        lat = equirect_to_lonlat(0, np.arange(h), 1, h)[1][:, None]
        with np.errstate(invalid="ignore", divide="ignore"):
            foot = -np.arctan(float(pose[2, 3]) / wall)
            far = np.isfinite(wall)[None] & (lat > foot[None]) & \
                (rng_map * np.cos(lat) > (1.0 + drop_beyond) * wall[None])
        out.append(np.where(far, 0.0, rng_map).astype(np.float32))
    return out
