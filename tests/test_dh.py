"""DH kinematics of Table 2.4: the Jacobian against finite differences, and the thesis's
printed claims (eqs. 2.7-2.9, Table 5.4) against the matrix product."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from hexcpg.kinematics.dh import (
    chain_origins,
    foot_position_leg,
    leg_frames,
    leg_jacobian_leg,
    thesis_dh_rows,
    thesis_eq_2_7_to_2_9,
)

angles = st.lists(st.floats(-np.pi, np.pi, allow_nan=False), min_size=4, max_size=4).map(np.array)


@settings(max_examples=60, deadline=None)
@given(angles)
def test_jacobian_matches_central_differences(q):
    # Central differences with h = 1e-6 rad are accurate to ~1e-12 m/rad for these
    # 0.1 m links; 1e-8 leaves room for round-off.
    h = 1e-6
    fd = np.stack([(foot_position_leg(q + h * e) - foot_position_leg(q - h * e)) / (2 * h) for e in np.eye(4)], axis=1)
    np.testing.assert_allclose(leg_jacobian_leg(q), fd, atol=1e-8)


@settings(max_examples=60, deadline=None)
@given(angles)
def test_printed_x_and_z_expansions_equal_the_matrix_product(q):
    p, printed = foot_position_leg(q), thesis_eq_2_7_to_2_9(q)
    np.testing.assert_allclose(printed[[0, 2]], p[[0, 2]], atol=1e-12)


def test_printed_y_expansion_is_wrong_somewhere():
    q = np.array([0.3, -0.5, 0.8, 0.2])
    assert abs(thesis_eq_2_7_to_2_9(q)[1] - foot_position_leg(q)[1]) > 0.01


def test_table_5_4_initial_foot_position_is_not_the_dh_product():
    # Table 5.4: theta = [0, -pi/2, 0, 0] -> p_e0 = [0.129, 0, -0.188]. The product of
    # Table 2.4's matrices gives [0.005, 0, +0.1957] m: the foot above joint 1.
    p = foot_position_leg(np.array([0.0, -np.pi / 2, 0.0, 0.0]))
    np.testing.assert_allclose(p, [0.005, 0.0, 0.1957], atol=1e-4)
    assert np.linalg.norm(p - [0.129, 0.0, -0.188]) > 0.3


def test_table_5_4_with_theta2_sign_corrected_matches_x_and_is_7_7_mm_off_in_z():
    # theta2 = +pi/2 puts the foot at [a1 + d3, 0, -(a2 + a3 + a4)] = [0.129, 0, -0.1957]:
    # x exactly as printed, z 7.7 mm lower than the printed -0.188 (thesis-notes K3).
    p = foot_position_leg(np.array([0.0, np.pi / 2, 0.0, 0.0]))
    np.testing.assert_allclose(p, [0.129, 0.0, -0.1957], atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.integers(3, 4), st.integers(0, 2**32 - 1))
def test_every_legs_frame_origins_at_once_are_each_legs_matrix_product(n, seed):
    # the dashboard draws every joint of six legs a frame (chain_origins); each leg's own chain of
    # 4x4 products (leg_frames) is the reference, to round-off on 0.1 m links
    q = np.random.default_rng(seed).uniform(-np.pi, np.pi, (6, n))
    rows = thesis_dh_rows()[:n]
    got = chain_origins(q, rows)
    assert got.shape == (6, n + 1, 3)
    for leg in range(6):
        ref = np.array([f[:3, 3] for f in leg_frames(q[leg], rows)])
        np.testing.assert_allclose(got[leg], ref, atol=1e-14)
