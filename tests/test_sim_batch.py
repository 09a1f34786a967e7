"""Many walks ticked together (hexcpg.sim.batch) are the walks the one loop makes, one by one.

Tolerance 1e-9 (the issue's): the batch calls the loop's own compiled kernels in the loop's order
on the same numbers, so its logs agree bit for bit; only the actuators' power is summed in another
order (24 terms of ~0.1 W: ~1e-15 W apart).
"""

import numpy as np
import pytest

from hexcpg.errors import HexcpgError
from hexcpg.sim.batch import simulate_batch
from hexcpg.sim.run import ActuatorWork, SimConfig, simulate_walk

TOL = 1e-9
LOG_FIELDS = ("t", "base_pos", "rpy", "imu_rpy", "com", "foot_pos", "foot_vel", "contact", "swing", "load", "q_cmd")
WALL_CLOCK_KEYS = ("realtime_factor", "controller_share")


def _same_walk(batched, single):
    """Every metric and every logged tick of the two walks agree to TOL."""
    assert batched.run.ticks == single.run.ticks
    assert (batched.run.reason, batched.run.ending) == (single.run.reason, single.run.ending)
    got, want = batched.to_dict(), single.to_dict()
    for key, value in want.items():
        if key in WALL_CLOCK_KEYS:
            continue
        if isinstance(value, float):
            assert got[key] == pytest.approx(value, rel=TOL, abs=TOL, nan_ok=True), key
        else:
            assert got[key] == value, key
    for f in (*LOG_FIELDS, "q_meas"):
        a, b = np.asarray(getattr(batched.log, f), float), np.asarray(getattr(single.log, f), float)
        assert a.shape == b.shape, f
        assert np.max(np.abs(a - b), initial=0.0) <= TOL, f


# Walks that differ in every way a batch may mix them: seed, terrain (flat, slope, rough), period,
# gait, turning, the heading hold off, length.
MIXED = [
    SimConfig.of(duration_s=0.8, seed=0),
    SimConfig.of(duration_s=0.8, terrain="slope:5", seed=1, period_s=1.2),
    SimConfig.of(duration_s=0.6, gait="wave", terrain="rough:0.01", seed=2, yaw_rate_rad_s=0.1),
    SimConfig.of(duration_s=0.8, heading_hold=False, seed=4),
]


def test_a_batch_walks_as_the_one_loop_walks_each():
    batched = simulate_batch(MIXED, actuator_work=True)
    for cfg, b in zip(MIXED, batched):
        s = simulate_walk(cfg, probes=[ActuatorWork])
        _same_walk(b, s)
        wb, ws = b.probes[0], s.probes[0]
        assert wb.n == ws.n
        assert np.max(np.abs(wb.power_w - ws.power_w)) <= TOL
        assert wb.cost_of_transport(0.01, 1.0, b.speed_mps) == pytest.approx(
            ws.cost_of_transport(0.01, 1.0, s.speed_mps), rel=TOL
        )


def test_threads_step_the_same_physics():
    one = simulate_batch(MIXED[:2], threads=1)
    two = simulate_batch(MIXED[:2], threads=2)
    for a, b in zip(one, two):
        _same_walk(a, b)


def test_a_fall_ends_that_walk_alone_and_walks_the_loop_cannot_batch_are_walked_by_it():
    """A robot that falls stops at its fall as the loop's GroundTruth stops it, the others walk on; a
    walk with attitude and touch feedback (Python in its tick) is walked by simulate_walk."""
    falls = SimConfig.of(duration_s=0.8, terrain="slope:20")
    feedback = SimConfig.of(duration_s=0.6, attitude_control=True, touch_feedback=True, seed=5)
    cfgs = [falls, MIXED[0], feedback]
    batched = simulate_batch(cfgs)
    assert batched[0].fell and batched[0].run.reason.startswith("fell at")
    assert not batched[1].fell and batched[1].run.ticks == 80
    for cfg, b in zip(cfgs, batched):
        _same_walk(b, simulate_walk(cfg))


def test_a_walk_with_no_measurement_is_an_error_in_its_place():
    """simulate_walk raises for a walk too short to measure; the batch returns that error in its place."""
    short = SimConfig.of(duration_s=0.01)
    with pytest.raises(HexcpgError) as single:
        simulate_walk(short)
    got = simulate_batch([short, MIXED[0]])
    assert isinstance(got[0], HexcpgError) and str(got[0]) == str(single.value)
    assert not isinstance(got[1], HexcpgError)


def test_only_a_plain_walk_is_ticked_without_python():
    """Controller.lean: a fresh controller of a walk with the heading hold alone (or no feedback) ticks
    in the batch's kernel; attitude or touch feedback and a schedule need Python in the tick."""
    from hexcpg.locomotion.config import Command, WalkConfig
    from hexcpg.locomotion.controller import Controller

    assert Controller(WalkConfig()).lean() is not None
    assert Controller(WalkConfig(heading_hold=False)).lean() is not None
    assert Controller(WalkConfig(attitude_control=True)).lean() is None
    assert Controller(WalkConfig(touch_feedback=True)).lean() is None
    assert Controller(WalkConfig(schedule=(Command(t_s=0.5, yaw_rate_rad_s=0.1),))).lean() is None


def test_bad_threads_are_refused():
    with pytest.raises(HexcpgError, match="threads"):
        simulate_batch(MIXED[:1], threads=0)


def _backend(model, robot, seed):
    from hexcpg.sim.backend import MujocoBackend
    from hexcpg.sim.model import parse_terrain

    return MujocoBackend(model, robot, 0.01, terrain=parse_terrain("flat"), rng=np.random.default_rng(seed))


def test_a_backend_started_from_a_settled_one_is_where_its_own_settling_ends():
    """start_as copies the state a backend of the same scene and stand settled to: the state (with
    the solver's warm start and the contacts) and the first readings are those of its own start,
    exactly; one of another model, or one that has stepped since, is refused."""
    from hexcpg.errors import ParameterError
    from hexcpg.locomotion.config import WalkConfig
    from hexcpg.locomotion.controller import Controller
    from hexcpg.robot import load_robot
    from hexcpg.sim.model import build_model, parse_terrain

    robot = load_robot()
    stand = Controller(WalkConfig(), robot).q_stand
    model = build_model(robot, parse_terrain("flat"), 0)
    settled, copied, own = _backend(model, robot, 1), _backend(model, robot, 2), _backend(model, robot, 2)
    settled.start(stand)
    copied.start_as(stand, settled)
    own.start(stand)
    for name in ("time", "qpos", "qvel", "qacc", "qacc_warmstart", "ctrl", "actuator_force", "sensordata", "xpos"):
        assert np.array_equal(getattr(copied.data, name), getattr(own.data, name)), name
    assert copied.data.ncon == own.data.ncon > 0
    for _ in range(30):  # the walk on from both: the same physics, the same IMU draws
        a, b = copied.read(), own.read()
        assert np.array_equal(a.q, b.q) and np.array_equal(a.load, b.load) and np.array_equal(a.rpy, b.rpy)
        copied.command(stand), own.command(stand)
        copied.advance(), own.advance()
    other = _backend(build_model(robot, parse_terrain("flat"), 0), robot, 3)
    with pytest.raises(ParameterError, match="settled"):
        other.start_as(stand, own)  # another model (built alike, but not this one)
    with pytest.raises(ParameterError, match="settled"):
        _backend(model, robot, 4).start_as(stand, own)  # own has walked since its start
    commanded = _backend(model, robot, 7)
    commanded.start(stand)
    commanded.command(stand + 0.01)  # a new goal, not yet stepped: its state is no longer the settle's
    with pytest.raises(ParameterError, match="settled"):
        _backend(model, robot, 8).start_as(stand, commanded)
    fresh = _backend(model, robot, 5)
    fresh.start(stand)
    with pytest.raises(ParameterError, match="settled"):
        _backend(model, robot, 6).start_as(stand + 0.01, fresh)  # another stand


def test_the_seeds_of_one_walk_settle_once_and_each_walks_as_the_one_loop_walks_it(monkeypatch):
    """Three seeds and another period on one scene settle once (one start); a walk at another
    control rate on the same scene (the same model) settles on its own. Each is simulate_walk's."""
    from hexcpg.sim.backend import MujocoBackend

    cfgs = [SimConfig.of(duration_s=0.6, seed=s) for s in (3, 7, 11)]
    cfgs.append(SimConfig.of(duration_s=0.6, seed=12, period_s=1.3))  # another walk on the same scene
    cfgs.append(SimConfig.of(duration_s=0.6, seed=13, control_hz=50.0))  # another control period
    starts = []
    real = MujocoBackend.start
    monkeypatch.setattr(MujocoBackend, "start", lambda self, q: (starts.append(self.dt_s), real(self, q))[1])
    batched = simulate_batch(cfgs)
    monkeypatch.undo()
    assert sorted(starts) == [0.01, 0.02], starts
    for cfg, b in zip(cfgs, batched):
        _same_walk(b, simulate_walk(cfg))
