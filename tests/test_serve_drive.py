"""Driving ``hexcpg serve`` from the keyboard and a gamepad (drive.js, issue 25) in a real
headless Chromium: keys change the heading, the stroke and the yaw rate the controller applies;
a gamepad given through the page's Gamepad API (``navigator.getGamepads`` stubbed before the
page loads) does the same while its dead-man button is held, and releasing it stops the walk at
the stand within 100 ms, measured at the servos (as tests/test_serve_browser.py's stop button)."""

from __future__ import annotations

import math
import time

import playwright.sync_api as playwright_sync  # a test dependency: these safety tests never skip
import pytest
from serve_helpers import NO_WEBGL_ARGS, busy_processes, chromium_path, serving
from test_serve_browser import STOP_WITHIN_S, RecordingPlant, _at_stand_from

from hexcpg.hardware.emulator import Emulator
from hexcpg.locomotion.config import LIMITS, WalkConfig
from hexcpg.locomotion.controller import Controller
from hexcpg.robot import load_robot
from hexcpg.servo_units import ServoMap

# A standard-mapping gamepad the test holds: window.__pad's axes and buttons are the sticks and
# buttons (the dead-man is button 4); connected until the test says otherwise.
GAMEPAD_STUB = """
window.__pad = { id: "test pad (standard)", index: 0, connected: true, mapping: "standard", timestamp: 0,
  axes: [0, 0, 0, 0], buttons: Array.from({ length: 17 }, () => ({ pressed: false, touched: false, value: 0 })) };
navigator.getGamepads = () => [window.__pad.connected ? window.__pad : null, null, null, null];
"""


@pytest.fixture(scope="module")
def browser_context(tmp_path_factory):
    with playwright_sync.sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(
            str(tmp_path_factory.mktemp("chromium-profile")),
            executable_path=chromium_path(),
            headless=True,
            args=NO_WEBGL_ARGS,  # the 3D view off: its software renders are not what a stop is timed on
        )
        ctx.add_init_script(GAMEPAD_STUB)
        try:
            yield ctx
        finally:
            ctx.close()


def _open(ctx, url):
    page = ctx.new_page()
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url)
    page.wait_for_function("() => window.hexcpg && window.hexcpg.hello !== null && window.hexcpgDrive", timeout=30_000)
    page.wait_for_function("() => window.hexcpg.control && window.hexcpg.control.you", timeout=30_000)
    return page, errors


def _walking(page):
    try:
        page.wait_for_function("() => window.hexcpg.walking && window.hexcpg.last !== null", timeout=30_000)
    except playwright_sync.TimeoutError:
        state = page.evaluate(
            "JSON.stringify([window.hexcpg.walking, window.hexcpg.frames, window.hexcpg.errors, window.hexcpgDrive])"
        )
        raise AssertionError(f"the walk did not start: {state}") from None


def _applied(page, key, value, timeout_ms=15_000):
    page.wait_for_function(
        f"() => window.hexcpg.last && Math.abs(window.hexcpg.last.{key} - {value}) < 1e-6", timeout=timeout_ms
    )


# wall clock: a browser, and the page's heartbeat to a paced server
@pytest.mark.wallclock
def test_keys_change_heading_stroke_and_yaw_rate_within_the_limits(browser_context):
    with serving("--dry-run", "--gait", "tripod") as srv:
        page, errors = _open(browser_context, srv.url)
        assert page.evaluate("window.hexcpg.hello.limits.yaw_rate") == [
            LIMITS["yaw_rate_rad_s"].low,
            LIMITS["yaw_rate_rad_s"].high,
        ]
        page.click("#walk")
        _walking(page)
        page.click("body")  # the keys go to the page, not to a field
        for key in ("ArrowLeft", "KeyA", "KeyA"):
            page.keyboard.press(key)
        _applied(page, "heading", 0.3)
        page.keyboard.press("ArrowRight")
        _applied(page, "heading", 0.2)
        for key in ("KeyQ", "KeyQ", "KeyE", "KeyQ"):
            page.keyboard.press(key)
        _applied(page, "yaw_rate", 0.2)
        acks = page.evaluate("window.hexcpg.acks")
        start = page.evaluate("window.hexcpg.hello.stroke_m")
        assert start == pytest.approx(0.07)  # the thesis robot's default stroke
        page.keyboard.press("ArrowUp")
        page.keyboard.press("KeyW")
        page.keyboard.press("KeyS")
        page.wait_for_function(f"() => window.hexcpg.acks >= {acks + 3}", timeout=5_000)
        assert page.evaluate("window.hexcpgDrive.step_length") == pytest.approx(start + 0.01)
        assert page.input_value("#step-length") == str(round(start + 0.01, 3))
        for _ in range(80):  # past the limit (65 presses reach it): the commands stay inside it (none is refused)
            page.keyboard.press("KeyE")
        _applied(page, "yaw_rate", round(LIMITS["yaw_rate_rad_s"].low, 3))  # drive.js sends mrad
        assert page.evaluate("window.hexcpg.errors") == []
        page.keyboard.press("Space")
        page.wait_for_function("() => window.hexcpg.summary !== null", timeout=30_000)
        assert errors == []
        page.close()
    assert srv.result["walks"][-1]["run"]["ending"] == "stand"


# wall clock: a browser, and the stand within 100 ms of the release on the machine's clock
@pytest.mark.wallclock
def test_gamepad_drives_while_its_dead_man_is_held_and_stops_at_the_stand_on_release(browser_context):
    robot = load_robot()
    host = busy_processes()  # what else runs, for a failure's reader
    ids = [int(i) for i in robot.servo_id.ravel()]
    plant = RecordingPlant(ids)
    ticks = ServoMap.of(robot).to_ticks(Controller(WalkConfig(), robot).q_stand)
    stand = {int(robot.servo_id[i, j]): int(ticks[i, j]) for i in range(6) for j in range(4)}
    with Emulator(ids=ids, plant=plant) as emu, serving("--port", emu.device) as srv:
        page, errors = _open(browser_context, srv.url)
        page.evaluate("window.__pad.buttons[4].pressed = true")  # the dead-man: the walk starts
        _walking(page)
        page.evaluate("window.__pad.axes[0] = -1.0; window.__pad.axes[2] = 0.5")  # left stick left, right stick right
        _applied(page, "heading", round(math.pi / 2, 3))
        _applied(page, "yaw_rate", -0.5)
        page.evaluate("window.__pad.axes[0] = 0.05")  # inside the dead zone: centred
        _applied(page, "heading", 0.0)
        time.sleep(0.5)  # mid-stride
        # the release happens in the page: its moment on the page's clock (the epoch, as time.time()),
        # put on the monotonic clock the goals are recorded on (Playwright's own hop is not the user's)
        released_ms = page.evaluate(
            "() => { window.__pad.buttons[4].pressed = false; return performance.timeOrigin + performance.now(); }"
        )
        act = released_ms / 1e3 - (time.time() - time.monotonic())
        page.wait_for_function("() => window.hexcpg.summary !== null", timeout=30_000)
        assert page.evaluate("window.hexcpgDrive.stops.map((s) => s.why)") == ["dead-man released"]
        assert errors == []
        page.close()
        result = srv.finish()
    walk = result["walks"][-1]
    assert walk["run"]["ending"] == "stand"
    moving = [g for t, _, g in plant.goals if t < act]
    assert max(moving) - min(moving) > 20  # it was walking
    reached, last = _at_stand_from(plant.goals, stand, act, math.inf)
    assert last == stand, walk["stop"]
    seen = walk["stop"]["seen_monotonic_s"]  # the server's part of it, beside, for a failure's reader
    assert 0.0 <= reached - act <= STOP_WITHIN_S, (reached - act, seen - act, walk["stop"], host, busy_processes())


# wall clock: a browser, and the page's heartbeat to a paced server
@pytest.mark.wallclock
def test_losing_the_gamepad_or_the_page_focus_stops_the_walk(browser_context):
    with serving("--dry-run", "--gait", "tripod") as srv:
        page, errors = _open(browser_context, srv.url)
        page.evaluate("window.__pad.buttons[4].pressed = true")
        page.wait_for_function("() => window.hexcpg.walking", timeout=30_000)
        page.evaluate("window.__pad.connected = false")  # the cable pulled, the dead-man still held
        page.wait_for_function("() => window.hexcpg.summary !== null", timeout=30_000)
        page.evaluate(
            "window.hexcpg.summary = null; window.__pad.connected = true; window.__pad.buttons[4].pressed = false"
        )
        page.click("#walk")
        page.wait_for_function("() => window.hexcpg.walking", timeout=30_000)
        page.evaluate("window.dispatchEvent(new Event('blur'))")  # the page loses its focus
        page.wait_for_function("() => window.hexcpg.summary !== null", timeout=30_000)
        assert page.evaluate("window.hexcpgDrive.stops.map((s) => s.why)") == ["gamepad lost", "page focus lost"]
        assert errors == []
        page.close()
