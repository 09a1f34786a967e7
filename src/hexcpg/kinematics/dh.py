"""Standard Denavit-Hartenberg kinematics of one 4-joint leg (thesis Table 2.4, eq. 2.5).

Frames (thesis Fig. 2.19): frame 0 sits at the leg's mount with z_0 along joint 1's
shaft; each DH row maps frame j-1 to frame j as Rz(theta) Tz(d) Tx(a) Rx(alpha)::

    frame 0 --[theta1, d=0,  a1, alpha=-pi/2]--> frame 1
    frame 1 --[theta2, d=0,  a2, alpha=+pi/2]--> frame 2
    frame 2 --[theta3, d=d3, a3, alpha=-pi/2]--> frame 3
    frame 3 --[theta4, d=0,  a4, alpha=0    ]--> frame 4 = foot

Lengths in metres, angles in radians. This module is the thesis's table as printed;
the robot description of issue 3 will build on it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

# Thesis Table 5.3, converted from mm to m.
THESIS_A1_M, THESIS_A2_M, THESIS_A3_M, THESIS_A4_M, THESIS_D3_M = 0.067, 0.0605, 0.0225, 0.1127, 0.062
# Thesis Table 2.4: alpha of each row.
THESIS_ALPHA_RAD = (-np.pi / 2, np.pi / 2, -np.pi / 2, 0.0)


def dh_transform(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """(4, 4) homogeneous transform Rz(theta) Tz(d) Tx(a) Rx(alpha)."""
    c, s, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array([[c, -s * ca, s * sa, a * c], [s, c * ca, -c * sa, a * s], [0.0, sa, ca, d], [0.0, 0.0, 0.0, 1.0]])


def thesis_dh_rows() -> tuple[tuple[float, float, float], ...]:
    """(d, a, alpha) per joint of Table 2.4 with Table 5.3's lengths."""
    d = (0.0, 0.0, THESIS_D3_M, 0.0)
    a = (THESIS_A1_M, THESIS_A2_M, THESIS_A3_M, THESIS_A4_M)
    return tuple(zip(d, a, THESIS_ALPHA_RAD))


def leg_frames(q: np.ndarray, rows: Sequence[tuple[float, float, float]] | None = None) -> list[np.ndarray]:
    """Transforms of frames 0..n in frame 0 (n + 1 (4, 4) arrays) at joint angles ``q`` (n,)."""
    rows = rows or thesis_dh_rows()
    frames = [np.eye(4)]
    for qi, (d, a, alpha) in zip(q, rows):
        frames.append(frames[-1] @ dh_transform(qi, d, a, alpha))
    return frames


def chain_origins(q: np.ndarray, rows: Sequence[tuple[float, float, float]]) -> np.ndarray:
    """(L, n + 1, 3) m: the origins of frames 0..n in frame 0 of L legs at once, joint angles
    ``q`` (L, n) (:func:`leg_frames`' chain, vectorised over the legs: one of the dashboard's
    frames draws every leg's joints, which leg by leg cost ~0.5 ms)."""
    q = np.asarray(q, dtype=float)
    n_legs, n = q.shape
    d, a, alpha = (np.array(col, dtype=float) for col in zip(*rows[:n]))
    c, s, ca, sa = np.cos(q), np.sin(q), np.cos(alpha), np.sin(alpha)
    step = np.empty((n_legs, n, 3, 3))  # Rz(theta) Rx(alpha) of each joint
    step[..., 0, 0], step[..., 0, 1], step[..., 0, 2] = c, -s * ca, s * sa
    step[..., 1, 0], step[..., 1, 1], step[..., 1, 2] = s, c * ca, -c * sa
    step[..., 2, 0], step[..., 2, 1], step[..., 2, 2] = 0.0, sa, ca
    shift = np.empty((n_legs, n, 3, 1))  # Tz(d) Tx(a), in the frame before the joint
    shift[..., 0, 0], shift[..., 1, 0], shift[..., 2, 0] = a * c, a * s, d
    out = np.zeros((n_legs, n + 1, 3))
    rot = step[:, 0]
    out[:, 1] = shift[:, 0, :, 0]
    for j in range(1, n):
        out[:, j + 1] = out[:, j] + (rot @ shift[:, j])[..., 0]
        rot = rot @ step[:, j]
    return out


def foot_position_leg(q: np.ndarray, rows: Sequence[tuple[float, float, float]] | None = None) -> np.ndarray:
    """(3,) m, the foot in frame 0 (eq. 2.6: the last column of eq. 2.5)."""
    return leg_frames(q, rows)[-1][:3, 3]


def leg_jacobian_leg(q: np.ndarray, rows: Sequence[tuple[float, float, float]] | None = None) -> np.ndarray:
    """(3, n) analytic position Jacobian d p / d q in frame 0 (eq. 4.6), n joints (3 or 4).

    Column j is z_{j} x (p - o_{j}) for revolute joint j + 1, whose axis is frame j's z.
    """
    frames = leg_frames(q, rows)
    p = frames[-1][:3, 3]
    return np.stack([np.cross(f[:3, 2], p - f[:3, 3]) for f in frames[:-1]], axis=1)


def thesis_eq_2_7_to_2_9(q: np.ndarray) -> np.ndarray:
    """(3,) m, the thesis's printed expansion of the foot position (eqs. 2.7-2.9), verbatim."""
    c1, s1, c2, s2, c3, s3, c4, s4 = (f(x) for x in q for f in (np.cos, np.sin))
    a1, a2, a3, a4, d3 = THESIS_A1_M, THESIS_A2_M, THESIS_A3_M, THESIS_A4_M, THESIS_D3_M
    x = (
        a1 * c1
        - a4 * c4 * (s1 * s3 - c1 * c2 * c3)
        + a2 * c1 * c2
        + d3 * c1 * s2
        - a3 * s1 * s3
        + a3 * c1 * c2 * c3
        - a4 * c1 * s2 * s4
    )
    y = (
        a1 * s1
        + a4 * c4 * (c1 * s3 - s1 * c2 * c3)
        + a2 * s1 * c2
        + a3 * c1 * s3
        - d3 * s1 * s2
        + a3 * s1 * c2 * c3
        - a4 * s1 * s2 * s4
    )
    z = d3 * c2 - a2 * s2 - a3 * c3 * s2 - a4 * c2 * s4 - a4 * s2 * c3 * c4
    return np.array([x, y, z])
