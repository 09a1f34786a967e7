"""Issue 25's whole path through the CLI, one test per protocol: a robot out of the box
(``emulate --scramble``), ``scan`` finds every servo, ``calibrate`` driven by an owner at the
terminal whose hands are the emulator's test channel (``emulate --hands``), and the
calibrated robot's stand check, then ``twin-check`` of the calibrated description against the
true servos (``--servos-as``) on the MuJoCo twin."""

import json
import math
import signal
import socket
import subprocess
import sys
import threading
import tomllib
from pathlib import Path

import numpy as np
import pytest
from bringup_helpers import owner_pose

from hexcpg.servos import servo_model
from hexcpg.shipped_robots import resolve_robot

LATENCY_MS = "8"  # the CLI default: two loaded cores run the emulator and the client processes
PROMPT_END = b"press Enter: "
CALIBRATE_TIMEOUT_S = 180.0  # 42-54 prompts, each a hand move and a few reads: ~20 s here at load 10


def _hexcpg(*argv, **kw):
    return subprocess.Popen([sys.executable, "-m", "hexcpg.cli", *argv], **kw)


def _emulate(*argv):
    p = _hexcpg("emulate", "--duration", "300", *argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    device = p.stdout.readline().strip()
    assert device.startswith("/dev/"), p.stderr.read()
    return p, device


def _stop(p):
    p.send_signal(signal.SIGINT)
    p.wait(timeout=20)


def _calibrate(robot_name, device, hands, out, q_ref):
    robot = resolve_robot(robot_name)
    p = _hexcpg(
        "calibrate", "--robot", robot_name, "--port", device, "--out", str(out), "--answers", "-",
        "--latency-ms", LATENCY_MS, "--json",
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip
    watchdog = threading.Timer(CALIBRATE_TIMEOUT_S, p.kill)  # a prompt misread must fail, not hang
    watchdog.start()
    chan = socket.socket(socket.AF_UNIX)
    chan.connect(str(hands))
    replies = chan.makefile("r")
    buf, prompts = b"", 0
    while True:
        ch = p.stderr.read(1)
        if not ch:
            break
        buf += ch
        if buf.endswith(PROMPT_END):
            leg, q = owner_pose(robot, q_ref, buf.decode())
            chan.sendall((json.dumps({"leg": leg, "q_deg": np.degrees(q).tolist()}) + "\n").encode())
            assert "moved" in json.loads(replies.readline())
            p.stdin.write(b"ok\n")
            p.stdin.flush()
            buf, prompts = b"", prompts + 1
    out_text, _ = p.communicate(timeout=60)
    watchdog.cancel()
    chan.close()
    assert p.returncode == 0, buf.decode()[-500:]
    return json.loads(out_text), prompts


def _check_against_truth(truth, out, model):
    desc = tomllib.loads(Path(out).read_text())["servos"]
    tick_deg = math.degrees(servo_model(model).rad_per_tick)
    zero = np.ravel(desc["zero_deg"])
    direction = np.ravel(desc["direction"])
    for k, j in enumerate(truth["joints"]):
        assert direction[k] == j["direction"], j
        assert abs(zero[k] - j["zero_deg"]) <= tick_deg, (j, zero[k])


def _path(tmp_path, robot_name, protocol, model):
    robot = resolve_robot(robot_name)
    truth_file = tmp_path / "truth.json"
    emu, device = _emulate("--robot", robot_name, "--scramble", "8", "--truth", str(truth_file))
    try:
        scan = subprocess.run(
            [sys.executable, "-m", "hexcpg.cli", "scan", "--port", device, "--protocol", protocol,
             "--robot", robot_name, "--latency-ms", LATENCY_MS, "--json"],
            capture_output=True, text=True, timeout=60,
        )  # fmt: skip
    finally:
        _stop(emu)
    assert scan.returncode == 0, scan.stderr
    found, truth = json.loads(scan.stdout), json.loads(truth_file.read_text())
    assert {(s["id"], s["baud_bps"], s["model"]) for s in found["servos"]} == {
        (j["bus_id"], j["baud_bps"], j["model"]) for j in truth["joints"]
    }
    assert found["elapsed_s"] <= 10.0  # issue 25: a one-protocol scan of all rates at IDs 0-30
    hands = tmp_path / "hands.sock"
    emu, device = _emulate("--robot", robot_name, "--servos-as", str(truth_file), "--hands", str(hands))
    try:
        from hexcpg.hardware.calibrate import reference_pose

        report, prompts = _calibrate(robot_name, device, hands, tmp_path / "mine.toml", reference_pose(robot)[0])
    finally:
        _stop(emu)
    assert prompts == 6 * (1 + 2 * robot.n_joints)
    _check_against_truth(truth, tmp_path / "mine.toml", model)
    assert report["stand"]["passed"], report["stand"]
    return truth_file, tmp_path / "mine.toml"


def _twin_check(tmp_path, truth, mine, duration_s, *walk):
    """``twin-check`` of the calibrated description ``mine`` against the true servos: its JSON,
    asserted to pass by twin-check's criteria."""
    from test_twin import sim_keys

    p = subprocess.run(
        [sys.executable, "-m", "hexcpg.cli", "twin-check", "--robot", str(mine), "--servos-as", str(truth),
         "--gait", "tripod", *walk, "--duration", str(duration_s), "--json"],
        capture_output=True, text=True, timeout=300, cwd=tmp_path,
    )  # fmt: skip
    assert p.stdout.strip(), (p.returncode, p.stderr[-2000:])
    d = json.loads(p.stdout)
    twin, v = d["twin"], d["verdict"]
    assert p.returncode == 0 and v["passed"], d
    ticks = d["robot"]["ticks"]
    assert not twin["fell"] and d["robot"]["ending"] == "stand" and 0 < ticks <= 100 * duration_s, d["robot"]
    # judged per s of the controller's clock, on a host that kept at least 0.8 of real time
    # (experiments/twin_check.py's TWIN_PACE_MIN: the twin's physics shares this machine's 2 cores)
    assert v["host_pace"] >= 0.8 and v["speed_vs_sim"] >= 0.9 and twin["heading_drift_deg_per_m"] <= 2.0
    assert {k for k in twin if k not in ("walked", "window_s")} <= sim_keys()  # the names hexcpg sim uses
    return d


# wall clock: hexcpg emulate (real time) in its own process, scan's 10 s goal, and twin-check's
# walk on the twin against the wall clock
@pytest.mark.wallclock
def test_ax12a_robot_from_the_box_to_the_twin(tmp_path):
    """Protocol 1.0, to issue 25's last step: the calibrated description walks the tripod on the
    MuJoCo twin of the true servos (``twin-check --servos-as``) and passes."""
    truth, mine = _path(tmp_path, "thesis-hexapod", "1", "AX-12A")
    # 8 s: three whole 2 s cycles after the first (the drift measured 0.10 deg/m at 12 s, 0.19 at
    # 8 s, against 2); the attitude control on, as its one twin walk
    _twin_check(tmp_path, truth, mine, 8, "--attitude-control")


@pytest.mark.wallclock
def test_xl430_robot_from_the_box_to_the_twin(tmp_path):
    """Protocol 2.0 and 3-joint legs, the same path: the twin answers in the XL430's units. 6 s:
    two whole 2 s cycles after the first (the AX-12A's walk judges the drift over more)."""
    truth, mine = _path(tmp_path, "xl430-hexapod", "2", "XL430-W250")
    _twin_check(tmp_path, truth, mine, 6)
