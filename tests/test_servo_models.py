"""Every catalogue model in its own units, on the driver and on the emulator (issue 23, item 1).

The expected ticks, speeds and loads here are computed in the tests from the e-manual's numbers
(kept below as golden data, and checked against the catalogue), never through the driver's or
the catalogue's own conversion functions: a driver that gave an MX-28 the AX-12A's 1024 ticks
over 300 deg, or an AX-18A the MX-28's 4096 over 360, fails them.
"""

import json
import math
import subprocess
import sys

import dynamixel_sdk as sdk
import numpy as np
import pytest
from sdk_helpers import PATIENT_LATENCY_MS

from hexcpg.hardware import protocol1 as p1
from hexcpg.hardware.codec import PROTOCOL_1, PROTOCOL_2
from hexcpg.hardware.driver import DriverError
from hexcpg.hardware.emulator import Emulator, EmulatorClock, KinematicPlant, ModelPlant, robot_emulator
from hexcpg.servo_units import FeedbackUnits
from hexcpg.servos import servo_model
from hexcpg.shipped_robots import resolve_robot

# the emulator answers on its own bus clock (the SDK patient): these run in the parallel part, but for the
# walks marked wallclock (timed on the wall clock, or whose ticks must keep up with the emulator thread)
pytestmark = pytest.mark.usefixtures("patient_sdk")

# e-manual golden numbers, per model: protocol, position ticks over degrees, centre tick, the
# goal-position register (address, bytes), the goal-speed register's rev/min per count, the load's
# full scale in counts (Protocol 1.0: a 10-bit magnitude, 1023 = 100 %; X-series: 0.1 % a count)
GOLDEN = {
    "AX-12A": (1.0, 1024, 300.0, 512, (30, 2), 0.111, 1023),
    "AX-18A": (1.0, 1024, 300.0, 512, (30, 2), 0.111, 1023),
    "MX-28": (1.0, 4096, 360.0, 2048, (30, 2), 0.114, 1023),
    "XL430-W250": (2.0, 4096, 360.0, 2048, (116, 4), 0.229, 1000),
    "XM430-W350": (2.0, 4096, 360.0, 2048, (116, 4), 0.229, None),  # reports a current, not a load
}
STALL_NM = {"AX-12A": 1.5, "AX-18A": 1.8, "MX-28": 2.5, "XL430-W250": 1.5}  # e-manual, at 12 V
MODEL_NUMBER = {"AX-12A": 12, "AX-18A": 18, "MX-28": 29, "XL430-W250": 1060, "XM430-W350": 1020}
# a robot of each model: 18 servos, 3-joint legs
ROBOT_OF = {
    "AX-12A": "phantomx-ax12a",
    "AX-18A": "phantomx-ax18a",
    "MX-28": "phantomx-mx28",
    "XL430-W250": "xl430-hexapod",
}


def _ticks(q, zero, direction, model_name):
    """Goal ticks of ``q`` rad, from the golden numbers alone: round to the nearest tick."""
    _, n, range_deg, centre, *_ = GOLDEN[model_name]
    rad_per_tick = math.radians(range_deg) / n
    return np.clip(np.rint(centre + direction * (q - zero) / rad_per_tick), 0, n - 1).astype(int)


def _backend(bus, robot, dt, emu):
    from hexcpg.hardware.backend import DynamixelBackend

    # the reply timeout below is a loaded test process's (stall-proof), not a robot's: the hold
    # budget's check of a silent servo's detection is not what is tested here
    return DynamixelBackend(bus, robot, dt, clock=EmulatorClock(emu), hold_budget_s=None)


def _bus(emu, robot):
    from hexcpg.hardware.driver import bus_for

    return bus_for(emu.device, robot, latency_ms=PATIENT_LATENCY_MS)


def test_the_catalogue_holds_the_e_manuals_units():
    for name, (protocol, n, range_deg, centre, goal, speed_rpm, _) in GOLDEN.items():
        m = servo_model(name)
        assert (m.protocol, m.position_ticks, m.position_range_deg, m.centre_tick) == (protocol, n, range_deg, centre)
        assert m.model_number == MODEL_NUMBER[name]
        reg = m.register("goal_position")
        assert (reg.address, reg.size) == goal and reg.hi >= n - 1
        if protocol == 1.0:
            assert reg.hi == n - 1  # a Protocol 1.0 goal beyond the last tick is a range error
        speed = m.register("moving_speed" if protocol == 1.0 else "profile_velocity")
        assert speed.scale == speed_rpm and speed.unit == "rev/min"
        assert STALL_NM.get(name, m.stall_torque_nm) == m.stall_torque_nm


def test_the_issues_example_half_a_radian_is_tick_2374_on_an_mx28_not_610():
    robot = resolve_robot(ROBOT_OF["MX-28"])
    q = robot.servo_zero + 0.5  # within every joint's limits
    assert np.all(q <= robot.upper)
    with robot_emulator(robot, record_goals=True) as emu:
        bus = _bus(emu, robot)
        try:
            sent = bus.write_goals(q)
            bus.read_position(0, 0)  # a reply: the goals before it have been taken in
            got = {sid: t for _, sid, t in emu.goals()}
        finally:
            bus.close()
    assert np.all(sent == 2374) and set(got.values()) == {2374}  # 2048 + 0.5 rad / (2 pi / 4096)
    # the planted defect: the AX-12A's units give the issue's 610, which this check refuses
    assert _ticks(0.5, 0.0, 1, "AX-12A") == 610 != 2374


@pytest.mark.parametrize("name", list(ROBOT_OF))
def test_the_bus_pings_configures_and_round_trips_positions_speeds_and_loads(name):
    """One robot of each model: ping, configure, goals out in its ticks, positions and loads
    back in radians and N m, the goal speed in its counts."""
    robot = resolve_robot(ROBOT_OF[name])
    protocol, n, range_deg, *_, full_scale = GOLDEN[name]
    load_count = -300  # CW: the sign the direction bit (Protocol 1.0) or two's complement (2.0) carries
    models = {int(sid): robot.servo_models[j] for (_i, j), sid in np.ndenumerate(robot.servo_id)}
    plant = _LoadedP1(models, load_count) if protocol == 1.0 else _LoadedP2(models, load_count)
    emu = Emulator(models, plant=plant, set_baud=True)
    with emu:
        bus = _bus(emu, robot)
        try:
            # one bus class: the codec, the tick's reads and the goal-speed register from the models
            assert bus.protocol == protocol and bus.codec.version == protocol
            assert type(bus.read_strategy).__name__ == ("ReadEachServo" if protocol == 1.0 else "SyncReadAll")
            assert bus.speed_register == ("moving_speed" if protocol == 1.0 else "profile_velocity")
            assert bus.has_bus_watchdog == (protocol == 2.0)
            if protocol == 1.0:  # no SYNC_READ on Protocol 1.0: refused, nothing sent
                with pytest.raises(DriverError, match="Protocol 1.0 has no SYNC_READ"):
                    bus.sync_read([1], 36, 2)
                with pytest.raises(DriverError, match=f"servos.model: {name} lack a Bus Watchdog"):
                    bus.set_bus_watchdog(0)
            assert set(bus.ping_all().values()) == {MODEL_NUMBER[name]}
            bus.configure()
            sid = int(robot.servo_id[2, 1])
            assert emu.register(sid, "return_delay_time") == 0 and emu.register(sid, "status_return_level") == 1
            bus.torque(True)
            bus.set_speed(1.0)  # rad/s
            bus.read_position(0, 0)  # a reply: the SYNC_WRITE before it has been taken in
            speed_name = "moving_speed" if protocol == 1.0 else "profile_velocity"
            assert emu.register(sid, speed_name) == round(1.0 / (GOLDEN[name][5] * 2 * math.pi / 60))
            q = np.tile(robot.standing_q, (6, 1)) + 0.1
            sent = bus.write_goals(q)
            bus.read_position(0, 0)
            emu.idle(10.0)  # at 1 rad/s, 0.1 rad and the way from the centre
            expected = _ticks(q, robot.servo_zero, robot.servo_direction, name)
            np.testing.assert_array_equal(sent, expected)
            assert {emu.register(int(s), "goal_position") for s in robot.servo_id.ravel()} == set(expected.ravel())
            back = bus.read_positions()
            loads = bus.read_loads(0)
            load_1 = bus.read_load(3, 2)
        finally:
            bus.close()
    err = max(abs(back[(i, j)] - q[i, j]) for i in range(6) for j in range(robot.n_joints))
    assert err <= math.radians(range_deg) / n / 2 + 1e-12  # within half of the model's own tick
    tau = load_count / full_scale * STALL_NM[name]  # servo frame; the description's directions are +1
    assert np.all(robot.servo_direction == 1)
    np.testing.assert_allclose(loads, tau, rtol=1e-12)
    assert load_1 == pytest.approx(tau, rel=1e-12)


class _LoadedP1(KinematicPlant):
    """Protocol 1.0 servos that carry a constant load of ``count`` (signed) counts."""

    def __init__(self, models, count):
        super().__init__(models, models=models)
        self._load = (abs(count) & 0x3FF) | (0x400 if count < 0 else 0)  # e-manual: bit 10 set for CW

    def present(self, servo):
        pos, speed, _ = super().present(servo)
        return pos, speed, self._load


class _LoadedP2(ModelPlant):
    """X-series servos that carry a constant load of ``count`` counts (0.1 % each)."""

    def __init__(self, models, count):
        super().__init__({s: servo_model(m) for s, m in models.items()})
        self._load = count

    def present(self, servo):
        pos, velocity, _ = super().present(servo)
        return pos, velocity, self._load


def test_the_xm430_reports_a_current_and_its_robot_is_refused_in_one_line(tmp_path, capsys):
    from importlib import resources

    from hexcpg.cli import main
    from hexcpg.errors import HexcpgError
    from hexcpg.shipped_robots import SHIPPED_ROBOTS

    text = (resources.files("hexcpg.data") / SHIPPED_ROBOTS["xl430-hexapod"]).read_text()
    assert text.count('"XL430-W250"') == 1
    path = tmp_path / "xm430.toml"
    path.write_text(text.replace('"XL430-W250"', '"XM430-W350"'))
    robot = resolve_robot(str(path))
    with robot_emulator(robot) as emu:  # the emulator serves it, in its units ...
        port, handler = sdk.PortHandler(emu.device), sdk.PacketHandler(2.0)
        assert port.openPort() and port.setBaudRate(1_000_000)
        try:
            assert handler.ping(port, 1)[:2] == (1020, sdk.COMM_SUCCESS)
            current = servo_model("XM430-W350").register("present_current")
            assert handler.read2ByteTxRx(port, 1, current.address)[1:] == (sdk.COMM_SUCCESS, 0)
            assert handler.read4ByteTxRx(port, 1, 132)[0] == 2048
        finally:
            port.closePort()
        with pytest.raises(HexcpgError, match="XM430-W350 report no present_load in %") as err:
            _bus(emu, robot)  # ... the driver refuses it: no torque constant in the catalogue
        assert "\n" not in str(err.value)
        assert main(["robot", "--robot", str(path), "--port", emu.device, "--duration", "1"]) == 2
    out = capsys.readouterr().err
    assert len(out.strip().splitlines()) == 1 and "torque constant" in out and "Traceback" not in out


@pytest.mark.parametrize(
    "description, on_the_bus, message",
    [
        ("MX-28", "AX-12A", r"servo 1 \(L1 joint 1\) is model 12 \(AX-12A\), the description names 29 \(MX-28\)"),
        ("AX-18A", "MX-28", r"servo 1 \(L1 joint 1\) is model 29 \(MX-28\), the description names 18 \(AX-18A\)"),
    ],
)
def test_bring_up_refuses_a_servo_whose_model_is_not_the_descriptions(description, on_the_bus, message):
    from hexcpg.hardware.backend import BringUpError

    robot = resolve_robot(ROBOT_OF[description])
    models = {int(s): robot.servo_models[0] for s in robot.servo_id.ravel()}
    models[int(robot.servo_id[0, 0])] = on_the_bus  # L1's coxa
    with Emulator(models, set_baud=True) as emu:
        bus = _bus(emu, robot)
        try:
            backend = _backend(bus, robot, 0.01, emu)
            with pytest.raises(BringUpError, match=message):
                backend.start(np.tile(robot.standing_q, (6, 1)))
            assert all(emu.register(s, "torque_enable") == 0 for s in models)  # nothing moved
        finally:
            bus.close()


@pytest.mark.parametrize("name", ["AX-12A", "AX-18A", "MX-28"])
def test_the_emulator_serves_each_protocol_1_model_in_its_own_units(name):
    """Through the raw SDK: its model number, its goal range (one past the last tick is a range
    error), and motion at its moving speed in its ticks, in bus time."""
    _, n, range_deg, centre, (goal_at, _), speed_rpm, _ = GOLDEN[name]
    with Emulator({3: name}, set_baud=True) as emu:
        port, ph = sdk.PortHandler(emu.device), sdk.PacketHandler(1.0)
        assert port.openPort()
        try:
            assert ph.ping(port, 3) == (MODEL_NUMBER[name], sdk.COMM_SUCCESS, 0)
            assert ph.read2ByteTxRx(port, 3, 36)[0] == centre  # it powers on at its centre
            assert ph.write2ByteTxRx(port, 3, goal_at, n) == (sdk.COMM_SUCCESS, 0x08)  # one past the last tick
            assert ph.write1ByteTxRx(port, 3, 24, 1) == (sdk.COMM_SUCCESS, 0)
            assert ph.write2ByteTxRx(port, 3, 32, 100) == (sdk.COMM_SUCCESS, 0)  # moving speed 100 counts
            assert ph.write2ByteTxRx(port, 3, goal_at, n - 1) == (sdk.COMM_SUCCESS, 0)
            t0 = emu.time_s
            emu.idle(0.5)
            mid = ph.read2ByteTxRx(port, 3, 36)[0]
            dt = emu.time_s - t0
            ticks_per_s = 100 * speed_rpm * 2 * math.pi / 60 / (math.radians(range_deg) / n)
            assert mid == pytest.approx(centre + ticks_per_s * dt, abs=2)
            emu.idle(60.0)
            assert ph.read2ByteTxRx(port, 3, 36)[0] == n - 1
        finally:
            port.closePort()


def _walk(robot, seconds):
    """Walk ``robot`` for ``seconds`` of bus time on its emulator: (report, the angles each
    write_goals was given, the emulator's goal log, the description)."""
    from hexcpg.io.loop import run
    from hexcpg.locomotion.config import WalkConfig
    from hexcpg.locomotion.controller import Controller

    commanded = []
    with robot_emulator(robot, record_goals=True) as emu:
        bus = _bus(emu, robot)
        write_goals = bus.write_goals

        def spy(q):  # the angles the backend sends, passed on unchanged
            commanded.append(np.array(q, dtype=float))
            return write_goals(q)

        bus.write_goals = spy
        try:
            controller = Controller(WalkConfig(), robot)
            rep = run(_backend(bus, robot, controller.dt, emu), controller, seconds, [])
            bus.read_position(0, 0)  # a reply: every goal sent before it has been taken in
            log = emu.goals()
        finally:
            bus.close()
    return rep, commanded, log


# 2.5 s of walking (the move to the stand before it): a whole tripod cycle and more on the bus; the
# retry bound is 5 a second, as 25 in the 5 s walks measured before (0 on a quiet machine)
WALK_S = "2.5"


@pytest.mark.wallclock
@pytest.mark.parametrize("name", ["MX-28", "AX-18A"])
def test_a_phantomx_walks_and_every_servo_gets_its_models_goal_ticks(name):
    robot = resolve_robot(ROBOT_OF[name])
    # 3 s of bus time (1.5 tripod cycles): every goal is checked one by one, so a longer walk
    # adds goals of the same conversion, not a new case (it was 10 s)
    rep, commanded, log = _walk(robot, 3.0)
    assert rep.reason == "completed" and rep.ending == "stand" and not rep.held
    # 3 s at 100 Hz, less the ticks that a lost reply's retry skips: a CI run on a quiet machine
    # lost one, whose tick took 46 ms of bus time and skipped 4 (296); 10 ticks allow two
    assert rep.ticks >= 290, rep
    per_servo: dict[int, list[int]] = {}
    for _t, sid, ticks in log:
        per_servo.setdefault(sid, []).append(ticks)
    assert set(per_servo) == {int(s) for s in robot.servo_id.ravel()}
    assert len(commanded) >= rep.ticks and all(len(v) == len(commanded) for v in per_servo.values())

    def mismatches(model_name):
        bad = 0
        for k, q in enumerate(commanded):
            q = np.clip(q, robot.lower, robot.upper)
            want = _ticks(q, robot.servo_zero, robot.servo_direction, model_name)
            bad += sum(per_servo[int(robot.servo_id[i, j])][k] != want[i, j] for i, j in np.ndindex(want.shape))
        return bad

    # goal k of each servo is the k-th write's angle in its model's ticks, every one of ~5 400
    assert mismatches(name) == 0
    # the planted defect: another model's units (the MX-28's for the AX-18A, the AX-12A's for
    # the MX-28) miss nearly every goal
    other = "AX-12A" if name == "MX-28" else "MX-28"
    assert mismatches(other) > 0.9 * len(commanded) * robot.servo_id.size
    # and the legs moved: strides of ~0.2-0.5 rad, many ticks of the model
    span = max(max(seq) - min(seq) for seq in per_servo.values())
    assert span * math.radians(GOLDEN[name][2]) / GOLDEN[name][1] > 0.1


def _emulate(*args):
    emu = subprocess.Popen(
        [sys.executable, "-m", "hexcpg.cli", "emulate", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    device = emu.stdout.readline().strip()
    assert device.startswith("/dev/"), emu.stderr.read()
    return emu, device


# 2.5 s of walking (the move to the stand before it): a whole tripod cycle and more on the bus; the
# retry bound is 5 a second, as 25 in the 5 s walks measured before (0 on a quiet machine)
WALK_S = "2.5"


@pytest.mark.wallclock
@pytest.mark.parametrize("name", ["MX-28", "AX-18A"])
def test_cli_robot_walks_the_phantomx_2_5_s_on_hexcpg_emulate(capsys, name):
    from hexcpg.cli import main

    path = ROBOT_OF[name]
    emu, device = _emulate("--robot", path, "--duration", "60")
    try:
        assert main(["robot", "--robot", path, "--port", device, "--duration", WALK_S, "--json"]) == 0
        d = json.loads(capsys.readouterr().out)
    finally:
        emu.terminate()
        emu.wait(10)
    # as tests/test_hw_protocol2.py's walk of phantomx-ax12a: wall time, the robot's own reply timeout
    assert d["reason"] == "completed" and d["ending"] == "stand" and not d["held"], d
    assert d["tolerated_reads"] == 0 and d["comm_errors"] <= 13 and 2.49 <= d["wall_s"] < 3.0, d
    assert 0 < d["ticks"] <= 250, d


def test_the_mx28s_baud_register_values_250_to_252_are_its_e_manuals_fast_rates():
    from hexcpg.hardware.bauds import baud_register, register_baud
    from hexcpg.servo_units import baud_rate_bps

    mx = servo_model("MX-28")
    # e-manual, MX-28 "Baud Rate": 2 Mbps / (n + 1), but 250: 2.25 Mbps, 251: 2.5 Mbps, 252: 3 Mbps
    assert [baud_rate_bps(mx, n) for n in (249, 250, 251, 252, 253)] == [8000.0, 2.25e6, 2.5e6, 3e6, 2e6 / 254]
    assert [baud_register(mx, bps) for bps in (2.25e6, 2.5e6, 3e6, 1e6, 8000)] == [250, 251, 252, 1, 249]
    assert register_baud(mx, 252) == 3_000_000
    assert baud_register(servo_model("AX-12A"), 3e6) is None  # an AX-12A has no such value
    with Emulator({1: "MX-28"}, baud=3_000_000, set_baud=True) as emu:  # heard at 3 Mbps
        assert emu.register(1, "baud_rate") == 252
        port, handler = sdk.PortHandler(emu.device), sdk.PacketHandler(1.0)
        assert port.openPort()
        try:
            assert handler.ping(port, 1)[1:] == (sdk.COMM_SUCCESS, 0)
        finally:
            port.closePort()


def test_protocol_1_load_and_speed_registers_are_sign_and_magnitude():
    assert [p1.signed_magnitude(r) for r in (0, 300, 0x400 | 300, 0x7FF)] == [0, 300, -300, -1023]
    for count in (-1023, -1, 0, 1, 512, 1023):
        assert p1.signed_magnitude(p1.to_signed_magnitude(count)) == count
    with pytest.raises(Exception, match="0..2047"):
        p1.signed_magnitude(0x800)


def test_an_emulator_refuses_what_it_cannot_serve_in_one_line():
    from hexcpg.errors import ParameterError

    with pytest.raises(ParameterError, match="Protocol 1.0 servo models") as err:
        Emulator({1: "XL430-W250"}, codec=PROTOCOL_1)
    assert "\n" not in str(err.value)
    with pytest.raises(ParameterError, match="Protocol 2.0 servo models"):
        Emulator({1: "MX-28"}, codec=PROTOCOL_2, set_baud=True)
    with pytest.raises(ParameterError, match="present load in %"):  # the twin reports loads, not currents
        FeedbackUnits.of(servo_model("XM430-W350"))
    with pytest.raises(ParameterError, match="record_goals"):
        Emulator(ids=[1]).goals()


# e-manual: the present speed register's rev/min per count (the MX-28's is not its moving speed's 0.114)
PRESENT_SPEED_RPM = {"AX-12A": 0.111, "AX-18A": 0.111, "MX-28": 0.11, "XL430-W250": 0.229}


@pytest.mark.parametrize("name", list(ROBOT_OF))
def test_the_twin_speaks_each_models_units_on_its_protocol(name):
    """The MuJoCo twin as its servos: a goal in the model's ticks and goal-speed counts becomes the
    joint's angle and rate, and the joint's angle, speed and torque come back as that model's
    registers (Protocol 1.0: a 10-bit magnitude, bit 10 set when negative; 2.0: a signed count),
    each computed here from the golden numbers."""
    from hexcpg.sim.twin import MujocoPlant

    protocol, n, range_deg, centre, _, goal_rpm, load_full = GOLDEN[name]
    robot = resolve_robot(ROBOT_OF[name])
    plant = MujocoPlant(robot, settle_s=0.2)
    rad_per_tick, rad_s_per_rpm = math.radians(range_deg) / n, 2 * math.pi / 60
    i, j = 2, 1  # L3's femur
    sid, zero, d = int(robot.servo_id[i, j]), robot.servo_zero[i, j], robot.servo_direction[i, j]
    tick = int(_ticks(robot.standing_q[j] + 0.2, zero, d, name))
    plant.set_goal(sid, tick, 40)
    assert plant._goal[i, j] == pytest.approx(zero + d * (tick - centre) * rad_per_tick, abs=1e-12)
    assert plant._rate[i, j] == pytest.approx(40 * goal_rpm * rad_s_per_rpm, rel=1e-12)
    plant.set_goal(sid, tick, 0)
    assert plant._rate[i, j] == math.inf  # 0: as fast as it can

    plant.advance(0.02)  # on its way to the goal: a speed to report
    q, qd, torque = (float(v) for v in plant.backend.joint(i, j))
    pos, speed, load = plant.present(sid)
    assert pos == int(_ticks(q, zero, d, name))
    speed_count = round(d * qd / (PRESENT_SPEED_RPM[name] * rad_s_per_rpm))
    load_count = round(d * torque / (STALL_NM[name] / load_full))
    if protocol == 1.0:  # sign and magnitude
        assert speed == min(abs(speed_count), 1023) | (0x400 if d * qd < 0 else 0)
        assert load == min(abs(load_count), 1023) | (0x400 if d * torque < 0 else 0)
    else:
        assert (speed, load) == (speed_count, max(-1000, min(1000, load_count)))
    assert abs(torque) > 0.01 and abs(qd) > 0.1, (torque, qd)  # values to encode, not zeros by chance
