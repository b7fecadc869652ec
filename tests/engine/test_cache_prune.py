"""`doorway cache prune`: age and size limits, least recently used first, map entries removed
with their elements, abandoned write folders cleaned, dry runs touching nothing."""

import os
import time

import numpy as np
import pytest

from engine import cache as cache_mod
from engine.artifacts import Blob
from engine.cache import Cache, entries, parse_age, parse_size, prune
from engine.cli import main
from engine.errors import ConfigError


def _put(c: Cache, key: str, kib: int, age_s: float, step: str = "s", now: float = 0.0):
    c.put(key, {"a": np.zeros(kib * 256, np.float32)}, {"step": step})
    meta = os.path.join(c.path(key), "meta.json")
    os.utime(meta, (now - age_s, now - age_s))


@pytest.fixture
def filled(tmp_path):
    now = time.time()
    c = Cache(str(tmp_path / "c"))
    for i, age in enumerate([10 * 86400, 5 * 86400, 3600, 60]):  # k0 oldest ... k3 newest
        _put(c, f"k{i}" + "0" * 30, kib=100, age_s=age, now=now)
    return c, now


def test_prune_by_age_removes_only_entries_unused_that_long(filled):
    c, now = filled
    report = prune(c.root, older_than_s=parse_age("2d"), now=now)
    assert sorted(e.key[:2] for e in report.removed) == ["k0", "k1"]
    assert not c.exists("k0" + "0" * 30) and not c.exists("k1" + "0" * 30)
    assert c.exists("k2" + "0" * 30) and c.exists("k3" + "0" * 30)


def test_prune_by_size_removes_least_recently_used_first_and_a_read_counts_as_use(filled):
    c, now = filled
    c.get("k0" + "0" * 30)  # the oldest entry is read now: it becomes the most recent
    one = entries(c.root)[0].bytes
    report = prune(c.root, max_bytes=2 * one + one // 2)
    assert sorted(e.key[:2] for e in report.removed) == ["k1", "k2"]
    assert report.kept_bytes <= 2 * one + one // 2
    assert c.exists("k0" + "0" * 30) and c.exists("k3" + "0" * 30)


def test_a_map_entry_goes_with_its_elements(tmp_path):
    now = time.time()
    c = Cache(str(tmp_path / "c"))
    _put(c, "e0" + "0" * 30, kib=10, age_s=9 * 86400, now=now)
    _put(c, "e1" + "0" * 30, kib=10, age_s=60, now=now)
    c.put("m0" + "0" * 30, Blob(data={"elements": ["e0" + "0" * 30, "e1" + "0" * 30]}),
          {"step": "m", "map": True})
    report = prune(c.root, older_than_s=86400, now=now)
    assert sorted(e.key[:2] for e in report.removed) == ["e0", "m0"]
    assert not c.exists("m0" + "0" * 30) and c.exists("e1" + "0" * 30)


def test_dry_run_removes_nothing_and_abandoned_write_folders_are_cleaned(filled):
    c, now = filled
    stale = os.path.join(c.root, "tmp", "abcd1234-dead")
    os.makedirs(stale)
    os.utime(stale, (now - 2 * 86400, now - 2 * 86400))
    fresh = os.path.join(c.root, "tmp", "abcd1234-live")  # a writer at work right now
    os.makedirs(fresh)
    before = {e.key for e in entries(c.root)}
    report = prune(c.root, max_bytes=0, dry_run=True, now=now)
    assert len(report.removed) == 4 and report.stale_tmp == 1
    assert {e.key for e in entries(c.root)} == before and os.path.isdir(stale)
    prune(c.root, max_bytes=0, now=now)
    assert entries(c.root) == [] and not os.path.exists(stale) and os.path.isdir(fresh)


@pytest.mark.parametrize("text,expected", [("20G", 20 * 1024 ** 3), ("500M", 500 * 1024 ** 2),
                                           ("1.5k", 1536), ("123", 123), ("2GiB", 2 * 1024 ** 3)])
def test_parse_size(text, expected):
    assert parse_size(text) == expected


@pytest.mark.parametrize("bad", ["twenty", "-1G", "5X", ""])
def test_bad_sizes_and_ages_name_the_value_and_the_form(bad):
    with pytest.raises(ConfigError, match=f"size '{bad}' is not a size; write e.g. 20G"):
        parse_size(bad)
    with pytest.raises(ConfigError, match=f"age '{bad}' is not an age; write e.g. 7d"):
        parse_age(bad)


def test_cli_info_and_prune(filled, capsys):
    c, _ = filled
    assert main(["cache", "info", "--dir", c.root]) == 0
    assert "4 entries" in capsys.readouterr().out
    assert main(["cache", "prune", "--dir", c.root, "--older-than", "2d"]) == 0
    assert "removed 2 entries" in capsys.readouterr().out
    assert len(entries(c.root)) == 2


def test_cli_prune_without_a_limit_or_with_a_missing_dir_is_one_error_line(tmp_path, capsys):
    assert main(["cache", "prune", "--dir", str(tmp_path)]) == 2
    assert "needs a limit: --max-size" in capsys.readouterr().err
    assert main(["cache", "info", "--dir", str(tmp_path / "nope")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "does not exist" in err


def test_read_only_cache_is_still_readable(filled, monkeypatch):
    c, _ = filled

    def refuse(*a, **k):
        raise PermissionError("read-only file system")

    monkeypatch.setattr(cache_mod.os, "utime", refuse)
    assert c.get("k3" + "0" * 30)["a"].shape == (100 * 256,)
