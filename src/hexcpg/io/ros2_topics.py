"""One tick as ROS 2 messages (CDR bytes), for the MCAP bag and the live Foxglove stream alike.

Topics and frames (``docs/ros2.md``)::

    /joint_states      sensor_msgs/JointState   measured positions (rad) and loads (N m), NaN where
                                                a joint was not read; empty without a measurement
    /joint_commands    sensor_msgs/JointState   the commanded positions (rad)
    /imu               sensor_msgs/Imu          the IMU's attitude (only with an IMU)
    /tf                tf2_msgs/TFMessage       odom -> base_link -> body -> {leg}_link1 .. -> {leg}_foot
    /robot_description std_msgs/String          the URDF of hexcpg export --urdf (latched)
    /hexcpg/cpg        hexcpg_msgs/CpgState     gait, six outputs, swing and touch flags, heading
    /hexcpg/stability  hexcpg_msgs/Stability    margin, attitude, support polygon (base_link)
    /hexcpg/events     hexcpg_msgs/Event        gait changes, commands, the stop, faults

Joint names are the URDF's, ``{leg}_j{k}``; stamps are the run's own clock (the tick's
``t_s``, from 0, as ROS's simulated time). ``body`` is the URDF's root link, at
``base_link`` (identity).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..export.geometry import BODY_NAME, joint_names, leg_links
from ..kinematics.body import standing_feet
from ..legs import LEG_NAMES, N_LEGS
from ..robot import Robot
from .cdr import CdrWriter, Template
from .ros2_msgs import BASE_FRAME, ODOM_FRAME

# (3,) m position and (4,) quaternion (w, x, y, z: MuJoCo's order) of base_link in odom
BasePose = Callable[[], tuple[np.ndarray, np.ndarray]]


def stamp_ns(t_s: float) -> int:
    """The stamp of a tick at ``t_s`` (s), in ns."""
    return int(round(t_s * 1e9))


def _header(w: CdrWriter, frame: str) -> None:
    w.slot_stamp()
    w.string(frame)


def _quat_of_matrix(r: np.ndarray) -> np.ndarray:
    """(4,) x, y, z, w of a (3, 3) rotation (Shepperd's method)."""
    m = r
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    return np.array(q)


def quat_of_rpy(rpy: np.ndarray) -> np.ndarray:
    """(4,) x, y, z, w of ``R = Rz(yaw) Ry(pitch) Rx(roll)`` (docs/conventions.md)."""
    cr, sr = math.cos(rpy[0] / 2), math.sin(rpy[0] / 2)
    cp, sp = math.cos(rpy[1] / 2), math.sin(rpy[1] / 2)
    cy, sy = math.cos(rpy[2] / 2), math.sin(rpy[2] / 2)
    return np.array(
        [
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy,
        ]
    )


@dataclass(frozen=True)
class TfFrames:
    """The TF tree's fixed parts: (parent, child) of every transform of ``/tf`` in order, and
    the (n, 7) translation + quaternion (x, y, z, w) of each joint's zero and each fixed frame."""

    pairs: tuple[tuple[str, str], ...]
    joint_zero: np.ndarray  # (6 n_joints, 7): each revolute joint's origin, before its turn about z
    fixed: np.ndarray  # (7, 7) base_link -> body, then each leg's last link -> foot

    @classmethod
    def of(cls, robot: Robot) -> TfFrames:
        def pose(t: np.ndarray) -> np.ndarray:
            return np.concatenate([t[:3, 3], _quat_of_matrix(t[:3, :3])])

        pairs = [(ODOM_FRAME, BASE_FRAME), (BASE_FRAME, BODY_NAME)]
        zero, fixed = [], [pose(np.eye(4))]
        for leg in range(N_LEGS):
            chain = leg_links(robot, leg)
            pairs += [(link.parent, link.name) for link in chain]
            zero += [pose(link.origin) for link in chain]
        for leg in range(N_LEGS):
            last = leg_links(robot, leg)[-1]
            pairs.append((last.name, f"{LEG_NAMES[leg]}_foot"))
            fixed.append(pose(last.next_frame))
        return cls(tuple(pairs), np.array(zero), np.array(fixed))

    def values(self, base_pos: np.ndarray, base_quat_xyzw: np.ndarray, q: np.ndarray) -> np.ndarray:
        """(n, 7) every transform of ``/tf`` for joint angles ``q`` (6 n_joints,) rad: each
        link's origin turned about its own z (``origin * Rz(q)``, quaternion product)."""
        z = self.joint_zero
        c, s = np.cos(0.5 * q), np.sin(0.5 * q)
        ax, ay, az, aw = z[:, 3], z[:, 4], z[:, 5], z[:, 6]
        joints = np.empty_like(z)
        joints[:, :3] = z[:, :3]
        joints[:, 3] = ax * c + ay * s
        joints[:, 4] = ay * c - ax * s
        joints[:, 5] = az * c + aw * s
        joints[:, 6] = aw * c - az * s
        base = np.concatenate([base_pos, base_quat_xyzw])[None]
        return np.concatenate([base, self.fixed[:1], joints, self.fixed[1:]])


def hull_xy(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """The convex hull of a few (x, y) points, counter-clockwise from the lowest x (then y),
    collinear points dropped (Andrew's monotone chain, in plain Python: six feet cost less so
    than in numpy; the support polygon of :func:`hexcpg.stability.support_polygon`, whose
    tolerance for collinear feet this leaves out)."""
    pts = sorted(set(points))
    if len(pts) <= 2:
        return pts

    def half(seq: list[tuple[float, float]]) -> list[tuple[float, float]]:
        out: list[tuple[float, float]] = []
        for p in seq:
            while (
                len(out) >= 2
                and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1]) - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0]))
                <= 0
            ):
                out.pop()
            out.append(p)
        return out[:-1]

    return half(pts) + half(pts[::-1])


_IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])


def _joint_state(names: list[str], position: bool, effort: bool) -> Template:
    w = CdrWriter()
    _header(w, BASE_FRAME)
    w.strings(names)
    for there in (position, False, effort):  # position, velocity, effort
        if there:
            w.slot_f64(len(names), sequence=True)
        else:
            w.u32(0)
    return w.template()


def _tf(pairs: tuple[tuple[str, str], ...]) -> Template:
    w = CdrWriter()
    w.u32(len(pairs))
    for parent, child in pairs:
        _header(w, parent)
        w.string(child)
        w.slot_f64(7)
    return w.template()


def _imu() -> Template:
    w = CdrWriter()
    _header(w, BASE_FRAME)
    w.slot_f64(4)  # orientation x, y, z, w
    w.f64s(np.zeros(9), fixed=True)  # its covariance: unknown (REP 145: all zeros)
    for _ in range(2):  # angular velocity, linear acceleration: not measured (covariance[0] = -1)
        w.f64s(np.zeros(3), fixed=True)
        w.f64s(np.r_[-1.0, np.zeros(8)], fixed=True)
    return w.template()


def _cpg(gait: str) -> Template:
    w = CdrWriter()
    _header(w, BASE_FRAME)
    w.string(gait)
    w.slot_f64(N_LEGS)
    w.slot_u8(2 * N_LEGS)  # swing, then touch
    w.slot_f64(2)  # heading, yaw rate
    return w.template()


def _stability(n_points: int) -> Template:
    w = CdrWriter()
    _header(w, BASE_FRAME)
    w.slot_f64(4)  # margin, roll, pitch, yaw
    w.u32(n_points)
    w.slot_f32(3 * n_points)
    return w.template()


def encode_string(text: str) -> bytes:
    """``std_msgs/String``."""
    w = CdrWriter()
    w.string(text)
    return bytes(w.buf)


def encode_event(t_s: float, kind: str, detail: str) -> bytes:
    """``hexcpg_msgs/Event``: ``kind`` (gait, command, stop, fault) and what it was."""
    w = CdrWriter()
    w.stamp(stamp_ns(t_s))
    w.string(BASE_FRAME)
    w.string(kind)
    w.string(detail)
    return bytes(w.buf)


class TickEncoder:
    """A tick's messages for ``robot``: :meth:`encode` gives (topic, CDR bytes) pairs, in the
    order of :data:`hexcpg.io.ros2_msgs.TOPICS` (the IMU only where one was read)."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.n_joints = robot.n_joints
        self.names = joint_names(robot)
        self.frames = TfFrames.of(robot)
        self.stand_height_m = float(-np.mean(standing_feet(robot)[:, 2]))
        self._stand_pos = np.array([0.0, 0.0, self.stand_height_m])
        self._states = {(p, e): _joint_state(self.names, p, e) for p in (False, True) for e in (False, True)}
        self._tf, self._imu = _tf(self.frames.pairs), _imu()
        self._cpg: dict[str, Template] = {}
        self._stability = [_stability(m) for m in range(N_LEGS + 1)]

    def encode(
        self,
        t_s: float,
        gait: str,
        y: np.ndarray,
        swing: np.ndarray,
        touch: np.ndarray,
        q_cmd: np.ndarray,
        q_meas: np.ndarray | None,
        load: np.ndarray | None,
        rpy: np.ndarray | None,
        margin_m: float | None,
        heading_rad: float,
        yaw_rate_rad_s: float,
        feet: np.ndarray,
        base: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> list[tuple[str, bytes]]:
        """The tick's messages. Arrays are (6, >= n_joints) rad or N m (the first n_joints
        columns used); ``feet`` (6, 3) m, the commanded feet (body frame) whose stance ones
        span the support polygon; ``base`` the ground truth (position, quaternion w x y z) of
        base_link in odom, or None: the IMU's attitude at the stand's height."""
        n, ns = self.n_joints, stamp_ns(t_s)
        qc = q_cmd[:, :n].ravel()
        qm = None if q_meas is None else q_meas[:, :n].ravel()
        ld = None if load is None else load[:, :n].ravel()
        has_q = qm is not None and bool(np.isfinite(qm).any())
        has_load = ld is not None and bool(np.isfinite(ld).any())
        state = self._states[has_q, has_load]
        meas: np.ndarray = np.empty(0)
        if has_q or has_load:
            meas = np.concatenate([a for a, there in ((qm, has_q), (ld, has_load)) if there and a is not None])
        out = [
            ("/joint_states", state.fill(ns, meas)),
            ("/joint_commands", self._states[True, False].fill(ns, qc)),
        ]
        attitude = rpy is not None and bool(np.isfinite(rpy).all())
        quat = quat_of_rpy(rpy) if attitude else _IDENTITY  # type: ignore[arg-type]
        if attitude:
            out.append(("/imu", self._imu.fill(ns, quat)))
        if base is not None:
            pos, quat = base[0], np.array([base[1][1], base[1][2], base[1][3], base[1][0]])
        else:
            pos = self._stand_pos
        q_tf = qc if qm is None else np.where(np.isfinite(qm), qm, qc)
        out.append(("/tf", self._tf.fill(ns, self.frames.values(pos, quat, q_tf))))
        cpg = self._cpg.get(gait)
        if cpg is None:
            cpg = self._cpg[gait] = _cpg(gait)
        flags = np.concatenate([np.asarray(swing, bool), np.asarray(touch, bool)])
        out.append(("/hexcpg/cpg", cpg.fill(ns, [*y, heading_rad, yaw_rate_rad_s], flags)))
        if margin_m is not None:
            out.append(("/hexcpg/stability", self.stability(t_s, margin_m, rpy, feet, swing)))
        return out

    def stability(
        self, t_s: float, margin_m: float, rpy: np.ndarray | None, feet: np.ndarray, swing: np.ndarray
    ) -> bytes:
        """``/hexcpg/stability`` of a tick: its margin (m), attitude, and the support polygon of
        the ``feet`` (6, 3) m on the ground (not ``swing``), at their mean height."""
        down = [(float(p[0]), float(p[1]), float(p[2])) for p, sw in zip(feet, swing) if not sw]
        hull = hull_xy([p[:2] for p in down])
        z = sum(p[2] for p in down) / len(down) if down else 0.0
        pts = [c for x, y_ in hull for c in (x, y_, z)]
        att = (math.nan,) * 3 if rpy is None else rpy
        return self._stability[len(hull)].fill(stamp_ns(t_s), [margin_m, *att], f32=pts)
