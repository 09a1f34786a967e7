"""What the dashboard draws, one message per frame: pure functions of one tick's values.

A frame is a JSON-able dict (SI units, radians, body frame; legs L1 L2 L3 R3 R2 R1)::

    t          s, the tick's time            gait       the gait in force
    y          (6,) CPG outputs              stance     (6,) 1 = the mapping's stance
    contact    (6,) 1 = the foot is down (MuJoCo's contacts, else the touch detector)
    rpy        (3,) rad or null              margin     m, static stability margin
    heading, yaw_rate                        load       (6, n) N m or null (n joints per leg)
    legs       (6, n + 1, 3) m: each leg's mount and the origins of its frames 1..n (the foot last)
    q          (6, n) rad: the joint angles (the URDF's ``{leg}_j{k}``, DH theta), commanded
    support    (n, 2) m: the support polygon of the feet down, counter-clockwise

The browser's 3D view turns the joints of the export's URDF (``GET /robot.urdf``) by ``q``;
``legs`` (hexcpg's own DH kinematics, computed here) put its feet and the floor.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..kinematics.body import dh_rows
from ..kinematics.dh import chain_origins
from ..robot import Robot
from ..stability import support_polygon


def leg_points_body(robot: Robot, q: np.ndarray) -> np.ndarray:
    """(6, n + 1, 3) m: each leg's frame-0 origin (its mount) and frames 1..n origins, body frame."""
    origins = chain_origins(np.asarray(q, dtype=float)[:, : robot.n_joints], dh_rows(robot))  # frame 0 of each leg
    return np.einsum("lij,lkj->lki", robot.mount_rot, origins) + robot.mount_xyz[:, None, :]


def _num(v: float, digits: int = 5) -> float | None:
    v = float(v)
    return round(v, digits) if math.isfinite(v) else None


def _arr(a: np.ndarray | None, digits: int = 5) -> Any:
    """Nested lists of ``a`` rounded to ``digits``, a non-finite value as None (JSON's null)."""
    if a is None:
        return None
    x = np.round(np.asarray(a, dtype=float), digits)
    finite = np.isfinite(x)
    if finite.all():
        return x.tolist()
    out = x.astype(object)
    out[~finite] = None
    return out.tolist()


def make_frame(
    robot: Robot,
    t_s: float,
    gait: str,
    y: np.ndarray,
    swing: np.ndarray,
    q: np.ndarray,
    contact: np.ndarray,
    rpy: np.ndarray | None,
    margin_m: float,
    heading_rad: float,
    yaw_rate_rad_s: float,
    load: np.ndarray | None,
) -> dict[str, Any]:
    """One dashboard frame (see the module's docstring) from one tick's values."""
    pts = leg_points_body(robot, np.asarray(q, dtype=float))
    down = np.asarray(contact, dtype=bool)
    hull = support_polygon(pts[:, -1, :2], down) if down.any() else np.zeros((0, 2))
    return {
        "type": "tick",
        "t": round(float(t_s), 6),
        "gait": gait,
        "y": _arr(y),
        "stance": [0 if s else 1 for s in np.asarray(swing, dtype=bool)],
        "contact": [1 if c else 0 for c in down],
        "rpy": _arr(rpy),
        "margin": _num(margin_m),
        "heading": _num(heading_rad),
        "yaw_rate": _num(yaw_rate_rad_s),
        "load": _arr(load, 4),
        "legs": _arr(pts, 4),
        "q": _arr(np.asarray(q, dtype=float)[:, : robot.n_joints]),
        "support": _arr(hull, 4),
    }
