"""Kinematics of the whole robot: every foot in the body frame (thesis Ch. 2.5).

A foot's body-frame position is its leg's DH product (eq. 2.5) carried through the
leg's mount transform (eq. 2.16). The inverse of a mount transform is
``[R^T, -R^T p]``; eq. 2.17's plain transpose is only right for the rotation block.
"""

from __future__ import annotations

import numpy as np

from ..legs import N_LEGS
from ..robot import Robot
from .dh import foot_position_leg, leg_jacobian_leg


def dh_rows(robot: Robot) -> tuple[tuple[float, float, float], ...]:
    """(d, a, alpha) per joint, the form :mod:`hexcpg.kinematics.dh` takes."""
    return tuple((r.d_m, r.a_m, r.alpha_rad) for r in robot.dh)


def leg_to_body(robot: Robot, p_leg: np.ndarray) -> np.ndarray:
    """(6, 3) m, one point per leg given in its frame 0 (6, 3) or (3,), in the body frame (eq. 2.16)."""
    p = np.broadcast_to(np.asarray(p_leg, dtype=float), (N_LEGS, 3))
    return np.einsum("lij,lj->li", robot.mount_rot, p) + robot.mount_xyz


def foot_positions(robot: Robot, q: np.ndarray) -> np.ndarray:
    """(6, 3) m, every foot in the body frame at joint angles ``q`` (6, 4)."""
    rows = dh_rows(robot)
    return leg_to_body(robot, np.array([foot_position_leg(q[i], rows) for i in range(N_LEGS)]))


def foot_jacobians(robot: Robot, q: np.ndarray) -> np.ndarray:
    """(6, 3, 4), d p_foot^b / d q of every leg (eq. 4.6 in the body frame)."""
    rows = dh_rows(robot)
    j_leg = np.array([leg_jacobian_leg(q[i], rows) for i in range(N_LEGS)])
    return robot.mount_rot @ j_leg


def body_to_leg(robot: Robot, leg: int, p_body: np.ndarray) -> np.ndarray:
    """(3,) m, a body-frame point in leg ``leg``'s frame 0 (eq. 2.17, properly inverted)."""
    return robot.mount_rot[leg].T @ (np.asarray(p_body, dtype=float) - robot.mount_xyz[leg])


def standing_q(robot: Robot) -> np.ndarray:
    """(6, 4) rad, every leg at the robot's stand pose."""
    return np.tile(robot.standing_q, (N_LEGS, 1))


def standing_feet(robot: Robot) -> np.ndarray:
    """(6, 3) m, the feet at the stand pose, in the body frame."""
    return foot_positions(robot, standing_q(robot))


def max_reach_m(robot: Robot) -> float:
    """An upper bound on a foot's distance from its frame-0 origin (all links stretched)."""
    return float(sum(abs(r.a_m) + abs(r.d_m) for r in robot.dh))
