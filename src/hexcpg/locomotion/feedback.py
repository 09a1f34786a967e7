"""Sensory feedback around the walker: attitude, heading and touch (thesis 1.3, 2.2).

One pure :func:`feedback_step` per control tick turns sensor readings into overrides
for :meth:`hexcpg.locomotion.walker.Walker.tick`:

* **attitude** (IMU roll and pitch): a PI law on the body's tilt moves every foot's
  P_0 up or down so the body levels, and tilts the strokes by the same angle so the
  feet travel along the ground rather than into it. Turning the body by ``delta`` while the feet stay
  put moves a foot at ``p`` by ``-delta x p`` in the body frame, so correcting roll phi
  and pitch theta needs ``dz_i = c_phi y_i - c_theta x_i``;
* **heading** (IMU yaw): a proportional law turns the strokes (a yaw rate, as the
  mapping's turning does) to hold the heading the walk started with;
* **touch** (foot contact): a swing that meets the ground in its second half ends
  there. The leg's P_0 keeps the height it touched at and relaxes back to the nominal
  ground over its next swing, so each step lands where the ground really is.

The controller (:mod:`hexcpg.locomotion.controller`) runs it for every backend.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from ..errors import ParameterError
from ..legs import N_LEGS
from .mapping import MapperState
from .walker import Walker, WalkerState

# Attitude PI: c = KP * tilt + KI * integral(tilt), rad per rad; time constant ~1/KI.
ATTITUDE_KP = 0.3
ATTITUDE_KI_PER_S = 3.0
ATTITUDE_MAX_RAD = math.radians(20.0)
MAX_FOOT_OFFSET_M = 0.04  # the most attitude and terrain feedback move a foot's P_0
HEADING_GAIN_PER_S = 1.0  # yaw rate per radian of heading error
HEADING_MAX_RATE_RAD_S = 0.15
_ZERO2 = np.zeros(2)
TOUCH_MIN_PROGRESS = 0.9  # a contact ends a swing only this late in it
GROUND_RELAX_FRACTION = 0.5  # touch height relaxes with this time constant (x swing time)


@dataclass(frozen=True)
class FeedbackGains:
    """Which feedback is on, and its gains (module constants by default)."""

    attitude: bool = False
    heading: bool = True
    touch: bool = False
    attitude_kp: float = ATTITUDE_KP
    attitude_ki: float = ATTITUDE_KI_PER_S
    heading_gain: float = HEADING_GAIN_PER_S


class FeedbackState(NamedTuple):
    """attitude_i (2,) rad, integrated roll and pitch corrections; yaw_ref rad;
    ground_z (6,) m, each foot's touched-ground height relative to nominal."""

    attitude_i: np.ndarray
    yaw_ref: float
    ground_z: np.ndarray


class Overrides(NamedTuple):
    """What one feedback step asks of the next tick (``Walker.tick`` keyword arguments)."""

    feet0: np.ndarray
    stroke: np.ndarray
    correction_rad: np.ndarray  # (2,) roll, pitch corrections in use
    yaw_rate_rad_s: float


def feedback_init(yaw0: float) -> FeedbackState:
    return FeedbackState(attitude_i=np.zeros(2), yaw_ref=float(yaw0), ground_z=np.zeros(N_LEGS))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def feedback_step(
    gains: FeedbackGains,
    fs: FeedbackState,
    walker: Walker,
    ws: WalkerState | None,
    rpy: np.ndarray | None,
    touch: np.ndarray | None,
    dt: float,
    feet_z: np.ndarray | None = None,
    yaw_rate_cmd: float = 0.0,
    stroke: np.ndarray | None = None,
    stroke_yaw_rate: float | None = None,
) -> tuple[FeedbackState, WalkerState | None, Overrides]:
    """One tick of feedback from the IMU's ``rpy`` (3,) rad, ``touch`` (6,) bool and the
    feet's measured body-frame heights ``feet_z`` (6,) m (forward kinematics of the servos'
    positions; needed for touch feedback).

    A backend without an IMU gives ``rpy=None`` (attitude and heading feedback then rest),
    one without load readings ``touch=None`` (touch feedback rests). ``stroke`` (6, 3) m
    is the commanded stroke, which already turns at ``stroke_yaw_rate`` rad/s (default:
    the walker's own stroke and yaw rate); ``yaw_rate_cmd`` rad/s is the commanded
    turning that the heading reference follows. ``ws`` is read only by touch feedback
    (it may be None when that is off) and comes back changed only by it.
    """
    has_imu, has_touch = rpy is not None, touch is not None
    roll, pitch, yaw = (float(rpy[0]), float(rpy[1]), float(rpy[2])) if rpy is not None else (0.0, 0.0, 0.0)
    attitude, touching = gains.attitude and has_imu, gains.touch and has_touch
    att_i, ground = fs.attitude_i, fs.ground_z
    corr = _ZERO2
    feet0 = walker.feet0
    ws_new = ws
    if attitude or touching:
        if attitude:
            tilt = np.array([roll, pitch])
            att_i = np.clip(att_i + gains.attitude_ki * dt * tilt, -ATTITUDE_MAX_RAD, ATTITUDE_MAX_RAD)
            corr = np.clip(gains.attitude_kp * tilt + att_i, -ATTITUDE_MAX_RAD, ATTITUDE_MAX_RAD)
        if touching:
            if ws is None:
                raise ParameterError("ws", None, "the walker state when touch feedback is on")
            mapper, ground = _touchdowns(walker, ws.mapper, ground, np.asarray(touch, bool), feet_z, dt)
            if mapper is not ws.mapper:
                ws_new = replace(ws, mapper=mapper)
        dz = math.tan(corr[0]) * feet0[:, 1] - math.tan(corr[1]) * feet0[:, 0] + ground
        feet0 = feet0.copy()
        feet0[:, 2] += np.clip(dz, -MAX_FOOT_OFFSET_M, MAX_FOOT_OFFSET_M)
    rate = heading_rate(gains, fs, yaw if has_imu else None, yaw_rate_cmd)
    fs_new = FeedbackState(attitude_i=att_i, yaw_ref=fs.yaw_ref + yaw_rate_cmd * dt, ground_z=ground)
    base, base_rate = (
        (walker.stroke, walker.mapping.yaw_rate_rad_s)
        if stroke is None
        else (stroke, walker.mapping.yaw_rate_rad_s if stroke_yaw_rate is None else stroke_yaw_rate)
    )
    stroke = _stroke(walker, base, base_rate, rate)
    if attitude:  # the ground is tilted by the correction: strokes follow it
        stroke = stroke.copy()
        stroke[:, 2] = math.tan(corr[0]) * stroke[:, 1] - math.tan(corr[1]) * stroke[:, 0]
    return fs_new, ws_new, Overrides(feet0=feet0, stroke=stroke, correction_rad=corr, yaw_rate_rad_s=rate)


def heading_rate(gains: FeedbackGains, fs: FeedbackState, yaw: float | None, yaw_rate_cmd: float) -> float:
    """rad/s, the turning of a tick: the commanded ``yaw_rate_cmd`` plus the heading hold's
    correction of the IMU's ``yaw`` (rad; None without an IMU) towards ``fs.yaw_ref``."""
    rate = yaw_rate_cmd
    if gains.heading and yaw is not None:
        err = _wrap(yaw - fs.yaw_ref)
        rate += max(-HEADING_MAX_RATE_RAD_S, min(HEADING_MAX_RATE_RAD_S, -gains.heading_gain * err))
    return rate


def _stroke(walker: Walker, base: np.ndarray, base_rate: float, yaw_rate: float) -> np.ndarray:
    """Strokes ``base`` (which turn at ``base_rate``) turning at ``yaw_rate`` instead (mapping.strokes)."""
    if yaw_rate == base_rate:
        return base
    f0 = walker.feet0
    k = (yaw_rate - base_rate) * walker.calibration.stance_s
    out = base.copy()
    out[:, 0] -= k * f0[:, 1]
    out[:, 1] += k * f0[:, 0]
    return out


def _touchdowns(
    walker: Walker, m: MapperState, ground: np.ndarray, touch: np.ndarray, feet_z: np.ndarray | None, dt: float
) -> tuple[MapperState, np.ndarray]:
    """End swings that touch the ground late in the swing; relax ground heights in swing.

    A touching leg's ground height is where its foot is, measured against the feet on
    the ground (whose own ground heights are known): on flat ground it is ~0 whatever
    the servos' sag, on a bump it is the bump.
    """
    cal = walker.calibration
    progress = (m.t - m.phase_start_s) / cal.swing_s
    end = m.swing & touch & (progress >= TOUCH_MIN_PROGRESS)
    relax = np.exp(-dt / (GROUND_RELAX_FRACTION * cal.swing_s))
    ground = np.where(m.swing & ~end, ground * relax, ground)
    support = ~m.swing & touch
    if not end.any() or support.sum() < 2 or feet_z is None:
        return m, ground
    ref = float(np.mean(feet_z[support] - ground[support]))
    ground = np.where(end, np.clip(feet_z - ref, -MAX_FOOT_OFFSET_M, MAX_FOOT_OFFSET_M), ground)
    aep_z = walker.stroke_ends(walker.stroke)[0][:, 2]
    swing = m.swing & ~end
    start = np.where(end, m.t, m.phase_start_s)
    offset = m.offset.copy()
    offset[end, 2] = aep_z[end]
    start_off = np.where(end[:, None], offset, m.start_offset)
    return replace(m, swing=swing, phase_start_s=start, start_offset=start_off, offset=offset), ground
