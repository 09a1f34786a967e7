"""The excitation for identify (``--excite``, hexcpg.locomotion.excite): its commands safe (limits,
speed, the stand at both ends, finite), played through the one loop on the dry run and on the sim,
refused with one line beside a walking option, and the point of it: identify on an excitation log
of a hidden robot fixes what a walk's log cannot (the torque limit) and the rest as well."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from test_identify import HIDDEN as IDENTIFY_HIDDEN

from hexcpg.errors import ParameterError
from hexcpg.identify.fit import identify
from hexcpg.identify.replay import read_log, replay_input
from hexcpg.io.dryrun import DryRunBackend
from hexcpg.io.loop import run
from hexcpg.io.telemetry import TelemetryCSV
from hexcpg.kinematics.body import foot_positions, standing_q
from hexcpg.locomotion.config import Command, WalkConfig
from hexcpg.locomotion.excite import (
    EXCITE_GAIT,
    PACED_SLACK,
    SPEED_SHARE,
    ExciteController,
    check_plan,
    excitation_plan,
    excite_config,
    excite_length_s,
    feet_of,
    walk_or_excite,
)
from hexcpg.robot import load_robot
from hexcpg.shipped_robots import resolve_robot
from hexcpg.sim.profile import parse_profile
from hexcpg.sim.run import SimConfig, simulate_walk

# test_identify's hidden robot (away from the default: 0.15 rad, 0.243 N m s/rad, no delay) in the
# four keys the reduced fit below frees; the torque scale 0.8 is a sagging supply
HIDDEN = {**IDENTIFY_HIDDEN, "torque_scale": 0.8}
KEYS = ("ramp_rad", "damping_nm_s_per_rad", "delay_s", "torque_scale")
# s of each log fitted: the excitation's stand, first lift and its joint-1 and joint-2 chirps (the
# joint-1 chirp is where a servo meets its torque limit); the walk's first 4.6 s (two cycles and more)
WINDOW_S = 4.6


@pytest.mark.parametrize("name", ["thesis-hexapod", "phantomx-ax12a"])
def test_the_plan_is_safe_and_excites_every_joint(name: str) -> None:
    """Every command finite, within the joint limits and SPEED_SHARE of the velocity limits, the
    first and the last the stand, at most 30 s; every joint of every leg swept (0.3 rad or more
    peak to peak while chirping); at 50 Hz as at 100 Hz."""
    robot = resolve_robot(name)
    stand = standing_q(robot)
    for dt in (0.01, 0.02):
        plan = excitation_plan(robot, dt, stand)
        q = plan.q
        assert plan.duration_s == pytest.approx(excite_length_s(robot.n_joints)) and plan.duration_s <= 30.0
        assert np.isfinite(q).all()
        assert (q >= robot.lower).all() and (q <= robot.upper).all()
        speed = np.abs(np.diff(q, axis=0)).max(axis=(0, 1)) / dt
        assert (speed <= SPEED_SHARE * robot.velocity_limit + 1e-9).all()
        assert speed.min() > 0.6 * robot.velocity_limit.min()  # the sweep's top asks for speed
        assert np.array_equal(q[0], stand) and np.array_equal(q[-1], stand)
        swept = np.ptp(q[plan.chirping], axis=0)  # (6, n)
        assert swept.min() >= 0.3, swept
        assert plan.lifted.sum(axis=1).max() == 3  # never more than a tripod in the air


def test_check_plan_refuses_an_unsafe_plan() -> None:
    """The checker fails a plan with a NaN, a joint past its limit, a step too fast, an end off the
    stand, a lifted foot on the ground, or legs lifted that leave the body unsupported."""
    robot = load_robot()
    stand = standing_q(robot)
    plan = excitation_plan(robot, 0.01, stand)
    faults = {"not finite": (500, np.nan), "joint limit": (500, 3.0), "rad/s": (500, None), "stand": (-1, None)}
    for needle, (k, value) in faults.items():
        q = plan.q.copy()
        if needle == "rad/s":
            q[k, 0, 0] += 0.06  # 6 rad/s for one tick
        elif needle == "stand":
            q[k, 0, 0] += 1e-3
        else:
            q[k, 0, 0] = value
        with pytest.raises(ParameterError, match=needle):
            check_plan(replace(plan, q=q), robot, stand)
    chirping = plan.lifted.copy()
    chirping[plan.chirping] = True  # every foot "lifted" while a tripod chirps: three of them are down
    with pytest.raises(ParameterError, match="mm up"):
        check_plan(replace(plan, lifted=chirping), robot, stand)
    side = plan.lifted.copy()
    side[0] = [True, True, True, False, False, False]  # the left legs up at the stand: no support
    with pytest.raises(ParameterError, match="static margin"):
        check_plan(replace(plan, lifted=side), robot, stand)
    some = np.flatnonzero(plan.chirping)[::97]  # the vectorised feet are hexcpg.kinematics.body's
    assert np.allclose(feet_of(robot, plan.q[some]), [foot_positions(robot, q) for q in plan.q[some]], atol=1e-12)


def test_it_plays_through_the_one_loop_on_the_dry_run(tmp_path: Path) -> None:
    """The dry run (unpaced), the loop and the CSV, with hexcpg robot's controller (walk_or_excite):
    every tick the plan's command, the log's gait "excite", the lifted legs in swing, the run
    ended by the excitation itself at the stand; a live command is refused."""
    robot = load_robot()
    cfg, ctrl = walk_or_excite({"excite": True}, WalkConfig(), robot)  # hexcpg robot --excite's
    assert isinstance(ctrl, ExciteController) and cfg.duration_s == pytest.approx(PACED_SLACK * excite_length_s(4))
    assert not isinstance(walk_or_excite({"excite": False}, WalkConfig(), robot)[1], ExciteController)
    log = tmp_path / "dry.csv"
    res = run(DryRunBackend(robot, ctrl.dt, paced=False), ctrl, cfg.duration_s, [TelemetryCSV(log)])
    # given PACED_SLACK x its length on the wall clock, the excitation ends itself once played
    assert (res.reason, res.ending, res.ticks) == ("the excitation completed", "stand", len(ctrl.plan.q))
    back = read_log(log)
    assert np.allclose(back.q_cmd, ctrl.plan.q, rtol=0, atol=1e-9)
    assert set(back.gait) == {EXCITE_GAIT}
    assert np.array_equal(back.swing.astype(bool), ctrl.plan.lifted)
    with pytest.raises(ParameterError, match="--excite"):
        ctrl.submit(Command(gait="wave"))


def test_a_walking_option_beside_excite_is_one_line_with_exit_2(tmp_path: Path, capsys) -> None:
    """In process, as the command runs: each refused before anything moves, the log not written."""
    from hexcpg.cli import main

    log = tmp_path / "x.csv"
    cases = [
        (["sim", "--excite", "--gait", "wave"], "--gait"),
        (["sim", "--excite", "--duration", "5"], "--duration"),
        (["sim", "--excite", "--attitude-control"], "--attitude-control"),
        (["robot", "--dry-run", "--excite", "--transitions", "wave@2"], "--transitions"),
        (["robot", "--dry-run", "--excite", "--heading", "0.5"], "--heading"),
    ]
    for argv, needle in cases:
        capsys.readouterr()
        assert main([*argv, "--log", str(log)]) == 2
        err = capsys.readouterr().err
        assert needle in err and "--excite" in err and len(err.strip().splitlines()) == 1, err
    assert not log.exists()


def _hidden():
    return parse_profile({"models": {"AX-12A": HIDDEN}}, "hidden")


@pytest.fixture(scope="module")
def logs(tmp_path_factory) -> dict[str, Path]:
    """The hidden robot's excitation (all of it, 16.4 s, through hexcpg sim's path) and a tripod walk."""
    d = tmp_path_factory.mktemp("excite")
    robot = load_robot()
    walk = excite_config({}, WalkConfig(), robot)
    sim = simulate_walk(
        SimConfig(walk=walk, servo_profile=_hidden(), excite=True), robot, observers=[TelemetryCSV(d / "ex.csv")]
    )
    assert sim.run.reason == "completed" and sim.run.ending == "stand"
    assert sim.roll_max_deg < 3 and sim.pitch_max_deg < 3  # the body stays level on its tripod
    cfg = SimConfig(walk=WalkConfig(duration_s=WINDOW_S), servo_profile=_hidden())
    simulate_walk(cfg, robot, observers=[TelemetryCSV(d / "walk.csv")])
    return {"excite": d / "ex.csv", "walk": d / "walk.csv"}


def _fit(path: Path, joint1_loads_only: bool = False):
    robot = load_robot()
    log = read_log(path)
    if joint1_loads_only:  # as hexcpg robot logs them: joint 1's loads (the touch detector's), no others
        load = log.load.copy()
        load[:, :, 1:] = np.nan
        log = replace(log, load=load)
    data = replay_input(log, robot, path.name).window(WINDOW_S)
    # one start: from the second, 3 iterations do not converge (tests/test_identify.py tests the two)
    res = identify(data, robot, workers=1, max_iterations=3, coarse_s=WINDOW_S, keys=KEYS, starts=1)
    got = res.profile.models["AX-12A"].to_dict()
    err = {k: got[k] / HIDDEN[k] - 1 for k in KEYS}
    return err, {e.key for e in res.estimates if not e.identifiable}


@pytest.fixture(scope="module")
def excite_fit(logs):
    return _fit(logs["excite"])


@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
def test_identify_fixes_every_key_from_an_excitation(excite_fit) -> None:
    """From 4.6 s of the excitation (~5 s of CPU, one process): all four keys identified, the
    torque limit among them. Measured: ramp +4.4 %, damping +1.2 %, delay +0.7 %, torque scale
    +3.1 % (2026-12-24); asserted within the issue's goals (15 %, 15 %, half, and 15 %)."""
    err, not_identified = excite_fit
    assert not not_identified
    assert abs(err["ramp_rad"]) <= 0.15 and abs(err["damping_nm_s_per_rad"]) <= 0.15
    assert abs(err["delay_s"]) <= 0.5 and abs(err["torque_scale"]) <= 0.15


def test_an_excitation_identifies_as_well_as_a_walk_and_more(logs, excite_fit) -> None:
    """The same fit of a tripod walk's 4.6 s: torque_scale not identifiable (its servos never meet
    their limit), so its ramp is the gain's at the prior's scale 1: +25 % (measured); damping -0.7 %,
    delay -1.3 %. The excitation names fewer keys not identifiable, and fixes every key as well or
    better, within 2 points where both fix it to a few percent (damping: 1.2 % against 0.7 %)."""
    err_x, none_x = excite_fit
    err_w, none_w = _fit(logs["walk"])
    assert none_w == {"torque_scale"} and len(none_x) < len(none_w)
    for k in KEYS:
        if k not in none_w:
            assert abs(err_x[k]) <= abs(err_w[k]) + 0.02, (k, err_x[k], err_w[k])
    assert abs(err_w["ramp_rad"]) > 0.15 > abs(err_x["ramp_rad"])  # the walk's ramp misses the goal


def test_a_robot_log_with_joint_1_loads_only_still_shows_the_torque_limit(logs) -> None:
    """hexcpg robot reads only joint 1's loads (for the touch detector); the excitation's torque
    limit shows on joint 1 (its widest chirp), so identify, taking the joints whose loads the log
    has, still identifies all four keys (before, such a log gave it no loads at all: torque_scale
    not identifiable). Measured: ramp +5.6 %, damping +0.1 %, delay -0.6 %, torque scale +2.2 %
    (2026-12-24); asserted within the goals, as from every joint's loads."""
    err, not_identified = _fit(logs["excite"], joint1_loads_only=True)
    assert not not_identified
    assert abs(err["ramp_rad"]) <= 0.15 and abs(err["damping_nm_s_per_rad"]) <= 0.15
    assert abs(err["delay_s"]) <= 0.5 and abs(err["torque_scale"]) <= 0.15
