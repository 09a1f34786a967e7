"""``optimize``: the subcommand's options, and the thin command that runs the search.

Every option is checked, the search space against the robot and its servos and a Ray address
by connecting to it, before any rollout starts.
"""

from __future__ import annotations

import argparse
from dataclasses import fields

from ..optimize.options import OBJECTIVES, PARAMETER_NAMES, OptimizeOptions
from .common import Add, add_robot_option, add_servo_profile_option, emit, finite, integer


def add_optimize(add: Add) -> None:
    """Register ``optimize`` through the CLI's ``add(name, help)`` (which adds ``--json``)."""
    p = add("optimize", "search gait parameters with CMA-ES over MuJoCo rollouts (local processes or Ray)")
    d = OptimizeOptions()  # every option's default is its field's
    p.add_argument(
        "--objective", choices=OBJECTIVES, default=d.objective, help="what to optimise (default %(default)s)"
    )
    p.add_argument("--config", metavar="FILE", help="TOML walk every candidate starts from (default: the default walk)")
    p.add_argument("--gait", default=d.gait, help="gait of the base walk (default: tripod)")
    add_robot_option(p, "a shipped robot (hexcpg robots) or a description file")
    p.add_argument(
        "--terrain", default=d.terrain, help="flat, slope:DEG[:DIR_DEG] or rough:HEIGHT_M (default %(default)s)"
    )
    p.add_argument("--seed", type=integer("--seed"), default=d.seed, help="optimiser and first terrain/noise seed")
    p.add_argument("--seeds", type=integer("--seeds"), default=d.seeds, help="terrain/noise seeds per candidate")
    p.add_argument(
        "--rollout", type=finite("--rollout"), default=d.rollout, help="s, length of each rollout (default %(default)g)"
    )
    p.add_argument(
        "--budget", type=integer("--budget"), default=d.budget, help="candidates to evaluate (default %(default)s)"
    )
    p.add_argument(
        "--popsize", type=integer("--popsize"), default=d.popsize, help="CMA-ES population (default %(default)s)"
    )
    p.add_argument(
        "--bound",
        action="append",
        default=list(d.bound),
        metavar="NAME=LO:HI",
        help="search bounds, SI units, replacing or adding to the default space (docs/optimize.md): "
        + ", ".join(PARAMETER_NAMES),
    )
    p.add_argument(
        "--torque-margin",
        type=finite("--torque-margin"),
        default=d.torque_margin,
        help="share of the stall torque the peak must leave unused (default %(default)s)",
    )
    p.add_argument(
        "--clamp-share",
        type=finite("--clamp-share"),
        default=d.clamp_share,
        help="largest share of joint-ticks at the torque clamp (default %(default)s)",
    )
    p.add_argument(
        "--min-speed", type=finite("--min-speed"), default=d.min_speed, help="m/s, for cot (default: the base's)"
    )
    p.add_argument(
        "--static-stability",
        type=finite("--static-stability"),
        nargs="?",
        const=0.0,
        default=d.static_stability,
        metavar="M",
        help="require a statically stable gait: stability margin >= M metres (default 0 when given)",
    )
    add_servo_profile_option(p, "the servos' profile (hexcpg identify; docs/identify.md)")
    p.add_argument(
        "--randomize",
        action="store_true",
        help="each seed's rollouts on a robot drawn from the profile's [uncertainty] (domain randomisation)",
    )
    p.add_argument("--holdout", type=integer("--holdout"), default=d.holdout, help="re-measure on N unseen seeds")
    p.add_argument(
        "--workers", type=integer("--workers"), default=d.workers, help="local worker processes (default %(default)s)"
    )
    p.add_argument(
        "--batch",
        type=integer("--batch"),
        default=d.batch,
        help="candidates a local worker walks together, their rollouts in one batch "
        "(default %(default)s: one at a time)",
    )
    p.add_argument("--ray", metavar="auto|ADDRESS", default=d.ray, help="run candidates as Ray tasks on this cluster")
    p.add_argument("--out", default=d.out, help="results folder (default %(default)s)")
    p.add_argument("--resume", action="store_true", help="go on from the checkpoint in --out")
    p.set_defaults(func=cmd_optimize, output_folders=(("out", "--out"),))


def cmd_optimize(args: argparse.Namespace) -> None:
    from ..optimize.search import result_summary, run_optimize

    d = run_optimize(options_of(args), not args.json)
    emit(args, d, result_summary(d))


def options_of(args: argparse.Namespace) -> OptimizeOptions:
    """The parsed options as :class:`OptimizeOptions` (an option the parser lacks: AttributeError)."""
    given = {f.name: getattr(args, f.name) for f in fields(OptimizeOptions)}
    return OptimizeOptions(**{**given, "bound": tuple(given["bound"])})
