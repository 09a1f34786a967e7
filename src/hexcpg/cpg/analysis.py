"""Measure what a simulated oscillator or network really does.

Conventions: a leg's *swing onset* is an upward zero crossing of its output y (the
thesis maps y > 0 to the swing phase, 4.2). Phases are swing-onset times relative to
L1 (oscillator 1), in cycles, in [0, 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import NotOscillatingError

# A run is periodic when the cycle-to-cycle spread of its period is below this (relative).
PERIODIC_REL_TOL = 0.01
# Amplitude "comparable to a single oscillator's": within this factor either way.
AMPLITUDE_RATIO_LIMITS = (0.5, 2.0)
# Any |y| or |state| beyond this is a runaway (a single Table 5.1 oscillator peaks < 1).
RUNAWAY_LIMIT = 1e3
# Peak-to-peak below this is no oscillation (a fixed point where y_f = y_e gives
# round-off crossings of |y| ~ 1e-14).
AMPLITUDE_FLOOR = 1e-4
# Over the measured cycles the peak may shrink by at most this fraction (else: decaying).
DECAY_REL_TOL = 0.01
# Phase pattern tolerance of the gait requirements, cycles.
PHASE_TOL_CYCLES = 0.05


def crossing_times(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Times (s) of upward zero crossings of ``y`` (from <= 0 to > 0), interpolated."""
    idx = np.nonzero((y[:-1] <= 0.0) & (y[1:] > 0.0))[0]
    frac = -y[idx] / (y[idx + 1] - y[idx])
    return t[idx] + frac * (t[idx + 1] - t[idx])


def onset_period_s(t: np.ndarray, y: np.ndarray) -> float | None:
    """s, the cycle of outputs ``y`` (T, N): the median time between successive swing onsets
    (upward zero crossings) of each column, pooled; None when no column has two onsets."""
    y2 = np.asarray(y, dtype=float).reshape(len(t), -1)
    gaps = [np.diff(crossing_times(t, y2[:, i])) for i in range(y2.shape[1])]
    pooled = np.concatenate(gaps) if gaps else np.zeros(0)
    return float(np.median(pooled)) if len(pooled) else None


def circular_diff(a: np.ndarray | float, b: np.ndarray | float) -> np.ndarray:
    """Signed difference a - b of phases in cycles, wrapped to [-0.5, 0.5)."""
    return (np.asarray(a) - np.asarray(b) + 0.5) % 1.0 - 0.5


@dataclass(frozen=True)
class Oscillation:
    """Period and amplitude of one output signal.

    Attributes
    ----------
    oscillates : False when the signal decays, runs away, or is not periodic.
    period_s : s, mean of the last cycles (nan if not oscillating).
    amplitude : peak of y over the last cycles.
    period_spread : relative cycle-to-cycle spread (std/mean) of the period.
    fraction_positive : fraction of the last cycles with y > 0.
    reason : why it does not oscillate ("" if it does).
    """

    oscillates: bool
    period_s: float
    amplitude: float
    period_spread: float
    fraction_positive: float
    reason: str = ""

    def require(self) -> Oscillation:
        """Self, or :class:`NotOscillatingError` saying why not."""
        if not self.oscillates:
            raise NotOscillatingError(self.reason)
        return self


def measure_oscillation(t: np.ndarray, y: np.ndarray, n_last: int = 5) -> Oscillation:
    """Period, amplitude and health of one signal ``y(t)``, from its last cycles."""
    y = np.asarray(y, dtype=float)
    if not np.all(np.isfinite(y)) or np.max(np.abs(y)) > RUNAWAY_LIMIT:
        return Oscillation(False, np.nan, np.inf, np.nan, np.nan, "the output runs away (unbounded)")
    tc = crossing_times(t, y)
    if len(tc) < n_last + 2:
        peak = float(np.max(np.abs(y[len(y) // 2 :])))
        return Oscillation(
            False,
            np.nan,
            peak,
            np.nan,
            np.nan,
            f"only {len(tc)} cycles in {t[-1]:.3g} s; the output settles at y = {y[-1]:.3g}",
        )
    periods = np.diff(tc[-(n_last + 1) :])
    period = float(np.mean(periods))
    spread = float(np.std(periods) / period)
    window = t >= tc[-(n_last + 1)]
    yw = y[window]
    amp = float(np.max(yw))
    frac = float(np.mean(yw[:-1] > 0.0))
    if np.ptp(yw) < AMPLITUDE_FLOOR:
        return Oscillation(False, np.nan, amp, spread, frac, f"the output settles at y = {y[-1]:.3g} (a fixed point)")
    half = len(yw) // 2
    if np.max(yw[half:]) < (1.0 - DECAY_REL_TOL) * np.max(yw[:half]):
        return Oscillation(False, np.nan, amp, spread, frac, "the oscillation decays")
    if spread > PERIODIC_REL_TOL:
        return Oscillation(
            False, period, amp, spread, frac, f"irregular: the period varies by {100 * spread:.1f} % cycle to cycle"
        )
    return Oscillation(True, period, amp, spread, frac)


@dataclass(frozen=True)
class PhaseHistory:
    """Phases of every leg relative to oscillator 0, one row per cycle of oscillator 0.

    Attributes
    ----------
    t_ref : (K,) s, swing onsets of oscillator 0.
    phase : (K, N) cycles in [0, 1); column 0 is 0.
    """

    t_ref: np.ndarray
    phase: np.ndarray


def phase_history(t: np.ndarray, y: np.ndarray) -> PhaseHistory:
    """Phase of each oscillator at each cycle of oscillator 0.

    For cycle k starting at onset t0_k of oscillator 0 with length T_k, oscillator i's
    phase is (t_i - t0_k) / T_k for its first onset t_i in [t0_k, t0_{k+1}).
    Cycles in which some oscillator has no onset are dropped.
    """
    n = y.shape[1]
    onsets = [crossing_times(t, y[:, i]) for i in range(n)]
    ref = onsets[0]
    rows, times = [], []
    for k in range(len(ref) - 1):
        t0, t1 = ref[k], ref[k + 1]
        row = np.zeros(n)
        ok = True
        for i in range(1, n):
            inside = onsets[i][(onsets[i] >= t0) & (onsets[i] < t1)]
            if len(inside) == 0:
                ok = False
                break
            row[i] = (inside[0] - t0) / (t1 - t0)
        if ok:
            rows.append(row % 1.0)
            times.append(t0)
    return PhaseHistory(np.array(times), np.array(rows).reshape(-1, n))


def settle_cycles(
    history: PhaseHistory, target: np.ndarray, period_s: float, t_start: float = 0.0, tol: float = PHASE_TOL_CYCLES
) -> float:
    """Cycles after ``t_start`` until every phase stays within ``tol`` of ``target``.

    Returns ``inf`` if the pattern is not held at the end of the run.
    """
    if len(history.t_ref) == 0:
        return np.inf
    ok = np.all(np.abs(circular_diff(history.phase, target)) <= tol, axis=1)
    if not ok[-1]:
        return np.inf
    bad = np.nonzero(~ok)[0]
    first = 0 if len(bad) == 0 else bad[-1] + 1
    if first >= len(ok):
        return np.inf
    return max(0.0, float((history.t_ref[first] - t_start) / period_s))
