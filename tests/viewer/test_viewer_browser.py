"""The viewer in headless Chromium on the fixture tour: it loads cleanly, draws the panorama with the
project's equirect convention, and an arrow click plays the transition video and lands at the target
node while the minimap marker follows."""

import json
import math

import cv2
import numpy as np
import pytest

from flows.view import install_viewer, serve_tour
from viewer_browser import Browser, browser_missing_reason
from viewer_fixture_tour import NODES, SECTOR_RGB

pytestmark = [pytest.mark.browser,
              pytest.mark.skipif(browser_missing_reason() is not None, reason=str(browser_missing_reason()))]

FRAME = "new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))"


@pytest.fixture(scope="module")
def viewer(fixture_tour):
    install_viewer(fixture_tour)
    server, url = serve_tour(fixture_tour)
    browser = Browser(width=800, height=500)
    page = browser.page
    messages = []
    page.on("console", lambda m: messages.append((m.type, m.text)))
    page.on("pageerror", lambda e: messages.append(("pageerror", str(e))))
    page.goto(url)
    page.wait_for_function("window.doorway && window.doorway.state === 'idle'", timeout=30_000)
    yield page, messages
    browser.close()
    server.shutdown()
    server.server_close()


def screenshot(page, keep, name):
    page.evaluate(FRAME)
    data = page.screenshot()
    keep(name, data)
    return cv2.cvtColor(cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)


def centre_colour(img):
    h, w = img.shape[:2]
    return np.median(img[h // 2 - 30:h // 2 + 30, w // 2 - 30:w // 2 + 30].reshape(-1, 3), axis=0)


def reset(page, node=0):
    page.evaluate(f"window.doorway.goTo({node})")
    assert page.evaluate("window.doorway.currentNode") == node


def test_page_loads_without_console_errors(viewer):
    page, messages = viewer
    errors = [m for m in messages if m[0] in ("error", "pageerror")]
    assert errors == []
    assert page.evaluate("window.doorway.nodes") == [n["id"] for n in NODES]
    assert page.evaluate("window.doorway.currentNode") == 0  # the tour's start node
    assert "living room" in page.inner_text("#status")
    assert page.locator("#VRButton").count() == 1  # three.js's VRButton (no headset: 'not supported')


def test_canvas_is_not_blank(viewer, keep_artifact):
    page, _ = viewer
    img = screenshot(page, keep_artifact, "start.png")
    assert img.reshape(-1, 3).std(axis=0).max() > 20  # a blank or black canvas has ~0 variance
    assert len(np.unique(img.reshape(-1, 3) // 32, axis=0)) > 8


@pytest.mark.parametrize("sector", range(4))
def test_looking_along_a_world_axis_shows_that_sector_of_the_panorama(viewer, keep_artifact, sector):
    """Sectors are painted around +x, +y, -x, -y (longitudes 0, pi/2, pi, -pi/2): a wrong sphere
    mapping (mirrored, rotated, y-up confusion) shows another sector's colour."""
    page, _ = viewer
    reset(page)
    page.evaluate(f"window.doorway.look({sector * math.pi / 2}, 0)")
    img = screenshot(page, keep_artifact, f"node0_lon{sector * 90}.png")
    assert np.abs(centre_colour(img) - SECTOR_RGB[0][sector]).max() < 40


def test_looking_up_shows_the_zenith(viewer, keep_artifact):
    page, _ = viewer
    reset(page)
    page.evaluate("window.doorway.look(0, 1.5)")
    img = screenshot(page, keep_artifact, "node0_zenith.png")
    assert centre_colour(img).min() > 215  # the fixture paints latitudes above 80 degrees white


@pytest.mark.parametrize("eye, nadir", [(None, "grey"), ("left", "black"), ("right", "white")])
def test_stereo_halves_top_is_the_left_eye(viewer, keep_artifact, eye, nadir):
    """?eye= shows one half of the top-bottom stereo panorama (the split XR uses per eye); the
    fixture's nadir is black in the left eye, white in the right, mid-tone in the mono panorama."""
    page, _ = viewer
    tab = page.context.new_page()
    try:
        tab.goto(page.url.split("?")[0] + (f"?eye={eye}" if eye else ""))
        tab.wait_for_function("window.doorway && window.doorway.state === 'idle'", timeout=30_000)
        tab.evaluate("window.doorway.look(0, -1.5)")
        value = centre_colour(screenshot(tab, keep_artifact, f"nadir_{eye or 'mono'}.png"))
    finally:
        tab.close()
    if nadir == "black":
        assert value.max() < 40
    elif nadir == "white":
        assert value.min() > 215
    else:
        assert 40 < value.max() and value.min() < 215


def test_dragging_turns_the_view_without_walking(viewer):
    page, _ = viewer
    reset(page)
    page.evaluate("window.doorway.look(0, 0)")
    page.mouse.move(300, 150)
    page.mouse.down()
    page.mouse.move(400, 150, steps=5)
    page.mouse.up()
    assert page.evaluate("window.doorway.yaw") > 0.2  # grab-the-image: drag right turns left (CCW)
    assert page.evaluate("window.doorway.currentNode") == 0 and page.evaluate("window.doorway.state") == "idle"


def click_arrow_to(page, target):
    page.evaluate(f"window.doorway.face({target})")
    page.evaluate(FRAME)
    arrows = [a for a in page.evaluate("window.doorway.arrows()") if a["target"] == target]
    assert len(arrows) == 1 and arrows[0]["onScreen"]
    page.mouse.click(arrows[0]["x"], arrows[0]["y"])


def test_clicking_an_arrow_plays_the_video_and_lands_at_the_target(viewer, keep_artifact):
    page, messages = viewer
    reset(page)
    before = page.evaluate("window.doorway.minimapMarker")
    keep_artifact("minimap_node0.png", page.locator("#minimap").screenshot())
    n_transitions = len(page.evaluate("window.doorway.transitions"))
    click_arrow_to(page, 1)
    page.wait_for_function("window.doorway.state === 'transition'", timeout=5_000)
    page.wait_for_function("window.doorway.currentNode === 1 && window.doorway.state === 'idle'",
                           timeout=20_000)
    log = page.evaluate("window.doorway.transitions")[n_transitions:]
    assert log == [{"source": 0, "target": 1, "played": True, "error": None}]
    after = page.evaluate("window.doorway.minimapMarker")
    keep_artifact("minimap_node1.png", page.locator("#minimap").screenshot())
    # Node 0 (2, 1) -> node 1 (6, 2): the marker moves right 4 units per unit up, y flipped on screen.
    dx, dy = after["x"] - before["x"], after["y"] - before["y"]
    assert dx > 50 and dy < 0 and dx / -dy == pytest.approx(4.0, rel=0.05)
    page.evaluate("window.doorway.look(Math.PI, 0)")
    img = screenshot(page, keep_artifact, "node1_lon180.png")
    assert np.abs(centre_colour(img) - SECTOR_RGB[1][2]).max() < 40  # node 1's panorama is shown
    assert "kitchen" in page.inner_text("#status")
    assert [m for m in messages if m[0] in ("error", "pageerror")] == []


def test_the_arrow_back_returns_to_the_first_node(viewer):
    page, _ = viewer
    reset(page, 1)
    click_arrow_to(page, 0)
    page.wait_for_function("window.doorway.currentNode === 0 && window.doorway.state === 'idle'",
                           timeout=20_000)
    assert page.evaluate("window.doorway.transitions")[-1]["played"] is True


def test_a_tour_without_media_is_explored_by_teleporting(viewer, fixture_tour, keep_artifact):
    """The exporter leaves a file name empty when a node's panorama or an arc's video is missing."""
    page, _ = viewer
    doc = json.loads((fixture_tour / "tour.json").read_text())
    doc["nodes"][1].update(mono="", stereo="")
    doc["arcs"][0]["video"] = ""
    (fixture_tour / "tour_nomedia.json").write_text(json.dumps(doc))
    tab = page.context.new_page()
    messages = []
    tab.on("console", lambda m: messages.append((m.type, m.text)))
    tab.on("pageerror", lambda e: messages.append(("pageerror", str(e))))
    try:
        tab.goto(page.url.split("?")[0] + "?tour=tour_nomedia.json")
        tab.wait_for_function("window.doorway && window.doorway.state === 'idle'", timeout=30_000)
        click_arrow_to(tab, 1)
        tab.wait_for_function("window.doorway.currentNode === 1 && window.doorway.state === 'idle'",
                              timeout=10_000)
        assert tab.evaluate("window.doorway.transitions") == [
            {"source": 0, "target": 1, "played": False, "error": None}]
        assert "(no panorama)" in tab.inner_text("#status")
        tab.evaluate("window.doorway.look(0, 0)")
        grey = centre_colour(screenshot(tab, keep_artifact, "node1_no_media.png"))
        assert np.ptp(grey) < 10 and 40 < grey.mean() < 90  # the plain grey sphere
        assert tab.evaluate("window.doorway.arrows()")[0]["target"] == 0  # and the way back
    finally:
        tab.close()
    assert [m for m in messages if m[0] in ("error", "pageerror")] == []
