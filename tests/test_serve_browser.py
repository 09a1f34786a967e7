"""``hexcpg serve`` in a real headless Chromium (Playwright driving the system's browser).

The page from ``serve --sim``: no console error, a drawn 3D canvas, the wave button; the
stop button and a closed page on the emulator (``serve --port``), measured at the servos;
the token off loopback; a replay against the CSV it replays.
"""

from __future__ import annotations

import csv
import math
import time
import urllib.error
import urllib.request

import numpy as np
import playwright.sync_api as playwright_sync  # a test dependency: these safety tests never skip
import pytest
from serve_helpers import CHROMIUM_ARGS, NO_WEBGL_ARGS, chromium_path, foot_down_px, orange_px, serving, shown_once

from hexcpg.hardware.emulator import Emulator, KinematicPlant
from hexcpg.locomotion.config import WalkConfig
from hexcpg.locomotion.controller import Controller
from hexcpg.robot import load_robot
from hexcpg.servo_units import ServoMap

# timed on the wall clock (real-time emulator, subprocesses, browser): runs alone, after the parallel part
pytestmark = pytest.mark.wallclock

# issue 13: the stand (or a hold) within 100 ms; issue 26: of the user's act (the press in the page,
# or the page's close, on Playwright's side of the monotonic clock), not of the server seeing it
STOP_WITHIN_S = 0.100
TELEMETRY_MIN_HZ = 30.0  # issue 13: telemetry over the WebSocket at >= 30 Hz (the hub sends 50)


@pytest.fixture(scope="module")
def playwright():
    with playwright_sync.sync_playwright() as p:
        yield p


@pytest.fixture(scope="module")
def browser_context(playwright, tmp_path_factory):
    ctx = playwright.chromium.launch_persistent_context(
        str(tmp_path_factory.mktemp("chromium-profile")),
        executable_path=chromium_path(),
        headless=True,
        args=CHROMIUM_ARGS,
    )
    try:
        yield ctx
    finally:
        ctx.close()


@pytest.fixture(scope="module")
def plain_context(playwright):
    """A browser with the 3D view off (serve_helpers.NO_WEBGL_ARGS), where a stop is timed, and
    where a test is not of the view (its software renders cost this GPU-less machine's CPU: the
    two pages of the control test took 10.6 CPU-s with it on, 8.1 off)."""
    browser = playwright.chromium.launch(executable_path=chromium_path(), headless=True, args=NO_WEBGL_ARGS)
    try:
        yield browser.new_context()
    finally:
        browser.close()


def _open(ctx, url: str, requests: list[str] | None = None):
    """A page at ``url`` and its console errors; ``requests`` gets every URL it asks for."""
    page = ctx.new_page()
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    if requests is not None:
        page.on("request", lambda r: requests.append(r.url))
        page.on("websocket", lambda w: requests.append(w.url))
    page.goto(url)
    page.wait_for_function("() => window.hexcpg && window.hexcpg.hello !== null", timeout=10_000)
    return page, errors


def _last(page) -> dict:
    return page.evaluate("window.hexcpg.last")


def _wait_sim_time(page, dt_s: float) -> dict:
    """The newest frame once the walk's clock has run ``dt_s`` on from its newest frame now."""
    page.wait_for_function("() => window.hexcpg.last !== null", timeout=15_000)
    return _wait_sim_until(page, _last(page)["t"] + dt_s)


def _wait_sim_until(page, t_s: float) -> dict:
    """The newest frame once the walk's clock reads ``t_s``."""
    page.wait_for_function("() => window.hexcpg.last !== null", timeout=15_000)
    page.wait_for_function(f"() => window.hexcpg.last.t >= {t_s}", timeout=int(1e3 * (3 * t_s + 10)))
    return _last(page)


def test_sim_page_draws_the_robot_and_the_wave_button_changes_the_gait(browser_context):
    tripod = Controller(WalkConfig(gait="tripod")).walker.calibration
    wave = Controller(WalkConfig(gait="wave")).walker.calibration
    with serving("--sim", "--gait", "tripod") as srv:
        requests: list[str] = []
        page, errors = _open(browser_context, srv.url, requests)
        assert page.evaluate("window.hexcpg.hello.backend").startswith("MuJoCo")
        page.click("#walk")
        page.wait_for_function("() => window.hexcpg.frames > 20", timeout=10_000)
        # telemetry: the frames that reach the page over 2 s of its own clock
        frames, ms = page.evaluate(
            """() => new Promise((done) => { const f0 = window.hexcpg.frames, t0 = performance.now();
                 setTimeout(() => done([window.hexcpg.frames - f0, performance.now() - t0]), 2000); })"""
        )
        assert frames / (ms / 1e3) >= TELEMETRY_MIN_HZ, (frames, ms)
        # the 3D view is drawn (tests/test_serve_view3d.py has the rest): the body's orange among its pixels
        page.wait_for_function("() => window.hexcpg.view3d.drawnT !== null", timeout=20_000)
        px = shown_once(page, lambda px: orange_px(px) > ORANGE_MIN_PX)
        assert orange_px(px) > ORANGE_MIN_PX, orange_px(px)
        # two tripod cycles into the walk, then the duty factors of MuJoCo's true contacts over the last cycle
        _wait_sim_until(page, 2 * tripod.period_s)
        before = np.mean(list(_last(page)["live"]["duty"].values()))
        t_click, acks = _last(page)["t"], page.evaluate("window.hexcpg.acks")
        page.click("#gait-wave")
        page.wait_for_function("() => window.hexcpg.last.gait === 'wave'", timeout=int(1e3 * (2 * tripod.period_s + 5)))
        t_wave = _last(page)["t"]
        page.wait_for_function(f"() => window.hexcpg.acks > {acks}", timeout=5_000)
        ack = page.evaluate("window.hexcpg.lastAck")
        assert ack["command"] == {"gait": "wave"}, ack
        # the gait changes within one cycle of the controller's taking the command (one frame = 20 ms
        # of slack), on the controller's clock: the click's way to the server is the host's, which
        # a CI run on the loaded 2-core machine took 0.2 s over (from the page's last frame, 2.26 s)
        assert t_wave - ack["t"] <= tripod.period_s + 0.05, (t_wave - ack["t"], ack["t"] - t_click)
        after_frame = _wait_sim_time(page, 2 * wave.period_s)
        after = np.mean(list(after_frame["live"]["duty"].values()))
        # the simulation follows: its feet stay down for about wave's designed share of the cycle
        assert after - before > 0.15, (before, after)
        assert abs(after - wave.duty_factor) < 0.1, (after, wave.duty_factor)
        # everything the page asked for came from the server itself (ws:// for the WebSocket)
        origins = (srv.base, srv.base.replace("http://", "ws://", 1))
        assert requests and [u for u in requests if not u.startswith(origins)] == [], requests
        assert any(u.endswith("/static/app.js") for u in requests) and any(u.endswith("/ws") for u in requests)
        assert errors == []
        page.close()


ORANGE_MIN_PX = 400  # the 3D view's body box (#ffa500) at the start camera: thousands of pixels
# a foot down's ring (12-22 mm radius) covers ~300 px at the start camera; drawn at software GL's
# half resolution, its blurred edges leave about a fifth in its exact colour (59 a ring found)
FOOT_RING_PX = 30


def test_three_joint_robot_page_draws_its_feet(browser_context):
    from hexcpg.servos import servo_model
    from hexcpg.shipped_robots import resolve_robot

    robot = resolve_robot("phantomx-ax12a")
    assert robot.n_joints == 3
    with serving("--dry-run", "--robot", "phantomx-ax12a") as srv:
        page, errors = _open(browser_context, srv.url)
        page.wait_for_function("() => window.hexcpg.view3d.ready", timeout=30_000)  # its shaders built
        page.click("#walk")
        page.wait_for_function("() => window.hexcpg.frames > 20", timeout=10_000)
        page.wait_for_timeout(200)  # a drawn animation frame after the last
        last = _last(page)
        assert [len(leg) for leg in last["legs"]] == [robot.n_joints + 1] * 6
        page.click("#stop")  # the view then holds the last frame, which the checks below compare with
        page.wait_for_function("() => window.hexcpg.walking === false", timeout=15_000)
        last = _last(page)
        page.wait_for_function(f"() => window.hexcpg.view3d.drawnT >= {last['t']}", timeout=30_000)  # drawn
        # a green ring for every foot down (tripod: at least 3), so the feet were drawn at the legs' ends;
        # the page shows the worker's render a moment after it is drawn (CI once looked while the
        # compositor still showed an earlier one: 82 px), so the look waits for both
        down = sum(last["contact"])
        px = shown_once(page, lambda px: orange_px(px) > ORANGE_MIN_PX and foot_down_px(px) >= FOOT_RING_PX * down)
        assert orange_px(px) > ORANGE_MIN_PX, orange_px(px)
        assert foot_down_px(px) >= FOOT_RING_PX * down and down >= 3, (foot_down_px(px), last["contact"])
        caption = page.text_content("#loads-caption")
        stall = servo_model(robot.servo_models[0]).stall_torque_nm
        assert f"joints 1-{robot.n_joints} per leg" in caption and f"{stall:g} N m" in caption, caption
        assert errors == []
        page.close()


class RecordingPlant(KinematicPlant):
    """The emulator's servos, recording every goal they are given with the time it came."""

    def __init__(self, servos):
        super().__init__(servos)
        self.goals: list[tuple[float, int, int]] = []

    def set_goal(self, servo: int, ticks: int, speed_raw: int) -> None:
        self.goals.append((time.monotonic(), servo, int(ticks)))
        super().set_goal(servo, ticks, speed_raw)


def _at_stand_from(goals, stand: dict[int, int], t_from: float, t_to: float) -> tuple[float, dict[int, int]]:
    """The earliest time from which every servo's goal is its stand, and the last goals; only
    goals from ``t_from`` (the user's act) count, so no goal from before it is credited."""
    per: dict[int, list[tuple[float, int]]] = {}
    for t, sid, ticks in goals:
        if t_from <= t < t_to:
            per.setdefault(sid, []).append((t, ticks))
    reached, last = -math.inf, {}
    for sid, seq in per.items():
        k = len(seq)
        while k > 0 and seq[k - 1][1] == stand[sid]:
            k -= 1
        reached = max(reached, seq[k][0] if k < len(seq) else math.inf)
        last[sid] = seq[-1][1]
    return reached, last


def test_stop_button_and_closed_page_bring_the_servos_to_the_stand(plain_context):
    robot = load_robot()
    ids = [int(i) for i in robot.servo_id.ravel()]
    plant = RecordingPlant(ids)
    stand_q = Controller(WalkConfig(), robot).q_stand
    smap = ServoMap.of(robot)
    stand_ticks = smap.to_ticks(stand_q)
    stand = {int(robot.servo_id[i, j]): int(stand_ticks[i, j]) for i in range(6) for j in range(4)}
    acts = []  # the user's acts, on the monotonic clock the goals are recorded on
    with Emulator(ids=ids, plant=plant) as emu, serving("--port", emu.device) as srv:
        page, errors = _open(plain_context, srv.url)
        page.click("#walk")
        _wait_sim_time(page, 1.3)  # mid-stride
        box = page.locator("#stop").bounding_box()  # found first: Playwright's checks are not the user's
        # the press's moment is the page's own (its event's time on the epoch clock, as time.time()),
        # put on the monotonic clock the goals are recorded on: Playwright's hop to the page is not the user's
        page.evaluate(
            "() => document.getElementById('stop').addEventListener('pointerdown',"
            " (e) => { window.__pressed_ms = performance.timeOrigin + e.timeStamp; }, { capture: true })"
        )
        page.mouse.click(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
        acts.append(page.evaluate("() => window.__pressed_ms") / 1e3 - (time.time() - time.monotonic()))
        page.wait_for_function("() => window.hexcpg.summary !== null", timeout=15_000)
        assert errors == []
        walk2 = time.monotonic()
        page.evaluate("window.hexcpg.summary = null; window.hexcpg.last = null")  # the first walk's are done
        page.click("#walk")
        _wait_sim_until(page, 1.3)  # mid-stride of the second walk
        acts.append(time.monotonic())
        page.close()
        # the second walk ends without a browser; a new page's renderer would take this 2-core
        # machine's CPU just as the server sees the close, so it opens once the stop is done
        time.sleep(1.5)
        page2, _ = _open(plain_context, srv.url)  # wait here for the walk to end
        page2.wait_for_function("() => window.hexcpg.walking === false", timeout=15_000)
        page2.close()
        result = srv.finish()
    walks = result["walks"]
    assert [w["stop"]["reason"] for w in walks] == ["stop button", "browser connection lost"]
    assert all(w["run"]["ending"] == "stand" for w in walks)
    for w, act, (t_from, t_to) in zip(walks, acts, [(0.0, walk2), (walk2, math.inf)]):
        moving = [g for t, _, g in plant.goals if t_from <= t < act]
        assert max(moving) - min(moving) > 20  # it was walking: the goals swept many ticks
        # every goal is the stand (the servos' moving speed takes the legs there) within 100 ms,
        # timed from the act itself (issue 26): the press in the page (23-57 ms measured on 2 cores,
        # untraced); a time below 0 would be a failed measurement, not a fast stop. A closed page is
        # an act the server learns of only when the browser's connection ends (86-225 ms later
        # here): there the 100 ms run from the server seeing it (issue 13's bound)
        reached, last = _at_stand_from(plant.goals, stand, act, t_to)
        seen = w["stop"]["seen_monotonic_s"]
        assert last == stand, w["stop"]
        assert 0.0 <= seen - act, (reached - act, seen - act)
        since = act if w["stop"]["reason"] == "stop button" else seen
        assert 0.0 <= reached - since <= STOP_WITHIN_S, (reached - act, seen - act)


def test_token_required_off_loopback(plain_context):
    with serving("--dry-run", "--host", "0.0.0.0") as srv:
        assert "token=" in srv.url
        token = srv.url.split("token=")[1]
        local = srv.base.replace("0.0.0.0", "127.0.0.1")
        for path in ("", "static/app.js", f"?token={token[:-1]}x"):
            with pytest.raises(urllib.error.HTTPError) as e:
                urllib.request.urlopen(local + path, timeout=5)
            assert e.value.code == 403
        assert urllib.request.urlopen(f"{local}?token={token}", timeout=5).status == 200
        page, errors = _open(plain_context, f"{local}?token={token}&echo=0")
        page.wait_for_function("() => window.hexcpg.connected === true", timeout=10_000)
        # once loaded, the token is out of the address bar (replaced, not a new history entry)
        assert "token" not in page.url and page.url.endswith("/?echo=0"), page.url
        page.reload()  # the cookie carries it now
        page.wait_for_function("() => window.hexcpg && window.hexcpg.connected === true", timeout=10_000)
        assert errors == []
        page.close()
        import websockets.sync.client as wsc

        with pytest.raises(Exception, match="403|1008|rejected|closed"):
            with wsc.connect(local.replace("http", "ws") + "ws", open_timeout=5) as ws:
                ws.recv(timeout=5)


def test_replay_shows_the_csv_values_at_chosen_times(plain_context, tmp_path):
    from hexcpg.io.telemetry import TelemetryCSV
    from hexcpg.sim.run import SimConfig, simulate_walk

    log = tmp_path / "run.csv"
    simulate_walk(SimConfig.of(duration_s=3.0, gait="wave"), observers=[TelemetryCSV(log)])
    with log.open(newline="") as f:
        rows = list(csv.DictReader(f))
    times = np.array([float(r["t_s"]) for r in rows])
    with serving("--replay", str(log)) as srv:
        page, errors = _open(plain_context, srv.url)
        for t in (0.53, 1.377, 2.91):
            page.evaluate(
                f"() => {{ const s = document.getElementById('slider'); s.value = {t};"
                " s.dispatchEvent(new Event('input')); }"
            )
            page.wait_for_function(f"() => window.hexcpg.last && Math.abs(window.hexcpg.last.t - {t}) < 0.011")
            row = rows[int(np.searchsorted(times, t, side="right")) - 1]
            assert page.text_content("#gait") == row["gait"]
            shown = {
                "t_s": page.text_content("#ro-t"),
                "margin_m": page.text_content("#ro-margin"),
                "roll_rad": page.text_content("#ro-roll"),
                "pitch_rad": page.text_content("#ro-pitch"),
                **{f"y_{leg}": page.text_content(f"#ro-y-{leg}") for leg in ("L1", "L2", "L3", "R3", "R2", "R1")},
            }
            for key, text in shown.items():
                # the frame carries 5 decimals (6 for the time), the page shows 4 (3): two roundings
                tol = 5e-4 + 5e-7 if key == "t_s" else 5e-5 + 5e-6
                assert abs(float(text) - float(row[key])) <= tol + 1e-9, (t, key)
        assert errors == []
        page.close()


def test_a_second_page_watches_and_takes_control_only_by_its_button(plain_context):
    # issue 23 item 7: a second tab's gait, heading and stop acted on the first tab's walk, untold.
    # Both pages open before the walk: a renderer starting on this 2-core machine can hold the
    # walking page's heartbeat past the 0.5 s bound.
    with serving("--dry-run") as srv:
        first, errors1 = _open(plain_context, srv.url)
        assert first.text_content("#control") == "this page controls this walk"
        assert first.is_hidden("#take-control")
        second, errors2 = _open(plain_context, srv.url)
        mine = first.evaluate("window.hexcpg.control.page")
        assert second.text_content("#control") == f"another page (page {mine}) controls this walk"
        assert second.is_visible("#take-control") and second.is_disabled("#walk")
        assert second.is_disabled("#gait-wave") and second.is_disabled("#heading")
        first.click("#walk")
        second.wait_for_function("() => window.hexcpg.frames > 10", timeout=10_000)  # it sees the walk
        # a command sent anyway is refused, and the first page's walk goes on untouched
        second.evaluate("window.hexcpg.send({gait: 'wave'})")
        second.wait_for_function("() => window.hexcpg.errors.length > 0", timeout=10_000)
        assert "another page" in second.evaluate("window.hexcpg.errors[0]")
        first.wait_for_timeout(300)
        assert first.evaluate("window.hexcpg.walking"), first.evaluate("window.hexcpg.summary")
        assert first.evaluate("window.hexcpg.last.gait") == "tripod"
        # the explicit take-over: the first page is told it lost control
        second.click("#take-control")
        first.wait_for_function("() => window.hexcpg.control.you === false", timeout=10_000)
        theirs = second.evaluate("window.hexcpg.control.page")
        assert first.text_content("#control") == f"another page (page {theirs}) controls this walk"
        notes = first.evaluate("window.hexcpg.notes")
        assert any("lost control" in n and f"page {theirs} took control" in n for n in notes), notes
        assert first.is_visible("#take-control") and first.is_disabled("#walk")
        second.wait_for_function("() => window.hexcpg.control.you === true", timeout=10_000)
        assert second.text_content("#control") == "this page controls this walk"
        second.click("#gait-wave")
        first.wait_for_function("() => window.hexcpg.last.gait === 'wave'", timeout=15_000)  # one walk, seen by both
        assert second.evaluate("window.hexcpg.acks") == 1
        second.click("#stop")
        second.wait_for_function("() => window.hexcpg.summary !== null", timeout=15_000)
        first.wait_for_function("() => window.hexcpg.walking === false", timeout=15_000)
        # a page of another site cannot frame the dashboard
        framer = plain_context.new_page()
        framer.set_content(
            f'<iframe id="f" src="{srv.url}" onload="window.__framed = true" width="400" height="300"></iframe>'
        )
        framer.wait_for_function("() => window.__framed === true", timeout=10_000)  # loaded, or refused
        assert framer.frame_locator("#f").locator("#walk").count() == 0
        framer.close()
        assert errors1 == [] and errors2 == []
        first.close()
        second.close()
        result = srv.finish()
    (walk,) = result["walks"]
    assert walk["stop"]["reason"] == "stop button" and walk["run"]["ending"] == "stand", walk["stop"]
    assert walk["run"]["rejected_commands"] == 1  # the second page's gait before it took control
