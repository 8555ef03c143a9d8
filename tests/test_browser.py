"""scene.html rendered in a real headless Chromium (Debian's chromium + chromedriver, driven by selenium).

Checks that the robot is drawn (pixels differ between the robot shown and hidden from the page's
JavaScript), that a later animation frame differs from the first, and that the page loaded nothing
from the network. Skipped with the reason where the browser is missing, unless
``PLANNER_REQUIRE_BROWSER=1`` (CI), where a missing browser fails.
"""

from __future__ import annotations

import base64
import io
import os
import re
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.browser

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMEDRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"
# WebGL2 on the CPU (SwiftShader), as measured in ../shared/reference/meshcat-headless.md
FLAGS = [
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
]
WIDTH, HEIGHT = 640, 480
LINKS_LOADED_TIMEOUT = 40.0  # [s] the UR5 meshes take 3-5 s here


def _browser_or_skip() -> None:
    missing = [p for p in (CHROMIUM, CHROMEDRIVER) if not os.access(p, os.X_OK)]
    try:
        import selenium  # noqa: F401
    except ImportError:
        missing.append("the selenium package")
    if missing:
        reason = f"browser test needs {', '.join(missing)} (apt-get install chromium chromium-driver)"
        if os.environ.get("PLANNER_REQUIRE_BROWSER") == "1":
            pytest.fail(f"PLANNER_REQUIRE_BROWSER=1 but {reason}")
        pytest.skip(reason)


def _png_pixels(data_url: str) -> np.ndarray:
    from PIL import Image

    raw = base64.b64decode(data_url.split(",", 1)[1])
    return np.asarray(Image.open(io.BytesIO(raw)).convert("RGB"), dtype=np.int16)


def _changed(a: np.ndarray, b: np.ndarray, threshold: int = 24) -> int:
    """Number of pixels whose largest channel difference exceeds ``threshold`` (of 255)."""
    return int((np.abs(a - b).max(axis=-1) > threshold).sum())


# Walks the scene tree without creating nodes (SceneNode.find would create missing ones).
_JS_NODE = """
function node(path) {
    let n = viewer.scene_tree;
    for (const name of path) { n = n.children[name]; if (n === undefined) return null; }
    return n;
}
"""


@pytest.fixture(scope="module")
def scene_html(ur5) -> Path:
    """A UR5 replay written by planner.viz: the shoulder and elbow swing over 2 s."""
    import planner.viz

    t = np.linspace(0.0, 2.0, 2001)
    q = np.tile(ur5.q_home, (len(t), 1))
    q[:, 0] += 1.2 * np.sin(np.pi * t / 4.0)
    q[:, 2] -= 0.6 * np.sin(np.pi * t / 4.0)
    scene = planner.viz.RobotScene(ur5)
    scene.animate(t, q, fps=30.0)
    out = Path(tempfile.mkdtemp(prefix="planner-browser-")) / "scene.html"
    scene.save_html(out)
    yield out
    shutil.rmtree(out.parent, ignore_errors=True)


@pytest.fixture(scope="module")
def driver():
    _browser_or_skip()
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    profile = tempfile.mkdtemp(prefix="planner-chromium-")
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in [*FLAGS, f"--user-data-dir={profile}"]:
        options.add_argument(flag)
    drv = webdriver.Chrome(service=Service(executable_path=CHROMEDRIVER), options=options)
    try:
        drv.set_script_timeout(30)
        drv.execute_cdp_cmd(
            "Emulation.setDeviceMetricsOverride",
            {"width": WIDTH, "height": HEIGHT, "deviceScaleFactor": 1, "mobile": False},
        )
        yield drv
    finally:
        drv.quit()
        shutil.rmtree(profile, ignore_errors=True)


@pytest.fixture(scope="module")
def page(driver, scene_html, ur5):
    """The page loaded, with every link's mesh parsed and the animation registered."""
    driver.get(scene_html.as_uri())
    links = [g.name for g in ur5.visual_model.geometryObjects]
    check = (
        _JS_NODE
        + """
        const links = arguments[0];
        if (typeof viewer === "undefined") return -1;
        let loaded = 0;
        for (const name of links) {
            const n = node(["meshcat", "robot", "visuals", name, "<object>"]);
            if (n !== null && n.object.isMesh) loaded += 1;
        }
        return viewer.animator.actions.length > 0 ? loaded : -2;
    """
    )
    deadline = time.monotonic() + LINKS_LOADED_TIMEOUT
    loaded = -1
    while time.monotonic() < deadline:
        loaded = driver.execute_script(check, links)
        if loaded == len(links):
            break
        time.sleep(0.25)
    assert loaded == len(links), f"only {loaded} of {len(links)} link meshes loaded (or no animation)"
    return driver


def _capture(driver, *, robot_visible: bool, time_s: float) -> np.ndarray:
    url = driver.execute_script(
        _JS_NODE
        + """
        const [visible, t] = arguments;
        node(["meshcat", "robot"]).object.visible = visible;
        viewer.animator.play();
        viewer.animator.pause();
        viewer.animator.seek(t);
        viewer.set_dirty();
        return viewer.capture_image();
        """,
        robot_visible,
        time_s,
    )
    return _png_pixels(url)


def test_robot_is_drawn(page):
    shown = _capture(page, robot_visible=True, time_s=0.0)
    hidden = _capture(page, robot_visible=False, time_s=0.0)
    assert shown.shape[:2] == (HEIGHT, WIDTH)
    changed = _changed(shown, hidden)
    # the UR5 covers a sizeable patch of a 640x480 view; a blank or failed render changes nothing
    assert changed > 0.01 * WIDTH * HEIGHT, f"only {changed} pixels differ with the robot hidden"


def test_later_animation_frame_differs(page):
    first = _capture(page, robot_visible=True, time_s=0.0)
    again = _capture(page, robot_visible=True, time_s=0.0)
    later = _capture(page, robot_visible=True, time_s=1.8)
    assert _changed(first, again) == 0, "the same frame rendered twice differs"
    changed = _changed(first, later)
    assert changed > 0.005 * WIDTH * HEIGHT, f"only {changed} pixels differ between t=0 and t=1.8 s"


def test_page_loads_nothing_from_the_network(page):
    names = page.execute_script("return performance.getEntriesByType('resource').map(e => e.name);")
    remote = [n for n in names if not n.startswith(("data:", "blob:", "file:"))]
    assert remote == []


# --- report.html: the summary, the plotly plots and the robot under one time cursor --------------------


@pytest.fixture(scope="module")
def report_page_path(ur5):
    """report.html of the demo spline on the UR5 (written by write_report with the run's scene)."""
    import planner
    from planner.cli.demo import demo_waypoints_path
    from planner.viz import show_tracking

    reference = planner.reference_for_robot(planner.load_waypoints(demo_waypoints_path()), ur5)
    result = planner.track(ur5, reference, dt=0.002)
    scene = show_tracking(result, ur5, reference=reference)
    out = Path(tempfile.mkdtemp(prefix="planner-report-page-"))
    paths = planner.write_report(result, out, plots=False, page=True, scene=scene)
    yield paths["page"]
    shutil.rmtree(out, ignore_errors=True)


_JS_CURSOR_PATH = """
const shapes = document.querySelectorAll("#plots .shapelayer path");
for (const s of shapes) { if (s.getAttribute("style").includes("rgb(0, 0, 0)")) return s.getAttribute("d"); }
return null;
"""


@pytest.fixture(scope="module")
def report_page(driver, report_page_path, ur5):
    driver.get(report_page_path.as_uri())
    links = [g.name for g in ur5.visual_model.geometryObjects]
    check = _JS_NODE + """
        const links = arguments[0];
        if (typeof viewer === "undefined" || typeof Plotly === "undefined") return -1;
        let loaded = 0;
        for (const name of links) {
            const n = node(["meshcat", "robot", "visuals", name, "<object>"]);
            if (n !== null && n.object.isMesh) loaded += 1;
        }
        return viewer.animator.actions.length > 0 ? loaded : -2;
    """  # fmt: skip
    deadline = time.monotonic() + LINKS_LOADED_TIMEOUT
    loaded = -1
    while time.monotonic() < deadline:
        loaded = driver.execute_script(check, links)
        if loaded == len(links):
            break
        time.sleep(0.25)
    assert loaded == len(links), f"only {loaded} of {len(links)} link meshes loaded (or no animation)"
    return driver


def _robot_image(driver, visible: bool = True) -> np.ndarray:
    url = driver.execute_script(
        _JS_NODE + """
        node(["meshcat", "robot"]).object.visible = arguments[0];
        viewer.set_dirty();
        return viewer.capture_image();
        """, visible)  # fmt: skip
    return _png_pixels(url)


def _move_cursor(driver, t: float) -> None:
    """As a user drags the slider: set its value and fire the input event."""
    driver.execute_script(
        """
        const s = document.getElementById("cursor");
        s.value = arguments[0];
        s.dispatchEvent(new Event("input"));
        """, t)  # fmt: skip


def test_report_page_loads_offline_with_the_summary(report_page):
    names = report_page.execute_script("return performance.getEntriesByType('resource').map(e => e.name);")
    assert [n for n in names if not n.startswith(("data:", "blob:", "file:"))] == []
    assert report_page.find_element("id", "verdict").text == "PASSED"
    rows = report_page.find_elements("css selector", "#summary tr")
    assert len(rows) > 10 and "orientation error max" in report_page.find_element("id", "summary").text


def test_report_page_plots_render(report_page):
    count = "return document.querySelectorAll(arguments[0]).length;"
    traces = report_page.execute_script(count, "#plots .scatterlayer .trace")
    subplots = report_page.execute_script(count, "#plots .cartesianlayer .subplot")
    assert traces >= 30 and subplots == 8
    assert report_page.execute_script(_JS_CURSOR_PATH) is not None  # the time marker is drawn


def test_report_page_robot_renders(report_page):
    _move_cursor(report_page, 0.0)
    shown, hidden = _robot_image(report_page, True), _robot_image(report_page, False)
    _robot_image(report_page, True)
    changed = _changed(shown, hidden)
    assert changed > 0.01 * shown.shape[0] * shown.shape[1], f"only {changed} pixels differ, robot hidden"


def test_moving_the_cursor_moves_the_robot_and_every_plot_marker(report_page):
    _move_cursor(report_page, 0.0)
    robot_before, marker_before = _robot_image(report_page), report_page.execute_script(_JS_CURSOR_PATH)
    _move_cursor(report_page, 4.5)
    robot_after, marker_after = _robot_image(report_page), report_page.execute_script(_JS_CURSOR_PATH)
    layout_x = report_page.execute_script(
        "const s = document.getElementById('plots').layout.shapes.find(s => s.name === 'cursor');"
        "return [s.x0, s.x1, document.getElementById('cursor-time').textContent];")  # fmt: skip
    assert layout_x == [4.5, 4.5, "4.500"]
    assert marker_after != marker_before  # the marker's drawn path moved
    changed = _changed(robot_before, robot_after)
    assert changed > 0.002 * robot_before.shape[0] * robot_before.shape[1], f"only {changed} pixels moved"
    # the marker spans every panel: its drawn line runs from the top of the first to the bottom of the last
    ys = [float(v) for v in re.findall(r"[ML][\d.]+,([\d.]+)", marker_after)]
    top, bottom = report_page.execute_script(
        "const L = document.getElementById('plots')._fullLayout;"
        "return [L.yaxis._offset, L.yaxis8._offset + L.yaxis8._length];")  # fmt: skip
    assert min(ys) <= top + 1 and max(ys) >= bottom - 1
