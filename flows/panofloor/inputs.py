"""Which homes a run covers, loading each from the scene source, and checking the captures.

A batch is a list of `HomeSpec`s: scene-source config overrides per home (`panofloor.homes.seeds`
with `key`, or explicit `overrides`). Each home is loaded by a fresh instance of the configured
source with its overrides, so any scene source (synthetic homes, ZInD, Structured3D) batches the
same way. A home whose capture is unusable raises an InputError: the flow is built with item
failures (engine.dag.Flow), so that home alone fails with its one-line reason.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from shapely.geometry import Point, Polygon

from engine.artifacts import Floorplan, SceneData
from engine.errors import ConfigError, InputError
from engine.settings import as_settings
from engine.stages import SceneSource
from flows.panofloor.artifacts import HomeSpec
from flows.panofloor.settings import HomesBatch, InputSettings


def list_homes(params: HomesBatch | dict) -> list[HomeSpec]:
    """HomeSpecs from a scene suite split (`suite`, `split`: a split name or "all", `limit`),
    from `seeds` (each becomes {key: seed}) and from explicit `overrides` dicts; `set` is merged
    into every one (e.g. {"panoramas": {"width": 512}}). None of these: the `parts` the source
    holds (added by flows.panofloor.homes_params: each floor of a tour, each tour of a dataset
    folder), else the source as configured. `params`: a HomesBatch or its mapping."""
    s = as_settings(params, HomesBatch)
    extra = dict(s.set or {})
    homes = []
    if s.suite:
        from flows.scenes import suite_entries

        for name, entry in suite_entries(s.suite).items():
            if s.split in ("all", entry.get("split")) and "scene" in entry.get("scenes", {}):
                homes.append(HomeSpec(name, merge(entry["scenes"]["scene"], extra)))
        if not homes:
            raise ConfigError(f"panofloor.homes: suite '{s.suite}' has no homes in split '{s.split}'")
    homes += [HomeSpec(f"{s.key}{seed}", merge({s.key: seed}, extra)) for seed in s.seeds]
    for i, ov in enumerate(s.overrides):
        ov = dict(ov)
        label = "_".join(f"{k}{v}" for k, v in sorted(ov.items()) if not isinstance(v, dict))
        homes.append(HomeSpec(label or f"home{i}", merge(ov, extra)))
    if not homes:
        homes = [HomeSpec(name, merge(dict(overrides), extra), capture=f"path:{overrides.get('path', '')}")
                 for name, overrides in s.parts]
    if s.limit:
        homes = homes[: s.limit]
    return homes or [HomeSpec("home", extra)]


def media_limit(homes: list[HomeSpec], captures: int | None) -> int | None:
    """How many of the first homes belong to the first `captures` captures (None: all): the
    `max_homes` the tour's media steps use, so that every floor of a tour gets its tour."""
    if captures is None:
        return None
    seen: list[str] = []
    for i, home in enumerate(homes):
        key = home.capture or f"home:{home.name}"
        if key not in seen:
            if len(seen) == captures:
                return i
            seen.append(key)
    return len(homes)


def merge(base: dict, over: dict) -> dict:
    """Recursive dict merge (nested sections merge key by key)."""
    out = dict(base)
    for k, v in (over or {}).items():
        out[k] = merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def configured(config, overrides: dict):
    """The source config with `overrides`; nested dict overrides merge into nested sections."""
    if not any(isinstance(v, dict) for v in overrides.values()):
        return dataclasses.replace(config, **overrides)
    return type(config)(**merge(dataclasses.asdict(config), overrides))


def load_home(home: HomeSpec, source: SceneSource, params) -> SceneData:
    """Step: one home's capture, checked (`params`: the `panofloor.input` section)."""
    s = as_settings(params, InputSettings)
    if home.overrides:
        try:
            config = configured(source.config, home.overrides)
        except TypeError as err:  # a wrong key is the whole batch's problem, not one home's
            raise ConfigError(f"home '{home.name}': scene source {type(source).__name__} "
                              f"has no setting {sorted(home.overrides)} ({err})") from err
        source = type(source)(config)
    data = source.load()
    if s.per_room:
        data = per_room(data, s.per_room)
    check_capture(data, home.name, s.inside_tolerance)
    data.meta = {**data.meta, "home": home.name}
    return data


def per_room(data: SceneData, n: int) -> SceneData:
    """The scene with the first `n` panoramas of each room (those the source marks primary in
    meta["panoramas"] first, as ZInD does; then in order); panoramas in no room are left out."""
    meta = data.meta.get("panoramas") or []
    primary = [bool(meta[i].get("is_primary")) if i < len(meta) and isinstance(meta[i], dict) else False
               for i in range(len(data.panoramas))]
    order = sorted(range(len(data.panoramas)), key=lambda i: (not primary[i], i))
    keep, count = [], {}
    for i in order:
        room = int(data.panoramas[i].room_id)
        if room >= 0 and count.get(room, 0) < n:
            count[room] = count.get(room, 0) + 1
            keep.append(i)
    keep.sort()
    out = dataclasses.replace(data, panoramas=[data.panoramas[i] for i in keep])
    if meta and len(meta) == len(data.panoramas):
        out.meta = {**data.meta, "panoramas": [meta[i] for i in keep]}
    return out


def check_capture(data: SceneData, home: str, tolerance: float = 0.3) -> None:
    """One clear InputError for a capture the flow cannot use."""
    if not data.panoramas:
        raise InputError(f"home '{home}': no panoramas; panofloor needs at least one per room")
    for i, pano in enumerate(data.panoramas):
        name = pano.name or f"{home}/panorama{i}"
        h, w = pano.image.shape[:2]
        if w != 2 * h:
            raise InputError(f"{name}: equirectangular image must be twice as wide as high, "
                             f"got {w}x{h}")
        pose = None if pano.pose is None else np.asarray(pano.pose, float)
        if pose is None or pose.shape != (4, 4) or not np.isfinite(pose).all() \
                or not np.allclose(pose[3], [0, 0, 0, 1]):
            raise InputError(f"{name}: missing or invalid pose (need a 4x4 T_world_pano); "
                             "panofloor fuses panoramas by their poses")
    if data.floorplan is not None and data.floorplan.rooms:
        outside = cameras_outside(data.floorplan, [p.pose for p in data.panoramas], tolerance)
        if outside:
            names = ", ".join(data.panoramas[i].name or f"panorama{i}" for i in outside)
            raise InputError(f"home '{home}': camera of {names} lies outside every room of the "
                             "floorplan; check its pose")


def cameras_outside(floorplan: Floorplan, poses, tolerance: float) -> list[int]:
    rooms = [Polygon(r.polygon).buffer(tolerance) for r in floorplan.rooms if len(r.polygon) >= 3]
    return [i for i, T in enumerate(poses)
            if not any(room.contains(Point(T[0][3], T[1][3])) for room in rooms)]
