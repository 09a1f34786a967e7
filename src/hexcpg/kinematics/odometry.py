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
from .body import dh_rows
from .dh import chain_origins

MIN_STANCE_FEET = 2  # a planar step and turn need two feet on the ground at both ticks
CHUNK_TICKS = 20_000  # ticks whose feet are computed at once (about 60 MB of chain_origins' arrays)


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
    the ground where ``stance`` (T, 6) is true; a leg with a non-finite joint counts as in the air.
    Vectorised over the ticks (the feet by :func:`~hexcpg.kinematics.dh.chain_origins`)."""
    q = np.asarray(q, dtype=float)
    n = robot.n_joints
    if q.ndim != 3 or q.shape[1:] != (N_LEGS, n) or np.shape(stance) != q.shape[:2]:
        raise ValueError(f"q (T, {N_LEGS}, {n}) and stance (T, {N_LEGS}); got {q.shape} and {np.shape(stance)}")
    t_n = len(q)
    finite = np.isfinite(q).all(axis=2)
    down = np.asarray(stance, dtype=bool) & finite
    if t_n < 2:
        return Odometry(np.zeros((t_n, 2)), np.zeros(t_n), 0)
    legs, rows = np.where(finite[..., None], q, 0.0), dh_rows(robot)
    feet = np.empty((t_n, N_LEGS, 2))
    for a in range(0, t_n, CHUNK_TICKS):  # in chunks: chain_origins' arrays for an hour's log would take a GB
        in_leg = chain_origins(legs[a : a + CHUNK_TICKS].reshape(-1, n), rows)[:, -1].reshape(-1, N_LEGS, 3)
        feet[a : a + CHUNK_TICKS] = (np.einsum("lij,tlj->tli", robot.mount_rot, in_leg) + robot.mount_xyz)[..., :2]
    w = (down[:-1] & down[1:]).astype(float)  # (T-1, 6): the legs on the ground at both ticks
    count = w.sum(axis=1)
    step = count >= MIN_STANCE_FEET
    safe = np.where(step, count, 1.0)[:, None]
    p, r = feet[:-1], feet[1:]
    cp, cr = (w[..., None] * p).sum(axis=1) / safe, (w[..., None] * r).sum(axis=1) / safe
    pc, rc = p - cp[:, None], r - cr[:, None]
    # the turn that best carries r onto p: atan2(sum of cross products, sum of dot products)
    cross = (w * (rc[..., 0] * pc[..., 1] - rc[..., 1] * pc[..., 0])).sum(axis=1)
    dot = (w * (rc * pc).sum(axis=2)).sum(axis=1)
    turn = np.where(step, np.arctan2(cross, dot), 0.0)
    yaw = np.concatenate([[0.0], np.cumsum(turn)])
    # the feet stay put in the floor's frame: body_k + R_k p = body_k+1 + R_k+1 r, averaged
    move = _rotate(yaw[:-1], cp) - _rotate(yaw[1:], cr)
    xy = np.concatenate([np.zeros((1, 2)), np.cumsum(np.where(step[:, None], move, 0.0), axis=0)])
    return Odometry(xy, yaw, int(step.sum()))


def _rotate(angle: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(K, 2): each row of ``v`` turned by its ``angle``."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]], axis=1)


def speed_along(t: np.ndarray, odo: Odometry, heading_rad: float, start: int = 0) -> float:
    """m/s along ``heading_rad`` (in the first tick's body frame, as the walk's heading is) from
    tick ``start`` to the last, as the simulation measures its speed from the truth."""
    span = float(t[-1] - t[start])
    if span <= 0:
        return math.nan
    d = odo.xy[-1] - odo.xy[start]
    return float(d @ np.array([math.cos(heading_rad), math.sin(heading_rad)])) / span


__all__ = ["MIN_STANCE_FEET", "Odometry", "leg_odometry", "speed_along"]
