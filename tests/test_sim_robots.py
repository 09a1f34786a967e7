"""Every shipped robot in MuJoCo (issue 12): the 3-joint models come from the description and
the servo catalogue, their backend checks commands, their default stroke and lift scale with
the leg and the servos, and they walk: a subset of ``python benchmarks/sim_robots.py``."""

from dataclasses import replace

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import hexcpg.envs  # noqa: F401  (registers the environment)
from hexcpg.cli import main
from hexcpg.envs import obs_size
from hexcpg.errors import ShapeError
from hexcpg.experiments.every_robot import (
    MAX_HEADING_DRIFT_DEG_PER_M,
    MIN_SPEED_RATIO,
    RobotWalk,
    robot_walk,
)
from hexcpg.io.telemetry import load_log
from hexcpg.kinematics.body import foot_positions
from hexcpg.legs import LEG_NAMES
from hexcpg.locomotion.mapping import THESIS_STEP_LENGTH_M
from hexcpg.locomotion.scaling import stroke_scale
from hexcpg.locomotion.walker import DEFAULT_LIFT_GAIN_M, walk_mapping
from hexcpg.servos import servo_model
from hexcpg.shipped_robots import shipped_robot
from hexcpg.sim.backend import MujocoBackend
from hexcpg.sim.model import build_model, parse_terrain

THREE_JOINT = ("phantomx-ax12a", "xl430-hexapod")


@pytest.mark.parametrize("name", THREE_JOINT)
def test_three_joint_model_is_the_description_and_its_servo_catalogue(name):
    robot = shipped_robot(name)
    m = build_model(robot, parse_terrain("flat"))
    assert m.nu == 18 and m.njnt == 19  # 18 hinges + the free base
    model = servo_model(robot.servo_models[0])
    np.testing.assert_allclose(m.actuator_forcerange, [[-model.stall_torque_nm, model.stall_torque_nm]] * 18)
    # the gain scales with the stall torque (the AX-12A's 10 N m/rad at 1.5 N m)
    kp = KP_PER_STALL * model.stall_torque_nm
    np.testing.assert_allclose(m.actuator_gainprm[:, 0], kp)
    np.testing.assert_allclose(m.dof_damping[6:], model.stall_torque_nm / model.no_load_speed_rad_s)
    d = mujoco.MjData(m)
    q = robot.standing_q + np.random.default_rng(3).normal(0, 0.3, (6, 3))
    d.qpos[7:], d.qpos[:3] = q.ravel(), 0.0
    mujoco.mj_forward(m, d)
    sites = np.array([d.site(f"{leg}_foot").xpos for leg in LEG_NAMES])
    np.testing.assert_allclose(sites, foot_positions(robot, q), atol=1e-12)  # the same DH chain


@pytest.mark.parametrize("name", THREE_JOINT)
def test_three_joint_backend_stands_on_a_slope_without_warnings_and_checks_the_shape(name):
    robot = shipped_robot(name)
    terrain = parse_terrain("slope:10")
    be = MujocoBackend(build_model(robot, terrain), robot, 0.01, terrain=terrain)
    be.start(robot.standing_q[None].repeat(6, 0))  # settles; raises SimulationError on a MuJoCo warning
    assert be.truth().contact.sum() >= 5 and be.read().q.shape == (6, 3)
    with pytest.raises(ShapeError, match=r"expected \(6, 3\)"):
        be.command(np.zeros((6, 4)))  # the values are tests/test_sim_model.py's, for every shipped robot


# docs/thesis-notes.md P1: 10 N m/rad for the AX-12A's 1.5 N m; each servo's gain scales with its stall torque
KP_PER_STALL = 10.0 / 1.5


def test_default_stroke_and_lift_scale_with_reach_and_servo_speed():
    thesis = shipped_robot("thesis-hexapod")
    assert stroke_scale(thesis) == 1.0
    m = walk_mapping("default", thesis)
    assert (m.step_length_m, m.lift_gain_m) == (THESIS_STEP_LENGTH_M, DEFAULT_LIFT_GAIN_M)  # unchanged
    px = shipped_robot("phantomx-ax12a")
    reach = (0.052 + 0.066 + 0.133) / (0.067 + 0.0605 + 0.0225 + 0.062 + 0.1127)  # stretched legs, DH rows
    assert stroke_scale(px) == pytest.approx(reach, rel=1e-12)
    assert walk_mapping("default", px).step_length_m == pytest.approx(THESIS_STEP_LENGTH_M * reach, rel=1e-12)
    slow = replace(px, servo_models=("MX-28",) * 3)  # 55 rpm against the AX-12A's 59
    assert stroke_scale(slow) == pytest.approx(reach * 55.0 / 59.0, rel=1e-12)
    fast = replace(px, servo_models=("AX-18A",) * 3)  # 97 rpm: the leg, not the servo, bounds the step
    assert stroke_scale(fast) == pytest.approx(reach, rel=1e-12)
    given = walk_mapping("default", px, step_length_m=0.08, lift_gain_m=0.02)
    assert (given.step_length_m, given.lift_gain_m) == (0.08, 0.02)  # an explicit value is kept


# A representative subset of the 18 walks: every gait, both 3-joint robots (the thesis robot's
# walks are tests/test_sim_walk.py's); benchmarks/sim_robots.py runs all of them.
@pytest.mark.parametrize(
    "name,gait", [("phantomx-ax12a", "wave"), ("phantomx-ax12a", "quadruped"), ("xl430-hexapod", "tripod")]
)
def test_three_joint_robots_walk_flat_ground_at_the_kinematic_speed(name, gait):
    walk = robot_walk(name, gait, "flat")
    assert not walk.fell
    assert walk.speed_ratio >= MIN_SPEED_RATIO  # measured 0.95-1.00
    assert walk.heading_drift_deg_per_m <= MAX_HEADING_DRIFT_DEG_PER_M  # measured 0.02-0.6
    assert walk.torque_clamp_share == 0.0 and walk.meets_goals


@pytest.mark.parametrize("name,gait", [("phantomx-ax12a", "wave"), ("xl430-hexapod", "tripod")])
def test_three_joint_robots_climb_a_10_deg_slope_with_attitude_control(name, gait):
    walk = robot_walk(name, gait, "slope:10")
    assert walk.attitude_control and not walk.fell and walk.meets_goals
    # the goal is "no fall"; it also climbs (measured 0.89-0.92 of the ideal speed). With the
    # thesis's 70 mm stroke these legs ran out of reach and slid back (ratio -0.1 to -0.3).
    assert walk.speed_ratio > 0.8
    assert abs(walk.pitch_rms_deg) < 2.0  # levelled (the slope is 10 deg)


def test_the_goal_verdict_catches_a_fall_a_slow_walk_and_a_drift():
    walk = RobotWalk("r", "tripod", "flat", False, False, None, 0.07, 0.07, 1.0, 0.1, 0.1, 0.0, 0.0)
    assert walk.meets_goals
    assert not replace(walk, fell=True, fell_at_s=3.0).meets_goals
    assert not replace(walk, speed_ratio=0.89).meets_goals
    assert not replace(walk, heading_drift_deg_per_m=2.1).meets_goals
    slope = replace(walk, terrain="slope:10", attitude_control=True, speed_ratio=0.5, heading_drift_deg_per_m=9.0)
    assert slope.meets_goals and not replace(slope, fell=True).meets_goals


def test_the_gym_env_takes_a_three_joint_robot():
    env = gym.make("hexcpg/Hexapod-v0", robot="xl430-hexapod", episode_s=1.0)
    obs, _ = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape == (obs_size(3),) == (54,)
    for _ in range(3):
        obs, reward, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape, np.float32))
    assert np.isfinite(obs).all() and np.isfinite(reward) and not terminated
    env.close()


def test_cli_sim_takes_a_three_joint_robot_and_its_log_reads_back(tmp_path, capsys):
    log = tmp_path / "s.csv"  # the working directory is tmp_path already (tests/conftest.py)
    rc = main(["sim", "--robot", "phantomx-ax12a", "--duration", "2", "--log", str(log)])
    assert rc == 0, capsys.readouterr().err
    lg = load_log(log)
    assert lg.q_cmd.shape[1:] == (6, 4) and np.isnan(lg.q_cmd[:, :, 3]).all()  # 3 joints; the 4th column is empty
    assert np.isfinite(lg.q_cmd[:, :, :3]).all() and len(lg.q_cmd) == 200


def test_serve_walks_a_three_joint_robot_in_mujoco_and_measures_it(tmp_path):
    from hexcpg.locomotion.config import WalkConfig
    from hexcpg.locomotion.controller import Controller
    from hexcpg.serve.frames import make_frame
    from hexcpg.serve.session import LiveBackend, Session
    from hexcpg.sim.run import SimConfig, scene

    robot = shipped_robot("xl430-hexapod")
    cfg = WalkConfig(duration_s=3.0)
    controller = Controller(cfg, robot)
    sim, terrain = scene(robot, SimConfig(walk=cfg))
    backend = LiveBackend(sim)
    backend.start(controller.q_stand)
    session = Session(robot=robot, config=cfg, backend=backend, logs=(tmp_path / "run.csv",))
    session.sim, session.terrain = sim, terrain
    session.start_walk()
    session._thread.join(60)
    (walk,) = session.walks
    assert walk.run.reason == "completed" and walk.sim is not None and not walk.sim["fell"]
    assert walk.sim["speed_mps"] > 0.5 * walk.sim["ideal_speed_mps"]  # 3 s: the first cycle is not measured
    obs = sim.read()
    frame = make_frame(
        robot, 0.0, "tripod", np.zeros(6), np.zeros(6, bool), obs.q, np.ones(6, bool), None, 0.0, 0.0, 0.0, obs.load
    )
    assert np.shape(frame["load"]) == (6, 3) and np.shape(frame["legs"]) == (6, 4, 3)  # what the page draws
