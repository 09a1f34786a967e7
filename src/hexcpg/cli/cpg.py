"""``oscillator``, ``gait``, ``sweep``, ``tune``, ``transition``, ``map``, ``track``: the CPG and one leg."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

import numpy as np

from ..budgets import MAX_GAIT_CYCLES, MAX_MAP_N
from ..cpg.gaits import GAIT_NAMES, PRESET_NAMES
from ..cpg.oscillator import (
    DEFAULT_DT_S,
    INTEGRATORS,
    THESIS_BETA,
    THESIS_TAU_PRIME_S,
    THESIS_TAU_S,
    THESIS_U0,
    THESIS_W_FE,
)
from ..cpg.sweep import SWEEP_PARAMS
from ..locomotion.tracking import LAWS
from .common import Add, emit, finite, progress, robot_of, seed_number, whole

if TYPE_CHECKING:
    from ..cpg.oscillator import KimuraParams


def _params(args: argparse.Namespace) -> KimuraParams:
    from ..cpg.oscillator import KimuraParams

    return KimuraParams(tau=args.tau, tau_prime=args.tau_prime, beta=args.beta, u0=args.u0, w_fe=args.wfe)


def cmd_oscillator(args: argparse.Namespace) -> None:
    from ..cpg.analysis import measure_oscillation
    from ..cpg.network import CPGNetwork, simulate
    from ..cpg.oscillator import initial_state
    from ..cpg.theory import matsuoka_period_s, predicts_oscillation

    p = _params(args)
    tr = simulate(
        CPGNetwork(np.zeros((1, 1)), p), args.duration, x0=initial_state(6)[:1], dt=args.dt, method=args.method
    )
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
    if o.oscillates:
        summary = (
            f"oscillates: period {o.period_s:.4f} s, amplitude {o.amplitude:.4f}, "
            f"y > 0 for {100 * o.fraction_positive:.1f} % of the cycle "
            f"(Matsuoka 2011 estimate {matsuoka_period_s(p):.4f} s)"
        )
    else:
        summary = f"does not oscillate: {o.reason}"
    emit(args, data, summary)


def _x0(seed: int | None) -> np.ndarray | None:
    from ..cpg.oscillator import initial_state

    return None if seed is None else initial_state(6, np.random.default_rng(seed))


def cmd_gait(args: argparse.Namespace) -> None:
    from ..cpg.gaits import gait_network, gait_spec
    from ..cpg.network import simulate
    from ..cpg.report import analyse_run, long_run, single_amplitude, transient_exceeds_limit
    from ..cpg.theory import run_length_s

    if args.sequence:
        from ..cpg.gaits import GaitSpec

        spec = GaitSpec(args.gait, tuple(tuple(g.split("+")) for g in args.sequence.split(",")))
        net = gait_network(spec)
        net = net.with_params(time_scale=gait_network(args.gait).params.time_scale)
    else:
        net = gait_network(args.gait, args.preset)
        spec = gait_spec(args.gait, args.preset)
    tr = simulate(
        net,
        run_length_s(net.params, args.cycles),
        x0=_x0(args.seed),
        record_dt=2e-3,
        progress=progress(f"{args.gait} ({args.preset})", not args.json),
    )
    rep = analyse_run(tr, spec, single_amplitude(net), args.gait, args.preset)
    data, after = rep.to_dict(), ""
    # what the notes measure (G6): the motion after a transient past the health limit
    lr = long_run(net, x0=_x0(args.seed)) if transient_exceeds_limit(rep) else None
    if lr is not None:
        data["long_run"] = lr.to_dict()
        after = f"\n  its {float(tr.t[-1]):.0f} s run passed the health limit; the long run, {lr.describe()}"
    if args.plot:
        from ..plotting import plot_network_output

        plot_network_output(
            tr.t,
            tr.y,
            args.plot,
            f"Output of CPG network for {args.gait} gait ({args.preset} preset)",
            last_s=min(tr.t[-1], 4 * rep.period_s) if rep.healthy else None,
        )
    word = "healthy" if rep.healthy else f"UNHEALTHY ({rep.reason})"
    if lr is not None:  # the run's own period and amplitude are the transient's: say what follows it
        word = f"UNHEALTHY (its transient passes the health limit: |y| {rep.amplitude:.0f})"
        level = f"after the transient {'bounded' if lr.bounded else 'unbounded'}: "
        size = f"period {lr.period_s:.3f} s, amplitude {lr.peak:.3f} ({lr.peak_ratio:.2f}x one oscillator)"
    else:
        level = ""
        size = f"period {rep.period_s:.3f} s, amplitude {rep.amplitude:.3f} ({rep.amplitude_ratio:.2f}x one oscillator)"
    summary = (
        f"{args.gait} gait, {args.preset} preset: {word}\n"
        f"  {level}{size}\n"
        f"  swing order {rep.order_text() or '-'}; settles in {rep.settle_cycles:.1f} cycles\n"
        f"  phase vs L1: " + ", ".join(f"{k} {v:.3f}" for k, v in rep.phase.items()) + "\n"
        f"  intended {rep.intended}: max phase error {rep.max_phase_error:.3f} cycle -> "
        + ("matches" if rep.matches_intended else "does NOT match")
        + after
    )
    emit(args, data, summary)


def cmd_sweep(args: argparse.Namespace) -> None:
    from ..cpg.sweep import sweep

    res = sweep(args.param, args.values, progress=progress(f"sweep {args.param}", not args.json))
    if args.plot:
        from ..plotting import plot_sweep

        plot_sweep(res.t, res.y, res.values, args.param, args.plot)
    lines = [
        f"{args.param} = {v:g}: "
        + (
            f"period {r.period_s:.4f} s, amplitude {r.amplitude:.4f}"
            if r.oscillates
            else f"no oscillation ({r.reason})"
        )
        for v, r in zip(res.values, res.results)
    ]
    emit(args, res.to_dict(), "\n".join(lines))


def cmd_tune(args: argparse.Namespace) -> None:
    from ..cpg.gaits import gait_network
    from ..cpg.tuning import tune

    net = None if args.gait is None else gait_network(args.gait, args.preset)
    r = tune(args.period, args.amplitude, net)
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
        "gait": args.gait,
        "first_guess_period_s": r.first_guess_period_s,
        "iterations": r.iterations,
        "converged": r.converged,
        "reason": r.reason,
    }
    what = "one oscillator" if args.gait is None else f"the {args.gait} network ({args.preset})"
    summary = (
        f"{what}: tau={p.tau:.5f} s, tau'={p.tau_prime:.5f} s, beta={p.beta:g}, "
        f"u0={p.u0:.5f}, w_fe={p.w_fe:g}\n  achieves period {r.period_s:.4f} s, amplitude "
        f"{r.amplitude:.4f} (first guess gave {r.first_guess_period_s:.4f} s; "
        f"{r.iterations} refinements)"
    )
    if not r.converged:
        summary += f"\n  MISSED the target: {r.reason}"
    emit(args, data, summary)
    if not r.converged:
        raise SystemExit(1)


def cmd_transition(args: argparse.Namespace) -> None:
    from ..cpg.transition import transition

    r = transition(args.from_gait, args.to_gait, args.preset, x0=_x0(args.seed))
    if args.plot:
        from ..plotting import plot_network_output

        plot_network_output(
            r.t,
            r.y,
            args.plot,
            f"Gait transition {r.from_gait} -> {r.to_gait}",
            last_s=r.t[-1] - r.t_switch_s + 6.0,
            switch_s=r.t_switch_s,
        )
    data = {
        "from": r.from_gait,
        "to": r.to_gait,
        "settle_cycles": r.settle_cycles,
        "t_switch_s": r.t_switch_s,
        "max_output_jump": r.max_output_jump,
        "typical_output_step": r.typical_output_step,
        "continuous": r.continuity.continuous,
    }
    summary = (
        f"{r.from_gait} -> {r.to_gait}: settles in {r.settle_cycles:.2f} cycles; output jump "
        f"at the switch {r.max_output_jump:.4f} (largest step of the run {r.typical_output_step:.4f})"
    )
    emit(args, data, summary)


def cmd_map(args: argparse.Namespace) -> None:
    from ..cpg.oscillator import KimuraParams
    from ..cpg.sweep import oscillation_map
    from ..cpg.theory import oscillation_bounds

    beta = np.linspace(args.beta_min, args.beta_max, args.n)
    w_fe = np.linspace(args.wfe_min, args.wfe_max, args.n)
    bar = progress("oscillation map", not args.json)
    m = oscillation_map(list(beta), list(w_fe), progress=lambda i, n: bar(i, n))
    if args.plot:
        from ..plotting import plot_oscillation_map

        bounds = np.array([oscillation_bounds(KimuraParams(beta=b)) for b in beta])
        plot_oscillation_map(beta, w_fe, m.period_s, bounds[:, 0], bounds[:, 1], args.plot)
    data = {
        "beta": beta.tolist(),
        "w_fe": w_fe.tolist(),
        "oscillates": m.oscillates.tolist(),
        "predicted": m.predicted.tolist(),
        "agreement": m.agreement,
    }
    emit(
        args,
        data,
        f"{m.oscillates.sum()} of {m.oscillates.size} grid points oscillate; "
        f"Matsuoka's conditions agree at {100 * m.agreement:.1f} % of them",
    )


def cmd_track(args: argparse.Namespace) -> None:
    from ..experiments.tracking_scenario import SCENARIO_DT_S, track_section_5_3
    from ..locomotion.tracking import TrackingParams

    dt = SCENARIO_DT_S if args.dt is None else args.dt
    tracking = TrackingParams(law=args.law, dt=dt, gain=args.gain, null_gain=args.k0)
    res = track_section_5_3(tracking=tracking, robot=robot_of(args))
    if args.plot:
        from ..plotting import plot_tracking_log

        lg = res.log
        plot_tracking_log(
            lg, args.plot, leg=res.leg, title=f"Section 5.3, one leg (L1), law {res.law}, dt {res.dt_s:g} s"
        )
    d = res.to_dict()
    emit(
        args,
        d,
        f"Section 5.3 with the {res.law} law (dt {res.dt_s:g} s): converges in "
        f"{res.converge_time_s:.3f} s (thesis 0.3 s); retract |e| <= "
        f"{1e3 * res.retract_error_max_m:.4f} mm (thesis 0.5 mm); |theta3| <= "
        f"{res.joint3_max_abs_rad:.2e} rad; {res.saturated_ticks} saturated ticks"
        + ("" if res.meets_thesis else "; does NOT meet the thesis's figures"),
    )


def add_oscillator(add: Add) -> None:
    p = add("oscillator", "period and amplitude of one Kimura oscillator (eq. 3.2)")
    p.add_argument("--tau", type=finite("--tau"), default=THESIS_TAU_S, help="s (default %(default)s)")
    p.add_argument(
        "--tau-prime", type=finite("--tau-prime"), default=THESIS_TAU_PRIME_S, help="s (default %(default)s)"
    )
    p.add_argument("--beta", type=finite("--beta"), default=THESIS_BETA, help="(default %(default)s)")
    p.add_argument("--u0", type=finite("--u0"), default=THESIS_U0, help="(default %(default)s)")
    p.add_argument("--wfe", type=finite("--wfe"), default=THESIS_W_FE, help="(default %(default)s)")
    p.add_argument("--method", choices=INTEGRATORS, default="euler", help="fixed-step integrator")
    p.add_argument("--dt", type=finite("--dt"), default=DEFAULT_DT_S, help="s (default %(default)s)")
    p.add_argument("--duration", type=finite("--duration"), default=30.0, help="s (default %(default)s)")
    p.set_defaults(func=cmd_oscillator)


def add_gait(add: Add) -> None:
    p = add("gait", "simulate a gait network and report what it really produces")
    p.add_argument("gait", choices=GAIT_NAMES)
    p.add_argument("--preset", choices=PRESET_NAMES, default="default", help="CPG preset")
    p.add_argument("--seed", type=seed_number, default=None, help="random initial state (default: Table 5.1's)")
    p.add_argument(
        "--sequence",
        metavar="LEGS",
        default=None,
        help="design your own gait: groups in swing order, comma-separated, legs of a group "
        "joined by '+', e.g. L3,L2,L1,R3,R2,R1 or L1+R2,L3+R1,L2+R3",
    )
    p.add_argument(
        "--cycles",
        type=whole("--cycles", 1, MAX_GAIT_CYCLES, " (about 1 GB of samples)"),
        default=30,
        help="cycles to simulate (default %(default)s)",
    )
    p.add_argument("--plot", metavar="FILE", help="write the six outputs (like Figs. 5.1-5.3)")
    p.set_defaults(func=cmd_gait)


def add_sweep(add: Add) -> None:
    p = add("sweep", "single-parameter analysis of one oscillator (thesis Ch. 3.2)")
    p.add_argument("param", choices=SWEEP_PARAMS)
    p.add_argument("values", nargs="+", type=finite("value"))
    p.add_argument("--plot", metavar="FILE", help="output vs time, one trace per value (Figs. 3.2-3.6)")
    p.set_defaults(func=cmd_sweep)


def add_tune(add: Add) -> None:
    p = add("tune", "parameters that give a target period (and amplitude)")
    p.add_argument("--period", type=finite("--period"), required=True, help="target period, s")
    p.add_argument("--amplitude", type=finite("--amplitude"), default=None, help="target peak of y")
    p.add_argument("--gait", choices=GAIT_NAMES, default=None, help="tune a coupled gait network")
    p.add_argument("--preset", choices=PRESET_NAMES, default="default", help="CPG preset")
    p.set_defaults(func=cmd_tune)


def add_transition(add: Add) -> None:
    p = add("transition", "switch gaits while running and measure the settling")
    p.add_argument("from_gait", choices=GAIT_NAMES, metavar="FROM")
    p.add_argument("to_gait", choices=GAIT_NAMES, metavar="TO")
    p.add_argument("--preset", choices=PRESET_NAMES, default="default", help="CPG preset")
    p.add_argument("--seed", type=seed_number, default=None, help="random initial state (default: Table 5.1's)")
    p.add_argument("--plot", metavar="FILE", help="the six outputs around the switch")
    p.set_defaults(func=cmd_transition)


def add_map(add: Add) -> None:
    p = add("map", "where the oscillator oscillates over (beta, w_fe), against Matsuoka's conditions")
    p.add_argument("--beta-min", type=finite("--beta-min"), default=0.0, help="adaptation gain, lowest")
    p.add_argument("--beta-max", type=finite("--beta-max"), default=10.0, help="adaptation gain, highest")
    p.add_argument("--wfe-min", type=finite("--wfe-min"), default=0.0, help="mutual inhibition, lowest")
    p.add_argument("--wfe-max", type=finite("--wfe-max"), default=6.0, help="mutual inhibition, highest")
    p.add_argument(
        "--n", type=whole("--n", 2, MAX_MAP_N, " (about 6 min of work)"), default=25, help="grid points per axis"
    )
    p.add_argument("--plot", metavar="FILE", help="period over the grid, with Matsuoka's bounds")
    p.set_defaults(func=cmd_map)


def add_track(add: Add) -> None:
    p = add("track", "one leg tracks one 2 s tripod cycle (thesis Section 5.3)")
    p.add_argument("--law", choices=LAWS, default="thesis", help="tracking law (default %(default)s)")
    p.add_argument("--dt", type=finite("--dt"), default=None, help="sample time, s (default 1e-4)")
    p.add_argument("--gain", type=finite("--gain"), default=None, help="K = gain * I (default: per law)")
    p.add_argument("--k0", type=finite("--k0"), default=None, help="null-space gain k0, 1/s")
    p.add_argument(
        "--robot", metavar="NAME|TOML", default=None, help="shipped robot or description file (default thesis-hexapod)"
    )
    p.add_argument("--plot", metavar="FILE", help="errors, joint velocities and angles, foot path")
    p.set_defaults(func=cmd_track)
