"""Schema of the run settings every flow shares (conf/config.yaml, conf/executor/*.yaml).

Checked with the flows' own sections by engine.config_check before a run starts; the YAML files
stay the source of the values. A flow's sections have their schema in the flow
(`flow.settings` in conf/flow/NAME.yaml names it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

from engine.errors import ConfigError
from engine.ranges import ranged


@dataclass
class RunSettings:
    """Top-level keys of conf/config.yaml."""

    seed: int = ranged(0, "[0, inf)")
    """Seed handed to every step (mixed with the step's own seeds)."""
    blas_threads: int = ranged(1, "[0, inf)")
    """BLAS threads per process while a flow runs (0: the library default, one per core)."""
    quiet: bool = False
    """No progress bar and no metrics table."""
    cache_dir: str = ""
    """Folder of the step cache ($DOORWAY_CACHE, else ~/.cache/doorway)."""


@dataclass
class RecordSettings:
    """`record`: what the run's MCAP recording keeps."""

    enabled: bool = True
    """Write run.mcap into the run folder."""
    images: bool = True
    """Record pixels (false: poses, metrics and decisions only)."""
    downscale: int = ranged(1, "[1, inf)")
    """Integer factor by which recorded images and depth are shrunk."""
    cached: bool = True
    """Also record steps whose results come from the cache."""


@dataclass
class LocalExecutorSettings:
    """conf/executor/local.yaml: an in-process thread pool."""

    name: str = "local"
    """Executor name."""
    workers: int = ranged(2, "[1, inf)")
    """Steps and map elements run at the same time."""


@dataclass
class PrefectExecutorSettings:
    """conf/executor/prefect.yaml: each step a Prefect task inside a Prefect flow run."""

    name: str = "prefect"
    """Executor name."""
    task_runner: str = "thread"
    """thread | dask."""
    workers: int = ranged(4, "[1, inf)")
    """Tasks run at the same time."""
    retries: int = ranged(0, "[0, inf)")
    """Retries of a failed task."""
    retry_delay_s: float = ranged(0, "[0, inf)")
    """Seconds between retries."""
    dask_address: Optional[str] = None
    """Scheduler address for task_runner=dask; null starts a local cluster."""


@dataclass(frozen=True)
class ByKey:
    """The schema of a section that depends on one of its values (an executor's `name`, a
    structure's `kind`): `options[value]`, else `default` (None: nothing to check)."""

    key: str
    options: dict
    default: Optional[type] = None

    def pick(self, node) -> Optional[type]:
        value = node.get(self.key) if hasattr(node, "get") else None
        return self.options.get(str(value), self.default)

    def classes(self) -> list:
        """Every schema this can pick."""
        return list(dict.fromkeys([*self.options.values(), *([self.default] if self.default else [])]))


EXECUTORS = ByKey("name", {"local": LocalExecutorSettings, "prefect": PrefectExecutorSettings})
"""The executor's schema by its `name` (a name the runner refuses is its error, not checked here)."""


def as_settings(value: Any, schema: Any) -> Any:
    """`value` (a section's mapping, a DictConfig, or already an instance) as an instance of its
    settings dataclass (`schema`, or the one a ByKey picks): the keys it lacks take the schema's
    defaults, nested sections become their dataclasses. Steps read their params through this,
    so a default lives in the schema alone; a key the schema lacks is a ConfigError."""
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    cls = schema.pick(value) if isinstance(schema, ByKey) else schema
    if cls is None:
        raise ConfigError(f"no settings schema for {value!r}")
    if isinstance(value, cls):
        return value
    try:
        return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(cls), value or {}))
    except OmegaConfBaseException as err:
        key = getattr(err, "full_key", None)
        where = f"{cls.__name__}.{key}" if key else cls.__name__
        raise ConfigError(f"{where}: {str(err).splitlines()[0]}") from None


ROOT = RunSettings
"""Schema of the top-level keys themselves."""

SECTIONS = {"record": RecordSettings, "executor": EXECUTORS}
"""Schema of each top-level section: a dataclass, or a ByKey choosing one."""
