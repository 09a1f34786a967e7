"""Six legs walking (kinematics only): duty factors, continuity, stability, speed, turning."""

import numpy as np
import pytest

from hexcpg.cpg.gaits import GAIT_NAMES, gait_spec
from hexcpg.errors import NotOscillatingError, ParameterError
from hexcpg.experiments.kinematic_walk import body_twist, kinematic_walk
from hexcpg.locomotion.mapping import MappingParams, calibrate, mapping_preset, strokes


@pytest.fixture(scope="module")
def default_walks():
    return {g: kinematic_walk(g, "default", cycles=5) for g in GAIT_NAMES}


@pytest.mark.parametrize("gait", GAIT_NAMES)
def test_contact_schedule_has_the_designed_duty_factor(default_walks, gait):
    # Issue 3's goal: within +-0.03 of 5/6, 2/3, 1/2.
    res = default_walks[gait]
    assert res.designed_duty_factor == pytest.approx(gait_spec(gait).duty_factor)
    for leg, duty in res.duty_factor.items():
        assert abs(duty - res.designed_duty_factor) <= 0.03, leg


@pytest.mark.parametrize("gait", GAIT_NAMES)
def test_swings_start_and_end_on_the_ground_without_jumps(default_walks, gait):
    log = default_walks[gait].log
    lift = log.target[:, :, 2] - log.target[0, :, 2]
    change = np.diff(log.swing.astype(int), axis=0) != 0
    # one 10 ms tick next to a phase change: the foot is within 3 mm of the ground
    # (lift-off and touchdown speeds are < 0.3 m/s)
    assert np.max(np.abs(lift[1:][change])) < 3e-3 and np.max(np.abs(lift[:-1][change])) < 3e-3
    # on the ground the foot starts where the swing ended and settles to the ground plane
    # before it lifts again (no jump at touchdown)
    assert np.max(np.abs(lift[~log.swing])) < 3e-3
    onset = np.diff(log.swing.astype(int), axis=0) == 1
    assert np.max(np.abs(lift[:-1][onset])) < 1e-4  # (a stance can end a few ms early)
    # no jumps: targets move at most ~ what the servos can follow (0.5 m/s) per tick
    step = np.linalg.norm(np.diff(log.target, axis=0), axis=-1)
    assert step.max() < 0.5 * 0.01


@pytest.mark.parametrize("gait", GAIT_NAMES)
def test_default_gaits_are_statically_stable_and_tracked(default_walks, gait):
    res = default_walks[gait]
    assert res.stability.statically_stable and res.stability.margin_min_m > 0.01
    assert res.tracking_error_max_m < 1e-3 and res.saturated_ticks == 0 and res.unreachable_ticks == 0
    # no-slip body speed = r / (duty T) (the stance feet cover the stroke in the stance time)
    expected = MappingParams().step_length_m / (res.designed_duty_factor * res.period_s)
    assert res.body_speed_mps == pytest.approx(expected, rel=0.03)
    assert abs(res.yaw_rate_rad_s) < 1e-3


def test_heading_and_yaw_rate_steer_the_body():
    side = kinematic_walk("tripod", heading_rad=np.pi / 2, cycles=3)
    v, _ = body_twist(side.log.foot, ~side.log.swing, 0.01)
    heading = np.arctan2(*np.nanmean(v, axis=0)[::-1])
    assert heading == pytest.approx(np.pi / 2, abs=0.02)
    turn = kinematic_walk("tripod", yaw_rate_rad_s=0.2, cycles=3)
    assert turn.yaw_rate_rad_s == pytest.approx(0.2, rel=0.03)


def test_thesis_rule_y_positive_gives_every_gait_about_half_duty():
    # "swing while y > 0" contradicts the duty factors 5/6 and 2/3 the same section gives.
    wave = kinematic_walk("wave", "thesis", cycles=4)
    assert all(abs(d - 0.5) < 0.06 for d in wave.duty_factor.values())
    assert not wave.stability.statically_stable  # three legs in the air at times
    with pytest.raises(NotOscillatingError, match="runs away"):
        kinematic_walk("tripod", "thesis")


def test_calibrate_puts_the_threshold_at_the_duty_quantile():
    t = np.linspace(0, 1, 400, endpoint=False)
    y = np.tile(np.sin(2 * np.pi * t)[:, None], (1, 6))
    cal = calibrate(y, 2.0, 5 / 6, mapping_preset("default"))
    assert np.mean(y[:, 0] > cal.threshold[0]) == pytest.approx(1 / 6, abs=0.01)
    assert cal.swing_s[0] == pytest.approx(2.0 / 6, rel=0.02)
    zero = calibrate(y, 2.0, 5 / 6, mapping_preset("thesis"))
    assert np.all(zero.threshold == 0) and zero.swing_s[0] == pytest.approx(2.0 / 6)  # eq. 4.2's T/6


def test_strokes_and_bad_mapping_values():
    feet0 = np.array([[0.1, 0.2, -0.15]] * 6)
    s = strokes(MappingParams(yaw_rate_rad_s=0.5), feet0, np.full(6, 1.0))
    np.testing.assert_allclose(s[0], [0.07 - 0.5 * 0.2, 0.5 * 0.1, 0.0])
    with pytest.raises(ParameterError, match="step_length_m"):
        MappingParams(step_length_m=-0.01)
    with pytest.raises(ParameterError, match="heading_rad"):
        MappingParams(heading_rad=float("nan"))
    with pytest.raises(ParameterError, match="cycles"):
        kinematic_walk("tripod", cycles=1)


def test_the_cli_walk_refuses_attitude_control_and_a_walk_shorter_than_two_cycles():
    from hexcpg.errors import ParameterError
    from hexcpg.experiments.kinematic_walk import check_measurable, check_no_imu
    from hexcpg.locomotion.config import WalkConfig
    from hexcpg.locomotion.controller import Controller
    from hexcpg.robot import load_robot

    check_no_imu(WalkConfig())
    with pytest.raises(ParameterError, match="--attitude-control"):
        check_no_imu(WalkConfig(attitude_control=True))
    controller = Controller(WalkConfig(), load_robot())
    two = 2 * controller.walker.calibration.period_s
    check_measurable(WalkConfig(duration_s=two), controller)
    with pytest.raises(ParameterError, match="--duration.*two CPG cycles"):
        check_measurable(WalkConfig(duration_s=two - 0.01), controller)
