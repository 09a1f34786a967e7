"""``serve``: the live dashboard's options and the thin command (the work is in :mod:`hexcpg.serve`)."""

from __future__ import annotations

import argparse
import json
import sys

from ..errors import ParameterError
from ..hardware.driver import ADAPTER_LATENCY_MS
from ..locomotion.config import WalkConfig
from ..serve import SERVE_DURATION_S
from ..serve.replay import MAX_REPLAY_BYTES
from .common import Add, add_foxglove_options, add_robot_option, add_server_options, add_walk_options, config_from_args


def add_serve(add: Add) -> None:
    """The options of ``hexcpg serve``."""
    p = add("serve", "a live dashboard in the browser: the robot in 3D, CPG, gait, attitude; controls")
    p.description = (
        f"{p.description}. The robot stands until the page's walk button; a walk lasts up to "
        f"{SERVE_DURATION_S:g} s here unless --duration says otherwise, and ends at the stand."
    )
    src = p.add_argument_group("backend (exactly one)").add_mutually_exclusive_group(required=True)
    src.add_argument("--sim", action="store_true", help="MuJoCo physics, paced to the wall clock")
    src.add_argument("--port", metavar="DEV", help="the robot's servo bus, or a `hexcpg emulate` device")
    src.add_argument("--dry-run", action="store_true", help="the robot's path without a port")
    src.add_argument(
        "--replay",
        metavar="FILE.csv",
        help=f"a telemetry log (--log of walk, sim, robot), with a slider; at most {MAX_REPLAY_BYTES // 2**20} MiB",
    )
    add_walk_options(p, duration_s=SERVE_DURATION_S)
    g = p.add_argument_group("server")
    add_server_options(g)
    g.add_argument("--terrain", default="flat", help="with --sim: flat, slope:DEG[:DIR_DEG], rough:HEIGHT_M")
    g.add_argument("--seed", type=int, default=0, help="with --sim: terrain and sensor noise seed (default 0)")
    g.add_argument("--baud", type=int, default=1_000_000, help="with --port: bus bit rate (default %(default)s)")
    g.add_argument(
        "--latency-ms",
        type=float,
        default=ADAPTER_LATENCY_MS,
        help="with --port: the USB adapter's latency, which sets the reply timeout (default %(default)s ms)",
    )
    add_robot_option(g)
    add_foxglove_options(p)
    p.set_defaults(func=cmd_serve)


def _announce(url: str) -> None:
    print(url, flush=True)
    sys.stderr.write(f"hexcpg: dashboard at {url} (Ctrl-C stops; a walk ends at the stand)\n")
    sys.stderr.flush()


def cmd_serve(args: argparse.Namespace) -> None:
    from ..io.ros2_bag import check_log_folders  # the bag's writer pulls in the controller: not at the CLI's import
    from ..serve.server import serve_dashboard
    from ..shipped_robots import resolve_robot

    if args.commands:
        raise ParameterError("--commands", args.commands, "left out: serve takes its live commands from the page")
    cfg = config_from_args(args, base=WalkConfig(duration_s=SERVE_DURATION_S))
    check_log_folders(args.log or [])
    robot = resolve_robot(args.robot)
    live = {"sim": args.sim, "terrain": args.terrain, "seed": args.seed, "dry_run": args.dry_run}
    live.update(port=args.port, baud=args.baud, latency_ms=args.latency_ms)
    logs, stream = args.log or [], {"foxglove": args.foxglove, "foxglove_public": args.foxglove_public}
    served = serve_dashboard(robot, cfg, args.host, args.http_port, _announce, args.replay, logs, **stream, **live)
    print(json.dumps(served.to_dict()) if args.json else served.summary())
    if served.signal is not None:  # Ctrl-C or SIGTERM ended the serving: 128 + its number (docs/safety.md)
        from ..io.signals import signal_exit_code

        raise SystemExit(signal_exit_code(served.signal))
