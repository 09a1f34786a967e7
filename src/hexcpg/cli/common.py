"""What every command shares: the parser, option types and adders, emit, the robot option,
the output checks, the walk's setup and observers, and the exit codes (docs/safety.md)."""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, NoReturn, TypeVar

from ..checks import (
    parse_finite,
    parse_in_range,
    parse_int,
    parse_measure,
    parse_positive,
    parse_size,
    parse_whole,
)
from ..outputs import check_outputs as check_output_paths
from ..outputs import json_safe, written_files

if TYPE_CHECKING:
    from ..io.foxglove_live import FoxgloveServer
    from ..io.loop import Observer, RunResult
    from ..locomotion.config import CommandStream, WalkConfig
    from ..robot import Robot
    from ..sim.profile import ServoProfile

EXAMPLES = {
    "oscillator": "hexcpg oscillator --u0 1 --beta 2.5 --json",
    "gait": "hexcpg gait tripod --preset thesis --plot tripod.png",
    "sweep": "hexcpg sweep u0 -1 0 1 2 4 --plot sweep_u0.png",
    "tune": "hexcpg tune --period 2 --amplitude 1 --gait tripod --json",
    "transition": "hexcpg transition tripod wave --plot switch.png",
    "map": "hexcpg map --plot map.png",
    "demo": "hexcpg demo --out hexcpg-out",
    "track": "hexcpg track --law pinv --plot track.png --json",
    "walk": "hexcpg walk --gait wave --duration 8 --log wave.csv --plot wave.png --json",
    "sim": "hexcpg sim --gait tripod --terrain slope:10 --attitude-control --video walk.mp4 --json",
    "log": "hexcpg log run.csv --plot footfall.png --json",
    "emulate": "hexcpg emulate --sim --faults corrupt=0.01 --truth-log truth.csv --json",
    "bus-plan": "hexcpg bus-plan --baud 1000000 --adapter ftdi --rate 100",
    "twin-check": "hexcpg twin-check --gait wave --terrain slope:10 --attitude-control --duration 20 --json",
    "robot": "hexcpg robot --port /dev/ttyUSB0 --gait tripod --duration 30 --log run.csv --commands -",
    "reproduce": "hexcpg reproduce --out report --quick",
    "optimize": "hexcpg optimize --objective speed --budget 96 --workers 2 --out opt-speed",
    "serve": "hexcpg serve --sim --gait tripod",
    "export": "hexcpg export --urdf hexapod.urdf --mjcf hexapod-mjcf --json",
    "robots": "hexcpg robots --json",
    "identify": "hexcpg identify robot.csv --robot thesis-hexapod --out profile.toml",
    "compare": "hexcpg compare robot.csv replay.csv --out gap --json",
    "scan": "hexcpg scan --port /dev/ttyUSB0 --robot phantomx-ax12a --json",
    "setup-ids": "hexcpg setup-ids --robot phantomx-ax12a --port /dev/ttyUSB0 --baud 1000000",
    "calibrate": "hexcpg calibrate --robot phantomx-ax12a --port /dev/ttyUSB0 --out my-robot.toml",
}


# argparse takes "-1e9", "-inf" or "-.5e-3" for an option unless told that they are numbers
# (its own pattern knows only "-1" and "-1.5"): every float literal is a value.
_NEGATIVE_NUMBER = re.compile(r"^-((\d+\.?\d*|\.\d+)([eE][-+]?\d+)?|inf|infinity|nan)$", re.IGNORECASE)


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """``--help`` shows every default (ArgumentDefaultsHelpFormatter), once."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if "default" in text or action.default is argparse.SUPPRESS or not action.option_strings:
            return text
        if action.default is None:
            return f"{text} (default: none)".lstrip()
        if action.default is False:
            return f"{text} (default: off)".lstrip()
        return super()._get_help_string(action)


class Parser(argparse.ArgumentParser):
    """hexcpg's parser: every default in ``--help``, negative numbers as values, errors on one line
    (exit 2); ``commands``: each subcommand's parser by name (set by ``build_parser``)."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        self.commands: dict[str, argparse.ArgumentParser] = {}
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message: str) -> NoReturn:  # one line, exit 2
        sys.stderr.write(f"hexcpg: error: {message} (see 'hexcpg --help')\n")
        raise SystemExit(2)


T = TypeVar("T")


def arg_type(parse: Callable[..., T], *spec: object) -> Callable[[str], T]:
    """An argparse type of a parser of hexcpg.checks, ``parse(text, *spec)``: its ValueError is
    argparse's one-line error."""

    def typed(text: str) -> T:
        try:
            return parse(text, *spec)
        except ValueError as e:
            raise argparse.ArgumentTypeError(str(e)) from None

    return typed


def finite(name: str) -> Callable[[str], float]:
    return arg_type(parse_finite, name)


def integer(name: str) -> Callable[[str], int]:
    """An argparse type: a whole number of any sign (its range is checked by the library)."""
    return arg_type(parse_int, name)


def whole(name: str, lo: int, hi: int | None = None, why: str = "") -> Callable[[str], int]:
    """An argparse type: a whole number in [lo, hi]; the error names the option and the range."""
    return arg_type(parse_whole, name, lo, hi, why)


seed_number = whole("--seed", 0)  # numpy's generators take seeds >= 0


def positive(name: str) -> Callable[[str], float]:
    """An argparse type: a finite number > 0."""
    return arg_type(parse_positive, name)


def emit(args: argparse.Namespace, data: Mapping[str, object], summary: str) -> None:
    """Print the summary (or ``data`` as JSON), with the output files written ("wrote")."""
    wrote = written_files(vars(args))
    if args.json:
        print(json.dumps(json_safe({**data, "wrote": wrote} if wrote else data)))
    else:
        print(summary + "".join(f"\nwrote {path} ({size:,} bytes)" for path, size in wrote.items()))


def robot_of(args: argparse.Namespace) -> Robot:
    from ..robot import require_four_joint_legs
    from ..shipped_robots import resolve_robot

    robot = resolve_robot(args.robot)
    # the kinematic walk, MuJoCo, the hardware path and the twin take 3-joint legs too
    if args.command not in ("export", "walk", "sim", "log", "compare", "robot", "emulate", "twin-check"):
        require_four_joint_legs(robot, f"hexcpg {args.command}")
    return robot


def walk_setup(args: argparse.Namespace) -> tuple[WalkConfig, list[CommandStream]]:
    """The shared walking options -> (validated config, command sources, telemetry); before anything moves."""
    from ..budgets import check_walk_ticks
    from ..locomotion.config import CommandStream

    cfg = config_from_args(args)
    check_walk_ticks(cfg, args.command, args.transitions, args.script)
    sources = [CommandStream(sys.stdin.fileno())] if args.commands == "-" else []
    return cfg, sources


def observers(
    args: argparse.Namespace, robot: Robot, ticks: int = 0, foxglove: FoxgloveServer | None = None
) -> list[Observer]:
    """The telemetry logs (``--log``, CSV or MCAP) and the live Foxglove stream
    (io.foxglove_live.walk_streams), and a progress bar of the walk's ``ticks`` (0: none)."""
    out: list[Observer] = []
    if args.log or foxglove is not None:
        from ..io.foxglove_live import walk_streams

        unpaced = foxglove is None and args.command == "walk"  # a bag then encoded after the walk
        out += walk_streams(args.log or [], robot, None, foxglove, False, unpaced)
    return out + tick_bar(args, ticks)


def tick_bar(args: argparse.Namespace, ticks: int) -> list[Observer]:
    """A progress bar of the walk's ``ticks`` on stderr (none with ``--json`` or 0 ticks)."""
    if not ticks or args.json:
        return []
    from ..experiments.progress import TickBar

    return [TickBar(f"{args.command} {ticks:,} ticks", ticks)]


def exit_of(r: RunResult) -> None:
    """Exit with the run's code after its summary (:attr:`RunResult.exit_code`, docs/safety.md),
    the stop's failure on stderr first; where it is 0 the command goes on."""
    if r.stop_failed:
        sys.stderr.write(f"hexcpg: the stop failed: {r.stop_failed}\n")
    if r.exit_code:
        raise SystemExit(r.exit_code)


def servo_profile(args: argparse.Namespace) -> ServoProfile | None:
    """``--servo-profile F``, validated (none: the model as built, the default profile's constants)."""
    from ..sim.profile import load_profile

    path = getattr(args, "servo_profile", None)
    return load_profile(path) if path else None


def add_servo_profile_option(p: argparse.ArgumentParser, help_: str = "") -> None:
    """``--servo-profile F`` of every command that runs the MuJoCo twin (read by :func:`servo_profile`)."""
    p.add_argument(
        "--servo-profile",
        metavar="F.toml",
        default=None,
        help=help_
        or "servo profile: ramp, damping, friction, armature, backlash, delay, torque scale per servo model "
        "(docs/identify.md) (default: the shipped profile, the twin's constants)",
    )


def check_outputs(args: argparse.Namespace) -> None:
    """Every output path of the command, checked before any work starts (hexcpg.outputs.check_outputs,
    with the folders the command names in ``output_folders``); ``args.replaced``: each non-empty one."""
    folders = getattr(args, "output_folders", ())  # set by the command
    args.replaced = check_output_paths(vars(args), folders, getattr(args, "resume", False))


def walk_number(option: str, unit: str) -> Callable[[str], float]:
    return arg_type(parse_measure, option, unit)


def add_walk_options(parser: argparse.ArgumentParser, duration_s: float | None = None) -> None:
    """Add the walking options shared by every backend (default None = not given).

    ``duration_s`` : s, the walk's length when ``--duration`` is not given, for its help
    (default: :class:`WalkConfig`'s).
    """
    from ..cpg.gaits import GAIT_NAMES, PRESET_NAMES
    from ..locomotion.config import MAX_LIFT_M, MAX_STEP_LENGTH_M, WalkConfig
    from ..locomotion.tracking import LAWS

    if duration_s is None:
        duration_s = WalkConfig().duration_s
    g = parser.add_argument_group("walking")
    g.add_argument("--config", metavar="FILE", help="TOML walk configuration; options given override it")
    g.add_argument("--gait", choices=GAIT_NAMES, help="gait (default: tripod)")
    g.add_argument("--preset", choices=PRESET_NAMES, help="CPG preset (default: default)")
    g.add_argument("--law", choices=LAWS, help="foot tracking law (default: pinv)")
    for opt, meta, unit, text in (
        ("--period", "S", "s", "CPG cycle, s (default: the preset's, 2 s)"),
        ("--step-length", "M", "m", f"stroke length, m, 0..{MAX_STEP_LENGTH_M} (default: the robot's; thesis 0.07)"),
        ("--lift", "M", "m", f"foot lift, m, 0..{MAX_LIFT_M} (default: the robot's; thesis 0.03)"),
        ("--heading", "RAD", "rad", "walking direction, rad (default: 0 = forward)"),
        ("--yaw-rate", "RAD_S", "rad/s", "turning rate, rad/s (default: 0)"),
        ("--rate", "HZ", "Hz", "control rate, Hz, 10 to 1000 (default: 100)"),
        ("--duration", "S", "s", f"length of the walk, s (default: {duration_s:g})"),
    ):
        g.add_argument(opt, metavar=meta, type=walk_number(opt, unit), help=text)
    g.add_argument("--transitions", metavar="GAIT@S,...", help="gait changes, e.g. quadruped@10,wave@20")
    g.add_argument("--script", metavar="FILE.jsonl", help="timed commands, one JSON object per line")
    g.add_argument(
        "--commands", metavar="SRC", choices=("-",), help="read live JSON-lines commands from SRC ('-' = stdin)"
    )
    g.add_argument("--attitude-control", action="store_true", help="level the body from the IMU")
    g.add_argument("--touch-feedback", action="store_true", help="end swings at foot contact")
    g.add_argument("--no-heading-hold", action="store_true", help="do not correct heading drift")
    g.add_argument(
        "--sag-compensation",
        action="store_true",
        help="command each stance joint ahead by its servo's sag under the body (sim, robot, twin-check)",
    )
    g.add_argument("--open-loop", action="store_true", help="all feedback off (applied last)")
    g.add_argument(
        "--log",
        metavar="FILE.csv|FILE.mcap",
        action="append",
        help="write a log of the walk: a CSV, or a ROS 2 bag (MCAP) by the suffix; give it twice for both",
    )


def config_from_args(args: argparse.Namespace, base: WalkConfig | None = None) -> WalkConfig:
    """The WalkConfig of parsed walking options: file (or base, or defaults), then options (their
    fields: locomotion.config.CONFIG_KEYS)."""
    from ..locomotion.config import config_with, option_fields

    files = {k: getattr(args, k, None) for k in ("config", "transitions", "script")}
    return config_with(base, option_fields(vars(args)), **files, open_loop=getattr(args, "open_loop", False))


video_size = arg_type(parse_size, "--video-size", 16, 3840)  # --video-size WIDTHxHEIGHT
video_fps = arg_type(parse_in_range, "--video-fps", 1, 100)


def add_video_options(parser: argparse.ArgumentParser) -> None:
    """``--video FILE``, ``--video-size WxH`` and ``--video-fps N`` (imports nothing heavy)."""
    parser.add_argument("--video", metavar="FILE", help="render to .mp4 or .gif (offscreen, follows the robot)")
    add_video_format_options(parser)


def add_video_format_options(parser: argparse.ArgumentParser) -> None:
    """``--video-size WxH`` and ``--video-fps N`` (``sim``, and ``demo``, whose video has its own name)."""
    from ..sim.video import DEFAULT_FPS, DEFAULT_HEIGHT, DEFAULT_WIDTH

    parser.add_argument(
        "--video-size",
        metavar="WxH",
        type=video_size,
        default=(DEFAULT_WIDTH, DEFAULT_HEIGHT),
        help=f"video pixels (default {DEFAULT_WIDTH}x{DEFAULT_HEIGHT})",
    )
    parser.add_argument(
        "--video-fps",
        metavar="N",
        type=video_fps,
        default=DEFAULT_FPS,
        help=f"video frames per second, recorded every round(rate / N) ticks (default {DEFAULT_FPS:g})",
    )


def add_server_options(g: Any) -> None:  # a parser or an argument group
    """``--host`` and ``--http-port`` of a page served (serve, calibrate --dashboard)."""
    from ..serve import DEFAULT_HTTP_PORT

    g.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to bind (default %(default)s); any but 127.0.0.1, ::1 and localhost needs the printed token",
    )
    g.add_argument(
        "--http-port", type=int, default=DEFAULT_HTTP_PORT, help="TCP port (0 = any free one; default %(default)s)"
    )


def add_foxglove_options(p: argparse.ArgumentParser) -> None:
    """``--foxglove [HOST:]PORT`` and ``--foxglove-public`` (sim, robot, serve)."""
    g = p.add_argument_group("ROS 2 tools")
    g.add_argument(
        "--foxglove",
        metavar="[HOST:]PORT",
        default=None,
        help="publish the walk live to Foxglove (WebSocket, foxglove.websocket.v1) on PORT of HOST "
        "(default host 127.0.0.1; PORT 0 = any free one)",
    )
    g.add_argument(
        "--foxglove-public",
        action="store_true",
        help="let --foxglove bind an address off loopback (the protocol has no authentication)",
    )


def add_adapter_options(p: argparse.ArgumentParser) -> None:
    """``--latency-ms`` and ``--adapter``: the USB adapter's latency, the same on every command."""
    from ..hardware.wire_time import ADAPTER_LATENCY_S, MAX_LATENCY_S

    p.add_argument(
        "--latency-ms",
        type=float,
        default=None,
        help=f"USB adapter latency, ms, 0..{MAX_LATENCY_S * 1e3:g} (default: the --adapter preset)",
    )
    p.add_argument(
        "--adapter",
        choices=tuple(ADAPTER_LATENCY_S),
        default="none",
        help="latency preset: none 0 ms, ftdi 1 ms (latency timer at 1), ftdi-default 16 ms (default none)",
    )


def add_robot_option(p: Any, help_: str = "", required: bool = False) -> None:  # a parser or an argument group
    """``--robot NAME|TOML``: a shipped robot (hexcpg robots) or a description file."""
    p.add_argument(
        "--robot",
        metavar="NAME|TOML",
        default=None,
        required=required,
        help=help_ or "shipped robot or description file (default thesis-hexapod)",
    )


class Commands:
    """The subcommands as they are added: ``add(name, help)`` makes one (with ``--json``) and keeps
    it by name, so that an error can name the option of the command that was run."""

    def __init__(self, parser: argparse.ArgumentParser) -> None:
        self.parsers: dict[str, argparse.ArgumentParser] = {}
        self._sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)

    def add(self, name: str, help_: str) -> argparse.ArgumentParser:
        p = self._sub.add_parser(name, help=help_, description=help_, epilog=f"example: {EXAMPLES[name]}")
        p.add_argument("--json", action="store_true", help="print one JSON object")
        self.parsers[name] = p
        return p


def has_option(parser: argparse.ArgumentParser, option: str) -> bool:
    """Whether ``option`` is one of ``parser``'s (read from its usage line, argparse's public text)."""
    return re.search(rf"(?<![\w-]){re.escape(option)}(?![\w-])", parser.format_usage()) is not None


Add = Callable[[str, str], argparse.ArgumentParser]  # Commands.add: a subcommand's parser, with --json
