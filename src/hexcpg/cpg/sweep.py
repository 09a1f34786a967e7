"""Single-parameter analysis (thesis Ch. 3.2) and the oscillation map over (beta, w_fe).

A sweep runs one uncoupled oscillator per value, all in one batch simulation, and
measures period, amplitude and whether it oscillates.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError, UnknownNameError
from .analysis import Oscillation, measure_oscillation
from .network import CPGNetwork, simulate
from .oscillator import DEFAULT_DT_S, KimuraParams, initial_state
from .theory import oscillation_bounds

SWEEP_PARAMS = ("u0", "beta", "w_fe", "tau", "tau_prime")
# Thesis 3.2.1 lists u0 in {-1, 0, 1, 2, 4}; it prints no values for the others, so these
# bracket the Table 5.1 value by the same kind of factors.
THESIS_SWEEP_VALUES = {
    "u0": (-1.0, 0.0, 1.0, 2.0, 4.0),
    "beta": (1.0, 2.5, 5.0, 7.5, 10.0),
    "w_fe": (0.5, 1.0, 1.5, 2.0, 3.0),
    "tau": (0.02, 0.04, 0.08, 0.16, 0.3),
    "tau_prime": (0.15, 0.3, 0.6, 1.2, 2.4),
}
SWEEP_DURATION_S = 30.0
RECORD_DT_S = 2e-3
# A sweep steps at min(dt, tau_eff / 4) for every value: a tiny tau makes a tiny step. 1.2e8
# steps took 15 s (`/usr/bin/time hexcpg sweep tau 1e-6`, 2 loaded cores, 2026-12-17), so this
# keeps a sweep to seconds (and the same 5e7 steps as hexcpg oscillator's MAX_OSCILLATOR_STEPS).
MAX_SWEEP_STEPS = 50_000_000
SWEEP_STEP_PER_TAU = 0.25  # the sweep's step, a share of tau_eff (network._check_dt allows 0.5)


@dataclass(frozen=True)
class SweepResult:
    """One parameter varied over ``values``, the others at ``base``.

    Attributes
    ----------
    param : swept parameter name.  values : (V,) swept values.
    results : one :class:`Oscillation` per value.
    t : (T,) s.  y : (T, V) outputs, one trace per value.
    """

    param: str
    values: np.ndarray
    results: tuple[Oscillation, ...]
    t: np.ndarray
    y: np.ndarray

    def to_dict(self) -> dict:
        def f(x):
            return None if not np.isfinite(x) else float(x)

        return {
            "param": self.param,
            "results": [
                {
                    "value": float(v),
                    "period_s": f(r.period_s),
                    "amplitude": f(r.amplitude),
                    "oscillates": bool(r.oscillates),
                    "reason": r.reason,
                }
                for v, r in zip(self.values, self.results)
            ],
        }


def _check_param(param: str) -> None:
    if param not in SWEEP_PARAMS:
        raise UnknownNameError("parameter", param, SWEEP_PARAMS)


def sweep(
    param: str,
    values: Sequence[float] | np.ndarray,
    base: KimuraParams | None = None,
    duration_s: float = SWEEP_DURATION_S,
    dt: float = DEFAULT_DT_S,
    progress: Callable[[float, float], None] | None = None,
) -> SweepResult:
    """Simulate one oscillator per value of ``param`` from the Table 5.1 initial state."""
    _check_param(param)
    base = base or KimuraParams()
    vals = np.asarray([float(v) for v in values])
    if vals.size == 0:
        raise ParameterError("values", [], "at least one value")
    nets = [CPGNetwork(np.zeros((1, 1)), base.replace(**{param: float(v)})) for v in vals]
    for v, net in zip(vals, nets):  # the step budget, per value, before anything runs
        if duration_s / min(dt, SWEEP_STEP_PER_TAU * net.params.tau_eff) > MAX_SWEEP_STEPS:
            low = duration_s / MAX_SWEEP_STEPS / SWEEP_STEP_PER_TAU / base.time_scale
            raise ParameterError(
                param,
                float(v),
                f">= {low:g} s: the sweep steps at tau/4 and a {duration_s:g} s sweep takes at most "
                f"{MAX_SWEEP_STEPS:.0e} steps",
            )
    dt = min([dt] + [SWEEP_STEP_PER_TAU * n.params.tau_eff for n in nets])
    x0 = np.broadcast_to(initial_state(6)[:1], (len(nets), 1, 4))
    tr = simulate(nets, duration_s, x0=x0, dt=dt, record_dt=max(dt, RECORD_DT_S), progress=progress)
    y = tr.y[:, :, 0]
    results = tuple(measure_oscillation(tr.t, y[:, k]) for k in range(len(vals)))
    return SweepResult(param, vals, results, tr.t, y)


@dataclass(frozen=True)
class OscillationMap:
    """Whether the oscillator oscillates over a (beta, w_fe) grid.

    Attributes
    ----------
    beta : (B,).  w_fe : (W,).
    oscillates : (B, W) bool, simulated.  predicted : (B, W) bool, Matsuoka's conditions.
    period_s : (B, W) s, nan where it does not oscillate.
    """

    beta: np.ndarray
    w_fe: np.ndarray
    oscillates: np.ndarray
    predicted: np.ndarray
    period_s: np.ndarray

    @property
    def agreement(self) -> float:
        """Fraction of grid points where simulation and theory agree."""
        return float(np.mean(self.oscillates == self.predicted))


def oscillation_map(
    beta: Sequence[float],
    w_fe: Sequence[float],
    base: KimuraParams | None = None,
    duration_s: float = SWEEP_DURATION_S,
    dt: float = DEFAULT_DT_S,
    progress: Callable[[int, int], None] | None = None,
) -> OscillationMap:
    """Simulate the grid row by row (one batch per beta) and compare with theory."""
    base = base or KimuraParams()
    b, w = np.asarray(beta, float), np.asarray(w_fe, float)
    osc = np.zeros((len(b), len(w)), bool)
    pred = np.zeros_like(osc)
    per = np.full(osc.shape, np.nan)
    for i, bv in enumerate(b):
        row = sweep("w_fe", w, base.replace(beta=float(bv)), duration_s, dt)
        for j, r in enumerate(row.results):
            osc[i, j] = r.oscillates
            per[i, j] = r.period_s if r.oscillates else np.nan
            lo, hi = oscillation_bounds(base.replace(beta=float(bv), w_fe=float(w[j])))
            pred[i, j] = lo < w[j] < hi and base.u0 > 0
        if progress:
            progress(i + 1, len(b))
    return OscillationMap(b, w, osc, pred, per)


# A trend is a claim about how a quantity moves along the swept values: it needs at least this
# many oscillating values (two points always make a "trend"; np.all over an empty difference
# would pass vacuously).
MIN_TREND_VALUES = 3


@dataclass(frozen=True)
class TrendCheck:
    """One claim of thesis Ch. 3.2 checked against a sweep.

    Attributes
    ----------
    section, claim : the thesis's section and what it says.
    measured : the values, each with its period and amplitude, or "no oscillation".
    holds : the trend holds over the oscillating values, and there are at least
        :data:`MIN_TREND_VALUES` of them.
    n_oscillating, n_values : how many of the swept values (of the claim's range) oscillate.
    """

    section: str
    claim: str
    measured: str
    holds: bool
    n_oscillating: int
    n_values: int


def monotone_trend(
    values: Sequence[float] | np.ndarray, results: Sequence[Oscillation], quantity: str, sign: int
) -> tuple[bool, int]:
    """Whether ``quantity`` ("period_s" or "amplitude") strictly rises (``sign`` +1) or falls (-1)
    with the value over the oscillating results, and how many oscillate; fewer than
    :data:`MIN_TREND_VALUES` oscillating values never hold."""
    ok = [(v, getattr(r, quantity)) for v, r in sorted(zip(values, results), key=lambda p: p[0]) if r.oscillates]
    if len(ok) < MIN_TREND_VALUES:
        return False, len(ok)
    q = np.array([x for _, x in ok])
    return bool(np.all(sign * np.diff(q) > 0)), len(ok)


def _counted(n_osc: int, n: int, text: str) -> str:
    """``text``, led by how many values oscillate when not all do."""
    if n_osc == n:
        return f"all {n} values oscillate; {text}"
    return f"{n_osc} of {n} values oscillate (a trend needs {MIN_TREND_VALUES}); {text}"


def check_thesis_trends(base: KimuraParams | None = None) -> list[TrendCheck]:
    """Sweep every parameter over :data:`THESIS_SWEEP_VALUES` and test each stated trend."""
    out = []
    s = {p: sweep(p, v, base) for p, v in THESIS_SWEEP_VALUES.items()}

    def fmt(p):
        return "; ".join(
            f"{p}={v:g}: " + (f"T={r.period_s:.3f} s, A={r.amplitude:.3f}" if r.oscillates else "no oscillation")
            for v, r in zip(s[p].values, s[p].results)
        )

    live = [(x, r) for x, r in zip(s["u0"].values, s["u0"].results) if x > 0]  # the claims' range: u0 > 0
    n_live = sum(r.oscillates for _, r in live)
    T = np.array([r.period_s for _, r in live if r.oscillates])
    ratio = np.array([r.amplitude / x for x, r in live if r.oscillates])
    enough = n_live == len(live) and n_live >= MIN_TREND_VALUES
    spread_T = float(np.ptp(T) / np.mean(T)) if n_live else float("nan")
    spread_A = float(np.ptp(ratio) / np.mean(ratio)) if n_live else float("nan")
    out.append(
        TrendCheck(
            "3.2.1",
            "u0 has no relation with the period",
            _counted(n_live, len(live), f"period spread {100 * spread_T:.3f} % over u0 > 0; " + fmt("u0")),
            bool(enough and spread_T < 0.01),
            n_live,
            len(live),
        )
    )
    out.append(
        TrendCheck(
            "3.2.1",
            "u0 mainly determines the amplitude (A proportional to u0)",
            _counted(n_live, len(live), f"A/u0 = {', '.join(f'{a:.4f}' for a in ratio)} over u0 > 0"),
            bool(enough and spread_A < 0.01),
            n_live,
            len(live),
        )
    )
    dead = [r for x, r in zip(s["u0"].values, s["u0"].results) if x <= 0]
    out.append(
        TrendCheck(
            "3.2.1",
            "u0 <= 0: the output goes to 0",
            ", ".join(f"peak |y| late = {r.amplitude:.2e}" for r in dead),
            bool(dead) and all((not r.oscillates) and r.amplitude < 1e-3 for r in dead),
            sum(r.oscillates for r in dead),
            len(dead),
        )
    )
    claims = [("beta", "3.2.2", "period_s", -1), ("beta", "3.2.2", "amplitude", -1)]
    claims += [("w_fe", "3.2.3", "period_s", 1), ("w_fe", "3.2.3", "amplitude", 1)]
    claims += [("tau", "3.2.4", "period_s", 1), ("tau_prime", "3.2.5", "period_s", 1)]
    for p, sec, quantity, sign in claims:
        holds, n_osc = monotone_trend(s[p].values, s[p].results, quantity, sign)
        word = {"period_s": "period", "amplitude": "amplitude"}[quantity]
        what = "smaller" if sign < 0 else "larger"
        n = len(s[p].values)
        out.append(
            TrendCheck(sec, f"larger {p}: the {word} becomes {what}", _counted(n_osc, n, fmt(p)), holds, n_osc, n)
        )
    return out
