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
