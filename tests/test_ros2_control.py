"""Issue 27 item 4: the URDF's <ros2_control> block and the joint trajectory controller's settings."""

import xml.etree.ElementTree as ET

import numpy as np
import pytest
import yaml
import yourdfpy
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from hexcpg.cli import main
from hexcpg.io.kinematic import KinematicBackend
from hexcpg.io.loop import run
from hexcpg.io.ros2_bag import TelemetryMCAP
from hexcpg.locomotion.config import WalkConfig
from hexcpg.locomotion.controller import Controller
from hexcpg.servos import servo_model
from hexcpg.shipped_robots import SHIPPED_ROBOTS, resolve_robot


@pytest.mark.parametrize("name", sorted(SHIPPED_ROBOTS))
def test_ros2_control_block_one_joint_per_servo(name, tmp_path):
    robot = resolve_robot(name)
    urdf, settings = tmp_path / "r.urdf", tmp_path / "r.yaml"
    assert main(["export", "--robot", name, "--urdf", str(urdf), "--ros2-control-yaml", str(settings)]) == 0
    parsed = yourdfpy.URDF.load(str(urdf), load_meshes=False)  # the block does not spoil the URDF
    revolute = {j.name: j for j in parsed.robot.joints if j.type == "revolute"}
    (rc,) = ET.parse(urdf).getroot().findall("ros2_control")
    joints = rc.findall("joint")
    assert [j.get("name") for j in joints] == list(revolute)  # one per servo, in the URDF's order
    ids = []
    for j in joints:
        (cmd,) = j.findall("command_interface")
        assert cmd.get("name") == "position"
        assert [s.get("name") for s in j.findall("state_interface")] == ["position", "effort"]
        p = {e.get("name"): e.text for e in cmd.findall("param")}
        limit = revolute[j.get("name")].limit
        assert (float(p["min"]), float(p["max"])) == (limit.lower, limit.upper)
        params = {e.get("name"): e.text for e in j.findall("param")}
        leg, k = "L1 L2 L3 R3 R2 R1".split().index(j.get("name")[:2]), int(j.get("name")[-1]) - 1
        model = servo_model(robot.servo_models[k])
        assert params["model"] == model.name
        # the catalogue's range about the servo's zero holds the commanded range
        half = model.position_range_rad / 2
        zero = robot.servo_zero[leg, k]
        assert zero - half - 1e-9 <= float(p["min"]) < float(p["max"]) <= zero + half + 1e-9
        assert limit.effort == model.stall_torque_nm
        ids.append(int(params["id"]))
    assert sorted(ids) == sorted(robot.servo_id.ravel().tolist())
    cfg = yaml.safe_load(settings.read_text())
    jtc = cfg["joint_trajectory_controller"]["ros__parameters"]
    assert jtc["joints"] == list(revolute) and jtc["command_interfaces"] == ["position"]
    assert cfg["controller_manager"]["ros__parameters"]["update_rate"] == 100


def test_the_controllers_joints_are_the_bags(tmp_path):
    """A 3-joint robot's bag names the same 18 joints as its controller settings."""
    robot = resolve_robot("phantomx-ax12a")
    cfg = WalkConfig(duration_s=0.1)
    c = Controller(cfg, robot)
    bag = tmp_path / "w.mcap"
    run(KinematicBackend(robot, c.dt), c, cfg.duration_s, [TelemetryMCAP(bag, robot)])
    with bag.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        names = next(m for _, ch, _, m in reader.iter_decoded_messages(topics=["/joint_commands"])).name
    settings = tmp_path / "c.yaml"
    argv = ["export", "--robot", "phantomx-ax12a", "--urdf", str(tmp_path / "u.urdf")]
    assert main([*argv, "--ros2-control-yaml", str(settings)]) == 0
    joints = yaml.safe_load(settings.read_text())["joint_trajectory_controller"]["ros__parameters"]["joints"]
    assert list(names) == joints and len(joints) == 18
    assert np.all([n.split("_j")[1] in "123" for n in joints])


def test_ros2_control_yaml_bad_input(tmp_path, capsys):
    for argv, why in (
        (["export", "--ros2-control-yaml", str(tmp_path / "c.yaml"), "--mjcf", str(tmp_path / "m")], "with --urdf"),
        (["export", "--urdf", str(tmp_path / "u.urdf"), "--ros2-control-yaml", str(tmp_path / "c.txt")], ".yaml"),
        (["export", "--urdf", str(tmp_path / "u.urdf"), "--rate", "5"], "10..1000 Hz"),
    ):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and why in err, err
    assert not (tmp_path / "u.urdf").exists()  # refused before anything was written
