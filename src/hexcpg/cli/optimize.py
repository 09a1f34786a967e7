"""``optimize``: the subcommand's options, and the thin command that runs the search.

Every option is checked, the search space against the robot and its servos and a Ray address
by connecting to it, before any rollout starts.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from ..optimize.options import (
    DEFAULT_CLAMP_SHARE_MAX,
    DEFAULT_TORQUE_MARGIN,
    OBJECTIVES,
    PARAMETER_NAMES,
    check_seeds,
    holdout_seeds,
)
from ..outputs import json_safe
from .common import Add


def _number(name: str, kind: type = float) -> Callable[[str], float]:
    def parse(text: str) -> float:
        try:
            v = kind(text)
        except ValueError:
            what = "a whole number (digits, e.g. 120)" if kind is int else "a number"
            raise argparse.ArgumentTypeError(f"{name} must be {what}, got {text!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{name} must be finite, got {text!r}")
        return float(v) if kind is float else int(v)

    return parse


def add_optimize(add: Add) -> None:
    """Register ``optimize`` through the CLI's ``add(name, help)`` (which adds ``--json``)."""
    p = add("optimize", "search gait parameters with CMA-ES over MuJoCo rollouts (local processes or Ray)")
    p.add_argument("--objective", choices=OBJECTIVES, default="speed", help="what to optimise (default speed)")
    p.add_argument("--config", metavar="FILE", help="TOML walk every candidate starts from (default: the default walk)")
    p.add_argument("--gait", default=None, help="gait of the base walk (default: tripod)")
    p.add_argument(
        "--robot", metavar="NAME|TOML", default=None, help="a shipped robot (hexcpg robots) or a description file"
    )
    p.add_argument("--terrain", default="flat", help="flat, slope:DEG[:DIR_DEG] or rough:HEIGHT_M (default flat)")
    p.add_argument("--seed", type=_number("--seed", int), default=0, help="optimiser and first terrain/noise seed")
    p.add_argument("--seeds", type=_number("--seeds", int), default=3, help="terrain/noise seeds per candidate")
    p.add_argument("--rollout", type=_number("--rollout"), default=8.0, help="s, length of each rollout (default 8)")
    p.add_argument("--budget", type=_number("--budget", int), default=120, help="candidates to evaluate (default 120)")
    p.add_argument("--popsize", type=_number("--popsize", int), default=8, help="CMA-ES population (default 8)")
    p.add_argument(
        "--bound",
        action="append",
        default=[],
        metavar="NAME=LO:HI",
        help="search bounds, SI units, replacing or adding to the default space (docs/optimize.md): "
        + ", ".join(PARAMETER_NAMES),
    )
    p.add_argument(
        "--torque-margin",
        type=_number("--torque-margin"),
        default=DEFAULT_TORQUE_MARGIN,
        help="share of the stall torque the peak must leave unused (default %(default)s)",
    )
    p.add_argument(
        "--clamp-share",
        type=_number("--clamp-share"),
        default=DEFAULT_CLAMP_SHARE_MAX,
        help="largest share of joint-ticks at the torque clamp (default %(default)s)",
    )
    p.add_argument("--min-speed", type=_number("--min-speed"), default=None, help="m/s, for cot (default: the base's)")
    p.add_argument(
        "--static-stability",
        type=_number("--static-stability"),
        nargs="?",
        const=0.0,
        default=None,
        metavar="M",
        help="require a statically stable gait: stability margin >= M metres (default 0 when given)",
    )
    p.add_argument(
        "--servo-profile",
        metavar="F.toml",
        default=None,
        help="the servos' profile (hexcpg identify; docs/identify.md)",
    )
    p.add_argument(
        "--randomize",
        action="store_true",
        help="each seed's rollouts on a robot drawn from the profile's [uncertainty] (domain randomisation)",
    )
    p.add_argument("--holdout", type=_number("--holdout", int), default=0, help="re-measure on N unseen seeds")
    p.add_argument("--workers", type=_number("--workers", int), default=1, help="local worker processes (default 1)")
    p.add_argument(
        "--batch",
        type=_number("--batch", int),
        default=1,
        help="candidates a local worker walks together, their rollouts in one batch (default 1: one at a time)",
    )
    p.add_argument("--ray", metavar="auto|ADDRESS", default=None, help="run candidates as Ray tasks on this cluster")
    p.add_argument("--out", default="hexcpg-optimize", help="results folder (default %(default)s)")
    p.add_argument("--resume", action="store_true", help="go on from the checkpoint in --out")
    p.set_defaults(func=cmd_optimize, output_folders=(("out", "--out"),))


def cmd_optimize(args: argparse.Namespace) -> None:
    from ..locomotion.config import WalkConfig, load_config
    from ..optimize.objective import Problem
    from ..optimize.pool import LocalPool, Pool, RayPool
    from ..optimize.search import Settings, check_run, generation_bar, optimize, remeasure, result_summary, run_files
    from ..optimize.space import check_space, parse_bound, space_from_bounds
    from ..shipped_robots import resolve_robot
    from ..sim.profile import load_profile

    base = load_config(args.config) if args.config else WalkConfig()
    if args.gait:
        base = replace(base, gait=args.gait)
    robot = resolve_robot(args.robot)
    space = space_from_bounds([parse_bound(b) for b in args.bound], base)
    check_seeds(args.seed, args.seeds, args.holdout)
    problem = Problem(
        objective=args.objective,
        space=space,
        base=base,
        terrain=args.terrain,
        seeds=tuple(args.seed + i for i in range(args.seeds)),
        rollout_s=args.rollout,
        robot_path=args.robot,
        torque_margin=args.torque_margin,
        clamp_share_max=args.clamp_share,
        min_speed_mps=args.min_speed,
        min_stability_m=args.static_stability,
        servo_profile=load_profile(args.servo_profile) if args.servo_profile else None,
        randomize=args.randomize,
    )
    settings = Settings(budget=args.budget, popsize=args.popsize, seed=args.seed)
    check_space(space, base, robot)
    out = Path(args.out)
    check_run(args.out, args.resume, args.ray, args.workers, args.batch)
    pool: Pool = RayPool(args.ray) if args.ray is not None else LocalPool(args.workers, args.batch)
    bar = generation_bar(settings.budget, not args.json, problem.objective)
    try:
        result = optimize(problem, settings, pool, out, resume=args.resume, on_generation=bar)
        if args.holdout:
            result = replace(result, holdout=remeasure(result, pool, holdout_seeds(args.seed, args.holdout)))
    finally:
        pool.close()
        bar(-1, settings.budget, None)
    d = {**result.to_dict(), "files": run_files(result, out)}
    print(json.dumps(json_safe(d)) if args.json else result_summary(d))
