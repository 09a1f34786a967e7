"""Whole-robot kinematics: body-frame feet and Jacobians, against finite differences and
against the compiled tick's own forward kinematics."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexcpg.kinematics.body import body_to_leg, dh_rows, foot_jacobians, foot_positions, max_reach_m
from hexcpg.kinematics.dh import foot_position_leg
from hexcpg.locomotion.tick_kernel import _inv3, _min_eig_sym3, fk_jac
from hexcpg.robot import load_robot

ROBOT = load_robot()
configs = st.lists(st.floats(-np.pi, np.pi, allow_nan=False), min_size=24, max_size=24).map(
    lambda v: np.array(v).reshape(6, 4)
)


@settings(max_examples=40, deadline=None)
@given(configs)
def test_body_jacobian_matches_central_differences(q):
    # h = 1e-6 rad: truncation ~h^2 * 0.3 m ~ 1e-13, round-off ~1e-16 / h ~ 1e-10.
    h = 1e-6
    jac = foot_jacobians(ROBOT, q)
    for j in range(4):
        dq = np.zeros((6, 4))
        dq[:, j] = h
        fd = (foot_positions(ROBOT, q + dq) - foot_positions(ROBOT, q - dq)) / (2 * h)
        np.testing.assert_allclose(jac[:, :, j], fd, atol=1e-8)


@settings(max_examples=40, deadline=None)
@given(configs)
def test_compiled_fk_and_jacobian_equal_the_dh_product(q):
    dh = np.array(dh_rows(ROBOT))
    p, jac, frames = np.empty(3), np.empty((3, 4)), np.empty((5, 4, 4))
    ref_p, ref_j = foot_positions(ROBOT, q), foot_jacobians(ROBOT, q)
    for i in range(6):
        fk_jac(dh, q[i], ROBOT.mount_rot[i], ROBOT.mount_xyz[i], p, jac, frames)
        np.testing.assert_allclose(p, ref_p[i], atol=1e-12)
        np.testing.assert_allclose(jac, ref_j[i], atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(configs)
def test_body_to_leg_inverts_the_mount_and_every_foot_is_within_reach(q):
    feet = foot_positions(ROBOT, q)
    reach = max_reach_m(ROBOT)
    for i in range(6):
        np.testing.assert_allclose(body_to_leg(ROBOT, i, feet[i]), foot_position_leg(q[i], dh_rows(ROBOT)), atol=1e-12)
        assert np.linalg.norm(feet[i] - ROBOT.mount_xyz[i]) <= reach + 1e-12


def test_compiled_3x3_helpers(rng):
    for _ in range(50):
        a = rng.normal(size=(3, 4))
        s = a @ a.T
        inv = np.empty((3, 3))
        _inv3(s, inv)
        np.testing.assert_allclose(inv @ s, np.eye(3), atol=1e-9)
        assert _min_eig_sym3(s) == pytest.approx(np.linalg.eigvalsh(s)[0], rel=1e-9, abs=1e-12)
    assert _min_eig_sym3(np.diag([3.0, 1.0, 2.0])) == 1.0
