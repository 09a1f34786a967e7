"""hexcpg calibrate (issue 25): zeros and directions measured by the emulated owner's hands on a
scrambled robot (horns within +-30 deg, random directions), through the real SDK."""

import math

import numpy as np
import pytest
from bringup_helpers import owner_pose
from sdk_helpers import IN_PROCESS_LATENCY_MS

from hexcpg.cli import main
from hexcpg.hardware.calibrate import (
    HAND_MOVE_DEG,
    CalibrationError,
    reference_pose,
    run_calibration,
)
from hexcpg.hardware.emulator import EmulatorClock
from hexcpg.hardware.emulator2 import robot_emulator
from hexcpg.hardware.scramble import hand_pose, scramble
from hexcpg.robots import resolve_robot
from hexcpg.servos import servo_model

LATENCY_MS = IN_PROCESS_LATENCY_MS  # beside an in-process emulator (tests/sdk_helpers.py)
STAND_ERROR_MAX_DEG = 2.0


def _owner(emu, truth, q_ref, log, move_deg=HAND_MOVE_DEG):
    """The emulated owner: holds the leg in the pose asked, or moves the joint asked the way its words say."""

    def ask(a):
        leg, q = owner_pose(truth, q_ref, a.text, move_deg)
        hand_pose(emu, truth, leg, q)
        log.append(a)
        return "ok"

    return ask


def _scrambled(name, seed):
    robot = resolve_robot(name)
    drawn = scramble(robot, seed)
    truth = drawn.truth_robot(robot)  # the emulator's servos sit at the description's IDs and 1 Mbps
    return robot, drawn, truth, robot_emulator(truth, line_baud=True)


@pytest.mark.parametrize("name", ["phantomx-ax12a", "xl430-hexapod"])
def test_recovers_every_zero_within_a_tick_and_every_direction(name, tmp_path):
    robot, drawn, truth, emu = _scrambled(name, 4)
    q_ref, _ = reference_pose(robot)
    out = tmp_path / "mine.toml"
    log = []
    with emu:
        ask = _owner(emu, truth, q_ref, log)
        run = run_calibration(robot, emu.device, out, ask, latency_ms=LATENCY_MS, clock=EmulatorClock(emu))
    tick_deg = math.degrees(servo_model(robot.servo_models[0]).rad_per_tick)
    for j, got in zip(drawn.joints, run.calibration.joints):
        assert got.direction == j.direction, (j, got)
        assert abs(got.zero_deg - j.zero_deg) <= tick_deg, (j, got)  # within 1 tick
    assert np.array_equal(run.robot.servo_direction, truth.servo_direction)
    assert run.stand is not None and run.stand.max_error_deg <= STAND_ERROR_MAX_DEG, run.stand
    assert len(log) == 6 * (1 + 2 * robot.n_joints)


def test_a_joint_not_moved_is_refused_with_torque_off_and_nothing_written(tmp_path):
    robot, drawn, truth, emu = _scrambled("phantomx-ax12a", 5)
    q_ref, _ = reference_pose(robot)
    out = tmp_path / "mine.toml"
    out.write_text("original\n")
    with emu:
        with pytest.raises(CalibrationError, match="moved 0.0 deg"):
            run_calibration(robot, emu.device, out, _owner(emu, truth, q_ref, [], move_deg=0.0), latency_ms=LATENCY_MS)
        assert all(emu.register(k, "torque_enable") == 0 for k in emu.ids)
    assert out.read_text() == "original\n"


def _calibrate_with(owner_q, tmp_path, preset=None, answers=None):
    """A calibration whose owner holds ``owner_q(q_ref, ask)``; returns (error, emulator torques, out)."""
    robot, drawn, truth, emu = _scrambled("phantomx-ax12a", 6)
    q_ref, _ = reference_pose(robot)
    out = tmp_path / "mine.toml"

    def ask(a):
        hand_pose(emu, truth, a.leg, owner_q(q_ref.copy(), a))
        return "ok" if answers is None else answers(a)

    with emu:
        for key, regs in (preset or {}).items():
            emu.preset(key, **regs)
        with pytest.raises(CalibrationError) as err:
            run_calibration(robot, emu.device, out, ask, latency_ms=LATENCY_MS, clock=EmulatorClock(emu))
        torques = [emu.register(k, "torque_enable") for k in emu.ids]
    return str(err.value), torques, out


def _moved(q_ref, a):
    return owner_pose(resolve_robot("phantomx-ax12a"), q_ref, a.text)[1]


def test_a_pose_read_outside_the_joints_range_is_refused(tmp_path):
    """The owner holds L1's coxa 80 deg off the reference: its measured zero leaves its range off the servo."""

    def wrong(q, a):
        q = _moved(q, a)
        if a.leg == 0:
            q[0] += math.radians(80.0)
        return q

    msg, torques, out = _calibrate_with(wrong, tmp_path)
    assert "L1 joint 1: the pose read is outside the joint's range" in msg and "\n" not in msg
    assert torques == [0] * 18 and not out.exists()


def test_a_stand_outside_the_servos_angle_limits_is_refused(tmp_path):
    robot = resolve_robot("phantomx-ax12a")
    sid = int(robot.servo_id[2, 1])  # L3 joint 2: its servo's limits leave out where the stand is
    msg, torques, out = _calibrate_with(_moved, tmp_path, preset={sid: {"cw_angle_limit": 1000}})
    assert "L3 joint 2: the calibration puts the stand" in msg and "angle limits 1000..1023" in msg
    assert torques == [0] * 18 and not out.exists()


def test_an_interrupted_calibration_leaves_the_description_and_every_torque_off(tmp_path):
    robot, drawn, truth, emu = _scrambled("phantomx-ax12a", 6)
    calls = []
    owner = _owner(emu, truth, reference_pose(robot)[0], calls)

    def stop_at_the_tenth(a):  # Ctrl-C while the owner holds L2
        if len(calls) == 9:
            raise KeyboardInterrupt
        return owner(a)

    original = tmp_path / "mine.toml"
    original.write_text("# the owner's description\n")
    with emu:
        for key in emu.ids:
            emu.preset(key, torque_enable=1)  # a robot left standing by its last run
        with pytest.raises(KeyboardInterrupt):
            run_calibration(robot, emu.device, original, stop_at_the_tenth, latency_ms=LATENCY_MS)
        assert [emu.register(k, "torque_enable") for k in emu.ids] == [0] * 18
    assert original.read_text() == "# the owner's description\n"


def test_cli_refuses_an_answers_file_that_does_not_match(tmp_path, capsys):
    answers = tmp_path / "answers.txt"
    answers.write_text("ok\n" * 5)
    robot, drawn, truth, emu = _scrambled("phantomx-ax12a", 6)
    with emu:
        argv = ["calibrate", "--robot", "phantomx-ax12a", "--port", emu.device, "--out", str(tmp_path / "m.toml")]
        assert main([*argv, "--answers", str(answers)]) == 2
        assert emu.stats().packets_in == 0  # refused before anything was sent
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "42 answers, one a prompt (it has 5)" in err[0]
