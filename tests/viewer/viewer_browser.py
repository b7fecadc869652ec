"""Headless Chromium (the Debian package) driven by pip's Playwright, with SwiftShader for WebGL.

Never `playwright install`: it downloads a browser, which fails offline; the system one is used."""

from __future__ import annotations

import os
import shutil
import tempfile

CHROMIUM = os.environ.get("DOORWAY_CHROMIUM", "/usr/bin/chromium")

# --headless=new keeps WebGL; SwiftShader is Chromium's CPU GL (no GPU here). The networking flags
# stop Chromium's background connections, which this machine's closed network refuses.
CHROMIUM_ARGS = [
    "--headless=new", "--no-sandbox", "--disable-gpu-sandbox",
    "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist", "--autoplay-policy=no-user-gesture-required",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--disable-quic", "--no-first-run", "--disable-default-apps", "--mute-audio",
]


def browser_missing_reason() -> str | None:
    """Why the browser tests cannot run here, or None."""
    if not (os.path.isfile(CHROMIUM) and os.access(CHROMIUM, os.X_OK)):
        return f"{CHROMIUM} not found (apt-get install chromium)"
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "the playwright Python package is not installed (pip install playwright)"
    return None


class Browser:
    """One persistent Chromium context with a fresh profile folder; `page` is its first tab."""

    def __init__(self, width: int = 800, height: int = 500):
        from playwright.sync_api import sync_playwright

        self.profile = tempfile.mkdtemp(prefix="doorway-chromium-")
        self._pw = sync_playwright().start()
        # A persistent context is how Playwright takes a --user-data-dir of our choosing.
        self.context = self._pw.chromium.launch_persistent_context(
            self.profile, executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS,
            viewport={"width": width, "height": height}, ignore_default_args=["--headless"])
        self.page = self.context.pages[0] if self.context.pages else self.context.new_page()

    def close(self) -> None:
        try:
            self.context.close()
        finally:
            self._pw.stop()
            shutil.rmtree(self.profile, ignore_errors=True)
