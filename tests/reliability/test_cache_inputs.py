"""The step cache sees the files a loader reads: an edited, added or removed file recomputes the
loader step and what depends on it, and nothing else."""

import os

import pytest
from omegaconf import OmegaConf

from engine.registry import registry


def _loaders():
    return [s for s in registry().all() if s.stage == "scene_source" and s.fixture]


def _fixture(spec, tmp_path) -> dict:
    import importlib

    module, _, attr = spec.fixture.rpartition(".")
    return getattr(importlib.import_module(module), attr)(str(tmp_path))


def _files(settings: dict) -> list[str]:
    roots = [v for k, v in settings.items() if isinstance(v, str) and os.path.exists(v)]
    found = []
    for root in roots:
        folder = root if os.path.isdir(root) else os.path.dirname(root)
        found += [os.path.join(r, f) for r, _, names in os.walk(folder) for f in names]
    return sorted(set(found))


@pytest.mark.parametrize("spec", _loaders(), ids=lambda s: s.name)
def test_every_loader_fingerprints_what_it_reads(spec, tmp_path):
    settings = _fixture(spec, tmp_path)
    node = OmegaConf.create(settings)
    before = spec.settings_fingerprint(node)
    assert before, f"{spec}: its cache key ignores the files it reads"
    victim = _files(settings)[-1]
    with open(victim, "ab") as f:  # edited
        f.write(b"\0")
    edited = spec.settings_fingerprint(node)
    assert edited != before
    extra = os.path.join(os.path.dirname(victim), "added.bin")
    with open(extra, "wb") as f:  # added
        f.write(b"x")
    added = spec.settings_fingerprint(node)
    assert added != edited
    os.remove(extra)  # removed again
    assert spec.settings_fingerprint(node) == edited


def test_content_fingerprint_sees_what_stat_cannot(tmp_path):
    from engine.versioning import path_fingerprint

    f = tmp_path / "pano.jpg"
    f.write_bytes(b"abcd")
    st = os.stat(f)
    stat_before, content_before = path_fingerprint(str(tmp_path)), path_fingerprint(str(tmp_path), "content")
    f.write_bytes(b"abce")  # same size, and the mtime put back: `stat` cannot tell
    os.utime(f, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert path_fingerprint(str(tmp_path)) == stat_before
    assert path_fingerprint(str(tmp_path), "content") != content_before


def compose(overrides):
    from hydra import compose as hydra_compose
    from hydra import initialize_config_module

    registry().register_configs()
    with initialize_config_module(config_module="conf", version_base="1.3"):
        return hydra_compose(config_name="config", overrides=list(overrides))


def _keys(overrides):
    from engine.dag import compute_keys
    from engine.runner import build_flow
    flow = build_flow(compose(overrides))
    fingerprint = "content" if "cache.fingerprint=content" in overrides else "stat"
    compute_keys(flow, fingerprint)
    return {name: step.key for name, step in flow.steps.items()}


@pytest.mark.parametrize("fingerprint", ["stat", "content"])
def test_an_edited_panorama_recomputes_the_loader_and_below_only(tmp_path, fingerprint):
    from plugins.loaders.testing.fixtures import zind_fixture

    path = zind_fixture(str(tmp_path))["path"]
    overrides = ["flow=panofloor", "scene_source=zind", f"scene_source.path={path}",
                 f"cache.fingerprint={fingerprint}"]
    before = _keys(overrides)
    assert _keys(overrides) == before  # stable while nothing changes
    pano = sorted(os.path.join(r, f) for r, _, names in os.walk(path) for f in names
                  if f.endswith((".jpg", ".png")))[0]
    with open(pano, "r+b") as f:  # one byte flipped, size kept
        f.seek(-3, os.SEEK_END)
        byte = f.read(1)
        f.seek(-3, os.SEEK_END)
        f.write(bytes([byte[0] ^ 0xFF]))
    after = _keys(overrides)
    changed = {name for name in before if before[name] != after[name]}
    assert "scene" in changed and "homes" not in changed
    assert changed == {"scene"} | _below(overrides, "scene")


def _below(overrides, name):
    from engine.runner import build_flow
    flow = build_flow(compose(overrides))
    out, todo = set(), [name]
    while todo:
        for down in flow.downstream(todo.pop()):
            if down not in out:
                out.add(down)
                todo.append(down)
    return out


def test_a_batch_of_zind_folders_keys_on_each_folders_files(tmp_path):
    """`panofloor.homes.overrides=[{path: A}, {path: B}]`: an edit under B changes the batch key."""
    from flows.panofloor import homes_params
    from plugins.loaders.testing.fixtures import zind_fixture

    a = zind_fixture(str(tmp_path / "a"))["path"]
    b = zind_fixture(str(tmp_path / "b"))["path"]
    source = compose(["flow=panofloor", "scene_source=zind", f"scene_source.path={a}"]).scene_source
    homes = {"overrides": [{"path": a}, {"path": b}], "seeds": []}
    before = homes_params(homes, source)
    assert homes_params(homes, source) == before
    with open(os.path.join(b, "zind_data.json"), "a") as f:
        f.write(" ")
    assert homes_params(homes, source) != before
