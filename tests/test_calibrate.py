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
from hexcpg.hardware.emulator import EmulatorClock, robot_emulator
from hexcpg.hardware.scramble import hand_pose, scramble
from hexcpg.servos import servo_model
from hexcpg.shipped_robots import resolve_robot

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


FOOT_STAND_MAX_MM = 2.0  # issue 25: the calibrated robot stands on the twin with every foot within 2 mm
LYING_MIN_MM = 20.0  # before the stand check the robot lies limp: its feet that far from the stand at least


def _stand_on_twin(truth, description=None, tmp_path=None):
    """The robot ``truth`` on the MuJoCo twin, calibrated there (``description`` None: by the
    emulated owner's hands, each joint held at rest, torque off; else that description as
    given), let go to fall limp for 1.5 s, then raised by calibrate's own stand check at
    1 rad/s: (the check, its feet lying and 0.5 s after the check, mm from the stand, body frame)."""
    from hexcpg.hardware.calibrate import check_stand
    from hexcpg.hardware.driver import bus_for
    from hexcpg.kinematics.body import foot_positions
    from hexcpg.sim.twin import MujocoPlant

    robot = resolve_robot("thesis-hexapod")
    plant = MujocoPlant(truth)
    emu = robot_emulator(truth, plant=plant, line_baud=True)
    stand = foot_positions(robot, np.tile(robot.standing_q, (6, 1)))

    def feet():
        return foot_positions(robot, plant.backend.joint_state()[0])

    with emu:
        clock = EmulatorClock(emu)
        if description is None:
            ask = _owner(emu, truth, reference_pose(robot)[0], [])
            out = tmp_path / "mine.toml"
            description = run_calibration(robot, emu.device, out, ask, latency_ms=LATENCY_MS, stand=False).robot
        with emu.held():
            plant.let_go()
            for sid in truth.servo_id.ravel():
                plant.set_torque(int(sid), False)
        emu.idle(1.5)
        lying = feet()
        bus = bus_for(emu.device, description, baud=1_000_000, latency_ms=LATENCY_MS)
        try:
            check = check_stand(bus, description, clock)
            emu.idle(0.5)
            standing = feet()
        finally:
            bus.close()
    return check, lying, standing, stand


def test_the_calibrated_robot_stands_on_the_twin_where_its_description_puts_it(tmp_path):
    """Calibrated on the MuJoCo twin itself, the scrambled robot, raised from lying by calibrate's
    stand check, stands with every foot within 2 mm of the description's stand (issue 25), and
    within 2 mm of where the same robot described perfectly stands by the same procedure. Without
    the check's trim the twin's servos sagged under the body's weight (joint 2 by 1.2-1.7 deg):
    both stood 2.8-4.6 mm off."""
    robot = resolve_robot("thesis-hexapod")
    truth = scramble(robot, 4).truth_robot(robot)
    check, lying, standing, stand = _stand_on_twin(truth, tmp_path=tmp_path)
    _, _, ideal, _ = _stand_on_twin(robot, robot)
    mm = lambda a, b: 1e3 * np.linalg.norm(a - b, axis=-1)  # noqa: E731
    assert mm(lying, stand).min() >= LYING_MIN_MM, mm(lying, stand).round(1)
    assert check.passed, check
    assert mm(standing, ideal).max() <= FOOT_STAND_MAX_MM, (mm(standing, ideal).round(2), mm(standing, stand).round(2))
    assert mm(standing, stand).max() <= FOOT_STAND_MAX_MM, mm(standing, stand).round(2)
    assert mm(ideal, stand).max() <= FOOT_STAND_MAX_MM, mm(ideal, stand).round(2)
    assert 0.5 < check.trim_deg < 5.0, check  # the sag was there, and the trim took it


def test_the_hands_socket_listens_before_the_emulator_announces_its_devices(tmp_path):
    # a client starts as soon as `hexcpg emulate` prints its device path: a calibration that
    # connected to the hands' socket then found none (the socket was made after the announcement)
    from hexcpg.emulation import EmulateOptions, serve_emulation

    sock = tmp_path / "hands.sock"
    seen: list[bool] = []

    def announce(devices: list[str], line: str) -> None:
        seen.append(sock.is_socket())
        raise KeyboardInterrupt  # as Ctrl-C: the serving ends

    serve_emulation(EmulateOptions(hands=str(sock), duration_s=5.0), announce)
    assert seen == [True]


def test_an_interrupt_inside_a_pose_read_still_turns_every_torque_off(tmp_path, monkeypatch):
    """A Ctrl-C that lands inside one of the page's pose reads (``Ask.pose``, every 0.1 s with
    ``--dashboard``) leaves the SDK's port marked in use: every torque is still turned off, and
    the interrupt, not a port error, ends the calibration (nothing written)."""
    from hexcpg.hardware import scan

    robot, _, truth, emu = _scrambled("phantomx-ax12a", 4)
    out = tmp_path / "mine.toml"
    ids = [int(s) for s in truth.servo_id.ravel()]

    def ask(a):
        for sid in ids:  # on, as if something had turned them on meanwhile: the stop must turn them off
            emu.preset(sid, torque_enable=1)

        def cut_short(self, *args, **kw):
            self.port.is_using = True  # what an interrupt inside the SDK's transaction leaves
            raise KeyboardInterrupt

        monkeypatch.setattr(scan.ScanPort, "read", cut_short)
        a.pose()

    with emu:
        with pytest.raises(KeyboardInterrupt):
            run_calibration(robot, emu.device, out, ask, latency_ms=LATENCY_MS)
        torque = [emu.register(sid, "torque_enable") for sid in ids]
    assert not any(torque), torque
    assert not out.exists()
