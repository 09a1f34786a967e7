"""The robot path proven in physics (issue 17): `hexcpg robot` walking the MuJoCo twin behind
the emulated bus and IMU, on the wall clock, judged by the twin's own ground truth."""

import json
import re
import signal
import subprocess
import sys

import pytest
from serve_helpers import busy_processes

from hexcpg.cli import main
from hexcpg.sim.run import SimConfig, simulate_walk

# timed on the wall clock (real-time emulator, subprocesses, browser): runs alone, after the parallel part
pytestmark = pytest.mark.wallclock


def sim_keys() -> set[str]:
    """The metric names hexcpg sim reports (a short walk, when a test asks: not at collection,
    which every process of the test command pays)."""
    return set(simulate_walk(SimConfig.of(duration_s=2.1)).to_dict())


def twin_check(capsys, *argv):
    """`hexcpg twin-check ... --json` in this process: (exit code, its JSON)."""
    try:
        rc = main(["twin-check", *argv, "--json"])
    except SystemExit as exc:  # a failed verdict exits 1
        rc = exc.code
    return rc, json.loads(capsys.readouterr().out)


# twin-check as a user runs it, on the wall clock, walks the tripod in
# tests/test_bring_up_e2e.py::test_ax12a_robot_from_the_box_to_the_twin, on a robot calibrated
# from the box; the wave and the quadruped walk in MuJoCo in tests/test_sim_walk.py, and the
# quadruped on the twin in tests/test_twin_bus_clock.py, with the slope and the corrupted packets.


def test_twin_check_reports_the_robot_the_twin_and_the_simulation(capsys, tmp_path):
    # a short check, untraced: under the tracer its robot's loop walked at half the simulation's speed
    rc, d = twin_check(capsys, "--duration", "4", "--log", str(tmp_path / "robot.csv"))
    assert rc == (0 if d["verdict"]["passed"] else 1)
    assert 0 < d["robot"]["ticks"] <= 400 and d["robot"]["ending"] == "stand" and d["twin"]["walked"]
    assert d["twin"]["speed_mps"] > 0.5 * d["sim"]["speed_mps"] > 0  # it walked forwards, like the simulation
    assert set(d["criteria"]) == {"speed_vs_sim_min", "heading_drift_max_deg_per_m", "host_pace_min"}
    assert main(["twin-check", "--truth-log", str(tmp_path / "truth.txt")]) == 2  # checked before the twin starts
    assert ".csv" in capsys.readouterr().err


@pytest.fixture
def twin():
    emu = subprocess.Popen(
        [sys.executable, "-m", "hexcpg.cli", "emulate", "--sim", "--duration", "60", "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    device = emu.stdout.readline().strip()
    banner = emu.stderr.readline()
    imu = re.search(r"IMU frames on (\S+)\)", banner)
    assert device.startswith("/dev/") and imu, banner
    yield emu, device, imu.group(1)
    if emu.poll() is None:
        emu.kill()
        emu.wait(10)


def test_wrong_ports_are_refused_before_anything_moves(capsys, twin):
    import os

    emu, device, imu = twin
    # the servo bus given as the IMU too: refused before the port is opened
    assert main(["robot", "--port", device, "--imu-port", device, "--duration", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--imu-port must be a device other than the servo bus" in err, err
    # a port that sends no $IMU frame
    master, slave = os.openpty()
    try:
        assert main(["robot", "--port", device, "--imu-port", os.ttyname(slave), "--duration", "2"]) == 2
    finally:
        os.close(master)
        os.close(slave)
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no valid IMU frame within 30 ms" in err, err
    # the IMU given as the servo bus: no servo answers
    assert main(["robot", "--port", imu, "--duration", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no servo answers" in err, err


# 6 s: the truth's window runs from one cycle after the goals first move (the move to the stand
# among them) to their last change, two whole 2 s cycles of walking (the ratio below measured
# 1.000 at 10 s, 1.002 at 7 s and 0.998 at 5 s on this 2-core machine, 2026-12-25)
WALK_S = "6"


def test_the_twin_reports_its_ground_truth_when_it_ends(twin):
    emu, device, imu = twin
    # the robot in its own process, as a user runs it: its 100 Hz loop shares no heap with pytest
    # (whose full collections, 60-130 ms on CI, stalled a READ past the watchdog's 50 ms and held an
    # in-process walk), and, as every wall-clock test's child (tests/conftest.py), runs untraced
    robot_cmd = [sys.executable, "-m", "hexcpg.cli", "robot", "--port", device, "--imu-port", imu]
    robot = subprocess.run(
        [*robot_cmd, "--duration", WALK_S, "--json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert robot.returncode == 0, robot.stderr
    emu.send_signal(signal.SIGTERM)
    out, _ = emu.communicate(timeout=30)
    d = json.loads(out.strip().splitlines()[-1])
    truth = d["truth"]
    assert emu.returncode == 0 and truth["walked"] and not truth["fell"]
    # the window runs from one cycle after the goals first move to their last change, so it holds
    # the slow return to the stand (~1 s of 5). On the
    # controller's clock, as twin-check judges it: a tick late on the wall clock walks the CPG's
    # cycle slower on the twin's (the robot kept 65-86 Hz of 100 against the twin on the 2-core
    # machine on 2026-12-24, its ticks waiting on the twin's answers, and walked 0.47-0.59 of the
    # simulation's speed on the wall clock)
    run = json.loads(robot.stdout.strip().splitlines()[-1])
    pace = run["achieved_hz"] / run["rate_hz"]
    ratio = truth["speed_mps"] / simulate_walk(SimConfig.of(duration_s=float(WALK_S))).speed_mps / pace
    if not 0.6 < ratio < 1.05:  # pytest shortens a long assertion message: the figures in full
        print(json.dumps({"ratio": ratio, "pace": pace, "truth": truth, "robot": run}), busy_processes(), sep="\n")
    assert 0.6 < ratio < 1.05, (ratio, pace)
    assert {
        "speed_mps",
        "speed_ratio",
        "heading_drift_deg_per_m",
        "roll_rms_deg",
        "pitch_max_deg",
        "fell",
        "fell_at_s",
        "foot_slip_mps",
        "torque_clamp_share",
    } <= set(truth)
    # A sync write and ten reads a tick, or, where bring-up measured a host too slow for all six
    # legs' touch (a tracer, a loaded machine), the legs in swing: a sync write and at least three
    # reads a tick. Either way, for WALK_S at 100 Hz (less a slow host's lost ticks: 0.75 of them).
    assert d["bus"]["packets_in"] > 4 * 100 * float(WALK_S) * 0.75


def test_the_twin_honours_the_moving_speed_and_torque_off():
    import numpy as np

    from hexcpg.robot import load_robot
    from hexcpg.servo_units import rad_s_to_goal_speed, rad_to_ticks
    from hexcpg.servos import servo_model
    from hexcpg.sim.twin import MujocoPlant

    robot = load_robot()
    i, j = 0, 2  # L1 joint 3
    sid = int(robot.servo_id[i, j])
    model = servo_model(robot.servo_models[j])

    def goal_ticks(q):
        zero, direction = robot.servo_zero[i, j], robot.servo_direction[i, j]
        return int(rad_to_ticks(model, np.array(q), zero, direction, robot.lower[j], robot.upper[j]))

    for speed in (0.5, 0.0):  # rad/s; 0: the servo's maximum (moving speed register 0)
        plant = MujocoPlant(robot)
        q0 = plant.backend.joint(i, j)[0]
        assert q0 + 0.3 < robot.upper[j]
        plant.set_goal(sid, goal_ticks(q0 + 0.3), int(rad_s_to_goal_speed(model, speed)) if speed else 0)
        qs = []
        for _ in range(8):
            plant.advance(0.05)
            qs.append(plant.backend.joint(i, j)[0] - q0)
        if speed:
            # once the loaded servo's lag has built up (~0.2 s), it moves at its moving speed: 0.5 rad/s
            # within 20 % (the lag still grows a little; the register's unit is 0.0116 rad/s)
            assert (qs[7] - qs[3]) / 0.2 == pytest.approx(speed, rel=0.2), qs
        else:
            assert qs[3] > 0.28, qs  # as fast as it can: there within 0.2 s (the slow one had moved 0.07 rad)
    # the torque off on every servo: the body sinks onto the ground; back on, it stands again
    z0 = plant.backend.truth().base_pos[2]
    for s in robot.servo_id.ravel():
        plant.set_torque(int(s), False)
    plant.advance(1.0)
    z_limp = plant.backend.truth().base_pos[2]
    assert z_limp < z0 - 0.02, (z0, z_limp)
    for s in robot.servo_id.ravel():
        plant.set_torque(int(s), True)
    plant.advance(1.5)
    assert plant.backend.truth().base_pos[2] > z_limp + 0.01
