"""The built viewer bundle, its installation into a tour folder, and `doorway view` serving it."""

import filecmp
import json
import os
import re
import shutil
import subprocess
import urllib.request
from pathlib import Path

import pytest

from engine.cli import main as cli_main
from engine.errors import ConfigError, InputError
from flows import view

VIEWER = Path(__file__).resolve().parents[2] / "viewer"
SOURCES = {"index.html": "index.html", "app.js": "viewer/app.js", "minimap.js": "viewer/minimap.js",
           "style.css": "viewer/style.css"}


def bundle_files(root: Path) -> dict:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_bundle_matches_sources_and_locked_three():
    bundle = VIEWER / "bundle"
    for src, dst in SOURCES.items():
        assert (VIEWER / "src" / src).read_bytes() == (bundle / dst).read_bytes(), \
            f"viewer/bundle/{dst} is stale: run viewer/build.sh"
    locked = json.loads((VIEWER / "package-lock.json").read_text())["packages"]["node_modules/three"]["version"]
    assert json.loads((bundle / "viewer" / "build.json").read_text())["three"] == locked
    revision = re.search(r"REVISION = '(\d+)'", (bundle / "viewer/lib/three.core.js").read_text()).group(1)
    assert locked.split(".")[1] == revision  # three 0.R.x carries REVISION 'R'
    assert "three" in json.loads((VIEWER / "package.json").read_text())["dependencies"]


@pytest.mark.skipif(shutil.which("node") is None or not (VIEWER / "node_modules" / "three").is_dir(),
                    reason="needs node and viewer/node_modules (npm ci in viewer/)")
def test_build_reproduces_the_committed_bundle(tmp_path):
    subprocess.run(["node", str(VIEWER / "build.mjs"), str(tmp_path / "out")], check=True, capture_output=True)
    assert bundle_files(tmp_path / "out") == bundle_files(VIEWER / "bundle")


def test_install_viewer_copies_the_bundle_and_its_imports_resolve(tmp_path):
    written = view.install_viewer(tmp_path)
    assert {p.relative_to(tmp_path).as_posix() for p in written} == set(bundle_files(VIEWER / "bundle"))
    html = (tmp_path / "index.html").read_text()
    imports = json.loads(re.search(r'<script type="importmap">(.*?)</script>', html, re.S).group(1))["imports"]
    assert (tmp_path / imports["three"]).is_file()
    assert (tmp_path / imports["three/addons/"] / "webxr" / "VRButton.js").is_file()
    for ref in re.findall(r'(?:src|href)="(viewer/[^"]+)"', html):
        assert (tmp_path / ref).is_file(), ref
    for ref in re.findall(r"from '\./([^']+)'", (tmp_path / "viewer/app.js").read_text()):
        assert (tmp_path / "viewer" / ref).is_file(), ref
    assert not re.search(r"https?://", (tmp_path / "viewer/app.js").read_text() + html)  # no CDN


def test_install_viewer_without_a_built_bundle_says_how_to_build(tmp_path, monkeypatch):
    monkeypatch.setattr(view, "VIEWER_BUNDLE", tmp_path / "nothing")
    with pytest.raises(ConfigError, match="viewer/build.sh"):
        view.install_viewer(tmp_path)


def test_find_tour_in_a_run_directory_or_the_tour_folder(tmp_path):
    (tmp_path / "run/steps/export/tour").mkdir(parents=True)
    (tmp_path / "run/steps/export/tour/tour.json").write_text("{}")
    assert view.find_tour(tmp_path / "run") == tmp_path / "run/steps/export/tour"
    assert view.find_tour(tmp_path / "run/steps/export/tour") == tmp_path / "run/steps/export/tour"
    (tmp_path / "other/tour").mkdir(parents=True)  # a tour folder without tour.json is no tour
    with pytest.raises(InputError, match="no tour.json under"):
        view.find_tour(tmp_path / "other")
    (tmp_path / "other/older/walk").mkdir(parents=True)
    (tmp_path / "other/older/walk/tour.json").write_text("{}")
    (tmp_path / "other/newer/walk").mkdir(parents=True)
    (tmp_path / "other/newer/walk/tour.json").write_text("{}")
    os.utime(tmp_path / "other/older/walk/tour.json", (1, 1))
    assert view.find_tour(tmp_path / "other") == tmp_path / "other/newer/walk"  # the newest export
    with pytest.raises(InputError, match="does not exist"):
        view.find_tour(tmp_path / "missing")


def test_view_without_a_tour_prints_one_error_line(tmp_path, capsys):
    assert cli_main(["view", str(tmp_path), "--no-open"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: no tour.json under") and "\n" not in err


def fetch(url, headers=None):
    with urllib.request.urlopen(urllib.request.Request(url, headers=headers or {}), timeout=10) as r:
        return r.status, dict(r.headers), r.read()


def test_serve_tour_binds_localhost_and_serves_byte_ranges(tmp_path):
    (tmp_path / "tour.json").write_text('{"version": 1}')
    (tmp_path / "clip.mp4").write_bytes(bytes(range(256)) * 4)
    server, url = view.serve_tour(tmp_path)
    try:
        assert server.server_address[0] == "127.0.0.1" and url.startswith("http://127.0.0.1:")
        status, headers, body = fetch(url + "tour.json")
        assert status == 200 and json.loads(body) == {"version": 1}
        status, headers, body = fetch(url + "clip.mp4", {"Range": "bytes=10-19"})
        assert status == 206 and body == bytes(range(10, 20))
        assert headers["Content-Range"] == "bytes 10-19/1024" and headers["Content-Type"] == "video/mp4"
        status, _, body = fetch(url + "clip.mp4", {"Range": "bytes=-6"})
        assert status == 206 and body == bytes(range(250, 256))
        with pytest.raises(urllib.error.HTTPError) as err:
            fetch(url + "clip.mp4", {"Range": "bytes=5000-"})
        assert err.value.code == 416
    finally:
        server.shutdown()
        server.server_close()


def test_doorway_view_installs_the_viewer_and_serves_it(tmp_path, monkeypatch, capsys):
    tour = tmp_path / "run/export/tour"
    tour.mkdir(parents=True)
    (tour / "tour.json").write_text('{"version": 1}')
    seen = {}

    def interrupt():  # stands in for Ctrl-C once the page has been fetched
        url = capsys.readouterr().out.split(" at ")[1].split()[0]
        seen["index"] = fetch(url)[2]
        raise KeyboardInterrupt

    monkeypatch.setattr(view, "_wait_for_interrupt", interrupt)
    assert view.main([str(tmp_path / "run"), "--port", "0", "--no-open"]) == 0
    assert seen["index"] == (VIEWER / "bundle/index.html").read_bytes()
    assert filecmp.cmp(tour / "viewer/app.js", VIEWER / "src/app.js", shallow=False)
