"""Benchmarks report the hypervisor's stolen CPU share next to the load average."""

import math

from flows.bench import BenchResult, steal_share


def test_steal_share_from_counters():
    start = [100, 0, 50, 800, 0, 0, 0, 50]
    end = [200, 0, 100, 900, 0, 0, 0, 150]  # 350 jiffies elapsed, 100 of them stolen
    assert steal_share(start, end) == 100 / 350
    assert math.isnan(steal_share(None, end)) and math.isnan(steal_share(start, start))


def test_markdown_names_the_steal_only_when_known():
    r = BenchResult("x")
    r.add("a", 1.0, "ms")
    assert "stolen" not in r.markdown("doorway bench x")
    r.steal = 0.25
    assert "25 % of the CPU time stolen by the hypervisor" in r.markdown("doorway bench x")
