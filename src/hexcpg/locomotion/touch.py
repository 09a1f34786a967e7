"""Touch detection from joint loads (thesis 2.2.2, Fig. 2.8), for every backend.

The AX-12A reports the direction of its load, and the thesis uses it "only to detect
the direction of the torque tau_1i" on joint 1 of each leg: :func:`touch_from_direction`
(one control tick: :func:`touch_direction_step`). :func:`touch_from_load` is a
magnitude detector with hysteresis for a joint that carries the weight (joint 2).
:func:`quantise_load` gives what the servo's Present Load register would report;
:func:`touch_accuracy` scores a detector against ground truth, and
:func:`calibrate_direction_sign` picks each leg's sign from a labelled run.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..checks import as_float_or_none as _as_float_or_none
from ..checks import check_scalar as _check_scalar
from ..errors import ParameterError, ShapeError
from ..legs import N_LEGS
from ..robot import DEFAULT_SERVO_MODEL
from ..servo_units import direction_mask, load_full_scale
from ..servos import servo_model

# ---------------------------------------------------------------------------------------
# Touch from joint loads (thesis 2.2.2, Fig. 2.8)
# ---------------------------------------------------------------------------------------

# The thesis robot's servo, the AX-12A (Table 2.1), as the catalogue has it: its Present Load
# (ROBOTIS e-manual, address 40) is a magnitude, 0..1023, "about 0.1 %" of the maximum torque
# per unit (512 is ~50 %), and a direction bit, bit 10 (clear: CCW, set: CW).
THESIS_SERVO = servo_model(DEFAULT_SERVO_MODEL)
THESIS_STALL_TORQUE_NM = THESIS_SERVO.stall_torque_nm  # thesis Table 2.1: 1.5 N m
LOAD_MAX_COUNT = int(load_full_scale(THESIS_SERVO))  # 1023, the stall torque
LOAD_RESOLUTION = 1.0 / LOAD_MAX_COUNT  # a fraction of the stall torque per register unit
LOAD_DIRECTION_BIT = direction_mask(THESIS_SERVO)  # 0x400

# N m, default deadband of the direction detector. Chosen, not from the thesis: ten
# register units at the 1.5 N m stall torque (0.0147 N m, 1 % of stall), so that the
# register's last bits and a lightly loaded joint in swing do not flip the decision.
DIRECTION_DEADBAND_NM = 10 * LOAD_RESOLUTION * THESIS_STALL_TORQUE_NM


def _check_load(load, name: str = "load") -> np.ndarray:
    """Load as a finite float (T, 6) or (6,) array, or :class:`ShapeError`."""
    a = _as_float_or_none(load)
    if a is None or a.ndim not in (1, 2) or a.shape[-1] != N_LEGS or not np.all(np.isfinite(a)):
        raise ShapeError(name, np.shape(load) if a is None else a.shape, f"(T, {N_LEGS}) or ({N_LEGS},) finite N m")
    return a


def _check_bool(name: str, value, shape: tuple) -> np.ndarray:
    """``value`` as a bool array of ``shape`` (bool or 0/1 accepted), or :class:`ShapeError`."""
    raw = np.asarray(value)
    if raw.shape != shape:
        raise ShapeError(name, raw.shape, f"{shape}")
    if raw.dtype != bool and (raw.dtype.kind not in "biuf" or not np.all((raw == 0) | (raw == 1))):
        raise ShapeError(name, raw.shape, f"{shape} of booleans (or 0/1)")
    return raw.astype(bool)


def _check_initial(initial) -> np.ndarray:
    """The decision before the first sample: a bool, or (6,) bools."""
    raw = np.asarray(initial)
    if raw.shape == ():
        raw = np.broadcast_to(raw, (N_LEGS,))
    return _check_bool("initial", raw, (N_LEGS,))


def _hold(on: np.ndarray, off: np.ndarray, initial: np.ndarray) -> np.ndarray:
    """Decisions along axis 0: True where ``on``, False where ``off``, else the previous one.

    ``on`` and ``off`` are (T, 6) and never both True; before the first decided sample
    a leg keeps ``initial``.
    """
    T = on.shape[0]
    decided = on | off
    idx = np.where(decided, np.arange(T)[:, None], -1)
    last = np.maximum.accumulate(idx, axis=0)  # the latest decided sample, or -1
    cols = np.broadcast_to(np.arange(on.shape[1]), on.shape)
    return np.where(last >= 0, on[np.maximum(last, 0), cols], initial[None, :])


# The joint-1 load's sign on the ground, per leg L1 L2 L3 R3 R2 R1: the right legs are
# mirrored (calibrated on flat ground with calibrate_direction_sign; thesis-notes P3).
JOINT1_TOUCH_SIGN = (1.0, 1.0, 1.0, -1.0, -1.0, -1.0)


@numba.njit(cache=True)
def _direction_step(load1, previous, sign, deadband_nm, out):
    for i in range(out.shape[0]):
        s = sign[i] * load1[i]
        out[i] = s > deadband_nm or (previous[i] and s >= -deadband_nm)
    return out


def touch_direction_step(
    load1: np.ndarray, previous: np.ndarray, sign=JOINT1_TOUCH_SIGN, deadband_nm: float = DIRECTION_DEADBAND_NM
) -> np.ndarray:
    """One sample of :func:`touch_from_direction` without its checks, for control loops (compiled)."""
    return _direction_step(
        np.ascontiguousarray(load1, dtype=float),
        np.asarray(previous, dtype=np.bool_),
        np.asarray(sign, dtype=float),
        float(deadband_nm),
        np.empty(len(previous), dtype=np.bool_),
    )


@numba.njit(cache=True)
def _touch_tick(load, previous, sign, deadband_nm, out):
    read = False
    for i in range(out.shape[0]):
        v = load[i, 0]
        read = read or math.isfinite(v)
        s = sign[i] * v
        out[i] = s > deadband_nm or (previous[i] and s >= -deadband_nm)
    return read


def touch_tick(
    load: np.ndarray, previous: np.ndarray, sign: np.ndarray, deadband_nm: float = DIRECTION_DEADBAND_NM
) -> np.ndarray | None:
    """The control tick's touch: :func:`touch_direction_step` of column 0 (joint 1) of ``load``
    (6, n) N m, in one compiled call; None where no leg's joint-1 load was read (all NaN: every
    leg keeps its state). ``previous`` (6,) bool, ``sign`` (6,) float; a new array each tick."""
    out = np.empty(N_LEGS, dtype=np.bool_)
    return out if _touch_tick(np.asarray(load, dtype=float), previous, sign, float(deadband_nm), out) else None


def touch_from_direction(load, sign, deadband_nm: float = DIRECTION_DEADBAND_NM, initial=False) -> np.ndarray:
    """The thesis's touch detector: a leg touches when its joint-1 load has ``sign``.

    At each sample, leg i touches when ``sign[i] * load[i] > deadband_nm``, does not
    when ``sign[i] * load[i] < -deadband_nm``, and inside the deadband keeps its previous
    decision: along a time series the one from the sample before, and at the first
    sample (or for a single (6,) sample) ``initial``.

    Parameters
    ----------
    load : (T, 6) or (6,) float, N m, joint-1 load of each leg (L1, L2, L3, R3, R2, R1).
    sign : (6,) of +1 / -1, the direction of the joint-1 load when the leg bears weight
        (see :func:`calibrate_direction_sign`).
    deadband_nm : N m, >= 0.
    initial : bool or (6,) bool, the decision before the first sample (False); pass the
        last decision of the previous chunk to process a run in pieces.

    Returns
    -------
    bool array, the shape of ``load``.

    Raises
    ------
    ShapeError : ``load``, ``sign`` or ``initial`` has the wrong shape or bad entries.
    ParameterError : ``deadband_nm`` is not a finite number >= 0.
    """
    a = _check_load(load)
    s = _check_sign(sign)
    db = _check_scalar("deadband_nm", deadband_nm, "a finite number >= 0 (N m)")
    init = _check_initial(initial)
    a2 = np.atleast_2d(a) * s
    out = _hold(a2 > db, a2 < -db, init)
    return out.reshape(a.shape)


def touch_from_load(load, threshold_nm: float, hysteresis_nm: float = 0.0, initial=False) -> np.ndarray:
    """A magnitude detector with hysteresis (a Schmitt trigger on ``|load|``).

    A leg switches to touching when ``|load| >= threshold_nm`` and back to not touching
    when ``|load| < threshold_nm - hysteresis_nm``; in between it keeps its previous
    decision (``initial`` at the first sample or for a single (6,) sample). With
    ``hysteresis_nm = 0`` it is memoryless: touching iff ``|load| >= threshold_nm``.

    Parameters
    ----------
    load : (T, 6) or (6,) float, N m, e.g. the joint-2 load, which carries the weight.
    threshold_nm : N m, > 0, the switch-on level.
    hysteresis_nm : N m, in [0, threshold_nm], how far below the switch-on level the
        switch-off level lies.
    initial : bool or (6,) bool, the decision before the first sample (False).

    Returns
    -------
    bool array, the shape of ``load``.

    Raises
    ------
    ShapeError : ``load`` or ``initial`` has the wrong shape or bad entries.
    ParameterError : a threshold is out of range.
    """
    a = _check_load(load)
    thr = _check_scalar("threshold_nm", threshold_nm, "a finite number > 0 (N m)", strict=True)
    hys = _check_scalar("hysteresis_nm", hysteresis_nm, f"a finite number in [0, threshold_nm={thr!r}] (N m)")
    if hys > thr:
        raise ParameterError("hysteresis_nm", hysteresis_nm, f"<= threshold_nm={thr!r} (N m)")
    init = _check_initial(initial)
    mag = np.abs(np.atleast_2d(a))
    out = _hold(mag >= thr, mag < thr - hys, init)
    return out.reshape(a.shape)


def _check_sign(sign) -> np.ndarray:
    s = _as_float_or_none(sign)
    if s is None or s.shape != (N_LEGS,) or not np.all(np.abs(s) == 1.0):
        raise ShapeError("sign", np.shape(sign) if s is None else s.shape, f"({N_LEGS},) of +1 / -1")
    return s


def quantise_load(load_nm, stall_nm: float = THESIS_STALL_TORQUE_NM) -> np.ndarray:
    """The load as the AX-12A's Present Load register reports it, back in N m.

    The magnitude is rounded to whole register units of ``stall_nm / 1023`` and
    saturates at 1023 units (the stall torque); the sign (the register's direction bit)
    is kept. A load that rounds to 0 units reports 0.

    Parameters
    ----------
    load_nm : float or array, N m, signed (positive: the register's CCW direction).
    stall_nm : N m, > 0, the servo's maximum torque (AX-12A: 1.5 N m, Table 2.1).

    Returns
    -------
    float array, the shape of ``load_nm``, N m.

    Raises
    ------
    ShapeError : ``load_nm`` is not finite numbers.
    ParameterError : ``stall_nm`` is not a finite number > 0.
    """
    counts = load_register(load_nm, stall_nm)
    mag = (counts & (LOAD_DIRECTION_BIT - 1)).astype(float)
    sign = np.where(counts & LOAD_DIRECTION_BIT, -1.0, 1.0)
    return sign * mag * (LOAD_RESOLUTION * stall_nm)


def load_register(load_nm, stall_nm: float = THESIS_STALL_TORQUE_NM) -> np.ndarray:
    """The raw Present Load register value, 0..2047: magnitude in bits 0-9, bit 10 set for CW (< 0).

    Parameters and errors as :func:`quantise_load`; returns an int array of ``load_nm``'s shape.
    """
    a = _as_float_or_none(load_nm)
    if a is None or not np.all(np.isfinite(a)):
        raise ShapeError("load_nm", np.shape(load_nm) if a is None else a.shape, "finite numbers (N m)")
    stall = _check_scalar("stall_nm", stall_nm, "a finite number > 0 (N m)", strict=True)
    mag = np.minimum(np.round(np.abs(a) / (LOAD_RESOLUTION * stall)), LOAD_MAX_COUNT).astype(int)
    return np.where((a < 0) & (mag > 0), mag | LOAD_DIRECTION_BIT, mag)


def touch_accuracy(detected, truth) -> dict:
    """How well a touch detector agrees with the true contacts.

    Parameters
    ----------
    detected, truth : (T, 6) bool (or 0/1), T >= 1; a (6,) single sample is accepted too.

    Returns
    -------
    dict of floats:

    - ``accuracy``: fraction of leg-samples where the two agree;
    - ``recall``: true-positive rate, TP / (TP + FN); 1.0 when ``truth`` has no
      contact (nothing to miss);
    - ``precision``: TP / (TP + FP); 1.0 when nothing is detected (no false alarm).
      Either vacuous 1.0 is paired with the other metric, which then shows the failure
      (e.g. detecting nothing gives precision 1.0 but recall 0.0 when there are contacts);
    - ``balanced_accuracy``: the mean of the true-positive and true-negative rates over
      the classes present in ``truth`` (with only one class present, that class's rate),
      so an always-True detector scores 0.5 on a run with both classes;
    - ``n``: the number of leg-samples.

    None is NaN.

    Raises
    ------
    ShapeError : the shapes differ, are not (T, 6) / (6,), T is 0, or an entry is not 0/1.
    """
    d_raw = np.asarray(detected)
    if d_raw.ndim not in (1, 2) or d_raw.shape[-1] != N_LEGS or d_raw.size == 0:
        raise ShapeError("detected", d_raw.shape, f"(T, {N_LEGS}) with T >= 1, or ({N_LEGS},)")
    d = _check_bool("detected", d_raw, d_raw.shape)
    g = _check_bool("truth", truth, d.shape)
    tp = float(np.count_nonzero(d & g))
    tn = float(np.count_nonzero(~d & ~g))
    fp = float(np.count_nonzero(d & ~g))
    fn = float(np.count_nonzero(~d & g))
    n = float(d.size)
    pos, neg = tp + fn, tn + fp
    recall = tp / pos if pos else 1.0
    tnr = tn / neg if neg else 1.0
    rates = [r for r, present in ((recall, pos), (tnr, neg)) if present]
    return {
        "accuracy": (tp + tn) / n,
        "balanced_accuracy": float(np.mean(rates)),
        "precision": tp / (tp + fp) if tp + fp else 1.0,
        "recall": recall,
        "n": n,
    }


def calibrate_direction_sign(load, truth, deadband_nm: float = DIRECTION_DEADBAND_NM) -> np.ndarray:
    """Per-leg sign for :func:`touch_from_direction` that best matches a labelled run.

    For each leg, the detector is run with sign +1 and with -1 (same deadband, starting
    from False) and the sign whose decisions agree with ``truth`` at more samples wins;
    a tie gives +1. Calibrate on flat ground, where the true contacts are known (e.g.
    from the simulator's contact list).

    Parameters
    ----------
    load : (T, 6) float, N m, joint-1 loads, T >= 1.
    truth : (T, 6) bool, the true contacts.
    deadband_nm : N m, >= 0, the deadband the detector will run with.

    Returns
    -------
    (6,) float of +1.0 / -1.0.

    Raises
    ------
    ShapeError : bad shapes or entries.
    ParameterError : bad ``deadband_nm``.
    """
    a = _check_load(load)
    if a.ndim != 2 or a.shape[0] < 1:
        raise ShapeError("load", a.shape, f"(T, {N_LEGS}) with T >= 1")
    g = _check_bool("truth", truth, a.shape)
    plus = touch_from_direction(a, np.ones(N_LEGS), deadband_nm)
    minus = touch_from_direction(a, -np.ones(N_LEGS), deadband_nm)
    agree_plus = np.count_nonzero(plus == g, axis=0)
    agree_minus = np.count_nonzero(minus == g, axis=0)
    return np.where(agree_minus > agree_plus, -1.0, 1.0)
