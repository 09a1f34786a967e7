"""The dashboard (``hexcpg serve``): telemetry latency from the tick to the browser, and the stop.

* **latency**: each frame carries the server's ``perf_counter`` at its tick; the page, opened
  with ``?echo=1`` in the system's headless Chromium, sends it straight back, and the server
  takes the difference when the echo arrives (a round trip: tick -> hub -> uvicorn -> browser
  -> server). Baseline, in the same run and the same browser: the same frame, stamped and sent
  by a bare ``websockets`` server on localhost to a page that only parses and echoes it.
* **frame rate**: the frames the page received per second of the walk.
* **stop**: the stop button on the emulator (``serve --port`` on an in-process AX-12A emulator
  recording every goal): from the server seeing the click to the moment after which every
  servo's goal only approaches the stand, and to the last goal (the stand reached).
"""

from __future__ import annotations

import asyncio
import json
import math
import shutil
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
    exe = shutil.which("chromium") or "/usr/bin/chromium"
    return p.chromium.launch(executable_path=exe, headless=True, args=CHROMIUM_ARGS)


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
        page.wait_for_function("window.hexcpg.connected === true", polling=100)
        page.click("#walk")
        page.wait_for_function("window.hexcpg.frames > 25", polling=100)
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


def _stop_on_emulator(browser, walks: int) -> dict:
    from hexcpg.ax12a import ServoMap
    from hexcpg.hardware.emulator import AX12Emulator, KinematicPlant
    from hexcpg.locomotion.config import WalkConfig
    from hexcpg.locomotion.controller import Controller
    from hexcpg.robot import load_robot

    robot = load_robot()
    ids = [int(i) for i in robot.servo_id.ravel()]
    goals: list[tuple[float, int, int]] = []

    class Recording(KinematicPlant):
        def set_goal(self, servo: int, ticks: int, speed_raw: int) -> None:
            goals.append((time.monotonic(), servo, int(ticks)))
            super().set_goal(servo, ticks, speed_raw)

    stand_ticks = ServoMap.of(robot).to_ticks(Controller(WalkConfig(), robot).q_stand)
    stand = {int(robot.servo_id[i, j]): int(stand_ticks[i, j]) for i in range(6) for j in range(4)}
    onset, arrive, starts = [], [], []
    with AX12Emulator(ids=ids, plant=Recording(ids)) as emu:
        cmd = [sys.executable, "-m", "hexcpg.cli", "serve", "--port", emu.device, "--latency-ms", "60"]
        proc = subprocess.Popen(
            [*cmd, "--http-port", "0", "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        url = proc.stdout.readline().strip()
        page = browser.new_page()
        page.goto(url)
        page.wait_for_function("window.hexcpg.connected === true", polling=100)
        for w in range(walks):
            starts.append(time.monotonic())
            page.evaluate("window.hexcpg.summary = null")
            page.click("#walk")
            page.wait_for_function("window.hexcpg.last !== null && window.hexcpg.walking === true")
            time.sleep(1.0 + 0.37 * w)  # stop at different phases
            page.click("#stop")
            page.wait_for_function("window.hexcpg.summary !== null", timeout=20_000)
        page.close()
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=60)
    result = json.loads(out.strip().splitlines()[-1])
    starts.append(math.inf)
    for k, walk in enumerate(result["walks"]):
        seen = walk["stop"]["seen_monotonic_s"]
        per: dict[int, list[tuple[float, int]]] = {}
        for t, sid, g in goals:
            if max(starts[k], seen - 1.0) <= t < starts[k + 1]:
                per.setdefault(sid, []).append((t, g))
        settled, last_t = -math.inf, -math.inf
        for sid, seq in per.items():
            d = [abs(g - stand[sid]) for _, g in seq]
            i = len(d) - 1
            while i > 0 and d[i - 1] >= d[i]:
                i -= 1
            settled = max(settled, seq[i][0])
            first_at_stand = next(t for (t, g) in seq[i:] if g == stand[sid])
            last_t = max(last_t, first_at_stand)
        onset.append(settled - seen)
        arrive.append(last_t - seen)
    return {
        "walks": len(onset),
        "onset_ms": [1e3 * v for v in onset],
        "onset_max_ms": 1e3 * max(onset),
        "stand_reached_ms": [1e3 * v for v in arrive],
        "stand_reached_median_ms": 1e3 * statistics.median(arrive),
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
                browser.close()
    return {
        "seconds": seconds * rounds,
        "frame_bytes": len(sample),
        "dashboard": _percentiles(dash),
        "raw_websocket": _percentiles(raw),
        "frames_per_s": min(fps),
        "stop": stop,
        "goal_frames_per_s": 30.0,
        "goal_stop_ms": 100.0,
    }


def rows(r: dict) -> list[tuple[str, str, str, str, str]]:
    d, b, s = r["dashboard"], r["raw_websocket"], r["stop"]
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
        ("dashboard frames received per second (worst round)", f"{r['frames_per_s']:.1f} /s", "-", "-", ">= 30 /s"),
        (
            f"stop button -> servos heading to the stand (emulator, {s['walks']} walks, max)",
            f"{s['onset_max_ms']:.0f} ms",
            "-",
            "-",
            "<= 100 ms",
        ),
        (
            "stop button -> every servo's goal at the stand (median)",
            f"{s['stand_reached_median_ms']:.0f} ms (max {max(s['stand_reached_ms']):.0f})",
            "-",
            "-",
            "<= 100 ms",
        ),
    ]


def notes(r: dict) -> str:
    return (
        f"Dashboard: {r['dashboard']['n']} echoes over {r['seconds']:g} s of dry-run walks ({r['frame_bytes']} "
        "bytes a frame), in the system's headless Chromium, interleaved with as long of the baseline: the same "
        "frame at 50 Hz from a bare `websockets` server to a page that only parses and echoes it. The dashboard's "
        "path adds the loop thread's hand-off, uvicorn, and a page that also draws; on a loaded machine the "
        "walk's thread competes with the server's for the GIL. The stop rows: `serve --port` on an "
        "in-process emulator that records every goal; the stop writes the stand's goals at once and the "
        "servos' own moving speed (`STAND_SPEED_RAD_S`, 0.5 rad/s) takes the legs there, so the goals are at "
        "the stand within a tick or two and the legs arrive about span / 0.5 rad/s later."
    )
