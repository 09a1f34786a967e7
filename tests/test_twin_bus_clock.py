"""The robot path in physics on the emulator's bus clock: `hexcpg robot`'s loop, controller and
driver walk the MuJoCo twin through the real SDK and the emulated bus and IMU, in this process,
with time taken from the bus (``EmulatorClock``), so no tick is lost to the host. What depends
on the terrain, the bus's faults and the gait is judged here by the twin's own ground truth,
against the direct simulation; keeping real time (`hexcpg twin-check`, `hexcpg emulate --sim`
in their own processes) is tests/test_twin.py's, on the wall clock."""

import numpy as np
import pytest

from hexcpg.cpg.gaits import gait_spec
from hexcpg.hardware.backend import DynamixelBackend
from hexcpg.hardware.driver import bus_for
from hexcpg.hardware.emulator import EmulatorClock, robot_emulator
from hexcpg.io.loop import run
from hexcpg.locomotion.config import WalkConfig, parse_transitions
from hexcpg.locomotion.controller import Controller
from hexcpg.robot import load_robot
from hexcpg.shipped_robots import resolve_robot
from hexcpg.sim.run import SimConfig, WalkRef, simulate_walk
from hexcpg.sim.sensors import EmulatedImu
from hexcpg.sim.twin import MujocoPlant, truth_summary, walking_window

ROBOT = load_robot()
# In process, a loaded 2-core machine can stall the emulator thread 50-130 ms (tests/test_hw_runner.py):
# a reply timeout that outlasts it. The bus clock does not advance while the process stalls.
LATENCY_MS = 60.0
# `hexcpg twin-check`'s criteria (its --help): the twin walks at >= 0.9 of the simulation's speed
# and holds its heading within 2 deg per metre.
SPEED_VS_SIM_MIN, DRIFT_MAX_DEG_PER_M = 0.9, 2.0


def walk_the_twin(duration_s, terrain="flat", faults=None, robot=ROBOT, **walk):
    """(loop report, truth summary, the plant, the driver's counters) of a walk of ``duration_s``,
    through the emulator and the bus of the robot's protocol, in its servos' units."""
    plant = MujocoPlant(robot, terrain)
    controller = Controller(WalkConfig(duration_s=duration_s, **walk), robot)
    with robot_emulator(robot, plant=plant, faults=faults) as emu:
        bus = bus_for(emu.device, robot, latency_ms=LATENCY_MS)
        try:
            backend = DynamixelBackend(bus, robot, controller.dt, imu=EmulatedImu(plant.rpy), clock=EmulatorClock(emu))
            rep = run(backend, controller, duration_s)
            stats = emu.stats()
        finally:
            bus.close()
    log, _ = plant.truth.log()
    ref = WalkRef.of(controller)
    summary = truth_summary(log, plant.terrain, robot, ref, walking_window(log, ref.period_s, duration_s=duration_s))
    summary["client_bus_errors"] = bus.errors  # failed tries the driver retried (named in a failure's message)
    return rep, summary, log, stats


def sim_speed(duration_s, terrain="flat", robot=ROBOT, **walk):
    return simulate_walk(SimConfig.of(terrain=terrain, duration_s=duration_s, **walk), robot).speed_mps


@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
def test_a_protocol_2_robot_of_three_joint_legs_walks_its_twin():
    # 18 XL430-W250s: the twin answers in their units (4096 ticks a turn, signed velocity and load
    # counts) through Protocol 2.0's emulator and bus; judged by twin-check's criteria, 8 s
    robot = resolve_robot("xl430-hexapod")
    rep, twin, log, _ = walk_the_twin(8.0, robot=robot)
    assert rep.ending == "stand" and rep.overruns == 0 and not twin["fell"], (rep, twin)
    assert twin["speed_mps"] >= SPEED_VS_SIM_MIN * sim_speed(8.0, robot=robot), twin
    assert twin["heading_drift_deg_per_m"] <= DRIFT_MAX_DEG_PER_M, twin
    walking = log.q_cmd[len(log.t) // 2 :]  # the goals the twin decoded from the bus, 3 joints a leg
    assert log.q_cmd.shape[1:] == (6, 3) and np.all(np.isfinite(walking))
    assert np.ptp(walking[:, :, 1], axis=0).min() > 0.1, np.ptp(walking, axis=0)  # every femur swung


@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
def test_a_ten_degree_slope_on_the_twin():
    # 12 s: six 2 s cycles, the first one settling (the walking window's). Beside other work the
    # twin's walk sometimes started 50 ms of bus time later and drifted more (1.1-1.6 deg/m over
    # 12 s beside 4 CPU hogs, the others 0.35-0.7; over 8 s one measured 2.5 against the bound of
    # 2): the bring-up's unanswered goal writes, taken after an idle instead of before it (fixed:
    # Emulator._settle). Walks with the same bus traffic still differ a little from run to run
    # (4 s: 0.28-0.60 deg/m, not root-caused), so the walk stays 12 s
    rep, twin, _, _ = walk_the_twin(12.0, "slope:10", attitude_control=True)
    assert rep.ending == "stand" and rep.overruns == 0 and not twin["fell"], (rep, twin)
    assert twin["speed_mps"] >= SPEED_VS_SIM_MIN * sim_speed(12.0, "slope:10", attitude_control=True), twin
    assert twin["heading_drift_deg_per_m"] <= DRIFT_MAX_DEG_PER_M, twin
    assert twin["pitch_max_deg"] < 5.0, twin  # the attitude control holds the body level on the slope


# on the bus clock: the ticks, and the watchdog's time of a failing servo (the driver's reply clock,
# here tests/quiet_clock.py's: see tests/test_safe_stop.py's 5 % walk); untraced, as the other twin
# walks: its lines are traced by other tests
@pytest.mark.no_cover
def test_the_twin_with_corrupted_packets_still_walks():
    # 1 % of the statuses corrupted: the driver's retries keep the walk; 8 s, as the slope's
    rep, twin, _, stats = walk_the_twin(8.0, faults="corrupt=0.01,seed=1", attitude_control=True)
    assert stats.corrupted > 15, stats  # ~1 % of the ~3000 statuses of 800 ticks: the faults were there
    assert rep.ending == "stand" and not rep.held and not twin["fell"], (rep, twin)
    assert twin["speed_mps"] >= SPEED_VS_SIM_MIN * sim_speed(8.0, attitude_control=True), twin
    assert twin["heading_drift_deg_per_m"] <= DRIFT_MAX_DEG_PER_M, twin


def test_a_transition_on_the_robot_shows_in_the_twins_truth():
    # tripod until 3 s, then the quadruped, which settles within 3 of its 2 s cycles (issue 10), and
    # one whole cycle of it measured: 11 s. A duty factor is a share of one cycle, so one whole cycle
    # of each stretch measures it (its tick resolution 1/200, against the 0.03 allowed); the two
    # cycles each of a 15 s walk measured the same to 0.003
    rep, twin, log, _ = walk_the_twin(11.0, schedule=parse_transitions("quadruped@3"), attitude_control=True)
    assert rep.ending == "stand" and not twin["fell"], (rep, twin)
    for gait, t0 in (("tripod", 1.0), ("quadruped", 9.0)):  # the last whole cycle of each stretch
        w = (log.t >= t0) & (log.t < t0 + 2.0)
        duty = log.contact[w].mean()
        assert abs(duty - gait_spec(gait, "default").duty_factor) <= 0.03, (gait, duty)
    assert np.all(np.isfinite(log.base_pos))
