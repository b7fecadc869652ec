"""Training data for `doorway train`: the synthetic homes of a scene suite split, loaded through
the panofloor flow's own `homes` and `scene` steps so the step cache is shared with `doorway run
flow=panofloor` (a home generated once, by either, is a cache hit for both), plus extra panoramas
rendered at random positions inside each room. `HomesData` hands them to a trainer of `homes`
data (engine.stages.HomesTrainData; its settings: `HomesSettings`).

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
from typing import Optional

import numpy as np

from engine.artifacts import Floorplan, Panorama, SceneData, failure_of
from engine.errors import ConfigError
from engine.ranges import ranged
from engine.stages import HomesTrainData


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


@dataclasses.dataclass
class HomesSettings:
    """Which homes a trainer of `homes` data learns from (flows/train/data.py): a split of a
    scene suite, loaded through the panofloor flow's cached `homes` and `scene` steps."""

    suite: str = "homes"
    """Scene suite (conf/suite/NAME.yaml)."""
    homes: str = "train"
    """Its split the trainer learns from (train | val | test | all)."""
    val_homes: str = "val"
    """Its split the card's validation figures come from ('' for none)."""
    limit: int = ranged(0, "[0, inf)")
    """First N homes of the training split (0: all)."""
    val_limit: int = ranged(0, "[0, inf)")
    """First N homes of the validation split (0: all)."""
    cache_dir: Optional[str] = None
    """Step cache (null: the run config's cache_dir, $DOORWAY_CACHE)."""
    overrides: list[str] = dataclasses.field(default_factory=list)
    """Hydra overrides of the panofloor config the homes come from, e.g.
    `panofloor.homes.set.panoramas.width=64`; on the command line give them bare (any override
    that is not a trainer setting lands here)."""


class HomesData(HomesTrainData):
    """The homes of `HomesSettings` for `Trainable.train`, loaded when first asked for; random
    views rendered with the `raycast` renderer."""

    def __init__(self, settings: HomesSettings, **kwargs):
        super().__init__(**kwargs)
        self.opts = settings
        self._renderer = None

    def homes(self, split: str) -> list[SceneData]:
        s = self.opts
        if split == "train":
            self.log(f"loading split '{s.homes}' of suite '{s.suite}'")
            homes = load_split(s.homes, suite=s.suite, limit=s.limit or None, overrides=s.overrides,
                               cache_dir=s.cache_dir)
            if not homes:
                raise ConfigError(f"suite '{s.suite}' split '{s.homes}': no usable homes to train on")
        elif split == "val":
            if not s.val_homes:
                return []
            self.log(f"validating on split '{s.val_homes}'")
            homes = load_split(s.val_homes, suite=s.suite, limit=s.val_limit or None,
                               overrides=s.overrides, cache_dir=s.cache_dir)
        else:
            raise ConfigError(f"homes data: no split role '{split}'; use train or val")
        return [h.data for h in homes]

    def random_panoramas(self, home: SceneData, per_room: int, width: int,
                         rng: np.random.Generator) -> list[Panorama]:
        if per_room <= 0:
            return []
        if self._renderer is None:
            from engine.registry import registry

            self._renderer = registry().build("renderer", "raycast")
        return random_panoramas(as_train_home(home), self._renderer, per_room=per_room,
                                width=width, rng=rng)

    def metric(self, name: str):
        from engine.registry import registry

        return registry().build("metric", name)

    def room_distances(self, home: SceneData, pose: np.ndarray, width: int) -> np.ndarray | None:
        from flows.panofloor.exact import camera_room, column_distances

        room = camera_room(home.floorplan, pose)
        return None if room is None else column_distances(room, pose, width)

    def describe(self) -> dict:
        s = self.opts
        return {"suite": s.suite, "split": s.homes, "val_split": s.val_homes,
                "overrides": list(s.overrides)}

    def settings(self) -> dict:
        return dataclasses.asdict(self.opts)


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
        if failure_of(data):
            print(f"warning: home '{data.name}' left out: {failure_of(data)}", file=sys.stderr)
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


def make_data(settings: HomesSettings, cfg, *, trainer: str, command: str,
              overrides: list[str]) -> HomesData:
    """The `homes` data of `settings` for the trainer `trainer` (its settings `cfg`), logging
    `[train NAME] ...` lines to stderr."""
    def log(msg: str) -> None:
        print(f"[train {trainer}] {msg}", file=sys.stderr, flush=True)

    return HomesData(settings, trainer=trainer, command=command, overrides=overrides, log=log)
