"""The MuJoCo model: generated from the robot description, warning-free in every scene,
with servos that behave like AX-12As, and a backend that refuses bad commands."""

import mujoco
import numpy as np
import pytest

from hexcpg.errors import ConfigError, ParameterError
from hexcpg.kinematics.body import foot_positions
from hexcpg.legs import LEG_NAMES
from hexcpg.robot import load_robot
from hexcpg.servos import servo_model
from hexcpg.shipped_robots import SHIPPED_ROBOTS, shipped_robot
from hexcpg.sim.backend import MujocoBackend, SimulationError
from hexcpg.sim.model import build_model, parse_terrain, robot_xml

ROBOT = load_robot()
AX12A = servo_model("AX-12A")  # the thesis robot's servo (Table 2.1), the catalogue's entry
SCENES = ["flat", "slope:10", "slope:20:45", "rough:0.02"]


@pytest.mark.parametrize("spec", SCENES)
def test_every_scene_compiles_and_stands_a_second_without_warnings(spec):
    terrain = parse_terrain(spec)
    be = MujocoBackend(build_model(ROBOT, terrain, seed=1), ROBOT, 0.01)
    be.reset(terrain)
    for _ in range(100):
        be.step()  # raises SimulationError on any MuJoCo warning
    d = be.data
    assert all(d.warning[i].number == 0 for i in range(len(d.warning)))
    assert be.truth().contact.sum() >= 5  # standing on its feet


def test_model_is_the_description():
    m = build_model(ROBOT, parse_terrain("flat"))
    assert m.nu == 24 and m.njnt == 25  # 24 hinges + the free base
    assert np.allclose(m.actuator_forcerange, [[-1.5, 1.5]] * 24)
    np.testing.assert_allclose(m.dof_damping[6:], AX12A.stall_torque_nm / AX12A.no_load_speed_rad_s)
    feet_mass = 6 * 0.005
    assert sum(m.body_mass) == pytest.approx(ROBOT.total_mass_kg + feet_mass, rel=1e-9)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(2)
    q = ROBOT.standing_q + rng.normal(0, 0.3, (6, 4))
    d.qpos[7:] = q.ravel()
    d.qpos[:3] = 0
    mujoco.mj_forward(m, d)
    sites = np.array([d.site(f"{leg}_foot").xpos for leg in LEG_NAMES])
    np.testing.assert_allclose(sites, foot_positions(ROBOT, q), atol=1e-12)  # same DH chain
    assert m.key("home").id == 0 and "<worldbody>" in robot_xml(ROBOT)


def test_servo_tops_out_at_the_no_load_speed_and_the_stall_torque():
    m = build_model(ROBOT, parse_terrain("flat"))
    m.opt.gravity[:] = 0  # no load: a floating robot in zero gravity
    be = MujocoBackend(m, ROBOT, 0.01)
    be.reset(parse_terrain("flat"))
    be.data.qpos[2] = 1.0
    q = np.tile(ROBOT.standing_q, (6, 1))
    q[0, 0] = ROBOT.upper[0]  # a 60 deg step on L1's joint 1
    be.command(q)
    speeds, forces = [], []
    for _ in range(40):
        be.step()
        speeds.append(abs(be.data.qvel[6]))
        forces.append(np.abs(be.data.actuator_force).max())
    # the motor line: stall torque at zero speed, zero torque at 59 rpm (6.18 rad/s); the
    # light, unloaded leg gets within 15 % of the no-load speed and never past it
    assert 0.85 * AX12A.no_load_speed_rad_s < max(speeds) <= AX12A.no_load_speed_rad_s * 1.01
    assert max(forces) <= AX12A.stall_torque_nm + 1e-9


@pytest.mark.parametrize("name", SHIPPED_ROBOTS)
def test_commands_are_checked_and_quantised(name):
    robot = shipped_robot(name)
    terrain = parse_terrain("flat")
    be = MujocoBackend(build_model(robot, terrain), robot, 0.01)
    be.reset(terrain)
    before = be.data.ctrl.copy()
    q = np.tile(robot.standing_q, (6, 1))
    for bad in (np.nan, robot.upper[1] + 0.1):
        qb = q.copy()
        qb[2, 1] = bad
        with pytest.raises(ParameterError, match="nothing was sent"):
            be.command(qb)
        np.testing.assert_array_equal(be.data.ctrl, before)
    # under half an XL430 tick (0.088 deg) and an AX-12A's (0.29 deg), more than a tenth of either
    be.command(q + 0.0004)
    tick = np.tile([servo_model(m).rad_per_tick for m in robot.servo_models], 6)
    ticks = (be.data.ctrl - robot.servo_zero.ravel()) / tick
    np.testing.assert_allclose(ticks, np.round(ticks), atol=1e-9)  # whole ticks of each joint's own servo


def test_an_unstable_simulation_stops_with_a_report():
    terrain = parse_terrain("flat")
    be = MujocoBackend(build_model(ROBOT, terrain), ROBOT, 0.01)
    be.reset(terrain)
    be.data.qvel[0] = np.nan
    with pytest.raises(SimulationError, match="unstable at t = .*no metrics"):
        be.step()


def test_bad_terrain_specs_and_models():
    for spec, words in [
        ("slope:90", "< 90"),
        ("slope:60", "<= 45"),
        ("rough:-0.01", "HEIGHT_M"),
        ("hills", "flat, slope"),
        ("slope:ten", "flat, slope"),
    ]:
        with pytest.raises(ParameterError, match=words):
            parse_terrain(spec)
    from dataclasses import replace

    bad = replace(ROBOT, mount_xyz=ROBOT.mount_xyz * np.nan)
    with pytest.raises(ConfigError, match="cannot build a model"):
        build_model(bad, parse_terrain("flat"))
