"""The ``hexcpg`` command line: parse, call the library, print or plot.

Every command prints a human summary, or one JSON object with ``--json``. Errors are
one line on stderr with exit code 2. This package is the only one that imports argparse:
:mod:`.common` holds what every command shares, and each other module a family of commands,
each a thin ``cmd_*`` over one library call and an ``add_*`` that declares its options.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from .. import __version__
from ..budgets import check_command
from ..errors import HexcpgError
from ..experiments.progress import close_bars
from . import bringup, cpg, logs, optimize, robot, serve, walk
from .common import Commands, Parser, check_outputs, has_option

# The subcommands in the order ``hexcpg --help`` lists them.
ADDERS = (
    cpg.add_oscillator,
    cpg.add_gait,
    cpg.add_sweep,
    cpg.add_tune,
    cpg.add_transition,
    cpg.add_map,
    cpg.add_track,
    walk.add_walk,
    walk.add_sim,
    robot.add_emulate,
    bringup.add_scan,
    bringup.add_setup_ids,
    bringup.add_calibrate,
    robot.add_twin_check,
    robot.add_robot,
    robot.add_bus_plan,
    logs.add_log,
    walk.add_reproduce,
    serve.add_serve,
    bringup.add_export,
    bringup.add_robots,
    walk.add_demo,
    optimize.add_optimize,
    logs.add_identify_compare,
)


def build_parser() -> Parser:
    """The parser of every command; ``parser.commands`` holds each subcommand's parser by name."""
    parser = Parser(
        prog="hexcpg",
        description="Walk a six-legged robot with a CPG network.",
        epilog="Run 'hexcpg COMMAND --help' for each command's options and an example.",
    )
    parser.add_argument("--version", action="version", version=f"hexcpg {__version__}")
    commands = Commands(parser)
    for add in ADDERS:
        add(commands.add)
    parser.commands = commands.parsers
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args: argparse.Namespace | None = None
    try:
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # argparse: --help, --version (0) or its one-line error (2)
            return int(exc.code or 0)
        check_outputs(args)  # every output path, before any work (hexcpg.outputs)
        check_command(args.command, vars(args))  # sizes and times that cannot fit, before any work (hexcpg.budgets)
        for folder, names in args.replaced:
            sys.stderr.write(
                f"hexcpg: {folder} is not empty ({len(names)} entries): files of the same names there are replaced\n"
            )
        args.func(args)
    except HexcpgError as exc:
        close_bars()
        sys.stderr.write(f"hexcpg: error: {as_typed(parser, args, exc)}\n")
        return 2
    except (KeyboardInterrupt, SystemError) as exc:  # outside a walk (a walk ends at the stand and reports it)
        from ..io.signals import signal_exit_code, signal_of, stop_within

        stop = stop_within(exc)  # a stop that landed inside a C extension's call comes as a SystemError
        if stop is None:
            return _internal_error(exc)
        close_bars()
        sys.stderr.write("hexcpg: interrupted\n")
        return signal_exit_code(signal_of(stop))
    except BrokenPipeError:  # e.g. `hexcpg ... --json | head`: the reader left; nothing more to say
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except Exception as exc:
        return _internal_error(exc)
    return 0


def _internal_error(exc: BaseException) -> int:
    """A bug, not the user's input: one line, exit 1 (``HEXCPG_DEBUG=1``: the traceback)."""
    import os

    if os.environ.get(DEBUG_ENV) == "1":
        raise exc
    close_bars()
    message = " ".join(str(exc).split())  # one line, whatever the message holds
    sys.stderr.write(f"hexcpg: internal error: {type(exc).__name__}: {message} (set {DEBUG_ENV}=1 for the traceback)\n")
    return 1


DEBUG_ENV = "HEXCPG_DEBUG"  # =1: an internal error shows its traceback instead of one line


# Library parameter names -> the CLI option that sets them, so an error names what the user typed.
OPTION_OF_PARAMETER = {
    "dt": "--dt",
    "duration_s": "--duration",
    "null_gain": "--k0",
    "gain": "--gain",
    "period": "--period",
    "amplitude": "--amplitude",
    "tau": "--tau",
    "tau_prime": "--tau-prime",
    "beta": "--beta",
    "u0": "--u0",
    "w_fe": "--wfe",
    "baud": "--baud",
    "terrain": "--terrain",
    "faults": "--faults",
}


def as_typed(parser: Parser, args: argparse.Namespace | None, exc: HexcpgError) -> str:
    """The error's message, with a library parameter renamed to the option the user typed."""
    from ..errors import ParameterError

    if not isinstance(exc, ParameterError) or args is None or exc.name.startswith("-"):
        return str(exc)
    option = OPTION_OF_PARAMETER.get(exc.name)
    sub = parser.commands.get(args.command)
    if option is None or sub is None or not has_option(sub, option):
        return str(exc)
    return str(ParameterError(option, exc.value, exc.allowed))


__all__ = ["build_parser", "main"]
