"""The legs' odometry (hexcpg.kinematics.odometry) against the twin's ground truth, and compare's
walking speed from it (issue 28: compare reports speed; a log has no body velocity)."""

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from hexcpg.identify.compare import odometry_speed
from hexcpg.identify.replay import read_log
from hexcpg.io.telemetry import TelemetryCSV
from hexcpg.kinematics.odometry import leg_odometry
from hexcpg.robot import load_robot
from hexcpg.shipped_robots import resolve_robot
from hexcpg.sim.run import SimConfig, simulate_walk

ROBOT = load_robot()
# compare's odometry (the planned stance, as late as the joints lag) against the truth over the
# same ticks, these tests' 8 s walks: tripod -1.1 %, wave at heading 0.5 rad -1.9 %, the 3-joint
# PhantomX +1.6 %, a lagging robot's wave (110 ms) -0.6 % where the plan's own stance put it 29 %
# slow; a turn's yaw -0.6 % (what a stance foot slips, and the body's roll and pitch, which the
# odometry's plane leaves out; `python benchmarks/run.py --only identify` prints it for the hidden
# robot's 20 s logs). 3 %: the speed compare reports is then as good as the prediction issue 28
# asks of a profile (within 3 %).
SPEED_REL_TOL = 0.03


def _walk(tmp_path, name="walk", robot=ROBOT, **walk):
    path = tmp_path / f"{name}.csv"
    cfg = SimConfig.of(duration_s=8.0, **walk)
    res = simulate_walk(SimConfig(walk=cfg.walk), robot, observers=[TelemetryCSV(path)])
    return res, read_log(path)


def _truth_speed(res, log, heading: float) -> float:
    """m/s of the true base along the heading (from the first tick's yaw) from where the odometry's
    window starts (the first CPG cycle's end) to the end."""
    start = int(np.searchsorted(log.t, log.t[0] + log.period_s()))
    u = heading + float(res.log.rpy[0, 2])
    d = res.log.base_pos[-1, :2] - res.log.base_pos[start, :2]
    return float(d @ np.array([math.cos(u), math.sin(u)])) / float(log.t[-1] - log.t[start])


@pytest.mark.parametrize(
    "walk", [{"gait": "tripod"}, {"gait": "wave", "heading_rad": 0.5}], ids=["tripod", "wave at heading 0.5"]
)
def test_the_legs_odometry_gives_the_twins_true_speed(tmp_path, walk):
    res, log = _walk(tmp_path, **walk)
    truth = _truth_speed(res, log, walk.get("heading_rad", 0.0))
    got = odometry_speed(log, ROBOT)
    assert truth > 0.02 and abs(got / truth - 1) <= SPEED_REL_TOL, (got, truth)


def test_a_robot_whose_servos_lag_walks_its_speed_too(tmp_path):
    """Soft servos 30 ms late (the joints 110 ms behind their commands): its feet land after the
    plan says, and the plan's own stance put this wave 29 % slow."""
    from hexcpg.sim.profile import parse_profile

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from bench_identify import HIDDEN as lagging  # the benchmark's hidden twin

    path = tmp_path / "lagging.csv"
    cfg = SimConfig.of(gait="wave", heading_rad=0.5, duration_s=8.0)
    prof = parse_profile({"models": {"AX-12A": lagging}}, "lagging")
    res = simulate_walk(SimConfig(walk=cfg.walk, servo_profile=prof), ROBOT, observers=[TelemetryCSV(path)])
    log = read_log(path)
    truth, got = _truth_speed(res, log, 0.5), odometry_speed(log, ROBOT)
    assert truth > 0.02 and abs(got / truth - 1) <= SPEED_REL_TOL, (got, truth)


def test_a_three_joint_robot_walks_its_speed_too(tmp_path):
    robot = resolve_robot("phantomx-ax12a")
    res, log = _walk(tmp_path, robot=robot)
    truth = _truth_speed(res, log, 0.0)
    got = odometry_speed(log, robot)
    assert truth > 0.02 and abs(got / truth - 1) <= SPEED_REL_TOL, (got, truth)


def test_a_turning_walk_turns_the_odometry_as_the_body_turned(tmp_path):
    """The turn comes from the feet alone (no IMU): within 3 % of the true yaw change (measured
    -0.6 %), and the path's length within 5 % of the true base's (measured 1.3 %; the true base
    also sways, which a path's length adds up)."""
    res, log = _walk(tmp_path, yaw_rate_rad_s=0.15)
    odo = leg_odometry(ROBOT, log.q_meas, ~log.swing.astype(bool))
    true_turn = float(np.unwrap(res.log.rpy[:, 2])[-1] - res.log.rpy[0, 2])
    assert true_turn > 0.5 and abs(odo.yaw[-1] / true_turn - 1) <= 0.03, (odo.yaw[-1], true_turn)
    path = np.sum(np.linalg.norm(np.diff(odo.xy, axis=0), axis=1))
    true_path = np.sum(np.linalg.norm(np.diff(res.log.base_pos[:, :2], axis=0), axis=1))
    assert abs(path / true_path - 1) <= 0.05, (path, true_path)


def test_the_legs_in_the_air_do_not_move_the_body(tmp_path):
    """With every leg marked in the air the body stays where it began; with one stance leg too
    (a step needs two); a leg with a NaN joint counts as in the air."""
    _, log = _walk(tmp_path)
    none = leg_odometry(ROBOT, log.q_meas, np.zeros_like(log.swing, dtype=bool))
    one = leg_odometry(ROBOT, log.q_meas, np.tile([True, False, False, False, False, False], (len(log.t), 1)))
    q = log.q_meas.copy()
    q[:, 1:, 0] = np.nan  # five legs unread: one readable leg in stance, no step
    unread = leg_odometry(ROBOT, q, np.ones_like(log.swing, dtype=bool))
    for odo in (none, one, unread):
        assert odo.steps == 0 and np.all(odo.xy == 0.0) and np.all(odo.yaw == 0.0)
    with pytest.raises(ValueError, match="stance"):
        leg_odometry(ROBOT, log.q_meas, np.ones((len(log.t), 5), bool))


def test_compare_reports_each_logs_speed_and_their_ratio(tmp_path, capsys):
    """A log against itself: each side's speed is the odometry's, the ratio 1. A robot of another
    number of joints a leg than the logs' gives no speed, and says why, the rest of the comparison
    as it was (compare took 3-joint logs without --robot before it had a speed)."""
    from hexcpg.cli import main

    _, log = _walk(tmp_path)
    capsys.readouterr()
    path = str(tmp_path / "walk.csv")
    assert main(["compare", path, path, "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["speed_ratio"] == 1.0 and d["a"]["speed_mps"] == pytest.approx(odometry_speed(log, ROBOT))
    _walk(tmp_path, "three", resolve_robot("phantomx-ax12a"))  # a 3-joint robot's logs, with its own kinematics
    three = str(tmp_path / "three.csv")
    assert main(["compare", three, three, "--robot", "phantomx-ax12a", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["a"]["speed_mps"] > 0.02
    assert main(["compare", three, three]) == 0
    out = capsys.readouterr().out
    assert "no speed: the logs have 3 joints a leg" in out and "--robot" in out, out
    assert main(["compare", three, three, "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["a"]["speed_mps"] is None and d["gap_rms_rad_mean"] == 0.0 and "speed_note" in d, d
