"""What the CPG commands measure (``hexcpg oscillator``, ``gait``, ``sweep``, ``tune``,
``transition``, ``map``), each as its data (the command's JSON) and its summary (its text)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .gaits import GaitSpec, gait_network, gait_spec
from .network import CPGNetwork, Trajectory, simulate
from .oscillator import KimuraParams, initial_state
from .report import analyse_run, long_run, single_amplitude, transient_exceeds_limit

GAIT_RECORD_DT_S = 2e-3  # gait samples its outputs every 2 ms


def seeded_state(seed: int | None) -> np.ndarray | None:
    """A random initial state of six oscillators from ``seed`` (None: Table 5.1's)."""
    return None if seed is None else initial_state(6, np.random.default_rng(seed))


def oscillator_run(p: KimuraParams, duration_s: float, dt: float, method: str) -> tuple[dict[str, Any], str]:
    """One oscillator of ``p`` for ``duration_s``: its period and amplitude beside Matsuoka's estimate."""
    from .analysis import measure_oscillation
    from .theory import matsuoka_period_s, predicts_oscillation

    tr = simulate(CPGNetwork(np.zeros((1, 1)), p), duration_s, x0=initial_state(6)[:1], dt=dt, method=method)
    o = measure_oscillation(tr.t, tr.y[:, 0])
    data = {
        "period_s": o.period_s if o.oscillates else None,
        "amplitude": o.amplitude,
        "oscillates": o.oscillates,
        "reason": o.reason,
        "matsuoka_predicts_oscillation": predicts_oscillation(p),
        "matsuoka_period_s": matsuoka_period_s(p),
        "params": vars(p),
    }
    if not o.oscillates:
        return data, f"does not oscillate: {o.reason}"
    return data, (
        f"oscillates: period {o.period_s:.4f} s, amplitude {o.amplitude:.4f}, "
        f"y > 0 for {100 * o.fraction_positive:.1f} % of the cycle "
        f"(Matsuoka 2011 estimate {matsuoka_period_s(p):.4f} s)"
    )


@dataclass(frozen=True)
class GaitRun:
    """A gait network's run (``trajectory``), what it really produces (``report``), and where its
    transient passed the health limit, the long run after it (``long``; the notes' G6)."""

    gait: str
    preset: str
    trajectory: Trajectory
    report: Any
    long: Any = None

    def to_dict(self) -> dict[str, Any]:
        data = dict(self.report.to_dict())
        if self.long is not None:
            data["long_run"] = self.long.to_dict()
        return data

    def summary(self) -> str:
        rep, lr = self.report, self.long
        word = "healthy" if rep.healthy else f"UNHEALTHY ({rep.reason})"
        after = ""
        if lr is not None:  # the run's own period and amplitude are the transient's: say what follows it
            word = f"UNHEALTHY (its transient passes the health limit: |y| {rep.amplitude:.0f})"
            level = f"after the transient {'bounded' if lr.bounded else 'unbounded'}: "
            size = f"period {lr.period_s:.3f} s, amplitude {lr.peak:.3f} ({lr.peak_ratio:.2f}x one oscillator)"
            t_end = float(self.trajectory.t[-1])
            after = f"\n  its {t_end:.0f} s run passed the health limit; the long run, {lr.describe()}"
        else:
            level = ""
            ratio = f"({rep.amplitude_ratio:.2f}x one oscillator)"
            size = f"period {rep.period_s:.3f} s, amplitude {rep.amplitude:.3f} {ratio}"
        return (
            f"{self.gait} gait, {self.preset} preset: {word}\n"
            f"  {level}{size}\n"
            f"  swing order {rep.order_text() or '-'}; settles in {rep.settle_cycles:.1f} cycles\n"
            f"  phase vs L1: " + ", ".join(f"{k} {v:.3f}" for k, v in rep.phase.items()) + "\n"
            f"  intended {rep.intended}: max phase error {rep.max_phase_error:.3f} cycle -> "
            + ("matches" if rep.matches_intended else "does NOT match")
            + after
        )


def gait_run(
    gait: str,
    preset: str,
    cycles: int,
    seed: int | None = None,
    sequence: str | None = None,
    progress: Callable[[float, float], None] | None = None,
) -> GaitRun:
    """The gait network of ``gait`` (or of one's own ``sequence``: groups in swing order, comma-
    separated, legs of a group joined by '+') for ``cycles`` cycles, analysed."""
    from .theory import run_length_s

    if sequence:
        spec = GaitSpec(gait, tuple(tuple(g.split("+")) for g in sequence.split(",")))
        net = gait_network(spec).with_params(time_scale=gait_network(gait).params.time_scale)
    else:
        net, spec = gait_network(gait, preset), gait_spec(gait, preset)
    x0 = seeded_state(seed)
    tr = simulate(net, run_length_s(net.params, cycles), x0=x0, record_dt=GAIT_RECORD_DT_S, progress=progress)
    rep = analyse_run(tr, spec, single_amplitude(net), gait, preset)
    lr = long_run(net, x0=seeded_state(seed)) if transient_exceeds_limit(rep) else None
    return GaitRun(gait, preset, tr, rep, lr)


def tune_report(r: Any, gait: str | None, preset: str) -> tuple[dict[str, Any], str]:
    """A :func:`~.tuning.tune` result as data and summary (``gait`` None: one oscillator)."""
    p = r.params
    data = {
        "tau": p.tau,
        "tau_prime": p.tau_prime,
        "beta": p.beta,
        "u0": p.u0,
        "w_fe": p.w_fe,
        "period_s": r.period_s,
        "amplitude": r.amplitude,
        "target_period_s": r.target_period_s,
        "target_amplitude": r.target_amplitude,
        "gait": gait,
        "first_guess_period_s": r.first_guess_period_s,
        "iterations": r.iterations,
        "converged": r.converged,
        "reason": r.reason,
    }
    what = "one oscillator" if gait is None else f"the {gait} network ({preset})"
    summary = (
        f"{what}: tau={p.tau:.5f} s, tau'={p.tau_prime:.5f} s, beta={p.beta:g}, "
        f"u0={p.u0:.5f}, w_fe={p.w_fe:g}\n  achieves period {r.period_s:.4f} s, amplitude "
        f"{r.amplitude:.4f} (first guess gave {r.first_guess_period_s:.4f} s; "
        f"{r.iterations} refinements)"
    )
    return data, summary + ("" if r.converged else f"\n  MISSED the target: {r.reason}")


def transition_report(r: Any) -> tuple[dict[str, Any], str]:
    """A :func:`~.transition.transition` result as data and summary."""
    data = {
        "from": r.from_gait,
        "to": r.to_gait,
        "settle_cycles": r.settle_cycles,
        "t_switch_s": r.t_switch_s,
        "max_output_jump": r.max_output_jump,
        "typical_output_step": r.typical_output_step,
        "continuous": r.continuity.continuous,
    }
    return data, (
        f"{r.from_gait} -> {r.to_gait}: settles in {r.settle_cycles:.2f} cycles; output jump "
        f"at the switch {r.max_output_jump:.4f} (largest step of the run {r.typical_output_step:.4f})"
    )


def map_report(beta: np.ndarray, w_fe: np.ndarray, m: Any) -> tuple[dict[str, Any], str]:
    """An :func:`~.sweep.oscillation_map` over ``beta`` x ``w_fe`` as data and summary."""
    data = {
        "beta": beta.tolist(),
        "w_fe": w_fe.tolist(),
        "oscillates": m.oscillates.tolist(),
        "predicted": m.predicted.tolist(),
        "agreement": m.agreement,
    }
    return data, (
        f"{m.oscillates.sum()} of {m.oscillates.size} grid points oscillate; "
        f"Matsuoka's conditions agree at {100 * m.agreement:.1f} % of them"
    )


def sweep_lines(param: str, res: Any) -> str:
    """A :func:`~.sweep.sweep` result, one line a value."""
    return "\n".join(
        f"{param} = {v:g}: "
        + (
            f"period {r.period_s:.4f} s, amplitude {r.amplitude:.4f}"
            if r.oscillates
            else f"no oscillation ({r.reason})"
        )
        for v, r in zip(res.values, res.results)
    )


__all__ = [
    "GaitRun",
    "gait_run",
    "map_report",
    "oscillator_run",
    "seeded_state",
    "sweep_lines",
    "transition_report",
    "tune_report",
]
