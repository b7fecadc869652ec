"""The `labelled` openings placer (stage `openings`): windows placed on the segmented
floorplan's walls from labelled panoramas, doors confirmed (or, with `doors_from_labels`,
placed).

With predicted depth the density map loses the cue the `classical` segmenter reads windows from
(the pane a few centimetres behind the wall face, classical_openings.py): on the training homes
with `net` depth it finds 1 of 175 windows. A window is plain to see in the panorama, though, and
the panorama's pose and predicted range say where it is. Per panorama (`pano_semantics` labels):

1. The columns with window pixels are cut into runs around the ring; runs narrower than
   `min_columns` (at a 512-wide panorama) are dropped.
2. Each column's window pixels give a top-down point: their median horizontal distance (range
   x cos latitude) along the column's longitude, moved into the world by the (gravity-aligned)
   pose.
3. The run's points go to the floorplan edge (of any room: a window seen through a door lies on
   the next room's wall) that most of them lie within `snap_tolerance` metres of, if at least
   half do; the window is the extent of their projections on that edge, at least `min_length`
   metres long. Its height range is the 10th-90th percentile of the pixels' world z.
4. Windows of several panoramas on one edge that overlap (or leave a gap under `merge_gap`) are
   one window.

These windows replace the segmenter's. The segmenter's doors are kept only where the
panoramas see a door there: at least `door_min_pixels` door-labelled pixels (counted at a
512-wide panorama), back-projected with their range, lie within `door_radius` metres of the
door's segment. With `net` depth the map's door candidates include narrowings that are no door
(precision 0.40 on the training homes); the check keeps 90 of their 95 true doors and drops 96
of the 140 others. With `door_keep_connected` (default) it never cuts a room with a capture off
from the rooms the segmenter's doors joined it to (a tour must reach every node): such doors
stay, even unseen (`checked_doors`). With `pano_semantics=none` the floorplan is left as the
segmenter made it.

Doors from the labels (`doors_from_labels`, on in `+experiment=panofloor_net`). With the wall
head's maps a door leaves almost no gap in the density map: the columns that look through it get
the fitted wall's distance, and the next room's floor just behind the opening is snapped onto
the wall. The segmenter's door candidates then miss about half the doors (door-only F1 0.51 /
0.56 / 0.60 on val / homes_dev2 / homes_dev, a scratch per-type count). A door's labelled pixels are
its reveal: the jambs and the lintel's soffit, each panorama seeing mostly the far jamb.
Back-projected, they lie on the wall at the door's ends:

5. All panoramas' door pixels within `door_radius` of a floorplan edge are projected onto it;
   along the edge, points less than `door_gap` metres apart form one group (the two jambs of
   one door are a door's width apart). A group with at least `door_min_pixels` pixels spanning
   `door_min_length` to `door_max_length` metres is a sighting of a door.
6. Sightings on the facing edges of two rooms (parallel, less than `DOOR_ACROSS` apart,
   overlapping) are one door, on the wall's centre line, spanning both; a door seen from one
   room only joins the room across its wall, if any.
7. These doors replace the segmenter's doors less than `door_merge` metres (between midpoints)
   away, taking over their rooms; the other segmenter doors go through the check above, which
   counts the labelled doors as seen.
"""

from __future__ import annotations

import dataclasses

import networkx as nx
import numpy as np

from engine import geometry
from engine.artifacts import SEM, Floorplan, Opening
from engine.floorplans import room_of
from engine.stages import OpeningsPlacer
from plugins.openings import LabelledOpeningsConfig

REFERENCE_WIDTH = 512  # the panorama width `min_columns` is given for
CAPTURE_TOLERANCE = 0.3  # metres outside a room a capture still counts as in it (the tour's default)


class LabelledOpenings(OpeningsPlacer):
    """See this module's docstring and plugins.openings.LabelledOpeningsConfig."""

    Config = LabelledOpeningsConfig

    def place(self, floorplan: Floorplan, labels: list[np.ndarray], ranges: list[np.ndarray],
              poses: list[np.ndarray], place_doors: bool = False) -> Floorplan:
        params = dataclasses.asdict(self.config)
        params["doors_from_labels"] = bool(params["doors_from_labels"] or place_doors)
        return panorama_openings(floorplan, labels, ranges, poses, params)


def panorama_openings(floorplan: Floorplan, labels, ranges, poses, params: dict) -> Floorplan:
    """`floorplan` with its windows placed from the labelled panoramas and only the doors they
    see (the module's rules; `params`: LabelledOpeningsConfig's fields)."""
    windows = windows_from_panoramas(floorplan, labels, ranges, poses,
                                     **{k: params[k] for k in ("min_columns", "snap_tolerance",
                                                               "min_length", "merge_gap")})
    doors = [o for o in floorplan.openings if o.kind == "door"]
    labelled = []
    if params.get("doors_from_labels", False):
        labelled = doors_from_panoramas(floorplan, labels, ranges, poses,
                                        radius=params["door_radius"], gap=params["door_gap"],
                                        min_pixels=params["door_min_pixels"],
                                        min_length=params["door_min_length"],
                                        max_length=params["door_max_length"])
        labelled, doors = replace_doors(labelled, doors, params["door_merge"])
    seen = door_evidence(doors, labels, ranges, poses, radius=params["door_radius"])
    captures = {room_of(floorplan, np.asarray(T, float)[:2, 3], CAPTURE_TOLERANCE)
                for T in poses} - {None} if params["door_keep_connected"] else set()
    kept = checked_doors(labelled + doors, [np.inf] * len(labelled) + seen,
                         params["door_min_pixels"], captures)
    return dataclasses.replace(floorplan, openings=kept + windows)


DOOR_ACROSS = 0.4  # metres between the two rooms' edges of one wall (its thickness and more)
DOOR_ANGLE = np.radians(15.0)  # facing edges of one wall are parallel within this
DOOR_OVERLAP = 0.2  # metres two rooms' sightings of one door overlap at least


def doors_from_panoramas(floorplan, labels, ranges, poses, *, radius: float, gap: float,
                         min_pixels: float, min_length: float,
                         max_length: float) -> list[Opening]:
    """Door openings (metres) from the door-labelled pixels of the panoramas (module, 5-6)."""
    pts, wts = door_pixels(labels, ranges, poses)
    sightings = []  # (2x2 segment, room id)
    for a, b, room_id in wall_edges(floorplan):
        length = float(np.linalg.norm(b - a))
        u = (b - a) / length
        t = (pts - a) @ u
        near = (np.abs((pts - a) @ np.array([-u[1], u[0]])) <= radius) & (t >= 0) & (t <= length)
        if not near.any():
            continue
        order = np.argsort(t[near])
        ts, ws = t[near][order], wts[near][order]
        cuts = np.flatnonzero(np.diff(ts) > gap) + 1
        for group_t, group_w in zip(np.split(ts, cuts), np.split(ws, cuts), strict=True):
            t0, t1 = float(group_t[0]), float(group_t[-1])
            if group_w.sum() >= min_pixels and min_length <= t1 - t0 <= max_length:
                sightings.append((np.stack([a + t0 * u, a + t1 * u]), int(room_id)))
    return [Opening(seg, "door", rooms) for seg, rooms in
            _joined_sightings(sightings, floorplan)]


def _joined_sightings(sightings, floorplan) -> list[tuple[np.ndarray, list[int]]]:
    """One door per pair of facing sightings from two rooms; a lone sighting joins the room
    across its wall (module, 6)."""
    out, used = [], [False] * len(sightings)
    for x, (seg, room) in enumerate(sightings):
        if used[x]:
            continue
        u = (seg[1] - seg[0]) / np.linalg.norm(seg[1] - seg[0])
        n = np.array([-u[1], u[0]])
        rooms = [room]
        for y in range(x + 1, len(sightings)):
            other, other_room = sightings[y]
            if used[y] or other_room in rooms:
                continue
            v = (other[1] - other[0]) / np.linalg.norm(other[1] - other[0])
            ta, tb = np.sort(seg @ u), np.sort(other @ u)
            if abs(float(u @ v)) < np.cos(DOOR_ANGLE) or \
                    np.max(np.abs((other - seg[0]) @ n)) > DOOR_ACROSS or \
                    min(ta[1], tb[1]) - max(ta[0], tb[0]) < DOOR_OVERLAP:
                continue
            used[y] = True
            rooms.append(other_room)
            middle = 0.5 * (float(seg[0] @ n) + float(np.mean(other @ n)))
            seg = np.stack([min(ta[0], tb[0]) * u + middle * n, max(ta[1], tb[1]) * u + middle * n])
            break
        if len(rooms) == 1:
            centre = seg.mean(axis=0)
            for side in (n, -n):
                across = room_of(floorplan, centre + DOOR_ACROSS * side, 0.0)
                if across is not None and across != room:
                    rooms.append(across)
                    break
        out.append((seg, sorted(rooms)))
    return out


def replace_doors(labelled: list[Opening], doors: list[Opening],
                  distance: float) -> tuple[list[Opening], list[Opening]]:
    """(the labelled doors, each with the rooms of the segmenter doors it replaces; the segmenter
    doors no labelled door lies within `distance` metres of, midpoint to midpoint)."""
    kept, rooms = [], [set(o.rooms) for o in labelled]
    for door in doors:
        centre = np.mean(np.asarray(door.segment, float), axis=0)
        gaps = [float(np.linalg.norm(np.mean(np.asarray(o.segment, float), axis=0) - centre))
                for o in labelled]
        if gaps and min(gaps) < distance:
            rooms[int(np.argmin(gaps))] |= set(int(r) for r in door.rooms)
        else:
            kept.append(door)
    return [dataclasses.replace(o, rooms=sorted(r)) for o, r in zip(labelled, rooms, strict=True)], kept


def checked_doors(doors: list[Opening], seen: list[float], min_pixels: float,
                  capture_rooms: set[int]) -> list[Opening]:
    """The doors with at least `min_pixels` of evidence, plus the unconfirmed ones the tour
    needs: the check never cuts a room with a capture (`capture_rooms`) off from another that the
    segmenter's doors connected. Unconfirmed doors that join rooms the confirmed ones leave apart
    are kept, the best seen first; then those of them that no capture room needs are dropped
    again, the least seen first."""
    pair = [tuple(sorted(set(int(r) for r in d.rooms))) for d in doors]
    keep = [n >= min_pixels for n in seen]
    joined = nx.utils.UnionFind()
    for p, ok in zip(pair, keep, strict=True):
        if ok and len(p) == 2:
            joined.union(*p)
    added = []
    for i in sorted(range(len(doors)), key=lambda i: -seen[i]):
        if not keep[i] and len(pair[i]) == 2 and joined[pair[i][0]] != joined[pair[i][1]]:
            joined.union(*pair[i])
            keep[i] = True
            added.append(i)

    def capture_groups(kept):
        g = nx.Graph()
        g.add_nodes_from(capture_rooms)
        g.add_edges_from(pair[i] for i in range(len(doors)) if kept[i] and len(pair[i]) == 2)
        return {frozenset(c & capture_rooms) for c in nx.connected_components(g)} - {frozenset()}

    groups = capture_groups(keep)
    for i in sorted(added, key=lambda i: seen[i]):
        trial = keep[:i] + [False] + keep[i + 1:]
        if capture_groups(trial) == groups:
            keep = trial
    return [d for d, ok in zip(doors, keep, strict=True) if ok]


def door_evidence(doors: list[Opening], labels, ranges, poses, *, radius: float) -> list[float]:
    """Per door, the door-labelled pixels (weighted to a 512-wide panorama's count) whose
    back-projected top-down point lies within `radius` metres of its segment."""
    if not doors:
        return []
    pts, wts = door_pixels(labels, ranges, poses)
    out = []
    for door in doors:
        a, b = np.asarray(door.segment, np.float64)
        length = max(float(np.linalg.norm(b - a)), 1e-9)
        u = (b - a) / length
        t = (pts - a) @ u
        off = np.abs((pts - a) @ np.array([-u[1], u[0]]))
        out.append(float(wts[(off <= radius) & (t >= -radius) & (t <= length + radius)].sum()))
    return out


def door_pixels(labels, ranges, poses) -> tuple[np.ndarray, np.ndarray]:
    """(N x 2 world top-down points of every panorama's door-labelled pixels, N weights that
    count each as its share of a 512-wide panorama's pixels)."""
    points, weights = [], []
    for lab, rng, pose in zip(labels, ranges, poses, strict=True):
        px = labelled_pixels(lab, rng, pose, SEM["door"])
        points.append(px.xy)
        weights.append(np.full(len(px.xy), (REFERENCE_WIDTH / np.shape(rng)[1]) ** 2))
    return np.concatenate(points), np.concatenate(weights)


@dataclasses.dataclass
class LabelledPixels:
    """The pixels of one class with a valid range, back-projected (gravity-aligned pose)."""

    cols: np.ndarray  # N image columns
    horiz: np.ndarray  # N horizontal distances from the camera (metres)
    xy: np.ndarray  # N x 2 world top-down points
    z: np.ndarray  # N world heights


def labelled_pixels(labels, range_map, pose, code: int) -> LabelledPixels:
    rng = np.asarray(range_map)
    rows, cols = np.nonzero((np.asarray(labels) == code) & np.isfinite(rng) & (rng > 0))
    h, w = rng.shape
    lon, lat = geometry.equirect_to_lonlat(cols, rows, w, h)
    r = rng[rows, cols].astype(np.float64)
    horiz = r * np.cos(lat)
    pose = np.asarray(pose, np.float64)
    xy = np.stack([horiz * np.cos(lon), horiz * np.sin(lon)], 1) @ pose[:2, :2].T + pose[:2, 3]
    return LabelledPixels(cols, horiz, xy, r * np.sin(lat) + pose[2, 3])


def windows_from_panoramas(floorplan, labels, ranges, poses, *, min_columns: int = 3,
                           snap_tolerance: float = 0.5, min_length: float = 0.3,
                           merge_gap: float = 0.1) -> list[Opening]:
    """Window openings (metres) from per-panorama labels, ranges and poses (see the module)."""
    edges = wall_edges(floorplan)
    if not edges:
        return []
    found = []  # (edge index, t0, t1, z0, z1)
    for lab, rng, pose in zip(labels, ranges, poses, strict=True):
        px = labelled_pixels(lab, rng, pose, SEM["window"])
        w = np.shape(rng)[1]
        lon, _ = geometry.equirect_to_lonlat(np.arange(w), np.zeros(w), w, np.shape(rng)[0])
        pose = np.asarray(pose, np.float64)
        need = max(1, int(round(min_columns * w / REFERENCE_WIDTH)))
        flags = np.zeros(w, bool)
        flags[px.cols] = True
        for start, length in ring_runs(flags):
            if length < need:
                continue
            cols = (start + np.arange(length)) % w
            in_run = np.isin(px.cols, cols)
            horiz = np.array([np.median(px.horiz[px.cols == c]) for c in cols])
            local = np.stack([horiz * np.cos(lon[cols]), horiz * np.sin(lon[cols])], 1)
            world = local @ pose[:2, :2].T + pose[:2, 3]
            k, t = best_edge(world, edges, snap_tolerance)
            if k < 0 or len(t) < max(need, 0.5 * length):
                continue
            a, b, _ = edges[k]
            edge_len = float(np.linalg.norm(b - a))
            t0, t1 = float(np.clip(t.min(), 0, edge_len)), float(np.clip(t.max(), 0, edge_len))
            if t1 - t0 < min_length:
                continue
            z0, z1 = np.percentile(px.z[in_run], [10, 90])
            found.append((k, t0, t1, float(z0), float(z1)))
    found.sort()
    merged: list[list] = []
    for k, t0, t1, z0, z1 in found:
        if merged and merged[-1][0] == k and t0 <= merged[-1][2] + merge_gap:
            last = merged[-1]
            last[2], last[3], last[4] = max(last[2], t1), min(last[3], z0), max(last[4], z1)
        else:
            merged.append([k, t0, t1, z0, z1])
    out = []
    for k, t0, t1, z0, z1 in merged:
        a, b, room_id = edges[k]
        u = (b - a) / np.linalg.norm(b - a)
        out.append(Opening(np.stack([a + t0 * u, a + t1 * u]), "window", [room_id], [z0, z1]))
    return out


def wall_edges(floorplan) -> list[tuple[np.ndarray, np.ndarray, int]]:
    """(start, end, room id) of every room polygon edge longer than a centimetre."""
    out = []
    for room in floorplan.rooms if floorplan is not None else []:
        poly = np.asarray(room.polygon, np.float64)
        for i in range(len(poly)):
            a, b = poly[i], poly[(i + 1) % len(poly)]
            if np.linalg.norm(b - a) > 0.01:
                out.append((a, b, room.room_id))
    return out


def best_edge(points: np.ndarray, edges, tolerance: float) -> tuple[int, np.ndarray]:
    """(index of the edge most `points` lie within `tolerance` of, their positions along it);
    (-1, empty) when none is that close to any."""
    best, best_t = -1, np.empty(0)
    for k, (a, b, _) in enumerate(edges):
        length = float(np.linalg.norm(b - a))
        u = (b - a) / length
        rel = points - a
        t = rel @ u
        off = np.abs(rel @ np.array([-u[1], u[0]]))
        near = (off <= tolerance) & (t >= -tolerance) & (t <= length + tolerance)
        if near.sum() > len(best_t):
            best, best_t = k, t[near]
    return best, best_t


def ring_runs(flags: np.ndarray) -> list[tuple[int, int]]:
    """(first index, length) of the runs of True in a cyclic 1D bool array."""
    n = len(flags)
    if not flags.any():
        return []
    if flags.all():
        return [(0, n)]
    shift = int(np.argmin(flags))  # start just after a False, so no run wraps
    padded = np.r_[False, np.roll(flags, -shift), False]
    starts = np.flatnonzero(~padded[:-1] & padded[1:])
    stops = np.flatnonzero(padded[:-1] & ~padded[1:])
    return [(int((s + shift) % n), int(e - s)) for s, e in zip(starts, stops, strict=True)]
