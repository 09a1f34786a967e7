"""CLI paths the other tests do not reach: the oscillation map, the MuJoCo twin behind the
emulator with its IMU pseudo-terminal, and touch feedback in the loop."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest

from hexcpg.cli import main
from hexcpg.sim.run import SimConfig, simulate_walk


def test_map_json_and_plot(capsys, tmp_path):
    plot = tmp_path / "map.png"
    assert main(["map", "--n", "4", "--beta-max", "5", "--plot", str(plot), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    osc = np.array(d["oscillates"])
    assert osc.shape == (4, 4)
    assert d["agreement"] == pytest.approx(np.mean(osc == np.array(d["predicted"])))  # as the map reports it
    # Table 5.1's beta = 2.5 lies inside the range, and some of the grid oscillates, some does not
    assert osc.any() and not osc.all()
    assert plot.stat().st_size > 10_000


# the robot paces its ticks on the wall clock against the twin, which follows it: run alone, after the parallel part
@pytest.mark.wallclock
def test_the_robot_walks_the_twin_through_the_emulated_bus_and_imu(tmp_path):
    emu = subprocess.Popen(
        [sys.executable, "-m", "hexcpg.cli", "emulate", "--sim", "--duration", "40"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        device = emu.stdout.readline().strip()
        banner = emu.stderr.readline()
        imu = re.search(r"IMU frames on (\S+)\)", banner)
        assert device.startswith("/dev/") and imu, banner
        log = tmp_path / "twin.csv"
        out = subprocess.run(
            [
                sys.executable,
                "-m",
                "hexcpg.cli",
                "robot",
                "--port",
                device,
                "--imu-port",
                imu.group(1),
                "--attitude-control",
                "--duration",
                "3",
                "--log",
                str(log),
                "--json",
            ],
            capture_output=True,
            text=True,
            timeout=120,
        )
    finally:
        emu.terminate()
        emu.wait(10)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert 0 < d["ticks"] <= 300 and d["ending"] == "stand"  # 3 s of wall time: fewer where ticks overran
    assert main(["log", str(log), "--json"]) == 0  # the IMU's attitude is in the robot's log


def test_touch_feedback_ends_swings_at_contact():
    plain = simulate_walk(SimConfig.of(duration_s=8.0))
    touch = simulate_walk(SimConfig.of(duration_s=8.0, touch_feedback=True))
    assert not touch.fell and touch.run.ending == "stand"
    # swings that meet the ground late end there: less time in swing than the CPG's own
    assert touch.log.swing[200:].mean() < plain.log.swing[200:].mean() - 0.005


def test_attitude_control_without_an_imu_is_refused(capsys):
    for argv in (["walk", "--attitude-control"], ["robot", "--dry-run", "--attitude-control"]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "--attitude-control" in err and "IMU" in err, err


# under load 10-16 (a shared machine) its Ctrl-C took over 60 s to end the map, in the parallel part
# and alone: run alone, after the parallel part, until that is understood
@pytest.mark.wallclock
def test_a_closed_pipe_and_ctrl_c_end_without_a_traceback():
    import signal

    piped = subprocess.run(
        f"{sys.executable} -m hexcpg.cli sweep u0 1 2 3 --json | head -c 5",
        shell=True,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert len(piped.stdout) == 5 and "Traceback" not in piped.stderr, piped.stderr
    p = subprocess.Popen(
        [sys.executable, "-m", "hexcpg.cli", "map", "--n", "300"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    # Ctrl-C once the map's progress bar has counted a step (its imports and its kernel's compilation
    # done, the map under way), however long a loaded machine takes
    start = ""
    while not re.search(r" [1-9][0-9]*/100 ", start):
        c = p.stderr.read(1)
        assert c, (p.wait(60), start)  # it ended before its progress bar showed
        start += c
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    err = start + err
    assert p.returncode == 130 and "interrupted" in err and "Traceback" not in err, err


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM", "SIGHUP"])
def test_a_walk_a_signal_stops_ends_at_the_stand_and_exits_128_plus_its_number(tmp_path, sig):
    # issue 11: Ctrl-C anywhere exits 130; a walk stopped by a signal reports its end, then exits
    # 128 + the signal's number (SIGINT 130, SIGTERM 143, SIGHUP 129), as `hexcpg robot` does
    import signal
    import time

    log = tmp_path / "walk.csv"
    p = subprocess.Popen(
        [sys.executable, "-m", "hexcpg.cli", "walk", "--duration", "4999", "--log", str(log), "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        end = time.monotonic() + 60
        while not log.exists() or sum(1 for _ in log.open()) < 50:  # walking: the loop has the signal
            assert p.poll() is None and time.monotonic() < end, p.communicate()
            time.sleep(0.05)
        p.send_signal(getattr(signal, sig))
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 128 + getattr(signal, sig), err
    run = json.loads(out)["run"]
    assert run["reason"] == f"stopped by the user ({sig})" and run["signal"] == sig and run["ending"] == "stand", run
    assert "Traceback" not in err, err


@pytest.mark.parametrize(
    "command", ["robots --json | true", "robots --json | head -c 1", "walk --duration 5 --json | head -c 1"]
)
def test_a_reader_that_leaves_ends_the_command_without_a_traceback(command):
    # `| true` closes the pipe before hexcpg writes (its imports take longer): the write meets a
    # broken pipe for certain; `head -c 1` leaves after one byte
    piped = subprocess.run(
        ["bash", "-c", f"{sys.executable} -m hexcpg.cli {command}; echo rc=${{PIPESTATUS[0]}} >&2"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert "Traceback" not in piped.stderr and "Exception ignored" not in piped.stderr, piped.stderr
    assert piped.stderr.strip().splitlines()[-1] == "rc=0", piped.stderr
    assert len(piped.stdout) == (0 if command.endswith("true") else 1), piped.stdout
