"""Any hexapod: 3-joint descriptions, square-Jacobian tracking, and files refused on load."""

import json
import tomllib
from importlib import resources

import numpy as np
import pytest

from hexcpg.cli import main
from hexcpg.errors import ConfigError
from hexcpg.kinematics.body import foot_jacobians, foot_positions, standing_q
from hexcpg.locomotion.tracking import TrackingParams, joint_velocity, limited_step
from hexcpg.robot import parse_robot
from hexcpg.shipped_robots import shipped_robot

THREE_JOINT = ("phantomx-ax12a", "xl430-hexapod")


def _data(file="phantomx_ax12a.toml"):
    return tomllib.loads((resources.files("hexcpg.data") / file).read_text())


@pytest.mark.parametrize("name", THREE_JOINT)
def test_three_joint_jacobian_matches_finite_differences(name, rng):
    robot = shipped_robot(name)
    assert robot.n_joints == 3
    h = 1e-6  # central differences: error ~ h^2 |p'''| ~ 1e-13 m/rad, well under the tolerance
    for _ in range(20):
        q = rng.uniform(robot.lower, robot.upper, size=(6, 3))
        jac = foot_jacobians(robot, q)
        assert jac.shape == (6, 3, 3)
        for k in range(3):
            dq = np.zeros_like(q)
            dq[:, k] = h
            fd = (foot_positions(robot, q + dq) - foot_positions(robot, q - dq)) / (2 * h)
            np.testing.assert_allclose(jac[:, :, k], fd, atol=1e-8)


def _track(robot, law, target, q0, ticks=200, dt=0.01, gain=None):
    params = TrackingParams(law=law, dt=dt, gain=gain)
    q = q0.copy()
    seconds = []
    for _ in range(ticks):
        e = target - foot_positions(robot, q)
        primary, secondary = joint_velocity(params, foot_jacobians(robot, q), e, np.zeros((6, 3)), q)
        seconds.append(np.abs(secondary).max())
        q, _ = limited_step(q, primary, secondary, dt, robot.lower, robot.upper, robot.velocity_limit, np.ones(6, bool))
    return q, max(seconds)


@pytest.mark.parametrize("law", ["thesis", "pinv", "dls"])
def test_square_jacobian_tracking_converges_without_a_null_space_term(law):
    robot = shipped_robot("phantomx-ax12a")
    q0 = standing_q(robot)
    target = foot_positions(robot, q0) + np.array([0.02, -0.015, 0.02])  # 3 cm away, inside reach
    gain, ticks = None, 200  # pinv/dls: K dt = 0.5 halves the error every tick
    if law == "thesis":
        # The thesis law's default K is the thesis robot's (K dt sigma^2 < 2 there); this leg's
        # sigma_max 0.194 m/rad needs K <= 2 / (dt sigma_max^2). K dt sigma_max^2 = 0.8 leaves its
        # slowest mode (sigma_min 0.045) shrinking by 4 % a tick: 600 ticks, a factor 1e-11.
        sigma = np.linalg.svd(foot_jacobians(robot, q0)[0], compute_uv=False)
        gain, ticks = 0.8 / (0.01 * sigma[0] ** 2), 600
    q, secondary = _track(robot, law, target, q0, ticks=ticks, gain=gain)
    assert secondary == 0.0  # no null space: the thesis's term is absent, not merely small
    assert np.abs(foot_positions(robot, q) - target).max() < 1e-6


def test_four_joint_legs_keep_the_thesis_null_space_term():
    robot = shipped_robot("thesis-hexapod")
    q0 = standing_q(robot).copy()
    q0[:, 2] = 0.3  # joint 3 away from 0: eq. 4.14 must pull it back
    _, secondary = _track(robot, "pinv", foot_positions(robot, q0), q0, ticks=5)
    assert secondary > 1.0  # rad/s


@pytest.mark.parametrize(
    ("edit", "key", "message"),
    [
        (lambda d: d.update(boddy=d.pop("body")), "boddy", "did you mean 'body'"),
        (lambda d: d["leg"].update(link_mass=[0.1] * 3), "leg.link_mass", "did you mean 'link_mass_kg'"),
        (lambda d: d["leg"].update(standing_q_deg=[0.0, -89.0, -10.0]), "leg.standing_q_deg", "below the hips"),
        (lambda d: d["leg"].update(upper_deg=[75.0, 100.0, 250.0]), "servos.zero_deg", "AX-12A range 0-300"),
        (lambda d: d["servos"]["id"][1].__setitem__(0, 1), "servos.id", "distinct"),
        (lambda d: d["servos"].update(protocol=2.0), "servos.protocol", "AX-12A speaks Protocol 1"),
        (lambda d: d["leg"].update(standing_q_deg=[0.0, -15.0, 160.0]), "leg.standing_q_deg", "inside [lower, upper]"),
        (lambda d: d["poses"].update(park_deg=[0.0, -60.0, 170.0]), "poses.park_deg", "inside [lower, upper]"),
        (lambda d: d["leg"]["dh"].pop(), "leg.dh", "3 or 4"),
    ],
)
def test_a_robot_file_that_cannot_work_is_refused_naming_the_key(edit, key, message):
    data = _data()
    parse_robot(data, "px.toml")  # unedited: fine
    edit(data)
    with pytest.raises(ConfigError) as info:
        parse_robot(data, "px.toml")
    assert info.value.path == "px.toml" and info.value.key == key and message in str(info.value)


def test_named_poses_load_in_radians():
    robot = shipped_robot("thesis-hexapod")
    np.testing.assert_allclose(robot.poses["table_5_4"], [0.0, np.pi / 2, 0.0, 0.0])
    np.testing.assert_array_equal(robot.poses["stand"], robot.standing_q)
    assert set(shipped_robot("phantomx-ax12a").poses) == {"stand", "park"}


def test_commands_that_need_four_joint_legs_refuse_a_three_joint_robot_before_moving(tmp_path, capsys):
    # Section 5.3's experiment retracts the thesis leg's joint 3 (a 4-joint leg's null space)
    rc = main(["track", "--robot", "xl430-hexapod", "--plot", str(tmp_path / "t.png")])
    err = capsys.readouterr().err
    assert rc == 2 and "needs 4-joint legs" in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "t.png").exists()


def test_cli_walk_takes_a_three_joint_robot_and_its_log_reads_back(tmp_path, capsys):
    from hexcpg.io.telemetry import load_log

    log = tmp_path / "px.csv"
    rc = main(["walk", "--robot", "phantomx-ax12a", "--duration", "6", "--log", str(log), "--json"])
    res = capsys.readouterr()
    assert rc == 0, res.err
    out = json.loads(res.out)
    assert out["saturated_ticks"] == 0 and out["tracking_error_max_m"] < 1e-3
    rows = log.read_text().splitlines()
    assert len({len(r.split(",")) for r in rows}) == 1  # every row has the header's columns
    tel = load_log(log)
    assert np.isfinite(tel.q_cmd[:, :, :3]).all() and np.isnan(tel.q_cmd[:, :, 3]).all()  # no joint 4


# Not the thesis law: its default K is tuned for the thesis leg (K dt sigma_max^2 ~ 1.6 there)
# and exceeds Euler's limit of 2 on this leg, so the two computations' rounding grows ~20 % a
# tick once it saturates (measured); scaling its default gain with the leg is not done yet.
@pytest.mark.parametrize("law", ["pinv", "dls"])
def test_compiled_tick_equals_the_numpy_reference_on_a_three_joint_robot(law):
    from hexcpg.locomotion.walker import make_walker

    walker, s1 = make_walker("tripod", "default", law, robot=shipped_robot("phantomx-ax12a"))
    s2 = s1
    for _ in range(250):  # 1.25 default tripod cycles: every leg swings and stands
        s1, a = walker.tick(s1)
        s2, b = walker.tick_reference(s2)
        for f in ("y", "q", "qdot", "foot", "target", "error"):
            np.testing.assert_allclose(getattr(a, f), getattr(b, f), atol=1e-9, err_msg=f)
        for f in ("swing", "saturated", "unreachable", "invalid"):
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    assert a.q.shape == (6, 3)


@pytest.mark.parametrize("name", THREE_JOINT)
@pytest.mark.parametrize("gait", ["tripod", "quadruped", "wave"])
def test_every_three_joint_robot_walks_kinematically(name, gait):
    """The issue's kinematic goal: duty within +-0.03, statically stable, |e| < 1 mm, no saturation."""
    from hexcpg.experiments.kinematic_walk import kinematic_walk

    res = kinematic_walk(gait, cycles=3, robot=shipped_robot(name))
    assert all(abs(d - res.designed_duty_factor) <= 0.03 for d in res.duty_factor.values()), res.duty_factor
    assert res.stability.statically_stable
    assert res.tracking_error_max_m < 1e-3
    assert res.saturated_ticks == 0 and res.unreachable_ticks == 0 and res.invalid_ticks == 0
    assert res.body_speed_mps > 0.03  # it goes forward (default stroke: 7/5/4 cm/s, tripod/quadruped/wave)


def test_link_inertias_that_no_body_has_are_refused():
    data = _data()
    data["leg"]["link_inertia_kg_m2"] = [[2e-5, 5e-5, 4e-5], [1e-5, 1e-5, 5e-5], [1e-5, 9e-5, 8.5e-5]]
    with pytest.raises(ConfigError, match="joint 2: principal moments") as info:
        parse_robot(data, "px.toml")
    assert info.value.key == "leg.link_inertia_kg_m2"
    data["leg"]["link_inertia_kg_m2"][1] = [1.5e-5, 6e-5, 6.5e-5]
    np.testing.assert_array_equal(parse_robot(data, "px.toml").link_inertia_kg_m2[1], [1.5e-5, 6e-5, 6.5e-5])
