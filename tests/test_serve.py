"""``hexcpg serve`` without a browser: frames, the hub in the one loop, messages, bad input."""

from __future__ import annotations

import json
import socket
import subprocess
import time

import numpy as np
import pytest
from serve_helpers import FreezableLink, beating, serving

from hexcpg.cli import main
from hexcpg.io.dryrun import DryRunBackend
from hexcpg.io.loop import run
from hexcpg.io.telemetry import TelemetryCSV, columns
from hexcpg.kinematics.body import foot_positions
from hexcpg.locomotion.config import WalkConfig
from hexcpg.locomotion.controller import Controller
from hexcpg.robot import load_robot
from hexcpg.serve.frames import leg_points_body, make_frame
from hexcpg.serve.hub import Hub
from hexcpg.serve.replay import read_replay
from hexcpg.serve.server import DashboardServer, bind, needs_token
from hexcpg.serve.session import LiveBackend, Session
from hexcpg.stability import support_polygon

ROBOT = load_robot()


def test_drawn_legs_end_at_the_feet_of_the_kinematics(rng):
    for _ in range(20):
        q = rng.uniform(ROBOT.lower, ROBOT.upper, size=(6, 4))
        pts = leg_points_body(ROBOT, q)
        assert np.allclose(pts[:, -1], foot_positions(ROBOT, q), atol=1e-12)
        assert np.allclose(pts[:, 0], ROBOT.mount_xyz, atol=1e-12)
        # each drawn link is as long as its DH row says (a and d of the row)
        for j, row in enumerate(ROBOT.dh):
            length = np.linalg.norm(pts[:, j + 1] - pts[:, j], axis=1)
            assert np.allclose(length, np.hypot(row.a_m, row.d_m), atol=1e-12)


def test_a_frame_draws_the_support_polygon_of_the_feet_down():
    q = np.tile(ROBOT.standing_q, (6, 1))
    down = np.array([True, False, True, False, True, False])
    f = make_frame(ROBOT, 1.0, "tripod", np.zeros(6), ~down, q, down, None, 0.05, 0.0, 0.0, None)
    hull = support_polygon(foot_positions(ROBOT, q)[:, :2], down)
    assert np.allclose(np.array(f["support"]), hull, atol=1e-4)
    assert f["contact"] == [1, 0, 1, 0, 1, 0] and f["stance"] == [1, 0, 1, 0, 1, 0]
    assert f["rpy"] is None and f["load"] is None
    json.dumps(f)  # JSON-able as it is


def test_the_hub_stops_a_walk_at_the_stand_within_a_tick():
    cfg = WalkConfig(duration_s=5.0)
    controller = Controller(cfg, ROBOT)
    frames: list[dict] = []
    hub = Hub(ROBOT, cfg.control_hz, lambda text: frames.append(json.loads(text)))

    class StopAt:
        def on_tick(self, k, obs, action):
            if k == 120:
                hub.stop("test")

        def close(self):
            pass

    backend = DryRunBackend(ROBOT, controller.dt, paced=False)
    r = run(backend, controller, cfg.duration_s, [hub, StopAt()], [hub])
    assert r.reason == "stopped by a command" and r.ending == "stand"
    assert r.ticks == 121  # the stop is taken at the next tick's poll
    assert np.allclose(backend.last_command, controller.q_stand)
    assert hub.stop_event is not None and hub.stop_event.reason == "test"
    assert frames and frames[0]["type"] == "tick" and frames[-1]["t"] <= 1.2
    assert set(frames[-1]["live"]["duty"]) == {"L1", "L2", "L3", "R3", "R2", "R1"}


@pytest.fixture
def dry_server():
    cfg = WalkConfig(duration_s=60.0)
    controller = Controller(cfg, ROBOT)
    backend = LiveBackend(DryRunBackend(ROBOT, controller.dt))
    backend.start(controller.q_stand)
    session = Session(robot=ROBOT, config=cfg, backend=backend, backend_label="dry run")
    server = DashboardServer(session, bind("127.0.0.1", 0), "127.0.0.1", None).start_thread()
    try:
        yield server
    finally:
        server.stop()


def _recv_until(ws, kind: str, n: int = 200) -> dict:
    for _ in range(n):
        m = json.loads(ws.recv(timeout=5))
        if m["type"] == kind:
            return m
    raise AssertionError(f"no {kind} message")


# a paced dry run behind the page's heartbeat, timed on the wall clock: runs alone, after the parallel part
@pytest.mark.wallclock
def test_malformed_messages_get_an_error_and_the_walk_goes_on(dry_server):
    import websockets.sync.client as wsc

    with wsc.connect(dry_server.url.replace("http", "ws") + "ws") as ws, beating(ws):
        assert json.loads(ws.recv(timeout=5))["type"] == "hello"
        ws.send(json.dumps({"gait": "wave"}))
        assert "no walk is running" in _recv_until(ws, "error")["message"]
        ws.send(json.dumps({"walk": 1}))  # 1 == True in Python, but not a walk request
        assert "walk: send" in _recv_until(ws, "error")["message"] and not dry_server.session.walking
        ws.send(json.dumps({"walk": True}))
        _recv_until(ws, "status")
        before = _recv_until(ws, "tick")
        bad = [
            "not json",
            "[1, 2]",
            json.dumps({"gait": "gallop"}),
            json.dumps({"period": -1}),
            json.dumps({"step_length": 5}),
            json.dumps({"speed": "fast"}),
            json.dumps({"warp": 9}),
            json.dumps({"stop": "yes"}),
            json.dumps({"seek": 1.0}),
            json.dumps({"walk": 1}),
            json.dumps({"echo": "x"}),
            json.dumps({"beat": 1}),
            "\u00ff" * 3,
            b'{"gait": "wave"}',  # a binary frame
            "[" * 100_000 + "]" * 100_000,  # nested deeper than the parser's recursion
            json.dumps({"gait": "wave", "x": [[[[[[[[1]]]]]]]]}),
        ]
        for text in bad:
            ws.send(text)
            assert _recv_until(ws, "error")["message"], text
        after = _recv_until(ws, "tick")
        assert after["t"] > before["t"] and after["gait"] == "tripod"
        assert dry_server.session.walking and dry_server.session.hub.stop_event is None
        ws.send(json.dumps({"walk": True}))
        assert "already running" in _recv_until(ws, "error")["message"]
        sent_after = _recv_until(ws, "tick")["t"]
        ws.send(json.dumps({"gait": "wave"}))
        ack = _recv_until(ws, "ack")
        assert ack["command"] == {"gait": "wave"}
        # the controller's time of the tick before it took the command: after the frame before it was sent
        assert ack["t"] >= sent_after, (ack, sent_after)
    # the connection closed: the walk stops at the stand
    deadline = time.monotonic() + 10
    while dry_server.session.walking and time.monotonic() < deadline:
        time.sleep(0.05)
    walk = dry_server.session.walks[-1]
    assert walk.stop.reason == "browser connection lost" and walk.run.ending == "stand"


# The hub looks at the silence once a tick (10 ms at 100 Hz) and the loop takes its stop at the
# next tick's poll: 2 ticks; the rest is this 2-core machine's scheduling of the server's threads.
SILENT_MARGIN_S = 0.1


# a paced dry run behind the page's heartbeat, timed on the wall clock: runs alone, after the parallel part
@pytest.mark.wallclock
def test_a_silent_browser_stops_the_walk_at_the_stand(dry_server):
    import websockets.sync.client as wsc

    from hexcpg.serve.hub import HEARTBEAT_TIMEOUT_S

    port = int(dry_server.url.rsplit(":", 1)[1].strip("/"))
    link = FreezableLink(port)
    try:  # through the link, but naming the server's own address as Host (another port is refused)
        sock = socket.create_connection(("127.0.0.1", link.port))
        with wsc.connect(f"ws://127.0.0.1:{port}/ws", sock=sock, close_timeout=0.5) as ws, beating(ws):
            _recv_until(ws, "hello")
            ws.send(json.dumps({"walk": True}))
            _recv_until(ws, "status")
            time.sleep(1.0)
            assert dry_server.session.walking  # beating, it walks on past the bound
            link.freeze()  # the link dies without closing: the beats no longer arrive
            deadline = time.monotonic() + 10
            while dry_server.session.walking and time.monotonic() < deadline:
                time.sleep(0.01)
            walk = dry_server.session.walks[-1]
            assert walk.stop is not None and walk.stop.reason.startswith("browser silent"), walk.stop
            assert walk.run.ending == "stand" and walk.run.reason == "stopped by a command"
            silent_s = walk.stop.seen_monotonic_s - link.last_up_s
            assert HEARTBEAT_TIMEOUT_S <= silent_s <= HEARTBEAT_TIMEOUT_S + SILENT_MARGIN_S, silent_s
            print(f"stop seen {silent_s * 1e3:.1f} ms after the last bytes went to the server")
    finally:
        link.close()


def test_only_loopback_binds_without_a_token():
    assert not needs_token("127.0.0.1") and not needs_token("::1") and not needs_token("localhost")
    # the rest of 127.0.0.0/8 is not this server's own: issue 23 served 127.0.0.2 without a token
    assert needs_token("127.0.0.2") and needs_token("127.1.0.1")
    assert needs_token("0.0.0.0") and needs_token("192.168.1.5") and needs_token("robot.local")


def _serve(capsys, *args: str) -> subprocess.CompletedProcess[str]:
    """``hexcpg serve ARGS`` refused in this process (the same main() a user's process runs: its
    exit code and streams), not in a new one (1-2 s of imports each)."""
    rc = main(["serve", *args])
    out, err = capsys.readouterr()
    return subprocess.CompletedProcess(["hexcpg", "serve", *args], rc, out, err)


def _one_line_exit_2(p: subprocess.CompletedProcess[str], *words: str) -> None:
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hexcpg: error:"), p.stderr
    for w in words:
        assert w in lines[0], lines[0]
    assert p.stdout == ""  # no URL: nothing was served


def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys):
    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen(1)
    try:
        _one_line_exit_2(_serve(capsys, "--dry-run", "--http-port", str(busy.getsockname()[1])), "in use")
    finally:
        busy.close()
    _one_line_exit_2(_serve(capsys, "--port", "/dev/no-such-port", "--http-port", "0"), "/dev/no-such-port")
    _one_line_exit_2(_serve(capsys, "--dry-run", "--commands", "-", "--http-port", "0"), "--commands")
    _one_line_exit_2(_serve(capsys, "--replay", "missing.csv", "--http-port", "0"), "not found")
    wrong = tmp_path / "wrong.csv"
    wrong.write_text("a,b,c\n1,2,3\n")
    _one_line_exit_2(_serve(capsys, "--replay", str(wrong), "--http-port", "0"), "missing t_s")
    good = tmp_path / "good.csv"
    controller = Controller(WalkConfig(duration_s=0.3), ROBOT)
    run(DryRunBackend(ROBOT, controller.dt, paced=False), controller, 0.3, [TelemetryCSV(good)])
    text = good.read_text()
    assert len(read_replay(good).log.t) == 30  # the good file replays
    cut = tmp_path / "cut.csv"
    cut.write_text(text[: len(text) - 200])  # the last row loses fields
    _one_line_exit_2(_serve(capsys, "--replay", str(cut), "--http-port", "0"), "row 30", "truncated")
    binary = tmp_path / "binary.csv"
    binary.write_bytes(bytes(range(256)) * 4)
    _one_line_exit_2(_serve(capsys, "--replay", str(binary), "--http-port", "0"), "binary.csv")
    nan = tmp_path / "word.csv"
    nan.write_text(text.replace(text.splitlines()[5].split(",")[2], "abc", 1))
    _one_line_exit_2(_serve(capsys, "--replay", str(nan), "--http-port", "0"), "row 5")
    empty = tmp_path / "empty.csv"
    empty.write_text(",".join(columns()) + "\n")
    _one_line_exit_2(_serve(capsys, "--replay", str(empty), "--http-port", "0"), "none")
    # a replay over the size limit (a sparse file: no disk used), refused before it is read
    from hexcpg.serve.replay import MAX_REPLAY_BYTES

    huge = tmp_path / "huge.csv"
    with huge.open("wb") as f:
        f.write(text.encode())
        f.truncate(MAX_REPLAY_BYTES + 1)
    _one_line_exit_2(
        _serve(capsys, "--replay", str(huge), "--http-port", "0"), "huge.csv", f"{MAX_REPLAY_BYTES // 2**20} MiB"
    )
    at_limit = tmp_path / "at_limit.csv"  # the limit itself is allowed: refused later, for its NUL padding
    with at_limit.open("wb") as f:
        f.write(text.encode())
        f.truncate(MAX_REPLAY_BYTES)
    p = _serve(capsys, "--replay", str(at_limit), "--http-port", "0")
    assert p.returncode == 2 and "MiB" not in p.stderr, p.stderr


def test_a_replay_with_the_wrong_robot_is_refused_naming_both(tmp_path, capsys):
    from hexcpg.shipped_robots import resolve_robot

    three = resolve_robot("phantomx-ax12a")
    logs = {}
    for robot in (ROBOT, three):
        controller = Controller(WalkConfig(duration_s=0.3), robot)
        logs[robot.n_joints] = tmp_path / f"joints{robot.n_joints}.csv"
        run(DryRunBackend(robot, controller.dt, paced=False), controller, 0.3, [TelemetryCSV(logs[robot.n_joints])])
    for log, robot_arg, wrong in ((logs[3], [], ROBOT), (logs[4], ["--robot", "phantomx-ax12a"], three)):
        p = _serve(capsys, "--replay", str(log), *robot_arg, "--http-port", "0")
        other = 4 if wrong is three else 3
        _one_line_exit_2(p, log.name, f"{other} joints per leg", f"{wrong.name} has {wrong.n_joints}")
    # the right robot replays: each drawn leg is its mount and its 3 joints' frames, all finite
    replay = read_replay(logs[3], three)
    f = replay.frame_at(three, 0.2)
    assert np.array(f["legs"], dtype=float).shape == (6, 4, 3) and np.isfinite(np.array(f["legs"], dtype=float)).all()


def test_each_walk_writes_its_own_log(tmp_path):
    from hexcpg.io.telemetry import load_log

    cfg = WalkConfig(duration_s=0.5)
    controller = Controller(cfg, ROBOT)
    backend = LiveBackend(DryRunBackend(ROBOT, controller.dt, paced=False))
    backend.start(controller.q_stand)
    session = Session(robot=ROBOT, config=cfg, backend=backend, logs=(tmp_path / "run.csv",))
    for _ in range(2):
        session.start_walk()
        session._thread.join(30)
    assert [w.run.reason for w in session.walks] == ["completed", "completed"]
    for name in ("run.csv", "run-2.csv"):
        assert len(load_log(tmp_path / name).t) == 50


# in the parallel part under load 10-16, serve took over 40 s to end on its SIGINT: run alone, after it
@pytest.mark.wallclock
@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM", "SIGHUP"])
def test_a_signal_ends_serve_after_its_summary_with_128_plus_its_number(sig):
    # issue 11: the rule of every command that runs the loop (docs/safety.md): 130 / 143 / 129
    import signal

    with serving("--dry-run") as srv:
        srv.proc.send_signal(getattr(signal, sig))
        out, err = srv.proc.communicate(timeout=40)
    assert out.strip(), (srv.proc.returncode, err)
    d = json.loads([ln for ln in out.splitlines() if ln.strip()][-1])
    assert srv.proc.returncode == 128 + getattr(signal, sig) and d["signal"] == sig, (srv.proc.returncode, d, err)
    assert d["ending"] == "stand" and "Traceback" not in err, err


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM", "SIGHUP"])
def test_a_stop_signal_after_the_address_is_out_only_asks_the_server_to_end(sig):
    # a CI run: a SIGINT just after the address, raised as KeyboardInterrupt at whatever bytecode it
    # landed on (one inside an import is dropped by importlib), left serve running past its summary.
    # The handler now only records the signal and ends the server; the code it lands in goes on.
    import signal

    from hexcpg.serve.server import serve

    cfg = WalkConfig(duration_s=60.0)
    backend = LiveBackend(DryRunBackend(ROBOT, Controller(cfg, ROBOT).dt))
    backend.start(Controller(cfg, ROBOT).q_stand)
    session = Session(robot=ROBOT, config=cfg, backend=backend, backend_label="dry run")
    went_on = []

    def announce(url: str) -> None:
        signal.raise_signal(getattr(signal, sig))  # lands here, as one could land in any import
        went_on.append(url)

    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    t0 = time.monotonic()
    served = serve(session, bind("127.0.0.1", 0), "127.0.0.1", announce)
    took = time.monotonic() - t0
    backend.close()
    assert went_on, "the signal was raised where it landed"
    assert served.signal == sig and served.to_dict()["ending"] == "stand", served.to_dict()
    assert took < 5.0, f"serve took {took:.1f} s to end after the signal"
    assert {s: signal.getsignal(s) for s in before} == before  # the caller's handlers are back


def test_serve_builds_the_robots_urdf_before_its_address_is_out(monkeypatch):
    # built at the first GET /robot.urdf, during a walk, yourdfpy's first import (1.4 s) held the
    # interpreter from the walk's thread: 42 Hz of 100, and a dead-man stop 195 ms from its release
    import signal

    from hexcpg.serve.robot_model import RobotUrdf
    from hexcpg.serve.server import serve

    events = []
    build = RobotUrdf.xml

    def xml(self):
        events.append("built")
        return build(self)

    monkeypatch.setattr(RobotUrdf, "xml", xml)
    cfg = WalkConfig(duration_s=60.0)
    backend = LiveBackend(DryRunBackend(ROBOT, Controller(cfg, ROBOT).dt))
    backend.start(Controller(cfg, ROBOT).q_stand)
    session = Session(robot=ROBOT, config=cfg, backend=backend, backend_label="dry run")

    def announce(url: str) -> None:
        events.append("announced")
        signal.raise_signal(signal.SIGINT)  # and the serving ends

    serve(session, bind("127.0.0.1", 0), "127.0.0.1", announce)
    backend.close()
    assert events == ["built", "announced"]


def _reply(ws, n: int = 400) -> dict:
    """The next answer to a message (an ``ack`` or an ``error``), past frames and status."""
    for _ in range(n):
        m = json.loads(ws.recv(timeout=5))
        if m["type"] in ("ack", "error"):
            return m
    raise AssertionError("no answer")


def _wait(cond, timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond() and time.monotonic() < deadline:
        time.sleep(0.02)


# a paced dry run behind the page's heartbeat, timed on the wall clock: runs alone, after the parallel part
@pytest.mark.wallclock
def test_one_page_controls_the_others_watch_and_take_control_explicitly(dry_server):
    # issue 23 item 7: a second tab's gait, heading and stop acted on the first tab's walk, untold
    import websockets.sync.client as wsc

    url = dry_server.url.replace("http", "ws") + "ws"
    session = dry_server.session
    with wsc.connect(url) as a, beating(a), wsc.connect(url) as b, beating(b):
        ha, hb = _recv_until(a, "hello"), _recv_until(b, "hello")
        pa, pb = ha["control"]["page"], hb["control"]["page"]
        assert ha["control"] == {"type": "control", "page": pa, "controller": pa, "you": True}
        assert hb["control"] == {"type": "control", "page": pb, "controller": pa, "you": False}
        b.send(json.dumps({"walk": True}))
        assert "another page" in _reply(b)["message"] and not session.walking
        a.send(json.dumps({"walk": True}))
        _recv_until(a, "status")
        _recv_until(b, "tick")  # the watching page sees the walk
        for cmd in ({"gait": "wave"}, {"heading": 0.5}, {"stop": True}):
            b.send(json.dumps(cmd))
            m = _reply(b)
            assert m["type"] == "error" and f"another page (page {pa}) controls" in m["message"], (cmd, m)
        assert session.walking and session.hub.stop_event is None
        a.send(json.dumps({"gait": "wave"}))
        assert _reply(a)["command"] == {"gait": "wave"}
        # the explicit take-over: the page that had control is told, by whom
        b.send(json.dumps({"control": True}))
        lost, got = _recv_until(a, "control"), _recv_until(b, "control")
        assert lost["you"] is False and lost["controller"] == pb and f"page {pb} took control" in lost["why"], lost
        assert got["you"] is True and got["controller"] == pb
        a.send(json.dumps({"gait": "tripod"}))
        assert "another page" in _reply(a)["message"]
        b.send(json.dumps({"gait": "tripod"}))
        assert _reply(b)["type"] == "ack"
        a.close()  # a watching page goes away: the walk goes on
        time.sleep(0.3)
        assert session.walking and session.hub.stop_event is None
    # the page in control went away: the walk stops at the stand
    _wait(lambda: not session.walking)
    walk = session.walks[-1]
    assert walk.stop.reason == "browser connection lost" and walk.run.ending == "stand"
    assert walk.run.rejected == 4  # b's three commands before the take-over, then a's gait


class _FailingDryRun(DryRunBackend):
    """A dry run whose read raises something no one expected after ``after`` reads."""

    def __init__(self, *args, after: int, **kwargs):
        super().__init__(*args, **kwargs)
        self.after, self.reads, self.stops = after, 0, []

    def read(self):
        self.reads += 1
        if self.reads > self.after:
            raise RuntimeError("planted fault in the backend")
        return super().read()

    def stop(self, hold: bool) -> str:
        self.stops.append(hold)
        return super().stop(hold)


# a paced dry run behind the page's heartbeat, timed on the wall clock: runs alone, after the parallel part
@pytest.mark.wallclock
def test_a_failed_walk_thread_tells_the_page_and_ends_at_the_stand():
    # issue 23 item 4: {"period": 1e9} killed the walk thread and the page went on showing "walking"
    import websockets.sync.client as wsc

    cfg = WalkConfig(duration_s=30.0)
    controller = Controller(cfg, ROBOT)
    inner = _FailingDryRun(ROBOT, controller.dt, after=50)
    backend = LiveBackend(inner)
    backend.start(controller.q_stand)
    session = Session(robot=ROBOT, config=cfg, backend=backend, backend_label="dry run")
    server = DashboardServer(session, bind("127.0.0.1", 0), "127.0.0.1", None).start_thread()
    try:
        with wsc.connect(server.url.replace("http", "ws") + "ws") as ws, beating(ws):
            _recv_until(ws, "hello")
            ws.send(json.dumps({"walk": True}))
            error = _recv_until(ws, "error")
            assert "the walk failed" in error["message"] and "planted fault" in error["message"], error
            status = _recv_until(ws, "status")
            while status["walking"]:  # the walk's own "walking: true" may come first
                status = _recv_until(ws, "status")
            assert "planted fault" in status["failed"]
            _wait(lambda: not session.walking)
            # the loop's stop ran: to the stand, at once
            assert inner.stops == [False] and np.allclose(inner.last_command, controller.q_stand)
            ws.send(json.dumps({"walk": True}))
            assert "the last walk failed" in _reply(ws)["message"] and not session.walking
    finally:
        server.stop()
    assert "planted fault" in session.error


# a paced dry run behind the page's heartbeat, timed on the wall clock: runs alone, after the parallel part
@pytest.mark.wallclock
def test_a_bug_in_handling_a_message_is_told_and_the_connection_stays(dry_server, monkeypatch, capfd):
    # the last resort behind the checks: a planted fault in the handler, not a real message
    import websockets.sync.client as wsc

    import hexcpg.serve.app as app

    real = app.handle_message

    def planted(session, page, text):
        if text == "plant":
            raise ZeroDivisionError("planted")
        return real(session, page, text)

    monkeypatch.setattr(app, "handle_message", planted)
    with wsc.connect(dry_server.url.replace("http", "ws") + "ws") as ws:
        _recv_until(ws, "hello")
        ws.send("plant")
        assert _reply(ws)["message"] == "internal error: ZeroDivisionError: planted"
        ws.send(json.dumps({"seek": 1.0}))  # the same connection answers the next message
        assert "only a replay" in _reply(ws)["message"]
    assert "ZeroDivisionError: planted" in capfd.readouterr().err  # the traceback, on the server's stderr


def _burst_messages() -> list[dict]:
    """100 distinct valid changes: periods, gaits and step lengths in turn (as on stdin,
    tests/test_live_commands.py)."""
    gaits = ("wave", "quadruped", "tripod")
    out: list[dict] = []
    for i in range(100):
        if i % 3 == 0:
            out.append({"period": round(1.0 + 0.013 * i, 3)})
        elif i % 3 == 1:
            out.append({"gait": gaits[(i // 3) % 3]})
        else:
            out.append({"step_length": round(0.02 + 0.0005 * i, 4)})
    return out


def _rss_mb() -> float:
    import os

    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6


# a paced dry run behind the page's heartbeat, timed on the wall clock: runs alone, after the parallel part
@pytest.mark.wallclock
def test_a_burst_of_100_live_changes_over_the_websocket_never_holds_a_tick_up(dry_server):
    # issue 23 item 3: {"period": 100} then {"period": 300} on the dashboard gave a 5.2 s tick and
    # +720 MB; a new gait or period now builds its walker between ticks
    import gc
    import sys
    import threading
    from pathlib import Path

    url = dry_server.url.replace("http", "ws") + "ws"
    session = dry_server.session
    gcs: list[float] = []

    def timed(phase, info, t0=[0.0]):  # noqa: B006  (the start of the pass under way)
        if phase == "start":
            t0[0] = time.perf_counter()
        else:
            gcs.append(1e3 * (time.perf_counter() - t0[0]))

    # the test process's heap (pytest, every test module, hypothesis) is not the server's: its
    # full collections took 64-83 ms here, mid-walk; frozen, the collector sees what the walk makes
    gc.collect()
    gc.freeze()
    gc.callbacks.append(timed)
    tracer = threading.gettrace()  # coverage's, in CI: the walk's thread would run its tracer's time
    threading.settrace(None)  # type: ignore[arg-type]
    # the page in its own process, as a browser is: in this one, its threads (the sender, the
    # WebSocket's reader, the heartbeat) took the interpreter from the walk's thread, and a tick
    # then measured the test (16-21 ms of a tick's wall time, 3 in 10 runs on 2 cores)
    burst = _burst_messages()
    client = subprocess.Popen(
        [sys.executable, str(Path(__file__).with_name("ws_burst_client.py")), url, json.dumps(burst)],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        _wait(lambda: session.walking)
        threading.settrace(tracer)  # type: ignore[arg-type]
        rss0 = _rss_mb()
        out, _ = client.communicate(timeout=60)
    finally:
        client.kill()
    answers = json.loads(out)
    _wait(lambda: not session.walking)
    grown_mb = _rss_mb() - rss0
    walk = session.walks[-1]
    r = walk.run
    assert [a["type"] for a in answers] == ["ack"] * 100, [a for a in answers if a["type"] != "ack"][:3]
    assert r.ending == "stand" and r.rejected == 0, r
    # no tick's work and no gap between two ticks' starts over 3 x dt (10 ms at 100 Hz), wall clock:
    # the bug held a tick 5.2 s and a walker's build takes 100-700 ms, so 30 ms fails any build in a
    # tick; a CI run on the shared 2-core machine measured a 17 ms tick of work and a 20.7 ms gap
    # (no GC pass over 0.33 ms), which 2 x dt failed, and later 20.5 and 39 ms with the page in
    # this process; with the page in its own process, a dashboard frame 4x cheaper and a walker's
    # slice 2.5 -> 0.85 ms, 3.7-7.2 ms and 10-14 ms here (4 runs, 2 cores)
    worst = (float(np.max(r.tick_ms)), r.interval_ms_max)
    gc.callbacks.remove(timed)
    gc.unfreeze()
    figures = (worst, int(np.argmax(r.tick_ms)), np.sort(r.tick_ms)[-5:], sorted(gcs)[-3:])
    assert max(worst) <= 3e3 * session.backend.dt_s, figures  # the worst ticks, the longest GC passes
    assert grown_mb < 50.0, grown_mb


def test_served_summary_a_line_a_walk_and_open_session_labels_its_replay_or_starts_its_backend(tmp_path):
    from hexcpg.serve.server import Served
    from hexcpg.serve.session import open_session

    class Walk:
        def __init__(self, run: dict, stop: dict | None) -> None:
            self.run, self._d = type("R", (), {"ending": run["ending"]})(), {"run": run, "stop": stop}

        def to_dict(self) -> dict:
            return self._d

    run1 = {"ticks": 200, "duration_s": 2.0, "reason": "duration reached", "held": False, "ending": "stand"}
    run2 = {**run1, "ticks": 50, "duration_s": 0.5, "reason": "stop command", "held": True, "ending": "hold"}
    session = Session(robot=ROBOT, config=WalkConfig())
    session.backend_label = "dry run"
    session.walks = [Walk(run1, None), Walk(run2, {"reason": "page gone"})]  # type: ignore[list-item]
    assert Served("http://127.0.0.1:1/", None, session).summary().splitlines() == [
        "served live (dry run) at http://127.0.0.1:1/; 2 walks",
        "  walk 1: 200 ticks (2 s); duration reached; ended at the stand",
        "  walk 2: 50 ticks (0.5 s); stop command; stop seen: page gone; ended in a HOLD",
    ]
    log = tmp_path / "walk.csv"
    log.write_text(",".join(columns()) + "\n" + "\n".join(",".join(["0"] * len(columns())) for _ in range(3)) + "\n")
    replay = read_replay(str(log), ROBOT)
    session, backend = open_session(ROBOT, WalkConfig(), replay, "walk.csv", [str(tmp_path / "x.csv")])
    assert backend is None and session.backend is None and session.backend_label == "replay of walk.csv"
    assert session.logs == ()  # a replay writes no log
    session, backend = open_session(ROBOT, WalkConfig(), logs=[str(tmp_path / "x.csv")], foxglove=None, dry_run=True)
    try:
        assert backend is session.backend and session.backend_label == "dry run"
        assert session.logs == (tmp_path / "x.csv",)
    finally:
        assert backend is not None
        backend.close()
