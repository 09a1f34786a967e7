"""URDF and MJCF export: both load, compile, and put every foot where hexcpg's kinematics does."""

import dataclasses
import json
import subprocess
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from hexcpg.cli import main
from hexcpg.export.geometry import FOOT_MASS_KG, joint_names
from hexcpg.export.mjcf import export_mjcf, robot_spec
from hexcpg.export.urdf import export_urdf
from hexcpg.kinematics.body import foot_positions
from hexcpg.legs import LEG_NAMES
from hexcpg.robot import load_robot
from hexcpg.servos import servo_model
from hexcpg.shipped_robots import shipped_robot

yourdfpy = pytest.importorskip("yourdfpy")

N_CONFIGS = 200  # the number of random joint configurations
# Both files are written with 17 significant digits; a foot ~0.3 m out then carries
# rounding of ~1e-16 m per transform, far below the 1e-9 m.
FOOT_TOL_M = 1e-9


def _odd_robot():
    """The thesis robot with mounts that six digits cannot write: 1/3-mm offsets, 37 deg yaws."""
    r = load_robot()
    yaw = np.radians(37.0) * np.array([1, 1, 1, -1, -1, -1])
    rot = np.array([[[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]] for a in yaw])
    return dataclasses.replace(r, mount_xyz=r.mount_xyz + 1e-3 / 3, mount_rot=rot @ r.mount_rot)


@pytest.fixture(scope="module", params=["thesis", "odd", "phantomx-ax12a", "xl430-hexapod"])
def robot(request):
    if request.param == "odd":
        return _odd_robot()
    return load_robot() if request.param == "thesis" else shipped_robot(request.param)


def _random_q(robot, rng, n):
    return rng.uniform(robot.lower, robot.upper, size=(n, len(LEG_NAMES), len(robot.dh)))


def test_urdf_feet_match_forward_kinematics_and_mujoco_compiles_it(robot, rng, tmp_path):
    path = export_urdf(robot, tmp_path / "hexapod.urdf")
    urdf = yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False)
    assert urdf.base_link == "body"
    names = joint_names(robot)
    assert urdf.actuated_joint_names == names
    worst = 0.0
    for q in _random_q(robot, rng, N_CONFIGS):
        urdf.update_cfg(dict(zip(names, q.ravel())))
        got = np.array([urdf.get_transform(f"{leg}_foot", "body")[:3, 3] for leg in LEG_NAMES])
        worst = max(worst, float(np.abs(got - foot_positions(robot, q)).max()))
    assert worst < FOOT_TOL_M
    for j, name in enumerate(names):
        limit = urdf.joint_map[name].limit
        k = j % len(robot.dh)
        servo = servo_model(robot.servo_models[k])
        assert (limit.lower, limit.upper) == (robot.lower[k], robot.upper[k])
        assert limit.effort == servo.stall_torque_nm
        assert limit.velocity == pytest.approx(servo.no_load_speed_rad_s, 1e-15)
    model = mujoco.MjModel.from_xml_path(str(path))
    hinges = [model.joint(i).name for i in range(model.njnt) if model.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE]
    assert hinges == names
    # every leg link's mass made it through MuJoCo's URDF reader (which fuses the root
    # link, a URDF without a floating joint, into its world body)
    expected = len(LEG_NAMES) * (robot.link_mass_kg.sum() + FOOT_MASS_KG)
    assert model.body_mass[1:].sum() == pytest.approx(expected, rel=1e-9)


def _sites(model, data, robot, q):
    data.qpos[:7] = [0, 0, 0, 1, 0, 0, 0]
    data.qpos[7:] = q.ravel()
    mujoco.mj_kinematics(model, data)
    return np.array([data.site(f"{leg}_foot").xpos for leg in LEG_NAMES])


def test_mjcf_scene_opens_and_its_foot_sites_match_forward_kinematics(robot, rng, tmp_path):
    robot_xml, scene_xml = export_mjcf(robot, tmp_path / "mjcf")
    first = ET.parse(robot_xml).getroot().find("worldbody")[0]
    assert (first.tag, first.get("name")) == ("body", "body")
    assert ET.parse(scene_xml).getroot()[0].attrib == {"file": "robot.xml"}
    model = mujoco.MjModel.from_xml_path(str(scene_xml))
    names = joint_names(robot)
    assert [model.joint(i).name for i in range(1, model.njnt)] == names
    assert [model.actuator(i).name for i in range(model.nu)] == names
    data = mujoco.MjData(model)
    worst = max(
        float(np.abs(_sites(model, data, robot, q) - foot_positions(robot, q)).max())
        for q in _random_q(robot, rng, N_CONFIGS)
    )
    assert worst < FOOT_TOL_M


def test_mujoco_s_own_six_digit_writer_would_miss_the_tolerance(rng):
    """The check has teeth: MjSpec.to_xml's 6-digit numbers miss 1e-9 m on the odd robot."""
    robot = _odd_robot()
    model = mujoco.MjModel.from_xml_string(robot_spec(robot).to_xml())
    data = mujoco.MjData(model)
    worst = max(
        float(np.abs(_sites(model, data, robot, q) - foot_positions(robot, q)).max()) for q in _random_q(robot, rng, 20)
    )
    assert worst > 10 * FOOT_TOL_M


def test_exported_scene_stands_for_a_second_without_warnings(robot, tmp_path):
    _, scene_xml = export_mjcf(robot, tmp_path)
    model = mujoco.MjModel.from_xml_path(str(scene_xml))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    z0 = data.qpos[2]
    for _ in range(int(round(1.0 / model.opt.timestep))):
        mujoco.mj_step(model, data)
    assert all(data.warning[i].number == 0 for i in range(len(data.warning)))
    # the servos hold the stand: the body sinks by less than 1 cm (the feet settle into contact)
    assert z0 - 0.01 < data.qpos[2] < z0 + 0.001
    assert np.abs(data.qpos[7:] - model.key("home").qpos[7:]).max() < 0.1


def _cli(capsys, *args):
    """``hexcpg export ARGS`` in this process (the same code as ``python -m hexcpg.cli``, without
    a process's imports and coverage start-up): its exit code, stdout and stderr."""
    capsys.readouterr()
    rc = main(["export", *args])
    out, err = capsys.readouterr()
    return subprocess.CompletedProcess(["hexcpg", "export", *args], rc, out, err)


def test_cli_export_writes_both_and_refuses_bad_outputs(tmp_path, capsys):
    res = _cli(capsys, "--urdf", str(tmp_path / "h.urdf"), "--mjcf", str(tmp_path / "m"), "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert (tmp_path / "h.urdf").is_file() and (tmp_path / "m" / "scene.xml").is_file()
    assert out["mjcf_scene"].endswith("scene.xml")
    for bad, what in [
        ((), "--urdf"),
        (("--urdf", str(tmp_path / "h.urdf" / "under-a-file.urdf")), "--urdf"),
        (("--urdf", str(tmp_path / "h.xml")), ".urdf"),
        (("--mjcf", str(tmp_path / "h.urdf")), "--mjcf"),
    ]:
        res = _cli(capsys, *bad)
        assert res.returncode == 2 and what in res.stderr and len(res.stderr.strip().splitlines()) == 1
        assert "Traceback" not in res.stderr
    # the one output policy (hexcpg.outputs): missing parent folders are created, like mkdir -p
    res = _cli(capsys, "--urdf", str(tmp_path / "missing" / "h.urdf"), "--mjcf", str(tmp_path / "new" / "m"))
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "missing" / "h.urdf").is_file() and (tmp_path / "new" / "m" / "robot.xml").is_file()
    assert sorted(p.name for p in (tmp_path / "missing").iterdir()) == ["h.urdf"]  # no temporary file left


def test_cli_export_into_a_non_empty_folder_says_it_replaces_files(tmp_path, capsys):
    first = _cli(capsys, "--mjcf", str(tmp_path / "m"))
    assert first.returncode == 0 and first.stderr == "", first.stderr  # a new folder: nothing to say
    again = _cli(capsys, "--mjcf", str(tmp_path / "m"))
    assert again.returncode == 0, again.stderr
    n = len(list((tmp_path / "m").iterdir()))
    assert f"{tmp_path / 'm'} is not empty ({n} entries): files of the same names there are replaced" in again.stderr


def test_a_description_s_link_inertias_reach_both_exports(tmp_path):
    base = shipped_robot("phantomx-ax12a")
    moments = np.array([[2e-5, 5e-5, 4e-5], [1.5e-5, 6e-5, 6.5e-5], [1e-5, 9e-5, 8.5e-5]])
    robot = dataclasses.replace(base, link_inertia_kg_m2=moments)
    urdf = yourdfpy.URDF.load(str(export_urdf(robot, tmp_path / "i.urdf")), load_meshes=False)
    np.testing.assert_allclose(urdf.link_map["L2_link3"].inertial.inertia, np.diag(moments[2]), rtol=1e-12)
    model = mujoco.MjModel.from_xml_path(str(export_mjcf(robot, tmp_path / "m")[1]))
    got = np.sort(model.body_inertia[model.body("R1_link2").id])
    np.testing.assert_allclose(got, np.sort(moments[1]), rtol=1e-5)  # MJCF numbers carry 6 digits
    # without them, the rod model's (different) moments are used: the check can tell
    rod = mujoco.MjModel.from_xml_path(str(export_mjcf(base, tmp_path / "r")[1]))
    assert not np.allclose(np.sort(rod.body_inertia[rod.body("R1_link2").id]), np.sort(moments[1]), rtol=1e-2)
