"""``scan``, ``setup-ids``, ``calibrate``, ``robots``, ``export``: an owner's robot, from the box to its description."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

from ..errors import ParameterError
from ..experiments.progress import progress
from ..outputs import check_output_file, write_bytes_atomic
from .common import Add, add_robot_option, add_server_options, emit, robot_of, whole


def cmd_scan(args: argparse.Namespace) -> None:
    from ..hardware.scan import against, format_table, parse_bauds, parse_ids, plan_scan, scan
    from ..shipped_robots import resolve_robot

    protocols = (1.0, 2.0) if args.protocol is None else (float(args.protocol),)
    bauds = parse_bauds(args.bauds) if args.bauds else None
    plan = plan_scan(protocols, bauds, parse_ids(args.ids), args.latency_ms)
    robot = resolve_robot(args.robot) if args.robot else None
    result = scan(args.port, plan, progress("scan", not args.json))
    if robot is not None:
        result = against(result, robot)
    emit(args, result.to_dict(), format_table(result))


def cmd_setup_ids(args: argparse.Namespace) -> None:
    from ..hardware.setup_ids import answer_source, setup_ids
    from ..shipped_robots import resolve_robot

    robot = resolve_robot(args.robot)
    ask, expected = answer_source(args.answers)
    res = setup_ids(robot, args.port, ask, args.baud, args.latency_ms, expected_prompts=expected)
    emit(args, res.to_dict(), res.summary())


def cmd_calibrate(args: argparse.Namespace) -> None:
    from ..hardware.calibrate import run_calibration
    from ..hardware.setup_ids import answer_source
    from ..shipped_robots import resolve_robot

    robot = resolve_robot(args.robot)
    check_output_file(args.out, "--out", (".toml",))
    if args.dashboard:
        from ..serve.calibration import calibrate_in_browser
        from ..serve.server import bind

        if args.answers:
            raise ParameterError("--answers", args.answers, "left out with --dashboard (the page answers)")
        sock = bind(args.host, args.http_port)  # a port in use is refused before anything is sent
        run = calibrate_in_browser(robot, args.port, args.out, sock, args.host, _announce, args.baud, args.latency_ms)
    else:
        ask, expected = answer_source(args.answers)
        run = run_calibration(robot, args.port, args.out, ask, args.baud, args.latency_ms, expected_prompts=expected)
    emit(args, {**run.to_dict(), "out": args.out}, run.summary(args.out))


def _announce(url: str) -> None:
    print(url, flush=True)
    sys.stderr.write(f"hexcpg: calibration at {url} (each prompt there; Ctrl-C stops: nothing written, torque off)\n")
    sys.stderr.flush()


def cmd_robots(args: argparse.Namespace) -> None:
    from ..shipped_robots import DEFAULT_ROBOT, SHIPPED_ROBOTS, robot_line, robot_summary, shipped_robot

    if args.template or args.check:
        return _template_or_check(args, emit)
    robots = {name: shipped_robot(name) for name in SHIPPED_ROBOTS}
    rows, lines = [robot_summary(n, r) for n, r in robots.items()], [robot_line(n, r) for n, r in robots.items()]
    emit(args, {"robots": rows, "default": DEFAULT_ROBOT}, "\n".join(lines))


def _template_or_check(args: argparse.Namespace, emit: Callable[..., None]) -> None:
    """robots --template KIND [--out FILE.toml] (stdout without --out), or robots --check FILE.toml."""
    import sys

    from ..robot_check import check_robot, template_text

    if args.template and args.check:
        raise ParameterError("--check", args.check, "given alone (not with --template)")
    if args.check:
        res = check_robot(args.check)
        return emit(args, res.to_dict(), res.summary())
    text = template_text(args.template)
    if not args.out:
        sys.stdout.write(text)
        return None
    check_output_file(args.out, "--out", (".toml",))
    write_bytes_atomic(args.out, text.encode())
    return emit(args, {"template": args.template, "out": args.out}, f"wrote {args.out} ({args.template} legs)")


def add_robots(add: Add) -> None:
    """Register ``robots`` through the CLI's ``add(name, help)`` (which adds --json)."""
    p = add("robots", "list the shipped robots (any of them, or a FILE.toml, goes to --robot)")
    p.add_argument(
        "--template", choices=("3-joint", "4-joint"), default=None, help="a commented description to fill in"
    )
    p.add_argument("--out", metavar="FILE.toml", default=None, help="where --template writes (default stdout)")
    p.add_argument("--check", metavar="FILE.toml", default=None, help="validate a description: reach, stroke, margin")
    p.set_defaults(func=cmd_robots)


def cmd_export(args: argparse.Namespace) -> None:
    from ..export.files import check_export, export_files

    check_export(args.urdf, args.mjcf, args.ros2_control_yaml, args.rate)
    # --urdf and the --mjcf folder are checked before the command runs (hexcpg.cli.common.check_outputs)
    emit(args, *export_files(robot_of(args), args.urdf, args.mjcf, args.ros2_control_yaml, args.rate))


def add_export(add: Add) -> None:
    """Register ``export`` through the CLI's ``add(name, help)`` (which adds --json)."""
    p = add("export", "write the robot as URDF (ROS, RViz, PyBullet, Isaac) and MJCF (MuJoCo)")
    add_robot_option(p)
    p.add_argument("--urdf", metavar="FILE", default=None, help="write the URDF here (.urdf)")
    p.add_argument("--mjcf", metavar="DIR", default=None, help="write robot.xml and scene.xml into this folder")
    p.add_argument(
        "--ros2-control-yaml",
        metavar="FILE",
        default=None,
        help="with --urdf: write the controller manager's settings for a joint trajectory controller (.yaml)",
    )
    p.add_argument(
        "--rate", type=float, default=100.0, help="the controller manager's update rate, Hz (default %(default)s)"
    )
    p.set_defaults(func=cmd_export, output_folders=(("mjcf", "--mjcf"),))


def add_scan(add: Add) -> None:
    p = add("scan", "which servos answer on a port: protocol, baud rate, ID, model, state (reads only)")
    p.add_argument("--port", required=True, help="the serial device, e.g. /dev/ttyUSB0")
    p.add_argument("--protocol", choices=("1", "2"), default=None, help="one protocol (default both)")
    p.add_argument("--bauds", default=None, help="rates to try, e.g. 1M,57600 (default each protocol's standard rates)")
    p.add_argument("--ids", default="0-30", help="IDs to ask, e.g. 0-30 or 1,3,5-8")
    p.add_argument("--latency-ms", type=float, default=8.0, help="USB adapter latency allowed in each reply, ms")
    p.add_argument("--robot", metavar="NAME|TOML", default=None, help="name the description's servos that are silent")
    p.set_defaults(func=cmd_scan)


def add_setup_ids(add: Add) -> None:
    p = add("setup-ids", "give factory-fresh servos the description's IDs and baud rate, one at a time (resumable)")
    p.add_argument("--robot", metavar="NAME|TOML", required=True, help="the description whose IDs to give")
    p.add_argument("--port", required=True, help="the serial device, e.g. /dev/ttyUSB0")
    p.add_argument("--baud", type=whole("--baud", 1), default=1_000_000, help="the rate to leave every servo at, bps")
    p.add_argument("--answers", metavar="FILE|-", default=None, help="one answer a prompt: ok (or empty), skip, quit")
    p.add_argument("--latency-ms", type=float, default=8.0, help="USB adapter latency allowed in each reply, ms")
    p.set_defaults(func=cmd_setup_ids)


def add_calibrate(add: Add) -> None:
    p = add("calibrate", "measure each servo's zero and direction by hand, write the description, check the stand")
    p.add_argument("--robot", metavar="NAME|TOML", required=True, help="the description to calibrate")
    p.add_argument("--port", required=True, help="the serial device, e.g. /dev/ttyUSB0")
    p.add_argument("--out", metavar="FILE.toml", required=True, help="the calibrated description (written atomically)")
    p.add_argument("--baud", type=whole("--baud", 1), default=1_000_000, help="the servos' rate, bps")
    p.add_argument("--answers", metavar="FILE|-", default=None, help="one answer a prompt: ok (or empty), quit")
    p.add_argument("--latency-ms", type=float, default=8.0, help="USB adapter latency allowed in each reply, ms")
    g = p.add_argument_group("the page (--dashboard)")
    g.add_argument(
        "--dashboard", action="store_true", help="the prompts in the browser, the 3D robot beside the pose asked"
    )
    add_server_options(g)
    p.set_defaults(func=cmd_calibrate)
