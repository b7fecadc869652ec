import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TOY = os.path.join(ROOT, "tests", "engine", "toy")
if TOY not in sys.path:
    sys.path.insert(0, TOY)


@pytest.fixture(autouse=True)
def _isolated_cache(tmp_path, monkeypatch):
    """Every test gets its own cache directory unless it sets one."""
    monkeypatch.setenv("DOORWAY_CACHE", str(tmp_path / "cache"))


def compose(overrides, extra_search_path=None):
    """Compose the project config as `doorway run` would (plugins registered first)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_module

    from engine.registry import registry

    registry().register_configs()
    overrides = list(overrides)
    if extra_search_path:
        overrides.append(f"hydra.searchpath=[file://{extra_search_path}]")
    with initialize_config_module(config_module="conf", version_base="1.3"):
        return hydra_compose(config_name="config", overrides=overrides)
