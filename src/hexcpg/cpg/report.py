"""What a gait network really produces: :class:`GaitReport`.

The report is measured, never assumed: the network is simulated from a given initial
state and every number comes from the simulated outputs (see :mod:`.analysis`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..legs import LEG_NAMES
from .analysis import (
    AMPLITUDE_RATIO_LIMITS,
    PERIODIC_REL_TOL,
    PHASE_TOL_CYCLES,
    RUNAWAY_LIMIT,
    circular_diff,
    measure_oscillation,
    phase_history,
    settle_cycles,
)
from .gaits import GaitSpec, format_groups
from .network import CPGNetwork, Trajectory, simulate
from .oscillator import DEFAULT_DT_S, initial_state
from .theory import run_length_s

# A gait is simulated for at least this many of its cycles.
REPORT_CYCLES = 40


@dataclass(frozen=True)
class GaitReport:
    """Measured behaviour of a gait network.

    Attributes
    ----------
    gait, preset : labels.
    healthy : bounded, periodic, every leg at one period, amplitude within a factor 2 of a
        single oscillator's.
    reason : why not healthy ("" if healthy).
    period_s : s, L1's period over the last cycles.
    amplitude : peak of y over all legs in the last cycles.
    amplitude_ratio : amplitude / the peak of one uncoupled oscillator of the same params.
    phase : leg -> swing onset after L1's, cycles in [0, 1).
    order : groups of legs within the phase tolerance of each other, in swing order from L1.
    swing_fraction : leg -> fraction of the cycle with y > 0 (the thesis's swing rule).
    settle_cycles : cycles until every phase stays within 0.05 of its final value.
    intended : the pattern compared against (the design, or the thesis's text).
    intended_phase : leg -> intended phase.
    max_phase_error : cycles, the largest |phase - intended_phase|.
    matches_intended : healthy and max_phase_error <= 0.05.
    """

    gait: str
    preset: str
    healthy: bool
    reason: str
    period_s: float
    amplitude: float
    amplitude_ratio: float
    phase: dict[str, float]
    order: list[list[str]]
    swing_fraction: dict[str, float]
    settle_cycles: float
    intended: str
    intended_phase: dict[str, float]
    max_phase_error: float
    matches_intended: bool

    def order_text(self) -> str:
        """E.g. ``"{L1 L3 R2} -> {L2 R3 R1}"``."""
        return format_groups(self.order)

    def to_dict(self) -> dict:
        """JSON-ready; non-finite numbers become None."""

        def clean(v):
            if isinstance(v, float) and not np.isfinite(v):
                return None
            if isinstance(v, dict):
                return {k: clean(x) for k, x in v.items()}
            if isinstance(v, list):
                return [clean(x) for x in v]
            return v

        return {k: clean(v) for k, v in asdict(self).items()}


def single_amplitude(network: CPGNetwork, dt: float = DEFAULT_DT_S) -> float:
    """Peak y of one uncoupled oscillator with the network's parameters."""
    one = CPGNetwork(np.zeros((1, 1)), network.params)
    tr = simulate(one, run_length_s(network.params, REPORT_CYCLES) / 2, x0=initial_state(6)[:1], dt=dt)
    return measure_oscillation(tr.t, tr.y[:, 0]).amplitude


def group_by_phase(phase: np.ndarray, tol: float = PHASE_TOL_CYCLES) -> list[list[int]]:
    """Cluster legs whose phases lie within ``tol`` of each other; order from L1's group."""
    order = np.argsort(phase, kind="stable")
    groups: list[list[int]] = []
    for i in order:
        if groups and abs(circular_diff(phase[i], phase[groups[-1][0]])) <= tol:
            groups[-1].append(int(i))
        else:
            groups.append([int(i)])
    if len(groups) > 1 and abs(circular_diff(phase[groups[-1][0]], phase[groups[0][0]])) <= tol:
        groups[0] = groups.pop() + groups[0]
    start = next(k for k, g in enumerate(groups) if 0 in g)
    return groups[start:] + groups[:start]


def analyse_run(tr: Trajectory, intended: GaitSpec, single_amp: float, gait: str = "", preset: str = "") -> GaitReport:
    """Build a :class:`GaitReport` from a simulated (T, 6) run."""
    y = tr.y
    osc = [measure_oscillation(tr.t, y[:, i]) for i in range(y.shape[1])]
    target = intended.target_phase()
    nan_legs = {leg: float("nan") for leg in LEG_NAMES}
    reason = next((f"{LEG_NAMES[i]}: {o.reason}" for i, o in enumerate(osc) if not o.oscillates), "")
    if reason:
        return GaitReport(
            gait,
            preset,
            False,
            reason,
            float("nan"),
            float(np.max(np.abs(y))) if np.all(np.isfinite(y)) else float("inf"),
            float("nan"),
            nan_legs,
            [],
            nan_legs,
            float("inf"),
            intended.describe(),
            dict(zip(LEG_NAMES, map(float, target))),
            float("nan"),
            False,
        )
    period = osc[0].period_s
    periods = np.array([o.period_s for o in osc])
    amp = float(max(o.amplitude for o in osc))
    ratio = amp / single_amp
    hist = phase_history(tr.t, y)
    if len(hist.phase) == 0:
        reason = "no cycle in which every leg swings once"
        phase = np.full(len(LEG_NAMES), np.nan)
    else:
        phase = hist.phase[-1]
    if not reason and np.max(np.abs(periods - period)) > PERIODIC_REL_TOL * period:
        reason = "legs oscillate at different periods: " + ", ".join(
            f"{leg} {p:.3f} s" for leg, p in zip(LEG_NAMES, periods)
        )
    if not reason and not (AMPLITUDE_RATIO_LIMITS[0] <= ratio <= AMPLITUDE_RATIO_LIMITS[1]):
        reason = (
            f"amplitude {amp:.3g} is {ratio:.2f}x a single oscillator's {single_amp:.3g}; "
            f"allowed {AMPLITUDE_RATIO_LIMITS[0]}x to {AMPLITUDE_RATIO_LIMITS[1]}x"
        )
    if not reason and np.max(np.abs(y)) > RUNAWAY_LIMIT:
        reason = "the output runs away"
    healthy = reason == ""
    settle = settle_cycles(hist, phase, period) if np.all(np.isfinite(phase)) else float("inf")
    err = float(np.max(np.abs(circular_diff(phase, target))))
    groups = group_by_phase(phase) if np.all(np.isfinite(phase)) else []
    return GaitReport(
        gait=gait,
        preset=preset,
        healthy=healthy,
        reason=reason,
        period_s=float(period),
        amplitude=amp,
        amplitude_ratio=float(ratio),
        phase={leg: round(float(p), 4) for leg, p in zip(LEG_NAMES, phase)},
        order=[[LEG_NAMES[i] for i in g] for g in groups],
        swing_fraction={leg: round(o.fraction_positive, 4) for leg, o in zip(LEG_NAMES, osc)},
        settle_cycles=float(settle),
        intended=intended.describe(),
        intended_phase={leg: round(float(p), 4) for leg, p in zip(LEG_NAMES, target)},
        max_phase_error=err,
        matches_intended=healthy and err <= PHASE_TOL_CYCLES,
    )


def gait_report(
    network: CPGNetwork,
    intended: GaitSpec,
    x0: np.ndarray | None = None,
    gait: str = "",
    preset: str = "",
    dt: float = DEFAULT_DT_S,
    cycles: int = REPORT_CYCLES,
) -> GaitReport:
    """Simulate ``network`` from ``x0`` (default Table 5.1) and report what it does."""
    tr = simulate(network, run_length_s(network.params, cycles), x0=x0, dt=dt, record_dt=max(dt, 2e-3))
    return analyse_run(tr, intended, single_amplitude(network, dt), gait, preset)


# The long run of a network: how long, and how much of its start is left out as transient.
LONG_RUN_S = 600.0
LONG_RUN_TRANSIENT_S = 60.0
# |y| below this counts as quiet (between the bursts of a relaxation oscillation).
QUIET_Y = 0.01


@dataclass(frozen=True)
class LongRun:
    """What a network does after its transient, over a long run (thesis-notes G6).

    Attributes
    ----------
    duration_s, transient_s : s, the run and the start left out.
    bounded : every output finite and below :data:`~hexcpg.cpg.analysis.RUNAWAY_LIMIT` after the transient.
    peak_transient, peak : max |y| during the transient, and after it.
    peak_ratio : ``peak`` / the peak of one uncoupled oscillator of the same parameters.
    period_s : median time between L1's upward zero crossings after the transient (nan if < 3).
    period_spread : (max - min) / median of those intervals.
    quiet_fraction : share of the time after the transient with |y_L1| < :data:`QUIET_Y`.
    groups : legs whose outputs correlate > 0.99 with each other, in LEG_NAMES order of
        their first member.
    anti_phase : whether there are two groups and they correlate < -0.99 (a tripod's halves).
    """

    duration_s: float
    transient_s: float
    bounded: bool
    peak_transient: float
    peak: float
    peak_ratio: float
    period_s: float
    period_spread: float
    quiet_fraction: float
    groups: list[list[str]]
    anti_phase: bool

    def to_dict(self) -> dict:
        """JSON-ready; non-finite numbers become None."""
        return {k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in asdict(self).items()}

    def describe(self) -> str:
        """One line: what the network does after its transient (the words of thesis-notes G6)."""
        head = (
            f"over {self.duration_s:.0f} s, after its {self.transient_s:.0f} s transient "
            f"(peak |y| {self.peak_transient:.0f})"
        )
        if not self.bounded:
            return f"{head}: unbounded (peak |y| {self.peak:.3g}, the limit {RUNAWAY_LIMIT:g})"
        period = (
            f"every {self.period_s:.3f} s (spread {100 * self.period_spread:.2f} %)"
            if np.isfinite(self.period_s)
            else "no period"
        )
        groups = " / ".join("{" + " ".join(g) + "}" for g in self.groups) or "-"
        return (
            f"{head}: bounded, bursts of |y| up to {self.peak:.0f} ({self.peak_ratio:.0f}x one oscillator) {period}, "
            f"at rest (|y| < {QUIET_Y:g}) {100 * self.quiet_fraction:.0f} % of the time, legs grouped {groups}"
            + (", in anti-phase" if self.anti_phase else "")
        )


def transient_exceeds_limit(report: GaitReport) -> bool:
    """Whether a run's output passed the health limit (:data:`RUNAWAY_LIMIT`): then only a
    :func:`long_run` says whether it settles after its transient, and into what."""
    return not np.isfinite(report.amplitude) or report.amplitude > RUNAWAY_LIMIT


def long_run(
    network: CPGNetwork,
    duration_s: float = LONG_RUN_S,
    transient_s: float = LONG_RUN_TRANSIENT_S,
    x0: np.ndarray | None = None,
    dt: float = DEFAULT_DT_S,
) -> LongRun:
    """Simulate ``network`` for ``duration_s`` from ``x0`` (default Table 5.1) and characterise
    what it does after ``transient_s``: bounded or not, its period, amplitude and leg grouping."""
    from .analysis import crossing_times

    tr = simulate(network, duration_s, x0=x0, dt=dt, record_dt=max(dt, 2e-3))
    after = tr.t >= transient_s
    y, t = tr.y[after], tr.t[after]
    finite = bool(np.all(np.isfinite(tr.y)))
    peak_tr = float(np.max(np.abs(tr.y[~after]))) if finite and (~after).any() else float("inf")
    peak = float(np.max(np.abs(y))) if finite else float("inf")
    bounded = finite and peak < RUNAWAY_LIMIT
    period, spread = float("nan"), float("nan")
    groups: list[list[str]] = []
    anti = False
    if finite:
        d = np.diff(crossing_times(t, y[:, 0]))
        if len(d) >= 2:
            period = float(np.median(d))
            spread = float((d.max() - d.min()) / period)
        if np.all(np.std(y, axis=0) > 0):
            c = np.corrcoef(y.T)
            left = list(range(y.shape[1]))
            idx: list[list[int]] = []
            while left:
                g = [j for j in left if c[left[0], j] > 0.99]
                idx.append(g)
                left = [j for j in left if j not in g]
            groups = [[LEG_NAMES[j] for j in g] for g in idx]
            anti = len(idx) == 2 and bool(np.all(c[np.ix_(idx[0], idx[1])] < -0.99))
    return LongRun(
        duration_s=float(duration_s),
        transient_s=float(transient_s),
        bounded=bounded,
        peak_transient=peak_tr,
        peak=peak,
        peak_ratio=peak / single_amplitude(network, dt),
        period_s=period,
        period_spread=spread,
        quiet_fraction=float(np.mean(np.abs(y[:, 0]) < QUIET_Y)) if finite else float("nan"),
        groups=groups,
        anti_phase=anti,
    )


# Coupling gains of the sweep over the printed matrices (issue 11): 0.1 to 1 in steps of 0.1.
COUPLING_GAINS = tuple(round(0.1 * k, 1) for k in range(1, 11))


@dataclass(frozen=True)
class CouplingPoint:
    """One gain of :func:`coupling_sweep`: the network with weights ``gain * W`` and its report."""

    gain: float
    report: GaitReport


def coupling_sweep(
    gait: str, preset: str = "thesis", gains: tuple[float, ...] = COUPLING_GAINS, cycles: int = REPORT_CYCLES
) -> list[CouplingPoint]:
    """Scale a gait's weight matrix by each gain and report what the network does (from Table 5.1's state).

    Shows where a printed matrix changes its pattern or becomes healthy (thesis-notes G8).
    """
    from .gaits import gait_network, gait_spec

    net = gait_network(gait, preset)
    spec = gait_spec(gait, preset)
    out = []
    for g in gains:
        scaled = CPGNetwork(float(g) * np.asarray(net.weights), net.params)
        out.append(CouplingPoint(float(g), gait_report(scaled, spec, gait=gait, preset=preset, cycles=cycles)))
    return out
