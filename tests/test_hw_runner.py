"""The driver and the robot runner, with the real dynamixel-sdk against the emulator."""

import csv

import numpy as np
import pytest

from hexcpg.errors import ParameterError
from hexcpg.hardware.backend import BringUpError, DynamixelBackend
from hexcpg.hardware.driver import DEFAULT_RETRIES, DriverError, DynamixelBus
from hexcpg.hardware.emulator import Emulator, EmulatorClock
from hexcpg.io.dryrun import DryRunBackend
from hexcpg.io.loop import run
from hexcpg.io.telemetry import TelemetryCSV
from hexcpg.locomotion.config import WalkConfig
from hexcpg.locomotion.controller import Controller
from hexcpg.robot import load_robot

# the walks on the emulator's bus clock and the refusals run in the parallel part; the tests marked wallclock
# are timed on the wall clock, or count ticks that must keep up with the emulator thread: run alone, after it

ROBOT = load_robot()
# The emulator answers from a thread of this process, and a loaded 2-core machine can
# stall a process for 50-130 ms (measured), far longer than a servo on its wire. The
# tests give the driver a reply timeout that outlasts such stalls; the real-hardware
# setting (ADAPTER_LATENCY_MS) is what the watchdog figure below is computed from.
TEST_LATENCY_MS = 60.0


def _bus(emu, **kw):
    return DynamixelBus(emu.device, ROBOT, latency_ms=TEST_LATENCY_MS, **kw)


def _controller(**kw):
    return Controller(WalkConfig(**kw), ROBOT)


def run_robot(bus, duration_s, telemetry=None, clock=None, imu=None, observers=(), positions_per_tick=4):
    """The robot path of ``hexcpg robot``: the controller and the one loop on the Dynamixel backend."""
    controller = _controller()
    backend = DynamixelBackend(bus, ROBOT, controller.dt, imu=imu, clock=clock, positions_per_tick=positions_per_tick)
    obs = [TelemetryCSV(telemetry)] if telemetry else []
    rep = run(backend, controller, duration_s, [*obs, *observers])
    return rep, backend


def test_goals_go_out_as_ticks_and_come_back_as_angles():
    with Emulator() as emu:
        bus = _bus(emu)
        try:
            assert all(m == 12 for m in bus.ping_all().values())
            bus.configure()
            assert emu.register(1, "return_delay_time") == 0 and emu.register(1, "status_return_level") == 1
            bus.torque(True)
            q = np.tile(ROBOT.standing_q, (6, 1)) + 0.1
            ticks = bus.write_goals(q)
            bus.read_loads()  # a read's reply: the sync write before it has been handled
            assert emu.register(int(ROBOT.servo_id[2, 1]), "goal_position") == ticks[2, 1]
            emu.idle(1.0)  # the servos reach their goals
            back = bus.read_positions()
            err = max(abs(back[(i, j)] - q[i, j]) for i in range(6) for j in range(4))
            assert err <= np.radians(300 / 1024)  # one tick
            with pytest.raises(ParameterError, match="finite"):
                bus.write_goals(q * np.nan)
        finally:
            bus.close()


def test_bad_ports_and_bauds_are_one_line_errors():
    with pytest.raises(DriverError, match="cannot open"):
        DynamixelBus("/dev/no-such-port", ROBOT)
    with pytest.raises(ParameterError, match="baud"):
        DynamixelBus("/dev/null", ROBOT, baud=1234)


@pytest.mark.wallclock
def test_dry_run_logs_every_tick(tmp_path):
    controller = _controller()
    log = tmp_path / "dry.csv"
    rep = run(DryRunBackend(ROBOT, controller.dt), controller, 1.0, [TelemetryCSV(log)])
    rows = list(csv.DictReader(log.open()))
    assert len(rows) == rep.ticks and rep.reason == "completed" and rep.ending == "stand"
    # paced to the wall clock, as the robot is: the walk lasts its 1 s of wall time (from half a
    # tick short to a 0.1 s stall of this shared machine over), with at most 100 ticks in it
    assert 0.995 <= rep.wall_s < 1.1 and 0 < rep.ticks <= 100
    assert float(rows[-1]["t_s"]) == pytest.approx(0.01 * (rep.ticks - 1))


@pytest.mark.wallclock
def test_runner_walks_the_emulated_bus_at_100_hz(tmp_path):
    with Emulator() as emu:
        bus = _bus(emu)
        try:
            rep, _ = run_robot(bus, 2.0, telemetry=tmp_path / "run.csv", clock=EmulatorClock(emu))
        finally:
            bus.close()
    # the timing model: a sync write of 24 goals and 10 reads fit in 10 ms at 1 Mbps
    # (2 s of bus time: a tick can start up to a packet time late, the sync write the emulator is
    # still handling, and the pacer starts again from there, so one tick of the 200 may not fit)
    assert 199 <= rep.ticks <= 200 and rep.overruns == 0 and rep.achieved_hz == pytest.approx(100.0, rel=0.01)
    assert max(rep.tick_ms) < 10.0


def test_missing_servo_refuses_to_start_and_names_it():
    with Emulator(faults="missing=7") as emu:
        bus = _bus(emu)
        try:
            with pytest.raises(BringUpError, match=r"servo 7 \(L2 joint 3\) does not answer"):
                run_robot(bus, 1.0, clock=EmulatorClock(emu))
            assert emu.register(1, "torque_enable") == 0  # nothing was moved
        finally:
            bus.close()


@pytest.mark.wallclock
def test_corrupted_packets_are_retried_and_reported(tmp_path):
    with Emulator(faults="corrupt=0.01,seed=2") as emu:
        bus = _bus(emu)
        try:
            rep, backend = run_robot(bus, 3.0, telemetry=tmp_path / "c.csv", clock=EmulatorClock(emu))
        finally:
            bus.close()
    # --duration is wall (here: bus-clock) time: a tick late past its period is lost, and counted
    assert not rep.held and rep.ticks + rep.lost_ticks == 300 and rep.lost_ticks <= 3 and backend.comm_errors > 0
    assert len(list(csv.DictReader((tmp_path / "c.csv").open()))) == rep.ticks


@pytest.mark.wallclock
def test_a_servo_lost_mid_run_triggers_the_watchdog_hold(tmp_path):
    import time

    log = tmp_path / "lost.csv"
    with Emulator() as emu:
        bus = _bus(emu)
        lost_at = {}

        class Saboteur:
            def on_tick(self, k, obs, action):
                if k == 99:  # after one second of walking, R2 joint 1 goes silent
                    emu.disconnect(int(ROBOT.servo_id[4, 0]))
                    lost_at["wall"] = time.perf_counter()

            def close(self):
                pass

        try:
            rep, _ = run_robot(bus, 3.0, telemetry=log, clock=EmulatorClock(emu), observers=[Saboteur()])
            held_after = time.perf_counter() - lost_at["wall"]
        finally:
            bus.close()
    assert rep.held and rep.ending == "hold" and f"servo {ROBOT.servo_id[4, 0]} (R2 joint 1)" in rep.reason
    # the watchdog's budget: the servo's failures have lasted SERVO_LOST_BUDGET_S (50 ms) at the end
    # of its first failed read (3 tries of a 122 ms reply timeout here): it holds in the tick after
    # the cut, before that tick's goals go out. The wall-clock figure with the real reply timeout
    # is tests/test_safe_stop.py's (under 100 ms).
    assert rep.ticks == 100 and "1 reads" in rep.reason
    tries = DEFAULT_RETRIES + 1
    assert held_after < tries * (2 * TEST_LATENCY_MS + 2) / 1e3 + 0.2
    rows = list(csv.DictReader(log.open()))
    assert len(rows) == 100  # every tick up to the fault
    t = np.array([float(r["t_s"]) for r in rows[:100]])
    # no tick missing from the log (the bus clock also counts a sync write the emulator is
    # still handling when a tick starts, so single intervals vary by up to a packet time)
    np.testing.assert_allclose(np.diff(t), 0.01, atol=2e-3)
    assert np.mean(np.diff(t)) == pytest.approx(0.01, abs=1e-4)


@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
def test_digital_twin_walks_like_the_direct_simulation():
    # The runner drives the MuJoCo robot through the real SDK, the emulated bus and an
    # emulated IMU; the goal is the direct simulation's speed within 10 %.
    from hexcpg.sim.run import SimConfig, WalkRef, simulate_walk
    from hexcpg.sim.sensors import EmulatedImu
    from hexcpg.sim.twin import MujocoPlant, truth_summary, walking_window

    # 6.1 s: three 2.0006 s cycles, the first settling and two measured, on both sides over the same
    # window (the twin's: from one cycle after the goals first move to the walk's last tick, so
    # the stand after the walk is not averaged in; the simulation's: after its first cycle), and a
    # tick to spare. Measured: 0.99-1.00 of the direct speed at 6, 8 and 12 s alike.
    duration_s = 6.1
    plant = MujocoPlant(ROBOT)
    with Emulator(ids=[int(v) for v in ROBOT.servo_id.ravel()], plant=plant) as emu:
        bus = _bus(emu)
        try:
            rep, _ = run_robot(bus, duration_s, imu=EmulatedImu(plant.rpy), clock=EmulatorClock(emu))
        finally:
            bus.close()
    assert not rep.held and rep.overruns == 0
    direct = simulate_walk(SimConfig.of(duration_s=duration_s)).speed_mps
    log, _ = plant.truth.log()
    ref = WalkRef.of(_controller())
    twin = truth_summary(log, plant.terrain, ROBOT, ref, walking_window(log, ref.period_s, duration_s=duration_s))
    assert twin["walked"] and not twin["fell"], twin
    assert twin["window_s"][1] - twin["window_s"][0] >= 2 * ref.period_s, twin  # two whole cycles measured
    assert twin["speed_mps"] == pytest.approx(direct, rel=0.10)


def test_a_busy_port_and_clashing_ids_are_one_line_errors(tmp_path):
    from pathlib import Path

    from hexcpg.data import __file__ as data_init
    from hexcpg.errors import ConfigError
    from hexcpg.robot import load_robot as load

    with Emulator() as emu:
        first = _bus(emu)
        try:
            with pytest.raises(DriverError, match="busy"):
                DynamixelBus(emu.device, ROBOT)
        finally:
            first.close()
    text = (Path(data_init).parent / "default_robot.toml").read_text().replace("[5, 6, 7, 8]", "[5, 6, 7, 1]")
    bad = tmp_path / "clash.toml"
    bad.write_text(text)
    with pytest.raises(ConfigError, match="servos.id.*distinct"):
        load(bad)


@pytest.mark.wallclock
def test_cli_robot_and_emulate(capsys, tmp_path):
    import json
    import subprocess
    import sys

    from hexcpg.cli import main

    log = tmp_path / "dry.csv"
    assert main(["robot", "--dry-run", "--duration", "0.5", "--log", str(log), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert 0 < d["ticks"] <= 50 and d["reason"] == "completed" and d["ending"] == "stand"
    assert 0.495 <= d["wall_s"] < 0.6  # --duration is wall time
    assert len(log.read_text().splitlines()) == d["ticks"] + 1
    assert main(["robot", "--port", "/dev/no-such-port"]) == 2
    assert "cannot open" in capsys.readouterr().err
    # the emulator as a process, driven by `hexcpg robot` through its device path
    emu = subprocess.Popen(
        [sys.executable, "-m", "hexcpg.cli", "emulate", "--duration", "20"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        device = emu.stdout.readline().strip()
        assert device.startswith("/dev/")
        assert main(["robot", "--port", device, "--duration", "1", "--json"]) == 0
        d = json.loads(capsys.readouterr().out)
        assert 0 < d["ticks"] <= 100 and 0.995 <= d["wall_s"] < 1.1 and not d["held"]
    finally:
        emu.terminate()
        emu.wait(10)


def test_a_baud_the_servos_do_not_speak():
    # the line runs at 57600 bps; the servos are at their factory 1 Mbps and hear noise
    with Emulator(baud=57600, deaf_ok=True) as emu:
        bus = DynamixelBus(emu.device, ROBOT, baud=57600, latency_ms=TEST_LATENCY_MS / 4, retries=0)
        try:
            with pytest.raises(BringUpError, match="no servo answers at 57600 bps: check the baud rate"):
                run_robot(bus, 1.0, clock=EmulatorClock(emu))
        finally:
            bus.close()
