"""hexcpg robots --template / --check (issue 25): a description to fill in, and what a walk
will meet with it, measured."""

import json

import numpy as np
import pytest

from hexcpg.cli import main
from hexcpg.kinematics.body import standing_feet
from hexcpg.robot import load_robot
from hexcpg.robot_check import stand_margins, template_text


@pytest.mark.parametrize("kind, joints", [("3-joint", 3), ("4-joint", 4)])
def test_template_is_a_valid_commented_description(kind, joints, tmp_path, capsys):
    out = tmp_path / "mine.toml"
    assert main(["robots", "--template", kind, "--out", str(out)]) == 0
    text = out.read_text()
    assert text.startswith("# A hexcpg robot description to fill in") and text.count("#") > 20
    assert load_robot(out).n_joints == joints
    capsys.readouterr()
    assert main(["robots", "--check", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    robot = load_robot(out)
    foot = standing_feet(robot)[0] - robot.mount_xyz[0]
    assert d["reach_m"] == pytest.approx(np.hypot(foot[0], foot[1]), abs=1e-12)
    assert 0 < d["reach_m"] < d["max_reach_m"] and d["default_step_length_m"] > 0 and d["default_lift_m"] > 0


def test_stand_margin_is_the_distance_to_the_front_and_rear_feet():
    """On six feet, a robot symmetric about its y axis: the margin is the front feet's x (the
    rear feet's -x), measured without the stability module."""
    robot = load_robot(None)  # the thesis robot: mounts at x = +-0.12 m, feet straight out
    feet = standing_feet(robot)
    six, tripod = stand_margins(robot)
    assert six == pytest.approx(min(feet[[0, 5], 0].min(), -feet[[2, 3], 0].max()), abs=1e-9)
    assert 0 < tripod < six  # three feet support less than six


def test_a_planted_unstable_stand_is_named(tmp_path, capsys):
    """Mounts 20 mm apart along the body and every coxa turned 60 deg (left feet back, right feet
    forward): the COG leaves either tripod's triangle, and the check says so."""
    bad = tmp_path / "squeezed.toml"
    stand = "standing_q_deg = [0.0, 60.0, 0.0, 45.0]"
    text = template_text("4-joint")
    assert stand in text
    bad.write_text(text.replace("L_m = 0.24", "L_m = 0.02").replace(stand, stand.replace("[0.0,", "[60.0,")))
    assert stand_margins(load_robot(bad))[1] < 0
    assert main(["robots", "--check", str(bad)]) == 0
    assert "NOT statically stable on a tripod" in capsys.readouterr().out


def test_check_refuses_a_broken_description_in_one_line(tmp_path, capsys):
    out = tmp_path / "mine.toml"
    assert main(["robots", "--template", "3-joint", "--out", str(out)]) == 0
    out.write_text(out.read_text().replace("lower_deg = [-75.0, -100.0, -10.0]", "lower_deg = [-75.0, -100.0]"))
    capsys.readouterr()
    assert main(["robots", "--check", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "lower_deg" in err[0]
    assert main(["robots", "--template", "5-joint"]) == 2
