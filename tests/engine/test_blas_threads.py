"""The run's BLAS thread limit (`blas_threads`): applied while the flow's steps run, restored
after, validated."""

import pytest
from omegaconf import OmegaConf
from threadpoolctl import threadpool_info

from engine.artifacts import Metrics
from engine.dag import Flow
from engine.errors import ConfigError
from engine.runner import blas_thread_limit, run_flow

SEEN: list[int] = []


def blas_threads_now() -> int:
    return max(i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas")


def probe() -> Metrics:
    SEEN.append(blas_threads_now())
    return Metrics({"threads": float(SEEN[-1])})


def build(cfg) -> Flow:
    flow = Flow("probe", cfg)
    flow.step("probe", probe, metrics=True, cache=False)
    return flow


def _cfg(tmp_path, threads):
    return OmegaConf.create({"flow": {"name": "probe", "build": f"{__name__}.build"},
                             "executor": {"name": "local", "workers": 2}, "seed": 0,
                             "cache": "off", "cache_dir": str(tmp_path / "c"), "quiet": True,
                             "record": {"enabled": False}, "blas_threads": threads})


def test_the_limit_holds_inside_and_is_restored_after():
    before = blas_threads_now()
    with blas_thread_limit(1):
        assert blas_threads_now() == 1
    assert blas_threads_now() == before
    with blas_thread_limit(0):  # 0: the library's own count
        assert blas_threads_now() == before


def test_run_flow_applies_the_configured_limit_to_its_steps(tmp_path):
    SEEN.clear()
    before = blas_threads_now()
    run_flow(_cfg(tmp_path, 1), str(tmp_path / "run"))
    run_flow(_cfg(tmp_path, 0), str(tmp_path / "run0"))
    assert SEEN == [1, before] and blas_threads_now() == before


def test_a_negative_count_is_one_clear_error(tmp_path):
    with pytest.raises(ConfigError, match=r"blas_threads=-2 is out of range \[0, inf\)"):
        run_flow(_cfg(tmp_path, -2), str(tmp_path / "run"))
    assert not (tmp_path / "run").exists()  # refused before the run folder is made
