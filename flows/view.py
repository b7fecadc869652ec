"""`doorway view RUN_DIR [--port N] [--no-open]`: serve an exported tour and its WebXR viewer.

The viewer is a static web app (viewer/src + three.js from the npm registry) whose built copy lives
in viewer/bundle/ (committed; `viewer/build.sh` regenerates it). `install_viewer` copies that bundle
into a tour folder next to tour.json; the tour exporter calls it, and `doorway view` calls it again
so an older export gets the current viewer. Serving binds 127.0.0.1 only.
"""

from __future__ import annotations

import argparse
import functools
import http.server
import os
import re
import shutil
import threading
from pathlib import Path

from engine.errors import ConfigError, InputError

VIEWER_BUNDLE = Path(__file__).resolve().parent.parent / "viewer" / "bundle"
TOUR_FILE = "tour.json"
HOST = "127.0.0.1"


def install_viewer(tour_dir: str | os.PathLike) -> list[Path]:
    """Copy the built viewer (index.html + viewer/) into `tour_dir`; returns the files written."""
    tour_dir = Path(tour_dir)
    if not (VIEWER_BUNDLE / "index.html").is_file():
        raise ConfigError(f"the built viewer is missing at {VIEWER_BUNDLE}",
                          hint="run viewer/build.sh to build it")
    if not tour_dir.is_dir():
        raise InputError(f"tour folder {tour_dir} does not exist")
    written = []
    for src in sorted(VIEWER_BUNDLE.rglob("*")):
        if src.is_file():
            dst = tour_dir / src.relative_to(VIEWER_BUNDLE)
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, dst)
            written.append(dst)
    return written


def find_tour(run_dir: str | os.PathLike) -> Path:
    """The folder holding tour.json: `run_dir` itself, or the newest tour.json under it (the
    exporter writes <step>/tour/tour.json; its folder name is configurable)."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise InputError(f"run directory {run_dir} does not exist",
                         hint="pass the output folder of a `doorway run flow=panofloor` run")
    if (run_dir / TOUR_FILE).is_file():
        return run_dir
    found = [p for p in run_dir.rglob(TOUR_FILE) if p.is_file()]
    if not found:
        raise InputError(f"no {TOUR_FILE} under {run_dir}",
                         hint="run `doorway run flow=panofloor` first, then view its run directory")
    return max(found, key=lambda p: p.stat().st_mtime).parent


class _TourHandler(http.server.SimpleHTTPRequestHandler):
    """Static files with HTTP Range support (browsers seek and stream MP4 with byte ranges)."""

    extensions_map = {**http.server.SimpleHTTPRequestHandler.extensions_map,
                      ".js": "text/javascript", ".mjs": "text/javascript", ".mp4": "video/mp4",
                      ".json": "application/json"}

    def send_head(self):
        match = re.fullmatch(r"bytes=(\d*)-(\d*)", self.headers.get("Range", "").strip())
        path = Path(self.translate_path(self.path))
        if match is None or not path.is_file():
            return super().send_head()
        size = path.stat().st_size
        first, last = match.groups()
        if first == "":  # suffix range: the last N bytes
            start, end = max(size - int(last or 0), 0), size - 1
        else:
            start, end = int(first), min(int(last) if last else size - 1, size - 1)
        if start >= size or start > end:
            self.send_response(416)
            self.send_header("Content-Range", f"bytes */{size}")
            self.end_headers()
            return None
        f = open(path, "rb")  # noqa: SIM115 - returned to SimpleHTTPRequestHandler, which closes it
        f.seek(start)
        self.send_response(206)
        self.send_header("Content-Type", self.guess_type(str(path)))
        self.send_header("Content-Range", f"bytes {start}-{end}/{size}")
        self.send_header("Content-Length", str(end - start + 1))
        self.send_header("Accept-Ranges", "bytes")
        self.end_headers()
        self._range_left = end - start + 1
        return f

    def copyfile(self, source, outputfile):
        left = getattr(self, "_range_left", None)
        if left is None:
            return super().copyfile(source, outputfile)
        self._range_left = None
        while left > 0:
            chunk = source.read(min(left, 1 << 16))
            if not chunk:
                break
            outputfile.write(chunk)
            left -= len(chunk)

    def end_headers(self):
        self.send_header("Cache-Control", "no-store")  # a re-export must not show stale files
        super().end_headers()

    def log_message(self, format, *args):  # noqa: A002 - the base class's name
        pass  # the browser's requests would drown the one line that matters (the URL)


def serve_tour(tour_dir: str | os.PathLike, port: int = 0):
    """Start serving `tour_dir` on 127.0.0.1:`port` (0 = any free port) in a daemon thread.
    Returns (server, url); stop with server.shutdown() and server.server_close()."""
    handler = functools.partial(_TourHandler, directory=str(tour_dir))
    try:
        server = http.server.ThreadingHTTPServer((HOST, port), handler)
    except OSError as err:
        raise ConfigError(f"cannot listen on {HOST}:{port}: {err.strerror}",
                          hint="pick another --port") from None
    server.daemon_threads = True
    threading.Thread(target=server.serve_forever, name="doorway-view", daemon=True).start()
    return server, f"http://{HOST}:{server.server_address[1]}/"


def _wait_for_interrupt() -> None:
    threading.Event().wait()  # interruptible by Ctrl-C; the server runs in its own thread


def main(args: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="doorway view",
                                     description="Serve an exported tour with its WebXR viewer.")
    parser.add_argument("run_dir", help="run directory (or tour folder) holding tour/tour.json")
    parser.add_argument("--port", type=int, default=8000, help="port on 127.0.0.1 (0 = any free)")
    parser.add_argument("--no-open", action="store_true", help="do not open a browser")
    opts = parser.parse_args(args)
    tour_dir = find_tour(opts.run_dir)
    install_viewer(tour_dir)
    server, url = serve_tour(tour_dir, opts.port)
    print(f"serving {tour_dir} at {url}  (Ctrl-C to stop)", flush=True)
    if not opts.no_open:
        import webbrowser

        webbrowser.open(url)
    try:
        _wait_for_interrupt()
    except KeyboardInterrupt:
        print("stopped")
    finally:
        server.shutdown()
        server.server_close()
    return 0
