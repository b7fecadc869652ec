"""Training data for `doorway train`: the synthetic homes of a scene suite split, loaded through
the panofloor flow's own `homes` and `scene` steps so the step cache is shared with `doorway run
flow=panofloor` (a home generated once, by either, is a cache hit for both), plus extra panoramas
rendered at random positions inside each room.

    homes = load_split("train")                    # list[TrainHome], one per home of the split
    homes = load_split("val", limit=2, overrides=["panofloor.homes.set.panoramas.width=64"])
    extra = random_panoramas(homes[0], renderer, per_room=4, width=512, rng=rng)

The composed config is the panofloor preset with `panofloor.homes.suite/split` set, no extra
seeds, and `overrides` (Hydra syntax) on top; `limit` keeps the first N homes *without* changing
the `homes` step's parameters (only those N scene elements run), so a partial load still shares
the cache entries of the full split.
"""

from __future__ import annotations

import dataclasses
import os
import sys
from collections.abc import Sequence

import numpy as np

from engine.artifacts import Floorplan, Panorama, SceneData
from engine.errors import ConfigError


@dataclasses.dataclass
class TrainHome:
    """One home of a split: the scene source's output and its panoramas as plain arrays."""

    name: str
    data: SceneData
    images: list[np.ndarray]  # HxWx3 float32 RGB [0, 1]
    ranges: list[np.ndarray]  # HxW float32 ground-truth range (metres, 0 = invalid)
    poses: list[np.ndarray]  # 4x4 float64 T_world_pano

    @property
    def floorplan(self) -> Floorplan | None:
        return self.data.floorplan


def add_data_arguments(p, *, views_per_room: int, render_width: int,
                       render_help: str = "width of those renders") -> None:
    """The options every `doorway train` network trainer shares: which homes (`load_split`),
    extra views per room (`random_panoramas`), the step cache, data overrides, threads."""
    p.add_argument("--suite", default="homes", help="scene suite (conf/suite/NAME.yaml)")
    p.add_argument("--homes", default="train", help="training split of the suite")
    p.add_argument("--val-homes", default="val", help="validation split ('' to skip)")
    p.add_argument("--limit", type=int, default=0, help="first N homes of the training split (0: all)")
    p.add_argument("--val-limit", type=int, default=0, help="first N validation homes (0: all)")
    p.add_argument("--views-per-room", type=int, default=views_per_room,
                   help="extra panoramas rendered at random positions in each room")
    p.add_argument("--render-width", type=int, default=render_width, help=render_help)
    p.add_argument("--threads", type=int, default=2, help="torch CPU threads")
    p.add_argument("--cache-dir", default=None, help="step cache (default: the config's cache_dir)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="Hydra override of the data config (the panofloor preset), repeatable, "
                        "e.g. panofloor.homes.set.panoramas.width=64")


def training_homes(args, log) -> list[TrainHome]:
    """The `--homes` split as `add_data_arguments` options name it; a ConfigError when none is
    usable."""
    log(f"loading split '{args.homes}' of suite '{args.suite}'")
    homes = load_split(args.homes, suite=args.suite, limit=args.limit or None, overrides=args.set,
                       cache_dir=args.cache_dir)
    if not homes:
        raise ConfigError(f"suite '{args.suite}' split '{args.homes}': no usable homes to train on")
    return homes


def validation_homes(args, log) -> list[TrainHome]:
    """The `--val-homes` split ([] when it is '')."""
    if not args.val_homes:
        return []
    log(f"validating on split '{args.val_homes}'")
    return load_split(args.val_homes, suite=args.suite, limit=args.val_limit or None,
                      overrides=args.set, cache_dir=args.cache_dir)


def panofloor_config(split: str, *, suite: str = "homes", overrides: Sequence[str] = (),
                     cache_dir: str | None = None):
    """The composed `flow=panofloor` config that `doorway run` would use for this split."""
    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    from engine.cli import CONFIG_MODULE, CONFIG_NAME
    from engine.registry import registry

    registry().register_configs()
    base = ["flow=panofloor", f"panofloor.homes.suite={suite}", f"panofloor.homes.split={split}",
            "panofloor.homes.seeds=[]", "panofloor.tour.enabled=false", "record.enabled=false"]
    if cache_dir:
        base.append(f"cache_dir={os.path.abspath(cache_dir)}")
    if GlobalHydra.instance().is_initialized():  # e.g. called from inside a Hydra app
        GlobalHydra.instance().clear()
    try:
        with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
            return compose(config_name=CONFIG_NAME, overrides=base + list(overrides))
    except (HydraException, OmegaConfBaseException) as err:
        raise ConfigError(f"training data config ({' '.join(list(overrides)) or 'no overrides'}): "
                          f"{str(err).splitlines()[0]}") from None


def load_split(split: str, *, suite: str = "homes", limit: int | None = None,
               overrides: Sequence[str] = (), cache_dir: str | None = None,
               workers: int = 2, quiet: bool = True) -> list[TrainHome]:
    """Every home of `suite`'s `split` (train | val | test | all), first `limit` only if given.
    Homes the scene step marks as unusable are left out (named on stderr)."""
    from engine.cache import Cache
    from engine.execute import RunState
    from engine.runner import build_flow

    cfg = panofloor_config(split, suite=suite, overrides=overrides, cache_dir=cache_dir)
    flow = build_flow(cfg)
    state = RunState(flow, Cache(cfg.cache_dir, "on"), seed=int(cfg.seed))
    for name in [s.name for s in state.plan(["homes"])]:
        state.run_step(flow.steps[name])
    step = flow.steps["scene"]
    items = state.map_items(step)
    if limit:
        items = items[: int(limit)]
    scenes = _run_elements(state, step, items, workers)
    homes = []
    for data in scenes:
        if data.meta.get("error"):
            print(f"warning: home '{data.name}' left out: {data.meta['error']}", file=sys.stderr)
            continue
        homes.append(as_train_home(data))
        if not quiet:
            print(f"  {homes[-1].name}: {len(homes[-1].images)} panoramas", file=sys.stderr)
    return homes


def _run_elements(state, step, items, workers: int) -> list[SceneData]:
    """The scene step's elements with their flow keys (cache hits load, misses generate)."""
    if workers <= 1 or len(items) <= 1:
        return [state.run_element(step, i, item, key) for i, item, key in items]
    import concurrent.futures as cf

    with cf.ThreadPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(lambda x: state.run_element(step, *x), items))


def as_train_home(data: SceneData) -> TrainHome:
    panos = [p for p in data.panoramas if p.depth is not None]
    return TrainHome(
        name=data.meta.get("home", data.name), data=data,
        images=[np.asarray(p.image, np.float32) for p in panos],
        ranges=[np.asarray(p.depth, np.float32) for p in panos],
        poses=[np.asarray(p.pose, np.float64) for p in panos],
    )


def random_panoramas(home: TrainHome, renderer, *, per_room: int, width: int,
                     rng: np.random.Generator, height_range=(1.2, 1.8), clearance: float = 0.4,
                     max_tries: int = 30) -> list[Panorama]:
    """`per_room` panoramas per GT room from random gravity-aligned poses (random yaw, camera
    height in `height_range`) at least `clearance` metres from walls and clutter, rendered with
    `renderer.render_panorama`; a render with misses or a surface closer than `clearance / 2`
    (the camera sits in furniture the floorplan does not list) is drawn again."""
    from shapely.geometry import Point, Polygon
    from shapely.ops import unary_union

    from engine.geometry import yaw_pose

    scene = home.data.scene
    if scene is None or home.floorplan is None or per_room <= 0:
        return []
    clutter = unary_union([Polygon(c).buffer(clearance) for c in home.floorplan.clutter
                           if len(c) >= 3]) if home.floorplan.clutter else None
    out = []
    for room in home.floorplan.rooms:
        free = Polygon(room.polygon).buffer(-clearance)
        if clutter is not None:
            free = free.difference(clutter)
        if free.is_empty or free.area < 0.05:
            continue
        x0, y0, x1, y1 = free.bounds
        made = 0
        for _ in range(max_tries * per_room):
            if made == per_room:
                break
            p = rng.uniform((x0, y0), (x1, y1))
            if not free.contains(Point(*p)):
                continue
            pose = yaw_pose(np.array([p[0], p[1], rng.uniform(*height_range)]),
                            rng.uniform(-np.pi, np.pi))
            pano = renderer.render_panorama(scene, width, pose)
            depth = np.asarray(pano.depth)
            if np.mean(depth <= 0) > 0.001 or np.quantile(depth[depth > 0], 0.002) < clearance / 2:
                continue
            pano.name = f"{home.name}/room{room.room_id}/random{made}"
            pano.room_id = room.room_id
            out.append(pano)
            made += 1
    return out
