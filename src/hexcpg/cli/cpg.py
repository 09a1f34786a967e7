"""``oscillator``, ``gait``, ``sweep``, ``tune``, ``transition``, ``map``, ``track``: the CPG and one leg."""

from __future__ import annotations

import argparse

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
from ..experiments.progress import progress
from ..locomotion.tracking import LAWS
from .common import Add, add_robot_option, emit, finite, robot_of, seed_number, whole


def cmd_oscillator(args: argparse.Namespace) -> None:
    from ..cpg.oscillator import KimuraParams
    from ..cpg.runs import oscillator_run

    p = KimuraParams(tau=args.tau, tau_prime=args.tau_prime, beta=args.beta, u0=args.u0, w_fe=args.wfe)
    emit(args, *oscillator_run(p, args.duration, args.dt, args.method))


def cmd_gait(args: argparse.Namespace) -> None:
    from ..cpg.runs import gait_run

    bar = progress(f"{args.gait} ({args.preset})", not args.json)
    run = gait_run(args.gait, args.preset, args.cycles, args.seed, args.sequence, bar)
    if args.plot:
        from ..plotting import plot_gait_run

        plot_gait_run(run, args.gait, args.preset, args.plot)
    emit(args, run.to_dict(), run.summary())


def cmd_sweep(args: argparse.Namespace) -> None:
    from ..cpg.runs import sweep_lines
    from ..cpg.sweep import sweep

    res = sweep(args.param, args.values, progress=progress(f"sweep {args.param}", not args.json))
    if args.plot:
        from ..plotting import plot_sweep

        plot_sweep(res.t, res.y, res.values, args.param, args.plot)
    emit(args, res.to_dict(), sweep_lines(args.param, res))


def cmd_tune(args: argparse.Namespace) -> None:
    from ..cpg.gaits import gait_network
    from ..cpg.runs import tune_report
    from ..cpg.tuning import tune

    r = tune(args.period, args.amplitude, None if args.gait is None else gait_network(args.gait, args.preset))
    emit(args, *tune_report(r, args.gait, args.preset))
    if not r.converged:
        raise SystemExit(1)


def cmd_transition(args: argparse.Namespace) -> None:
    from ..cpg.runs import seeded_state, transition_report
    from ..cpg.transition import transition

    r = transition(args.from_gait, args.to_gait, args.preset, x0=seeded_state(args.seed))
    if args.plot:
        from ..plotting import plot_transition

        plot_transition(r, args.plot)
    emit(args, *transition_report(r))


def cmd_map(args: argparse.Namespace) -> None:
    from ..cpg.runs import map_report
    from ..cpg.sweep import oscillation_map

    beta = np.linspace(args.beta_min, args.beta_max, args.n)
    w_fe = np.linspace(args.wfe_min, args.wfe_max, args.n)
    bar = progress("oscillation map", not args.json)
    m = oscillation_map(list(beta), list(w_fe), progress=lambda i, n: bar(i, n))
    if args.plot:
        from ..plotting import plot_oscillation_map_bounds

        plot_oscillation_map_bounds(beta, w_fe, m.period_s, args.plot)
    emit(args, *map_report(beta, w_fe, m))


def cmd_track(args: argparse.Namespace) -> None:
    from ..experiments.tracking_scenario import SCENARIO_DT_S, track_section_5_3
    from ..locomotion.tracking import TrackingParams

    dt = SCENARIO_DT_S if args.dt is None else args.dt
    tracking = TrackingParams(law=args.law, dt=dt, gain=args.gain, null_gain=args.k0)
    res = track_section_5_3(tracking=tracking, robot=robot_of(args))
    if args.plot:
        from ..plotting import plot_tracking_log

        title = f"Section 5.3, one leg (L1), law {res.law}, dt {res.dt_s:g} s"
        plot_tracking_log(res.log, args.plot, leg=res.leg, title=title)
    emit(args, res.to_dict(), res.summary())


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
    add_robot_option(p)
    p.add_argument("--plot", metavar="FILE", help="errors, joint velocities and angles, foot path")
    p.set_defaults(func=cmd_track)
