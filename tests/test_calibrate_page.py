"""``hexcpg calibrate --dashboard`` (issue 25 item 3): the owner answers each prompt in the page,
in a real headless Chromium, with the emulated owner's hands on a scrambled robot (horns within
+-30 deg, random directions). The page shows the prompt, the asked leg joint by joint (the angle
asked and the angle its servo reads, by the description as it stands) and the 3D robot twice: the
pose read and, pale, the pose asked; the calibration recovers what the terminal's does."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest
from bringup_helpers import owner_pose
from sdk_helpers import IN_PROCESS_LATENCY_MS
from test_serve_view3d import FEET_TOL_M, _launch

from hexcpg.hardware.calibrate import reference_pose
from hexcpg.hardware.emulator import EmulatorClock, robot_emulator
from hexcpg.hardware.scramble import hand_pose, scramble
from hexcpg.kinematics.body import foot_positions
from hexcpg.serve.calibration import calibrate_in_browser
from hexcpg.serve.server import bind
from hexcpg.servo_units import ServoMap
from hexcpg.servos import servo_model
from hexcpg.shipped_robots import resolve_robot

pytestmark = pytest.mark.wallclock  # a browser and the page's polls: runs alone, after the parallel part
PROMPT_TIMEOUT_MS = 15_000
# The page shows degrees to 0.1: a joint read agrees with the ticks the hands set, decoded by the
# description, within half that plus the frame's rounding (1e-5 rad)
SHOWN_TOL_DEG = 0.06


@pytest.fixture(scope="module")
def browser():
    import playwright.sync_api as playwright_sync  # a test dependency: never skipped

    with playwright_sync.sync_playwright() as p:
        b = _launch(p)
        try:
            yield b
        finally:
            b.close()


class Calibrating:
    """``calibrate_in_browser`` on its own thread against an in-process scrambled emulator."""

    def __init__(self, name: str, seed: int, out):
        self.robot = resolve_robot(name)
        self.drawn = scramble(self.robot, seed)
        self.truth = self.drawn.truth_robot(self.robot)
        self.emu = robot_emulator(self.truth, line_baud=True)
        self.out, self.urls, self.result = out, [], {}
        self.ready = threading.Event()

    def start(self):
        self.emu.__enter__()
        sock = bind("127.0.0.1", 0)

        def announce(url):
            self.urls.append(url)
            self.ready.set()

        def run():
            try:
                self.result["run"] = calibrate_in_browser(
                    self.robot, self.emu.device, str(self.out), sock, "127.0.0.1", announce,
                    latency_ms=IN_PROCESS_LATENCY_MS, clock=EmulatorClock(self.emu),
                )  # fmt: skip
            except BaseException as e:  # the test reads it
                self.result["error"] = e
            finally:
                self.ready.set()

        self.thread = threading.Thread(target=run, daemon=True)
        self.thread.start()
        assert self.ready.wait(30) and self.urls, self.result
        return self.urls[0]

    def stop(self):
        self.thread.join(30 if self.result else 5)  # a failed test leaves it waiting for an answer: let it be
        self.emu.__exit__(None, None, None)


def _answer(page, cal, q_ref, n, check=None):
    """Wait for prompt ``n`` in the page, do what it asks with the owner's hands, wait for the
    page to show the joints read after it, then ``check(page, ask, q)`` and press done."""
    page.wait_for_function(f"() => window.hexcpg.ask && window.hexcpg.ask.n === {n}", timeout=PROMPT_TIMEOUT_MS)
    ask = page.evaluate("window.hexcpg.ask")
    leg, q = owner_pose(cal.truth, q_ref, ask["text"])
    hand_pose(cal.emu, cal.truth, leg, q)
    # what the description reads at the ticks the hands set: the page's "read" column must show it
    ticks = ServoMap.of(cal.truth).to_ticks(np.tile(q, (6, 1)))[leg]
    want = np.degrees(ServoMap.of(cal.robot).to_rad(np.tile(ticks, (6, 1)))[leg])
    page.wait_for_function(
        """([n, leg, want, tol]) => { const p = window.hexcpg.pose; return p && p.n === n &&
           p.q[leg].every((v, k) => v !== null && Math.abs(v * 180 / Math.PI - want[k]) <= tol); }""",
        arg=[n, leg, want.tolist(), 1e-3],
        timeout=PROMPT_TIMEOUT_MS,
    )
    shown = [
        float(c) for c in page.eval_on_selector_all("#joints tr td:nth-child(3)", "cs => cs.map(c => c.textContent)")
    ]
    assert np.abs(np.array(shown) - want).max() <= SHOWN_TOL_DEG, (shown, want)
    if check is not None:
        check(page, ask, want)
    page.click("#ok")
    return want


def test_a_calibration_in_the_page_recovers_every_zero_and_shows_the_pose_asked_and_read(browser, tmp_path):
    cal = Calibrating("phantomx-ax12a", 4, tmp_path / "mine.toml")
    robot = cal.robot
    q_ref = reference_pose(robot)[0]
    url = cal.start()
    page = browser.new_page()
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    try:
        page.goto(url)

        held = {}  # L1's joints read (deg, by the description) when it was held at the reference

        def the_3d_view_shows_both_poses(page, ask, want):
            # prompt 4 (1 holds L1, 2 moves its joint 1, 3 puts it back), L1's joint 2 moved by hand:
            # the pale robot stands in the pose asked, the other in the pose read (their feet from the
            # page's own URDF model, body frame, against hexcpg's kinematics)
            assert ask["joint"] == 1 and ask["leg"] == 0, ask
            page.wait_for_function(
                "() => window.hexcpg.view3d && window.hexcpg.view3d.ghost", timeout=PROMPT_TIMEOUT_MS
            )
            pose = page.evaluate("window.hexcpg.pose")
            ghost = np.array(pose["ghost"], dtype=float)
            asked = np.array(ask["target"])
            assert ghost[0] == pytest.approx(asked, abs=1e-5) and abs(asked[1] - q_ref[1]) == pytest.approx(
                math.radians(15)
            )
            got = np.array(page.evaluate("async () => await window.hexcpg.view3d.ghostFeetBody()"))
            assert np.abs(got - foot_positions(robot, ghost)).max() <= FEET_TOL_M
            read = np.array(page.evaluate("async () => await window.hexcpg.view3d.feetBody()"))
            assert np.abs(read - np.array(pose["legs"])[:, 0]).max() <= FEET_TOL_M
            assert page.eval_on_selector("#joints tr.asked td", "c => c.textContent") == "2"  # the asked row marked
            # "moved": since the leg was held at the reference (the readings' own zeros are uncalibrated)
            moved = float(page.eval_on_selector("#joints tr.asked td:nth-child(4)", "c => c.textContent"))
            assert abs(moved - (want[1] - held["L1"][1])) <= SHOWN_TOL_DEG and abs(moved) > 10, (moved, want)

        prompts = 6 * (1 + 2 * robot.n_joints)
        for n in range(1, prompts + 1):
            want = _answer(page, cal, q_ref, n, the_3d_view_shows_both_poses if n == 4 else None)
            if n == 1:
                held["L1"] = want
        page.wait_for_function("() => window.hexcpg.done !== null", timeout=PROMPT_TIMEOUT_MS)
        done = page.evaluate("window.hexcpg.done")
    finally:
        page.close()
        cal.stop()
    assert "error" not in cal.result, cal.result
    run = cal.result["run"]
    tick_deg = math.degrees(servo_model(robot.servo_models[0]).rad_per_tick)
    for j, got in zip(cal.drawn.joints, run.calibration.joints):
        assert got.direction == j.direction and abs(got.zero_deg - j.zero_deg) <= tick_deg, (j, got)
    assert done["passed"] and "stands" in done["text"] and str(cal.out) in done["text"], done
    assert cal.out.exists() and not errors, errors


def test_stop_in_the_page_writes_nothing_and_leaves_every_torque_off(browser, tmp_path):
    cal = Calibrating("phantomx-ax12a", 5, tmp_path / "mine.toml")
    url = cal.start()
    page = browser.new_page()
    try:
        page.goto(url)
        page.wait_for_function("() => window.hexcpg.ask && window.hexcpg.ask.n === 1", timeout=PROMPT_TIMEOUT_MS)
        for sid in cal.truth.servo_id.ravel():  # on, as if something had turned them on: the stop turns them off
            cal.emu.preset(int(sid), torque_enable=1)
        page.click("#quit")
        page.wait_for_function("() => window.hexcpg.done !== null", timeout=PROMPT_TIMEOUT_MS)
        done = page.evaluate("window.hexcpg.done")
        torque = [cal.emu.register(int(s), "torque_enable") for s in cal.truth.servo_id.ravel()]
    finally:
        page.close()
        cal.stop()
    assert "stopped by the owner" in str(cal.result.get("error")), cal.result
    assert not done["passed"] and "stopped" in done["text"] and not cal.out.exists()
    assert not any(torque), torque


def test_the_page_is_guarded_as_the_dashboard_and_bad_options_are_refused_before_anything_is_sent(tmp_path, capsys):
    import http.client

    from hexcpg.cli import main
    from hexcpg.serve.calibration import CalibrationDesk, CalibrationServer

    def get(port, host, origin=None, path="/"):
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
        conn.request("GET", path, headers={"Host": host, **({"Origin": origin} if origin else {})})
        status = conn.getresponse().status
        conn.close()
        return status

    robot = resolve_robot("phantomx-ax12a")
    for token in (None, "s3cret"):
        with CalibrationServer(CalibrationDesk(robot), bind("127.0.0.1", 0), "127.0.0.1", token) as server:
            port = server.sock.getsockname()[1]
            me = f"127.0.0.1:{port}"
            assert get(port, f"evil.example:{port}") == 421  # a DNS-rebound name
            assert get(port, me, origin="http://evil.example") == 403  # a page of another site
            assert get(port, me, path="/?token=s3cret") == 200
            assert get(port, me) == (200 if token is None else 403)
    out = tmp_path / "mine.toml"
    argv = ["calibrate", "--robot", "phantomx-ax12a", "--port", "/dev/null", "--out", str(out), "--dashboard"]
    with bind("127.0.0.1", 0) as taken:
        used = str(taken.getsockname()[1])
        for extra, says in ((["--answers", "-"], "--answers"), (["--http-port", used], "--http-port")):
            assert main([*argv, *extra]) == 2
            err = capsys.readouterr().err.strip().splitlines()
            assert len(err) == 1 and says in err[0] and "Traceback" not in err[0], err
    assert not out.exists()
