"""A first guess of each servo's gain and delay from a log's loads, without physics.

A position servo's load is its gain times its position error: ``load[k] = kp (c[k] - q[k])``,
``c`` the command it acts on, which is the command sent one tick before, ``delay_s`` late.
Over a grid of delays, :func:`gain_and_delay` fits ``kp`` by linear least squares and keeps
the delay that explains the loads best. The replay fit (:mod:`hexcpg.identify.fit`) starts
there. It also tells whether a log ever shows a servo at its torque limit: a plateau of
loads held below what the gain asks (:func:`shows_torque_limit`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DELAY_GRID_S = np.arange(0.0, 0.1005, 0.001)  # 0 to 100 ms in 1 ms steps
SETTLE_TICKS = 50  # the first 0.5 s at 100 Hz: the walk's start-up transient is left out
# a torque limit: on 1 % of a joint's ticks the gain asks 10 % over the peak load (the gain's fit leaves
# ~3 % of the peak load, RMS, on the hidden twin's 20 s walk)
CLIPPED_SHARE = 0.01
OVER_PEAK = 0.10
LOWEST_LIMIT_SHARE = 0.2  # hexcpg.sim.profile's lowest torque_scale


@dataclass(frozen=True)
class GainDelay:
    """kp (N m/rad), delay (s) and the loads' RMS misfit (N m) of one group of joints."""

    kp_nm_per_rad: float
    delay_s: float
    load_rms_nm: float


def delayed(q_cmd: np.ndarray, ticks: float) -> np.ndarray:
    """The commands ``ticks`` late (linear between ticks; the first held before the start)."""
    n = len(q_cmd)
    w = int(np.floor(ticks))
    f = ticks - w
    k = np.arange(n)
    return (1 - f) * q_cmd[np.clip(k - w, 0, n - 1)] + f * q_cmd[np.clip(k - w - 1, 0, n - 1)]


def gain_and_delay(q_cmd: np.ndarray, q_meas: np.ndarray, load: np.ndarray, dt_s: float) -> GainDelay:
    """The gain and delay that best explain ``load`` (T, ...) from ``q_cmd`` and ``q_meas``."""
    best = GainDelay(float("nan"), 0.0, float("inf"))
    for d in DELAY_GRID_S:
        e = (delayed(q_cmd, 1.0 + d / dt_s) - q_meas)[SETTLE_TICKS:]
        y = load[SETTLE_TICKS:]
        ee = float(np.sum(e * e))
        if ee <= 0:
            continue
        kp = float(np.sum(e * y)) / ee
        rms = float(np.sqrt(np.mean((y - kp * e) ** 2)))
        if rms < best.load_rms_nm and kp > 0:
            best = GainDelay(kp, float(d), rms)
    return best


def shows_torque_limit(load: np.ndarray, predicted: np.ndarray, stall_nm: float) -> bool:
    """Whether the loads (T, ...) show a torque limit: the gain and delay's ``predicted`` load
    (``kp (c - q)``) goes past the measured peak by :data:`OVER_PEAK` on at least
    :data:`CLIPPED_SHARE` of the ticks of a joint, where that peak could be a limit (over the
    lowest ``torque_scale`` a profile allows times ``stall_nm``): the servo wanted more than it gave."""
    a = np.abs(load.reshape(len(load), -1))[SETTLE_TICKS:]
    want = np.abs(predicted.reshape(len(predicted), -1))[SETTLE_TICKS:]
    peak = a.max(axis=0)
    over = (want > (1.0 + OVER_PEAK) * peak) & (peak > LOWEST_LIMIT_SHARE * stall_nm)
    return bool(np.any(over.mean(axis=0) >= CLIPPED_SHARE))
