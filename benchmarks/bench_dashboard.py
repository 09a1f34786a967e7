"""The dashboard (``hexcpg serve``): telemetry latency from the tick to the browser, and the stop.

* **latency**: each frame carries the server's ``perf_counter`` at its tick; the page, opened
  with ``?echo=1`` in the system's headless Chromium, sends it straight back, and the server
  takes the difference when the echo arrives (a round trip: tick -> hub -> uvicorn -> browser
  -> server). Baseline, in the same run and the same browser: the same frame, stamped and sent
  by a bare ``websockets`` server on localhost to a page that only parses and echoes it.
* **frame rate**: the frames the page received per second of the walk, median of the rounds.
* **stop**: the stop button on the emulator (``serve --port`` on an in-process AX-12A emulator
  recording every goal on the machine's monotonic clock): from the user's act, the button's
  ``pointerdown`` in the page (its event time, put on the monotonic clock), to the moment from
  which every servo's goal is the stand. Playwright's own hop, from its call to the press in the
  page, is measured beside it and is not the user's. Only goals after the press count, so no
  motion from before the stop is credited; a walk whose goals never all reach the stand, or a
  negative time, is a failed measurement, counted and reported, never a figure.
"""

from __future__ import annotations

import asyncio
import gc
import json
import math
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

NAME = "dashboard"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
ECHO_PAGE_JS = """(url) => new Promise((ok) => { const ws = new WebSocket(url);
  ws.onmessage = (e) => { const m = JSON.parse(e.data); ws.send(JSON.stringify({echo: m.ts})); };
  ws.onopen = () => ok(true); })"""


def _percentiles(samples_s: list[float]) -> dict:
    """n, median and p99 (ms) of round trips in s."""
    a = np.array(samples_s) * 1e3
    return {"n": len(a), "median_ms": float(np.median(a)), "p99_ms": float(np.percentile(a, 99))}


def _browser(p):
    """A context of the system's headless Chromium; Playwright's own probes (``wait_for_function``)
    evaluate strings, which the page's Content-Security-Policy may forbid, so they bypass it."""
    browser = p.chromium.launch(executable_path=_chromium(), headless=True, args=CHROMIUM_ARGS)
    return browser.new_context(bypass_csp=True)


def _chromium() -> str:
    """The system Chromium as the browser tests start it (tests/serve_helpers.py): at a lower
    priority than the server and the emulator, unable to raise it. Run as root, as on the test
    machine, Chromium raised its own processes to niceness -8, above them, which no user's
    browser can (one stop of 4 took 169 ms, the others 25-60)."""
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from serve_helpers import chromium_path

    return chromium_path()


def _dashboard_latency(browser, seconds: float) -> tuple[list[float], float, str]:
    """Round trips (s) of a dry-run walk's frames, the frames per second the page got, a frame."""
    from hexcpg.io.dryrun import DryRunBackend
    from hexcpg.locomotion.config import WalkConfig
    from hexcpg.locomotion.controller import Controller
    from hexcpg.robot import load_robot
    from hexcpg.serve.server import DashboardServer, bind
    from hexcpg.serve.session import LiveBackend, Session

    robot = load_robot()
    cfg = WalkConfig(duration_s=seconds + 30)
    controller = Controller(cfg, robot)
    backend = LiveBackend(DryRunBackend(robot, controller.dt))
    backend.start(controller.q_stand)
    session = Session(robot=robot, config=cfg, backend=backend, backend_label="dry run")
    server = DashboardServer(session, bind("127.0.0.1", 0), "127.0.0.1", None).start_thread()
    try:
        page = browser.new_page()
        page.goto(server.url + "?echo=1")
        page.wait_for_function("() => window.hexcpg.connected === true", polling=100)
        page.click("#walk")
        page.wait_for_function("() => window.hexcpg.frames > 25", polling=100)
        session.latency_s.clear()
        f0, t0 = page.evaluate("window.hexcpg.frames"), time.perf_counter()
        time.sleep(seconds)
        f1, t1 = page.evaluate("window.hexcpg.frames"), time.perf_counter()
        sample = json.dumps({k: v for k, v in page.evaluate("window.hexcpg.last").items()}, separators=(",", ":"))
        lat = list(session.latency_s)
        page.close()
    finally:
        server.stop()
    return lat, (f1 - f0) / (t1 - t0), sample


def _raw_latency(browser, frame_text: str, seconds: float, rate_hz: float) -> list[float]:
    """The same frame from a bare websockets server, echoed by a page that only parses it."""
    import websockets.asyncio.server as wss

    samples: list[float] = []
    frame = json.loads(frame_text)
    ready, stop = threading.Event(), threading.Event()
    port: list[int] = []

    async def handler(ws):
        async def sender():
            while True:
                frame["ts"] = time.perf_counter()
                await ws.send(json.dumps(frame, separators=(",", ":")))
                await asyncio.sleep(1.0 / rate_hz)

        task = asyncio.create_task(sender())
        try:
            async for msg in ws:
                samples.append(time.perf_counter() - json.loads(msg)["echo"])
        finally:
            task.cancel()

    async def main():
        async with wss.serve(handler, "127.0.0.1", 0) as srv:
            port.append(srv.sockets[0].getsockname()[1])
            ready.set()
            while not stop.is_set():
                await asyncio.sleep(0.05)

    th = threading.Thread(target=lambda: asyncio.run(main()), daemon=True)
    th.start()
    ready.wait(10)
    page = browser.new_page()
    page.evaluate(ECHO_PAGE_JS, f"ws://127.0.0.1:{port[0]}/")
    time.sleep(1.0)
    samples.clear()
    time.sleep(seconds)
    got = list(samples)
    page.close()
    stop.set()
    th.join(5)
    return got


def stand_reached_after(goals: list[tuple[float, int, int]], stand: dict[int, int], press: float, end: float) -> float:
    """Seconds from ``press`` to the first moment from which every servo's goal (``goals``:
    time, servo, ticks) is its ``stand``, over goals in [press, end); nan when a servo's goals
    there do not end at the stand or a servo got none (a failed measurement)."""
    per: dict[int, list[tuple[float, int]]] = {sid: [] for sid in stand}
    for t, sid, g in goals:
        if press <= t < end:
            per[sid].append((t, g))
    reached = -math.inf
    for sid, seq in per.items():
        if not seq or seq[-1][1] != stand[sid]:
            return math.nan
        k = len(seq)
        while k > 0 and seq[k - 1][1] == stand[sid]:
            k -= 1
        reached = max(reached, seq[k][0])
    out = reached - press
    return out if out >= 0 else math.nan  # a goal before the press cannot be the stop's


def _stop_on_emulator(browser, walks: int) -> dict:
    from hexcpg.hardware.emulator import Emulator, KinematicPlant
    from hexcpg.locomotion.config import WalkConfig
    from hexcpg.locomotion.controller import Controller
    from hexcpg.robot import load_robot
    from hexcpg.servo_units import ServoMap

    robot = load_robot()
    ids = [int(i) for i in robot.servo_id.ravel()]
    goals: list[tuple[float, int, int]] = []

    class Recording(KinematicPlant):
        def set_goal(self, servo: int, ticks: int, speed_raw: int) -> None:
            goals.append((time.monotonic(), servo, int(ticks)))
            super().set_goal(servo, ticks, speed_raw)

    stand_ticks = ServoMap.of(robot).to_ticks(Controller(WalkConfig(), robot).q_stand)
    stand = {int(robot.servo_id[i, j]): int(stand_ticks[i, j]) for i in range(6) for j in range(4)}
    presses, starts, hops = [], [], []
    # the emulator answers from a thread of this process, whose heap (Playwright, the benchmarks
    # before) is not a robot's: frozen, a full collection no longer stalls its answers (a goal
    # recorded 113 ms after the server saw the press, against 11-34 in the other walks)
    gc.collect()
    gc.freeze()
    with Emulator(ids=ids, plant=Recording(ids)) as emu:
        cmd = [sys.executable, "-m", "hexcpg.cli", "serve", "--port", emu.device]  # the default adapter latency
        proc = subprocess.Popen(
            [*cmd, "--http-port", "0", "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        try:
            url = proc.stdout.readline().strip()
            page = browser.new_page()
            page.goto(url)
            page.wait_for_function("() => window.hexcpg.connected === true", polling=100)
            page.evaluate(  # the press's own moment, on the epoch clock as time.time()
                "() => document.getElementById('stop').addEventListener('pointerdown',"
                " (e) => { window.__pressed_ms = performance.timeOrigin + e.timeStamp; }, { capture: true })"
            )
            for w in range(walks):
                starts.append(time.monotonic())
                page.evaluate("window.hexcpg.summary = null")
                page.click("#walk")
                page.wait_for_function("() => window.hexcpg.last !== null && window.hexcpg.walking === true")
                time.sleep(1.0 + 0.37 * w)  # stop at different phases
                box = page.locator("#stop").bounding_box()  # found first: Playwright's checks are not the user's
                called = time.monotonic()
                page.mouse.click(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
                # the user's act: the press in the page, put on the monotonic clock the goals are on
                presses.append(page.evaluate("() => window.__pressed_ms") / 1e3 - (time.time() - time.monotonic()))
                hops.append(presses[-1] - called)
                page.wait_for_function("() => window.hexcpg.summary !== null", timeout=20_000)
            page.close()
        finally:  # a failed round leaves no server behind (an orphan held its port and CPU)
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=60)
    gc.unfreeze()
    result = json.loads(out.strip().splitlines()[-1])
    ends = [*starts[1:], math.inf]
    reached = [stand_reached_after(goals, stand, p, e) for p, e in zip(presses, ends)]
    seen = [w["stop"]["seen_monotonic_s"] - p for w, p in zip(result["walks"], presses)]
    ok = [1e3 * v for v in reached if math.isfinite(v)]
    return {
        "walks": len(reached),
        "failed_measurements": len(reached) - len(ok),
        "stand_reached_ms": [1e3 * v if math.isfinite(v) else None for v in reached],
        "stand_reached_median_ms": statistics.median(ok) if ok else None,
        "stand_reached_min_ms": min(ok) if ok else None,
        "stand_reached_max_ms": max(ok) if ok else None,
        "server_saw_press_ms": [1e3 * v for v in seen],
        "playwright_call_to_press_ms": [1e3 * v for v in hops],
        "endings": [w["run"]["ending"] for w in result["walks"]],
    }


def run(quick: bool) -> dict:
    from playwright.sync_api import sync_playwright

    seconds, rounds = 5.0, 1 if quick else 3  # rounds interleave the two paths: the machine's load drifts
    dash: list[float] = []
    raw: list[float] = []
    fps: list[float] = []
    with tempfile.TemporaryDirectory():
        with sync_playwright() as p:
            browser = _browser(p)
            try:
                for _ in range(rounds):
                    lat, rate, sample = _dashboard_latency(browser, seconds)
                    dash += lat
                    fps.append(rate)
                    raw += _raw_latency(browser, sample, seconds, rate_hz=50.0)
                stop = _stop_on_emulator(browser, 2 if quick else 4)
            finally:
                browser.browser.close()
    return {
        "seconds": seconds * rounds,
        "frame_bytes": len(sample),
        "dashboard": _percentiles(dash),
        "raw_websocket": _percentiles(raw),
        "frames_per_s": statistics.median(fps),
        "frames_per_s_rounds": fps,
        "stop": stop,
        "goal_frames_per_s": 30.0,
        "goal_stop_ms": 100.0,
    }


def _met(ok: bool) -> str:
    return " (met)" if ok else " (not met)"


def rows(r: dict) -> list[tuple[str, str, str, str, str]]:
    d, b, s = r["dashboard"], r["raw_websocket"], r["stop"]
    fps = r.get("frames_per_s_rounds", [r["frames_per_s"]])
    med = s.get("stand_reached_median_ms")
    stop_goal = r["goal_stop_ms"]
    stop_ok = med is not None and s["failed_measurements"] == 0 and s["stand_reached_max_ms"] <= stop_goal
    stop_text = (
        f"{med:.0f} ms median of {s['walks'] - s['failed_measurements']} walks "
        f"({s['stand_reached_min_ms']:.0f}-{s['stand_reached_max_ms']:.0f})"
        if med is not None
        else "no walk measured"
    ) + (f"; {s['failed_measurements']} failed measurement(s)" if s["failed_measurements"] else "")
    return [
        (
            "dashboard telemetry round trip, tick -> browser -> server, median",
            f"{d['median_ms']:.2f} ms",
            f"{b['median_ms']:.2f} ms (same frame, bare websockets echo)",
            f"{d['median_ms'] / b['median_ms']:.1f}x",
            "-",
        ),
        (
            "dashboard telemetry round trip, p99",
            f"{d['p99_ms']:.2f} ms",
            f"{b['p99_ms']:.2f} ms",
            f"{d['p99_ms'] / b['p99_ms']:.1f}x",
            "-",
        ),
        (
            f"dashboard frames received per second (median of {len(fps)} rounds)",
            f"{statistics.median(fps):.1f} /s ({min(fps):.1f}-{max(fps):.1f})",
            "-",
            "-",
            f">= {r['goal_frames_per_s']:g} /s" + _met(min(fps) >= r["goal_frames_per_s"]),
        ),
        (
            "stop button pressed in the page (its pointerdown, the user's act) -> every servo's goal at the "
            "stand (emulator; only goals after the press count)",
            stop_text,
            "-",
            "-",
            f"<= {stop_goal:g} ms in every walk" + _met(stop_ok),
        ),
    ]


def notes(r: dict) -> str:
    return (
        f"Dashboard: {r['dashboard']['n']} echoes over {r['seconds']:g} s of dry-run walks ({r['frame_bytes']} "
        "bytes a frame), in the system's headless Chromium, interleaved with as long of the baseline: the same "
        "frame at 50 Hz from a bare `websockets` server to a page that only parses and echoes it. The dashboard's "
        "path adds the loop thread's hand-off, uvicorn, and a page that also draws; on a loaded machine the "
        "walk's thread competes with the server's for the GIL. The stop row: `serve --port` on an "
        "in-process emulator that records every goal on the monotonic clock, timed from the button's "
        "pointerdown in the page (the server saw the press "
        + ", ".join(f"{v:.0f}" for v in r["stop"].get("server_saw_press_ms", []))
        + " ms after it; Playwright's call reached the page "
        + ", ".join(f"{v:.0f}" for v in r["stop"].get("playwright_call_to_press_ms", []))
        + " ms after it was made, not counted); the stop writes the stand's goals at once and the "
        "servos' own moving speed (`STAND_SPEED_RAD_S`, 0.5 rad/s) takes the legs there, so the goals are at "
        "the stand within a tick or two and the legs arrive about span / 0.5 rad/s later."
    )
