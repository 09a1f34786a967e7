"""The dashboard's 3D view (issue 27 item 5): three.js, vendored, drawing the export's URDF.

``GET /robot.urdf`` is the export's URDF behind the app's checks; the page's policy loads
scripts from the server only, without eval. In a real headless Chromium (software WebGL), the
view draws every shipped robot with no console error; the URDF model's feet sit where hexcpg's
own kinematics put them; its pixels change as the robot walks and, the robot standing still,
after a drag (orbit), not without one. Without WebGL the page says so and still walks.
"""

from __future__ import annotations

import http.client
import time
from contextlib import contextmanager

import numpy as np
import playwright.sync_api as playwright_sync  # a test dependency: never skipped
import pytest
from serve_helpers import CHROMIUM_ARGS, chromium_path, orange_px, shown_pixels

from hexcpg.export.urdf import urdf_robot, urdf_xml
from hexcpg.io.dryrun import DryRunBackend
from hexcpg.locomotion.config import WalkConfig
from hexcpg.locomotion.controller import Controller
from hexcpg.robot import load_robot
from hexcpg.serve.server import DashboardServer, bind
from hexcpg.serve.session import LiveBackend, Session
from hexcpg.shipped_robots import DEFAULT_ROBOT, SHIPPED_ROBOTS

# A pixel "changed" when its R + G + B moved by more than this (of 765): above the antialiasing
# and shadow-filter noise of one scene drawn twice (0 here), far below a moved leg's colour.
CHANGED_SUM = 30
MOVED_SHARE = 0.01  # a walk or an orbit changes at least 1 % of the view's 235,200 pixels
STILL_SHARE = 0.001  # the robot standing, no drag: at most 0.1 % (found: 0)
# The frame's feet are rounded to 0.1 mm (5e-5 m a coordinate) and its q to 1e-5 rad (at most
# 6e-6 m at the foot over 4 joints of < 0.3 m): the URDF's feet agree with them to within 1e-4 m.
FEET_TOL_M = 1e-4
ORANGE_MIN_PX = 400  # the body box's lit faces (#ffa500) at the start camera: ~5,000 px found


def changed_share(a: np.ndarray, b: np.ndarray) -> float:
    return float((np.abs(a.astype(int) - b.astype(int)).sum(axis=2) > CHANGED_SUM).mean())


@contextmanager
def dashboard(robot=None, token: str | None = None):
    """A dry-run dashboard of ``robot`` (default: the thesis's) on 127.0.0.1, any free port, served
    from this process (a ``hexcpg serve`` process would cost its imports, seconds, each time)."""
    robot = robot or load_robot()
    cfg = WalkConfig(duration_s=30.0)
    controller = Controller(cfg, robot)
    backend = LiveBackend(DryRunBackend(robot, controller.dt))
    backend.start(controller.q_stand)
    session = Session(robot=robot, config=cfg, backend=backend, backend_label="dry run")
    server = DashboardServer(session, bind("127.0.0.1", 0), "127.0.0.1", token).start_thread()
    try:
        yield server.sock.getsockname()[1], session
    finally:
        session.shutdown()
        server.stop()


def _get(port: int, path: str, host: str | None = None) -> tuple[int, dict[str, str], bytes]:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    conn.request("GET", path, headers={"Host": host or f"127.0.0.1:{port}"})
    r = conn.getresponse()
    body = r.read()
    conn.close()
    return r.status, {k.lower(): v for k, v in r.getheaders()}, body


def test_robot_urdf_is_the_exports_and_guarded_and_the_page_allows_only_its_own_scripts():
    with dashboard() as (port, session):
        robot = session.robot
        status, headers, body = _get(port, "/robot.urdf")
        assert status == 200 and headers["content-type"].startswith("application/xml")
        assert body == urdf_xml(robot).encode()  # the file export_urdf writes
        assert _get(port, "/robot.urdf", host=f"evil.example:{port}")[0] == 421  # the same Host check
        status, headers, _ = _get(port, "/")
        csp = [d.strip() for d in headers["content-security-policy"].split(";")]
        assert "script-src 'self'" in csp and "default-src 'self'" in csp and "connect-src 'self'" in csp
        assert "unsafe-eval" not in headers["content-security-policy"] and "frame-ancestors 'none'" in csp
    with dashboard(token="t0ken-for-the-urdf") as (port, _):
        assert _get(port, "/robot.urdf")[0] == 403
        assert _get(port, "/robot.urdf?token=t0ken-for-the-urdf")[0] == 200


# timed on the wall clock (subprocesses, a browser): runs alone, after the parallel part
BROWSER = pytest.mark.wallclock


def _launch(p, *extra: str, software_gl: bool = True):
    args = [a for a in CHROMIUM_ARGS if software_gl or "swiftshader" not in a]
    return p.chromium.launch(executable_path=chromium_path(), headless=True, args=[*args, *extra])


@pytest.fixture(scope="module")
def playwright():
    with playwright_sync.sync_playwright() as p:
        yield p


@pytest.fixture(scope="module")
def browser(playwright):
    b = _launch(playwright)
    try:
        yield b
    finally:
        b.close()


def _open(browser, url: str):
    page = browser.new_page()
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url)
    # function predicates: the page's policy forbids eval, which a string predicate needs
    page.wait_for_function("() => window.hexcpg && window.hexcpg.hello !== null", timeout=10_000)
    return page, errors


def _rendered_since(page, n: int) -> None:
    page.wait_for_function(f"() => window.hexcpg.view3d.renders > {n}", timeout=15_000)


def _shown_after(page, before: np.ndarray, timeout_s: float = 10.0) -> np.ndarray:
    """The view once it differs from ``before`` and holds still (the compositor shows a render a
    moment after the worker's): screenshots until two in a row agree and differ from ``before``."""
    prev = shown_pixels(page)
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        cur = shown_pixels(page)
        if changed_share(prev, cur) <= STILL_SHARE and changed_share(before, cur) > MOVED_SHARE:
            return cur
        prev = cur
    return prev


def _drawn_from(page, t_s: float) -> np.ndarray:
    """The view once the worker has drawn a frame of time ``t_s`` or later (it draws ~4 a second
    in software GL on a loaded 2-core machine, 30 on a GPU)."""
    page.wait_for_function(
        f"() => !window.hexcpg.walking || window.hexcpg.view3d.drawnT !== null && window.hexcpg.view3d.drawnT >= {t_s}",
        timeout=15_000,
    )
    assert page.evaluate("window.hexcpg.walking"), page.evaluate("window.hexcpg.summary")  # ended early: why
    return shown_pixels(page)


def _still(page) -> np.ndarray:
    """The view of the last frame, once the worker has drawn it and the page shows it."""
    t = page.evaluate("window.hexcpg.last.t")
    page.wait_for_function(f"() => window.hexcpg.view3d.drawnT >= {t}", timeout=15_000)
    page.wait_for_timeout(300)
    return shown_pixels(page)


def _walk_and_stop(page, walk_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Walk ``walk_s`` of the walk's time: the view at its start and at its end; then stop, and stand."""
    page.click("#walk")
    page.wait_for_function("() => window.hexcpg.walking", timeout=15_000)
    early = _drawn_from(page, 0.0)
    late = _drawn_from(page, page.evaluate("window.hexcpg.view3d.drawnT") + walk_s)
    page.click("#stop")
    page.wait_for_function("() => window.hexcpg.walking === false && window.hexcpg.summary !== null", timeout=15_000)
    return early, late


def _feet_error_m(page) -> float:
    feet = np.array(page.evaluate("async () => await window.hexcpg.view3d.feetBody()"))
    legs = page.evaluate("window.hexcpg.last.legs")
    return float(np.abs(feet - np.array([leg[-1] for leg in legs])).max())


def _drag(page, dx: float, dy: float) -> None:
    box = page.locator("#robot").bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + dx, y + dy, steps=6)
    page.mouse.up()


def _orbit_and_zoom(page, stood: np.ndarray) -> None:
    """Standing and untouched the picture holds; a drag orbits it, the wheel zooms."""
    page.wait_for_timeout(300)
    still = shown_pixels(page)
    assert changed_share(stood, still) <= STILL_SHARE, changed_share(stood, still)
    n = page.evaluate("window.hexcpg.view3d.renders")
    _drag(page, 120, 30)
    _rendered_since(page, n)
    orbited = _shown_after(page, still)
    assert changed_share(still, orbited) > MOVED_SHARE, changed_share(still, orbited)
    n = page.evaluate("window.hexcpg.view3d.renders")
    page.mouse.wheel(0, 400)
    _rendered_since(page, n)
    zoomed = _shown_after(page, orbited)
    assert changed_share(orbited, zoomed) > MOVED_SHARE and orange_px(zoomed) < orange_px(orbited)


@BROWSER
@pytest.mark.parametrize("name", list(SHIPPED_ROBOTS))
def test_the_3d_view_draws_each_shipped_robot_from_its_urdf_as_it_walks_and_orbits_one(browser, name):
    from hexcpg.shipped_robots import resolve_robot

    robot = resolve_robot(name)
    urdf = urdf_robot(robot)
    with dashboard(robot) as (port, _):
        page, errors = _open(browser, f"http://127.0.0.1:{port}/")
        page.wait_for_function("() => window.hexcpg.view3d && window.hexcpg.view3d.ready", timeout=20_000)
        view = page.evaluate("({...window.hexcpg.view3d, frame: undefined, feetBody: undefined})")
        assert view["robot"] == robot.name and view["links"] == len(urdf.robot.links), view
        assert view["joints"] == 6 * robot.n_joints  # every {leg}_j{k} turns
        early, late = _walk_and_stop(page, 0.3)
        assert orange_px(early) > ORANGE_MIN_PX, orange_px(early)  # drawn from the walk's first frames
        assert changed_share(early, late) > MOVED_SHARE, changed_share(early, late)
        assert page.evaluate("window.hexcpg.view3d.pathPoints") >= 2  # the body moved on the floor
        stood = _still(page)
        assert orange_px(stood) > ORANGE_MIN_PX, orange_px(stood)
        assert _feet_error_m(page) < FEET_TOL_M  # the URDF's feet, posed by q, are the frame's feet
        if name == DEFAULT_ROBOT:  # the camera is the page's, the same for every robot
            _orbit_and_zoom(page, stood)
        assert errors == [], errors
        page.close()


@BROWSER
def test_without_webgl_the_page_says_so_and_still_walks(playwright):
    # no GPU (--disable-gpu) and no software GL either: no WebGL at all, on the page or in a worker
    b = _launch(playwright, "--disable-software-rasterizer", software_gl=False)
    try:
        with dashboard() as (port, session):
            page, errors = _open(b, f"http://127.0.0.1:{port}/")
            page.wait_for_function("() => window.hexcpg.view3d && window.hexcpg.view3d.error !== null", timeout=10_000)
            assert page.is_visible("#view3d-status") and page.is_hidden("#robot")
            assert "WebGL" in page.text_content("#view3d-status")
            page.click("#walk")
            page.wait_for_function("() => window.hexcpg.frames > 20", timeout=15_000)
            assert float(page.text_content("#ro-t")) > 0  # the readout, plots and controls go on
            page.click("#stop")
            page.wait_for_function("() => window.hexcpg.summary !== null", timeout=15_000)
            assert errors == [], errors
            assert session.walks[0].stop is not None and session.walks[0].stop.reason == "stop button"
    finally:
        b.close()
