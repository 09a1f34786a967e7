"""Leg odometry: where the body went, from the measured joints of the legs on the ground.

A stance foot stays where it is on the ground, so between two ticks the body moves by what its
stance feet moved in the body frame, the other way. Each tick the feet come from the measured
joints (:func:`~hexcpg.kinematics.body.foot_positions`, eq. 2.16); over the legs in stance at
both ticks, the body's planar step and turn are the rigid motion that best carries the feet of
the second tick onto those of the first (least squares, 2-D Kabsch). Summed, they are the body's
path in the floor's plane, from the log alone: no ground truth, no IMU.

Which legs are on the ground is the caller's (``hexcpg compare``: the planned stance, as late as
the joints lag their commands). What it leaves out: a foot that slips (on the twin the speed is
within 3 % of the truth: ``tests/test_odometry.py``), the body's roll and pitch (the floor's
plane is the body's), and height.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..legs import N_LEGS
from ..robot import Robot
from .body import foot_positions

MIN_STANCE_FEET = 2  # a planar step and turn need two feet on the ground at both ticks


@dataclass(frozen=True)
class Odometry:
    """The body's path from its legs: ``xy`` (T, 2) m and ``yaw`` (T,) rad from the first tick's
    body frame; ``steps`` the ticks with at least :data:`MIN_STANCE_FEET` stance feet (the others
    carry the last pose)."""

    xy: np.ndarray
    yaw: np.ndarray
    steps: int


def leg_odometry(robot: Robot, q: np.ndarray, stance: np.ndarray) -> Odometry:
    """The path of the body whose measured joints are ``q`` (T, 6, n) rad and whose legs are on
    the ground where ``stance`` (T, 6) is true; a leg with a non-finite joint counts as in the air."""
    q = np.asarray(q, dtype=float)
    n = robot.n_joints
    if q.ndim != 3 or q.shape[1:] != (N_LEGS, n) or np.shape(stance) != q.shape[:2]:
        raise ValueError(f"q (T, {N_LEGS}, {n}) and stance (T, {N_LEGS}); got {q.shape} and {np.shape(stance)}")
    t_n = len(q)
    finite = np.isfinite(q).all(axis=2)
    feet = np.full((t_n, N_LEGS, 2), np.nan)
    for k in range(t_n):
        feet[k] = foot_positions(robot, np.where(finite[k][:, None], q[k], 0.0))[:, :2]
    down = np.asarray(stance, dtype=bool) & finite
    xy, yaw, steps = np.zeros((t_n, 2)), np.zeros(t_n), 0
    for k in range(t_n - 1):
        legs = down[k] & down[k + 1]
        xy[k + 1], yaw[k + 1] = xy[k], yaw[k]
        if legs.sum() < MIN_STANCE_FEET:
            continue
        p, r = feet[k, legs], feet[k + 1, legs]
        pc, rc = p - p.mean(axis=0), r - r.mean(axis=0)
        # the turn that best carries r onto p: atan2(sum of cross products, sum of dot products)
        turn = math.atan2(float(np.sum(rc[:, 0] * pc[:, 1] - rc[:, 1] * pc[:, 0])), float(np.sum(rc * pc)))
        yaw[k + 1] = yaw[k] + turn
        # the feet stay put in the floor's frame: body_k + R_k p = body_k+1 + R_k+1 r
        xy[k + 1] = xy[k] + np.mean(p @ _rot(yaw[k]).T - r @ _rot(yaw[k + 1]).T, axis=0)
        steps += 1
    return Odometry(xy, yaw, steps)


def _rot(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def speed_along(t: np.ndarray, odo: Odometry, heading_rad: float, start: int = 0) -> float:
    """m/s along ``heading_rad`` (in the first tick's body frame, as the walk's heading is) from
    tick ``start`` to the last, as the simulation measures its speed from the truth."""
    span = float(t[-1] - t[start])
    if span <= 0:
        return math.nan
    d = odo.xy[-1] - odo.xy[start]
    return float(d @ np.array([math.cos(heading_rad), math.sin(heading_rad)])) / span


__all__ = ["MIN_STANCE_FEET", "Odometry", "leg_odometry", "speed_along"]
