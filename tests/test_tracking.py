"""Tracking laws (eqs. 4.15-4.19 and the options): what each step guarantees."""

import numpy as np
import pytest

from hexcpg.errors import ParameterError, UnknownNameError
from hexcpg.kinematics.body import foot_jacobians, foot_positions, standing_q
from hexcpg.locomotion.tracking import LAWS, TrackingParams, joint_velocity, limited_step, task_scale
from hexcpg.locomotion.walker import make_walker, run_ticks
from hexcpg.robot import load_robot

ROBOT = load_robot()


def _near_stand(rng):
    return standing_q(ROBOT) + rng.normal(0, 0.2, size=(6, 4))


def test_pinv_law_realises_feedforward_plus_feedback_exactly(rng):
    q = _near_stand(rng)
    jac = foot_jacobians(ROBOT, q)
    e, pd = rng.normal(0, 1e-3, (6, 3)), rng.normal(0, 0.05, (6, 3))
    p = TrackingParams(law="pinv", dt=0.01)
    prim, sec = joint_velocity(p, jac, e, pd, q)
    # J qdot = pdot_d + K e, and the null-space part moves no foot (eq. 4.17's last term).
    np.testing.assert_allclose(np.einsum("lij,lj->li", jac, prim), pd + e @ p.k, atol=1e-10)
    np.testing.assert_allclose(np.einsum("lij,lj->li", jac, sec), 0.0, atol=1e-12)


def test_thesis_law_decreases_the_lyapunov_function_for_a_fixed_target(rng):
    # Eq. 4.18: with p_d constant, V = e^T K e / 2 decreases under qdot = J^T K e + N qdot0.
    # (Joint 3 starts at 0, so the null-space motion, which is foot-neutral only to first
    # order per Euler step, stays small.)
    q = _near_stand(rng)
    q[:, 2] = 0.0
    p = TrackingParams(law="thesis", dt=1e-4)
    target = foot_positions(ROBOT, q) + rng.normal(0, 2e-3, (6, 3))
    v0 = v_prev = None
    for _ in range(50):
        jac = foot_jacobians(ROBOT, q)
        e = target - foot_positions(ROBOT, q)
        v = np.einsum("li,ij,lj->l", e, p.k, e) / 2
        if v_prev is not None:
            # (below ~1e-14 m^2/s^2 scale V is round-off: |e| ~ 1e-9 m)
            assert np.all((v < v_prev) | (v < 1e-14))
        v0 = v if v0 is None else v0
        v_prev = v
        prim, sec = joint_velocity(p, jac, e, np.zeros((6, 3)), q)
        q = q + p.dt * (prim + sec)
    assert np.all((v_prev < 0.5 * v0) | (v_prev < 1e-14))


def test_null_space_term_drives_joint_3_to_zero_without_moving_the_foot():
    q = standing_q(ROBOT).copy()
    q[:, 2] = 0.2
    p = TrackingParams(law="pinv", dt=1e-3)
    target = foot_positions(ROBOT, q)
    # 0.2 s: joint 3's 0.2 rad at the 6.18 rad/s velocity limit takes 33 ms, then the null gain's
    # 1000/s brings it below 1e-3 rad by ~36 ticks and the foot back within 1e-6 m by ~40 (measured)
    for _ in range(200):
        jac = foot_jacobians(ROBOT, q)
        prim, sec = joint_velocity(p, jac, target - foot_positions(ROBOT, q), np.zeros((6, 3)), q)
        q, _ = limited_step(q, prim, sec, p.dt, ROBOT.lower, ROBOT.upper, ROBOT.velocity_limit, np.ones(6, bool))
    assert np.max(np.abs(q[:, 2])) < 1e-3
    assert np.max(np.abs(foot_positions(ROBOT, q) - target)) < 1e-6


def test_task_scale_keeps_limits_and_the_primary_direction(rng):
    vmax = ROBOT.velocity_limit
    for _ in range(200):
        prim, sec = rng.normal(0, 10, (6, 4)), rng.normal(0, 2, (6, 4))
        out = task_scale(prim, sec, vmax)
        assert np.all(np.abs(out) <= vmax + 1e-12)
        over = np.max(np.abs(sec) / vmax, axis=1, keepdims=True)
        s_prim = out - sec / np.maximum(over, 1.0)
        # what is left of the primary part is a non-negative multiple of it
        ratio = np.sum(s_prim * prim, axis=1) / np.sum(prim * prim, axis=1)
        np.testing.assert_allclose(s_prim, ratio[:, None] * prim, atol=1e-9)
        assert np.all((ratio >= -1e-12) & (ratio <= 1 + 1e-12))


def test_limits_are_respected_and_counted_and_nan_targets_hold_the_leg():
    q = np.tile(ROBOT.upper - 1e-3, (6, 1))
    prim = np.full((6, 4), 50.0)
    prim[0] = np.nan
    valid = np.ones(6, bool)
    valid[1] = False
    q_new, lim = limited_step(q, prim, np.zeros((6, 4)), 0.01, ROBOT.lower, ROBOT.upper, ROBOT.velocity_limit, valid)
    assert np.all(np.isfinite(q_new)) and np.all(q_new <= ROBOT.upper)
    np.testing.assert_array_equal(q_new[:2], q[:2])  # NaN velocity / invalid target: held
    assert list(lim.invalid_target) == [True, True, False, False, False, False]
    assert np.all(lim.velocity[2:]) and np.all(lim.position[2:])


@pytest.mark.parametrize("law", LAWS)
def test_an_unreachable_target_is_flagged_and_never_gives_nan(law):
    walker, state = make_walker("tripod", law=law)
    far = state.target.copy()
    far[0] = walker.robot.mount_xyz[0] + [0.0, 1.0, 0.0]  # 1 m away: beyond the 0.3 m leg
    from dataclasses import replace

    far_walker = replace(walker, feet0=walker.feet0 + (far - state.target))
    _, log = run_ticks(far_walker, replace(state, target=far), 100)
    assert np.all(np.isfinite(log.q)) and np.all(log.q <= ROBOT.upper) and np.all(log.q >= ROBOT.lower)
    assert log.unreachable[:, 0].all() and not log.unreachable[:, 1:].any()


def test_params_reject_bad_values():
    with pytest.raises(UnknownNameError, match="tracking law"):
        TrackingParams(law="jacobian")
    with pytest.raises(ParameterError, match="dt"):
        TrackingParams(dt=0.0)
    with pytest.raises(ParameterError, match="symmetric positive definite"):
        TrackingParams(gain=[[1, 2, 0], [0, 1, 0], [0, 0, 1]])
    with pytest.raises(ParameterError, match="stable Euler step"):
        TrackingParams(law="pinv", dt=0.01, gain=300.0)
    assert TrackingParams(law="thesis", dt=1e-4).k[2, 2] == pytest.approx(1e6)


@pytest.mark.parametrize("law", LAWS)
def test_a_nan_target_holds_that_leg_and_the_walk_never_emits_nan(law):
    from dataclasses import replace

    walker, state = make_walker("tripod", law=law)
    feet0 = walker.feet0.copy()
    feet0[2, 1] = np.nan
    _, log = run_ticks(replace(walker, feet0=feet0), state, 100)
    assert np.all(np.isfinite(log.q)) and np.all(np.isfinite(log.qdot))
    assert log.invalid[1:, 2].all() and not log.invalid[:, [0, 1, 3, 4, 5]].any()
    np.testing.assert_array_equal(log.q[:, 2], np.broadcast_to(log.q[0, 2], log.q[:, 2].shape))
