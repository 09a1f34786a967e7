"""The robot's sensors as the simulation reads them: the IMU.

IMU (thesis Fig. 2.10, the mySen-M board): roll, pitch and yaw at 100 Hz, static
accuracy 1 deg in roll and pitch and 2 deg in heading, resolution 0.1 deg. The model
adds a per-run constant bias and white noise to the true angles, holds each sample
until the next is due, wraps to (-pi, pi] and quantises (:class:`ImuModel`,
:func:`imu_init`, :func:`imu_read`).

Attitude convention (body frame x forward, y left, z up; world z up)::

    R = Rz(yaw) @ Ry(pitch) @ Rx(roll)        (ZYX, intrinsic yaw -> pitch -> roll)

    roll  > 0: about +x, the left side rises (the right side goes down);
    pitch > 0: about +y, the nose goes DOWN (Ry(p) takes x to (cos p, 0, -sin p));
    yaw   > 0: about +z, the nose turns left.

Quaternions are ``(w, x, y, z)``, MuJoCo's order (``data.qpos[3:7]`` of a free joint).

Touch detection from the joint loads is :mod:`hexcpg.locomotion.touch`.

Every function is pure; randomness comes only from the ``np.random.Generator`` passed in.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike

from ..checks import as_float_or_none as _as_float_or_none
from ..checks import check_scalar as _check_scalar
from ..errors import ParameterError, ShapeError
from ..io.imu import ImuSample

# ---------------------------------------------------------------------------------------
# IMU: mySen-M (thesis Fig. 2.10)
# ---------------------------------------------------------------------------------------

IMU_RATE_HZ = 100.0  # Hz, update rate (Fig. 2.10)
IMU_ROLL_PITCH_ACCURACY_RAD = math.radians(1.0)  # rad, static accuracy, roll and pitch (Fig. 2.10)
IMU_YAW_ACCURACY_RAD = math.radians(2.0)  # rad, static accuracy, heading (Fig. 2.10)
IMU_RESOLUTION_RAD = math.radians(0.1)  # rad, angular resolution (Fig. 2.10)

# Chosen, not from the datasheet (which gives only the accuracy bound): the per-run bias
# is drawn uniformly within +-IMU_BIAS_FRACTION of the accuracy, and the noise sigma is
# set so that bias + IMU_COVERAGE_Z sigma + resolution / 2 <= accuracy. z = 2.576 is the
# two-sided 99 % point of the normal distribution, so even at the largest bias at most
# 0.5 % of samples (one tail) leave the accuracy bound.
IMU_BIAS_FRACTION = 0.3
IMU_COVERAGE_Z = 2.576

# s, slack in "has t advanced by a whole sample period?": far above the round-off of a
# time summed from ~1e5 steps (~1e-12 s), far below a sample period (10 ms).
IMU_TIME_TOL_S = 1e-9


def _mysen_noise_std(accuracy_rad: float) -> float:
    """rad, the noise sigma that fits the bias, the 99 % tail and the quantisation in ``accuracy_rad``."""
    return (accuracy_rad * (1.0 - IMU_BIAS_FRACTION) - IMU_RESOLUTION_RAD / 2.0) / IMU_COVERAGE_Z


def _check_vector3(name: str, value: ArrayLike, nonneg: bool = True) -> tuple[float, float, float]:
    """``value`` as a 3-tuple of finite (non-negative) floats, or :class:`ParameterError`."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "3 finite numbers") from None
    if arr.shape != (3,) or not np.all(np.isfinite(arr)) or (nonneg and np.any(arr < 0)):
        raise ParameterError(name, value, "3 finite numbers >= 0" if nonneg else "3 finite numbers")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


@dataclass(frozen=True)
class ImuModel:
    """An attitude sensor: sample rate, per-axis bias and noise, resolution.

    The defaults are the mySen-M of thesis Fig. 2.10 (see :meth:`mysen_m`): a bias
    drawn once per run uniformly within ``+-bias_limit_rad`` (0.3 of the accuracy), and
    white noise of ``noise_std_rad`` with ``0.3 acc + 2.576 sigma + res / 2 = acc``:
    sigma = 0.252 deg in roll and pitch, 0.524 deg in yaw. The error
    ``reading - true`` then stays within the accuracy in >= 99.5 % of samples whatever
    bias was drawn (only the noise tail on the bias's side can cross it).

    Attributes
    ----------
    rate_hz : Hz, > 0, samples per second; between samples the last one is held.
    bias_limit_rad : (roll, pitch, yaw) rad, >= 0, half-width of the uniform bias draw.
    noise_std_rad : (roll, pitch, yaw) rad, >= 0, white-noise sigma per sample.
    resolution_rad : rad, >= 0, quantisation step of the reading (0: none).
    """

    rate_hz: float = IMU_RATE_HZ
    bias_limit_rad: tuple[float, float, float] = (
        IMU_BIAS_FRACTION * IMU_ROLL_PITCH_ACCURACY_RAD,
        IMU_BIAS_FRACTION * IMU_ROLL_PITCH_ACCURACY_RAD,
        IMU_BIAS_FRACTION * IMU_YAW_ACCURACY_RAD,
    )
    noise_std_rad: tuple[float, float, float] = (
        _mysen_noise_std(IMU_ROLL_PITCH_ACCURACY_RAD),
        _mysen_noise_std(IMU_ROLL_PITCH_ACCURACY_RAD),
        _mysen_noise_std(IMU_YAW_ACCURACY_RAD),
    )
    resolution_rad: float = IMU_RESOLUTION_RAD

    def __post_init__(self) -> None:
        object.__setattr__(self, "rate_hz", _check_scalar("rate_hz", self.rate_hz, "a finite number > 0", strict=True))
        object.__setattr__(self, "bias_limit_rad", _check_vector3("bias_limit_rad", self.bias_limit_rad))
        object.__setattr__(self, "noise_std_rad", _check_vector3("noise_std_rad", self.noise_std_rad))
        object.__setattr__(
            self, "resolution_rad", _check_scalar("resolution_rad", self.resolution_rad, "a finite number >= 0")
        )

    @classmethod
    def mysen_m(cls) -> ImuModel:
        """The thesis's IMU (Fig. 2.10): 100 Hz, 1 / 1 / 2 deg accuracy, 0.1 deg resolution."""
        return cls()

    @classmethod
    def ideal(cls, rate_hz: float = IMU_RATE_HZ) -> ImuModel:
        """No bias, no noise, no quantisation; only the sample-and-hold remains."""
        return cls(rate_hz=rate_hz, bias_limit_rad=(0.0, 0.0, 0.0), noise_std_rad=(0.0, 0.0, 0.0), resolution_rad=0.0)

    @property
    def period_s(self) -> float:
        """s, time between samples."""
        return 1.0 / self.rate_hz


@dataclass(frozen=True, eq=False)
class ImuState:
    """What an IMU remembers between reads.

    Samples fall on the grid ``t0_s + k / rate_hz`` anchored at the first read, so the
    mean rate is ``rate_hz`` whatever rate the simulation calls at.

    Attributes
    ----------
    bias_rad : (3,) rad, the run's constant (roll, pitch, yaw) bias; read-only.
    t0_s : s, time of the first sample; None before the first read.
    sample_index : k of the held sample on the grid; -1 before the first read.
    t_sample_s : s, nominal time of the held sample, ``t0_s + k / rate_hz``; None
        before the first read.
    reading_rad : (3,) rad, the held (roll, pitch, yaw) reading; read-only; None before
        the first read.
    """

    bias_rad: np.ndarray
    t0_s: float | None = None
    sample_index: int = -1
    t_sample_s: float | None = None
    reading_rad: np.ndarray | None = None


def _check_rng(rng: object) -> np.random.Generator:
    if not isinstance(rng, np.random.Generator):
        raise ParameterError("rng", rng, "a numpy.random.Generator (e.g. np.random.default_rng(seed))")
    return rng


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def imu_init(model: ImuModel, rng: np.random.Generator, bias_rad: ArrayLike | None = None) -> ImuState:
    """A fresh IMU: draw the run's bias, hold nothing yet.

    Parameters
    ----------
    model : the sensor.
    rng : the run's random generator; the bias takes three uniform draws from it.
    bias_rad : (3,) rad, optional: use this bias instead of drawing one (no draw is made).

    Returns
    -------
    :class:`ImuState` with no sample; the first :func:`imu_read` takes one.

    Raises
    ------
    ParameterError : ``model`` is not an :class:`ImuModel`, ``rng`` not a Generator, or
        ``bias_rad`` not 3 finite numbers.
    """
    if not isinstance(model, ImuModel):
        raise ParameterError("model", model, "an ImuModel")
    _check_rng(rng)
    if bias_rad is None:
        limit = np.asarray(model.bias_limit_rad)
        bias = rng.uniform(-1.0, 1.0, size=3) * limit
    else:
        bias = np.asarray(_check_vector3("bias_rad", bias_rad, nonneg=False))
    return ImuState(bias_rad=_readonly(bias))


def wrap_angle(angle_rad: ArrayLike) -> np.ndarray:
    """Angles wrapped to (-pi, pi] (pi stays pi; -pi becomes pi)."""
    a = np.asarray(angle_rad, dtype=float)
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def _quantise_angle(angle_rad: np.ndarray, resolution_rad: float) -> np.ndarray:
    """Wrapped to (-pi, pi] and rounded to whole ``resolution_rad`` steps.

    When the step divides a full turn (0.1 deg does: 3600 steps), the wrap is done on the
    integer step count, so the result is an exact multiple of the step and pi stays in.
    """
    w = wrap_angle(angle_rad)
    if resolution_rad == 0.0:
        return w
    k = np.round(w / resolution_rad)
    n_turn = 2.0 * np.pi / resolution_rad
    n = round(n_turn)
    if n >= 2 and n % 2 == 0 and abs(n_turn - n) < 1e-9 * n:
        half = n // 2
        k = half - np.mod(half - k, n)  # into (-n/2, n/2]
        return k * resolution_rad
    return wrap_angle(k * resolution_rad)


def imu_read(
    model: ImuModel, state: ImuState, t: float, true_rpy: ArrayLike, rng: np.random.Generator
) -> tuple[ImuState, np.ndarray]:
    """Read the IMU at time ``t``: a new sample if one is due, else the held one.

    A sample is due on the first read and whenever ``t`` has reached the next point of
    the grid ``t0 + k / rate_hz`` (within :data:`IMU_TIME_TOL_S`); it is
    ``true + bias + noise``, wrapped to (-pi, pi] and quantised to ``resolution_rad``.
    Grid points skipped by a slow caller are not sampled (the noise is white, so that
    loses nothing). Between samples the reading is held and ``rng`` is not used.

    Parameters
    ----------
    model : the sensor (the same one given to :func:`imu_init`).
    state : the IMU's state after the previous read (or :func:`imu_init`).
    t : s, simulation time, not earlier than the held sample's.
    true_rpy : (3,) rad, the true (roll, pitch, yaw), e.g. ``quat_to_rpy(qpos[3:7])``.
    rng : the run's random generator; a new sample takes three normal draws from it.

    Returns
    -------
    (new state, (3,) float rad reading); the reading is read-only. ``state`` is unchanged.

    Raises
    ------
    ParameterError : bad ``model``, ``state``, ``t`` or ``rng``; ``t`` before the held sample.
    ShapeError : ``true_rpy`` is not 3 finite numbers.
    """
    if not isinstance(model, ImuModel):
        raise ParameterError("model", model, "an ImuModel")
    if not isinstance(state, ImuState):
        raise ParameterError("state", state, "an ImuState from imu_init or imu_read")
    t = _check_scalar("t", t, "a finite number of seconds", lo=-math.inf)
    true = _as_float_or_none(true_rpy)
    if true is None or true.shape != (3,) or not np.all(np.isfinite(true)):
        raise ShapeError(
            "true_rpy", np.shape(true_rpy) if true is None else true.shape, "(3,) finite (roll, pitch, yaw) in rad"
        )
    _check_rng(rng)
    if state.t0_s is None:
        t0, k = t, 0
    else:
        t0 = state.t0_s
        k = math.floor((t - t0 + IMU_TIME_TOL_S) * model.rate_hz)
        if k < state.sample_index:
            raise ParameterError("t", t, f">= the held sample's time {state.t_sample_s!r} s")
        if k == state.sample_index and state.reading_rad is not None:
            return state, state.reading_rad
    noise = rng.standard_normal(3) * np.asarray(model.noise_std_rad)
    reading = _readonly(_quantise_angle(true + state.bias_rad + noise, model.resolution_rad))
    return ImuState(state.bias_rad, t0, k, t0 + k * model.period_s, reading), reading


@numba.njit(cache=True)
def imu_sample_kernel(true_rpy, bias, noise, std, res, steps, out):
    """``out`` (3,) rad: ``true + bias + noise * std``, wrapped to (-pi, pi] and quantised as
    :func:`_quantise_angle` does (on the step count where ``steps`` > 0 divides the turn)."""
    two_pi = 2.0 * math.pi
    for i in range(3):
        a = true_rpy[i] + bias[i] + noise[i] * std[i]
        w = math.pi - np.fmod(np.fmod(math.pi - a, two_pi) + two_pi, two_pi)  # math.fmod, as numba has it
        if res == 0.0:
            out[i] = w
            continue
        k = np.rint(w / res)  # half to even, as round() and np.round
        if steps > 0:
            half = steps // 2
            out[i] = (half - (half - np.int64(k)) % steps) * res
        else:  # np.pi - np.mod(np.pi - x, 2 pi), numpy's floored modulo
            m = np.fmod(math.pi - k * res, two_pi)
            if m < 0.0:
                m += two_pi
            elif m == 0.0:
                m = 0.0
            out[i] = math.pi - m


class ImuSampler:
    """:func:`imu_read` as a small stateful object for the control loop, without its checks.

    The same sensor: the bias drawn as :func:`imu_init` draws it, a new sample on the
    same time grid with the same three normal draws from ``rng``, wrapped and quantised
    the same way, in one compiled call (``tests/test_sim_sensors.py`` holds the two equal).
    """

    def __init__(self, model: ImuModel, rng: np.random.Generator):
        self.model, self.rng = model, rng
        st = imu_init(model, rng)
        self._bias = np.array(st.bias_rad, dtype=float)
        self._std = np.array(model.noise_std_rad, dtype=float)
        self._res, self._rate = float(model.resolution_rad), float(model.rate_hz)
        self._t0: float | None = None
        self._k = -1
        self._reading: np.ndarray = np.full(3, np.nan)  # replaced by the first read, which always samples
        n_turn = 2.0 * math.pi / self._res if self._res > 0 else 0.0
        n = round(n_turn)
        self._steps = n if (n >= 2 and n % 2 == 0 and abs(n_turn - n) < 1e-9 * n) else 0  # as _quantise_angle
        imu_sample_kernel(
            np.zeros(3), self._bias, np.zeros(3), self._std, self._res, self._steps, np.empty(3)
        )  # compiled now

    @property
    def constants(self) -> tuple[np.ndarray, np.ndarray, float, int, float]:
        """What :func:`imu_sample_kernel` is given: bias (3,) rad, noise sigma (3,) rad, resolution rad,
        steps in a turn (0: the wrap is not on the step count), rate Hz (for batched reads)."""
        return self._bias, self._std, self._res, self._steps, self._rate

    def read(self, t: float, true_rpy: np.ndarray) -> np.ndarray:
        """(3,) rad, the reading at time ``t`` s of the true ``(roll, pitch, yaw)``; a new array
        at each new sample, the held one between samples."""
        if self._t0 is None:
            self._t0, k = t, 0
        else:
            k = math.floor((t - self._t0 + IMU_TIME_TOL_S) * self._rate)
            if k <= self._k:
                return self._reading
        self._k = k
        noise = self.rng.standard_normal(3)
        self._reading = np.empty(3)
        imu_sample_kernel(true_rpy, self._bias, noise, self._std, self._res, self._steps, self._reading)
        return self._reading


# ---------------------------------------------------------------------------------------
# Attitude: quaternion <-> roll, pitch, yaw
# ---------------------------------------------------------------------------------------

# cos(pitch) below which quat_to_rpy treats the attitude as gimbal-locked. Off lock, roll
# and yaw come from atan2 of entries ~cos(pitch) with ~1e-16 round-off, so their error
# is ~1e-16 / cos(pitch); the lock branch errs by ~cos(pitch). 1e-8 balances the two:
# either way the returned rotation is within ~1e-8 rad of the input.
GIMBAL_LOCK_TOL = 1e-8


def quat_to_rpy(quat_wxyz: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Roll, pitch, yaw of a quaternion, for ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

    Parameters
    ----------
    quat_wxyz : (..., 4) float, ``(w, x, y, z)``; need not be unit (it is normalised),
        must not be zero.

    Returns
    -------
    (roll, pitch, yaw), each (...) float rad: roll and yaw in (-pi, pi], pitch in
    [-pi/2, pi/2]. At pitch = +-pi/2 (gimbal lock) only yaw - roll (pitch > 0) or
    yaw + roll (pitch < 0) is defined; within :data:`GIMBAL_LOCK_TOL` of it, roll is
    returned as 0 and yaw carries that combination.

    Raises
    ------
    ShapeError : the last axis is not 4, an entry is not finite, or a quaternion is ~0.
    """
    q = _as_float_or_none(quat_wxyz)
    if q is None or q.ndim < 1 or q.shape[-1] != 4 or not np.all(np.isfinite(q)):
        raise ShapeError("quat_wxyz", np.shape(quat_wxyz) if q is None else q.shape, "(..., 4) finite (w, x, y, z)")
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(norm < 1e-12):
        raise ShapeError("quat_wxyz", q.shape, "(..., 4) with no zero quaternion")
    w, x, y, z = np.moveaxis(q / norm, -1, 0)
    r31 = 2.0 * (x * z - w * y)
    r32 = 2.0 * (y * z + w * x)
    r33 = 1.0 - 2.0 * (x * x + y * y)
    cos_pitch = np.hypot(r32, r33)
    pitch = np.arctan2(-r31, cos_pitch)  # better than arcsin near +-pi/2
    lock = cos_pitch < GIMBAL_LOCK_TOL
    roll = np.where(lock, 0.0, np.arctan2(r32, r33))
    # At lock, R = Rz(yaw) Ry(pitch) (roll = 0), whose middle column is (-sin yaw, cos yaw, 0).
    yaw = np.where(
        lock,
        np.arctan2(-2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z)),
        np.arctan2(2.0 * (x * y + w * z), 1.0 - 2.0 * (y * y + z * z)),
    )
    return wrap_angle(roll), pitch, wrap_angle(yaw)


def rpy_to_quat(roll, pitch, yaw) -> np.ndarray:
    """The unit quaternion ``(w, x, y, z)`` of ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

    Parameters
    ----------
    roll, pitch, yaw : float or arrays broadcastable together, rad.

    Returns
    -------
    (..., 4) float, with ``w >= 0`` (q and -q are the same rotation).

    Raises
    ------
    ShapeError : the angles do not broadcast or are not finite.
    """
    try:
        r, p, y = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (roll, pitch, yaw)))
    except (TypeError, ValueError):
        raise ShapeError(
            "roll, pitch, yaw",
            tuple(np.shape(a) for a in (roll, pitch, yaw)),
            "numbers or arrays that broadcast together",
        ) from None
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(p)) and np.all(np.isfinite(y))):
        raise ShapeError("roll, pitch, yaw", r.shape, "finite angles in rad")
    cr, sr = np.cos(r / 2), np.sin(r / 2)
    cp, sp = np.cos(p / 2), np.sin(p / 2)
    cy, sy = np.cos(y / 2), np.sin(y / 2)
    q = np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=-1,
    )
    return np.where(q[..., :1] < 0, -q, q)


class EmulatedImu:
    """An IMU whose truth is ``source(t) -> (roll, pitch, yaw)`` rad, read through the
    mySen-M model of this module (100 Hz, bias, noise, 0.1 deg)."""

    def __init__(self, source: Callable[[], tuple[float, np.ndarray]], seed: int = 0):
        self._source = source
        self._model = ImuModel.mysen_m()
        self._rng = np.random.default_rng(seed)
        self._state = imu_init(self._model, self._rng)
        self._last: ImuSample | None = None

    def latest(self) -> ImuSample | None:
        t, rpy = self._source()
        if not np.all(np.isfinite(rpy)):
            raise ParameterError("imu source", rpy, "finite roll, pitch, yaw")
        if self._last is not None and t < self._last.t_s:
            return self._last
        self._state, reading = imu_read(self._model, self._state, t, rpy, self._rng)
        t_sample = self._state.t_sample_s
        t_sample = t if t_sample is None else t_sample  # imu_read always holds a sample; this narrows the type
        self._last = ImuSample(t_s=float(t_sample), rpy=np.array(reading))
        return self._last

    def close(self) -> None:
        pass
