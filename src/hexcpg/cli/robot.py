"""``emulate``, ``twin-check``, ``robot``, ``bus-plan``: the servo bus, real or emulated, and the twin."""

from __future__ import annotations

import argparse
import json
import sys
from typing import TYPE_CHECKING

from ..hardware.plan import TOUCH_MODES, adapter_latency_s
from ..io.signals import raise_on_stop_signals
from ..outputs import json_safe
from .common import (
    Add,
    add_adapter_options,
    add_foxglove_options,
    add_robot_option,
    add_servo_profile_option,
    add_walk_options,
    emit,
    exit_of,
    observers,
    positive,
    robot_of,
    seed_number,
    servo_profile,
    walk_setup,
    whole,
)

if TYPE_CHECKING:
    from ..io.backend import Backend


def cmd_emulate(args: argparse.Namespace) -> None:
    from dataclasses import fields

    from ..emulation import EmulateOptions, serve_emulation

    same = {f.name: getattr(args, f.name) for f in fields(EmulateOptions) if hasattr(args, f.name)}
    latency_s = adapter_latency_s(args.latency_ms, args.adapter)
    opts = EmulateOptions(**{**same, "latency_s": latency_s, "duration_s": args.duration})

    def announce(devices: list[str], line: str) -> None:
        print("\n".join(devices), flush=True)  # the bus, then the twin's IMU: one line each
        sys.stderr.write(f"hexcpg: {line}\n")
        sys.stderr.flush()

    raise_on_stop_signals()  # SIGTERM ends the emulation like Ctrl-C: the twin's truth is still reported
    res = serve_emulation(opts, announce)
    if args.json:
        print(json.dumps(json_safe(res.to_dict())), flush=True)
    elif res.truth is not None:
        print(res.summary(), flush=True)


def cmd_twin_check(args: argparse.Namespace) -> None:
    """``hexcpg robot``'s path against the MuJoCo twin, judged by its truth against ``hexcpg sim``."""
    from ..experiments.twin_check import TwinSpec, twin_check
    from ..sim.model import parse_terrain

    cfg, sources = walk_setup(args)
    parse_terrain(args.terrain)  # checked before the twin starts, as the robot and the profile are
    robot, profile = robot_of(args), servo_profile(args)
    spec = TwinSpec(args.robot, args.terrain, args.faults, args.servo_profile, args.servos_as)
    obs = observers(args, robot)
    raise_on_stop_signals()  # from here on SIGTERM stops the walk at the stand and the twin with it
    res = twin_check(cfg, robot, spec, profile, obs, sources, args.truth_log)
    emit(args, res.to_dict(with_rows=bool(args.log)), res.summary(res.run.summary()))
    exit_of(res.run)  # a stopped walk says so first: its verdict is of a walk cut short
    if not res.passed:
        raise SystemExit(1)


def cmd_bus_plan(args: argparse.Namespace) -> None:
    """``hexcpg bus-plan``: the highest loop rate and its traffic, from packet sizes."""
    from ..hardware.bus_plan import bus_plan, check_request
    from ..hardware.plan import BusModel
    from ..shipped_robots import resolve_robot

    robot = resolve_robot(args.robot)
    check_request(robot, args.baud, args.positions, args.rate)
    model = BusModel(float(args.baud), adapter_latency_s(args.latency_ms, args.adapter))
    rep = bus_plan(robot, model, args.touch, args.positions, args.rate, args.check, args.robot)
    emit(args, rep.data, rep.summary())


def cmd_robot(args: argparse.Namespace) -> None:
    from ..hardware.backend import open_robot_backend
    from ..io.dryrun import DryRunBackend
    from ..io.loop import run
    from ..io.run_report import check_imu_request
    from ..io.signals import StopSignals
    from ..locomotion.excite import walk_or_excite
    from ..sim.profile import robot_sag

    cfg, sources = walk_setup(args)
    check_imu_request(args.dry_run, args.imu_port, cfg.attitude_control)
    robot = robot_of(args)
    sag = robot_sag(robot, args.servo_profile, cfg.sag_compensation, 1.0 / cfg.control_hz)
    cfg, controller = walk_or_excite(vars(args), cfg, robot, sag)  # every change is checked before anything moves
    from ..io.foxglove_live import foxglove_server

    fox = foxglove_server(args.foxglove, args.foxglove_public, robot)  # a port in use is refused before anything moves
    backend: Backend
    with StopSignals() as signals:  # from here on a stop signal waits for the bus transaction under way
        if args.dry_run:
            backend = DryRunBackend(robot, controller.dt)
        else:
            ports = {"baud": args.baud, "imu_port": args.imu_port, "imu_baud": args.imu_baud}
            backend = open_robot_backend(
                args.port, robot, controller.dt, **ports, torque_off=args.torque_off, signals=signals
            )
        try:
            rep = run(backend, controller, cfg.duration_s, observers(args, robot, 0, fox), sources, signals=signals)
        finally:
            signals.disarm()  # the summary comes out whatever arrives now
            backend.close()
            if fox is not None:
                fox.stop()
        from ..io.run_report import bring_up_lines, robot_run_report

        d, line = robot_run_report(rep, backend, cfg.duration_s, with_imu=bool(args.imu_port))
        emit(args, d, line + "\n" + rep.summary() + bring_up_lines(backend))
    exit_of(rep)


def add_emulate(add: Add) -> None:
    p = add("emulate", "serve the robot's servos (AX-12A or X-series) on a pseudo-terminal (prints its device path)")
    p.add_argument("--sim", action="store_true", help="back the servos with the MuJoCo robot (digital twin)")
    p.add_argument("--terrain", default="flat", help="the twin's terrain (with --sim)")
    add_servo_profile_option(p)
    p.add_argument(
        "--faults",
        metavar="SPEC",
        default=None,
        help="e.g. corrupt=0.01,drop=0.01,missing=5+7,overload=12,reset_id=1@2.0,seed=0",
    )
    p.add_argument("--baud", type=whole("--baud", 1), default=1_000_000, help="bit rate, bps")
    p.add_argument("--duration", type=positive("--duration"), default=None, help="s (default: until Ctrl-C)")
    p.add_argument("--seed", type=seed_number, default=0, help="the twin's terrain seed (with --sim)")
    p.add_argument(
        "--truth-log",
        metavar="FILE.csv",
        default=None,
        help="the twin's ground truth every 10 ms, in the telemetry format (with --sim)",
    )
    p.add_argument(
        "--config",
        metavar="FILE.toml",
        default=None,
        help="the walk the client runs, for the ideal speed the truth is compared with (with --sim)",
    )
    add_robot_option(p)
    add_adapter_options(p)
    p.add_argument(
        "--relayed",
        action="store_true",
        help="the line is a link to a relay (the thesis's Bluetooth bridge): the servos hear it at any --baud",
    )
    p.add_argument(
        "--poll-ms",
        type=float,
        default=0.0,
        help="after each status, poll the pty this long for the next request instead of sleeping "
        "(a core to spare: the emulator's wake-up leaves its reply; default 0, never)",
    )
    p.add_argument(
        "--scramble",
        type=seed_number,
        default=None,
        metavar="SEED",
        help="the owner's robot out of the box: servos at unknown IDs and baud rates, horns off by up to 30 deg "
        "(docs/bring-up.md)",
    )
    p.add_argument("--truth", metavar="F.json", default=None, help="write what --scramble drew (for tests)")
    p.add_argument(
        "--servos-as", metavar="F.json", default=None, help="the horns and directions of a --truth file, IDs set up"
    )
    p.add_argument("--hands", metavar="SOCKET", default=None, help="the owner's hands: a Unix socket (bring-up.md)")
    p.set_defaults(func=cmd_emulate)


def add_twin_check(add: Add) -> None:
    p = add("twin-check", "prove the robot path in physics: hexcpg robot on the MuJoCo twin, with its ground truth")
    add_walk_options(p)
    p.add_argument("--servos-as", metavar="F.json", default=None, help="the twin's horns as emulate --truth wrote them")
    p.add_argument("--terrain", default="flat", help="the twin's terrain (default flat)")
    add_servo_profile_option(p)
    p.add_argument("--faults", metavar="SPEC", default=None, help="bus faults, as for emulate (e.g. corrupt=0.01)")
    p.add_argument(
        "--truth-log",
        metavar="FILE.csv",
        default=None,
        help="the twin's ground truth during the walk, on the controller's clock (t_s)",
    )
    add_robot_option(p)
    p.set_defaults(func=cmd_twin_check)


def add_robot(add: Add) -> None:
    p = add("robot", "walk the real robot (or the emulator) through the Dynamixel bus")
    add_walk_options(p)
    p.add_argument("--port", default=None, help="serial device of the servo bus")
    p.add_argument("--baud", type=whole("--baud", 1), default=1_000_000, help="bit rate, bps")
    p.add_argument("--dry-run", action="store_true", help="compute, check and log the commands without a port")
    p.add_argument("--imu-port", default=None, help="serial device of the IMU ($IMU frames)")
    p.add_argument("--imu-baud", type=whole("--imu-baud", 1), default=115200, help="bit rate, bps")
    p.add_argument("--torque-off", action="store_true", help="turn the torque off at the end")
    p.add_argument("--excite", action="store_true", help="chirps per joint at the stand, for identify")
    add_servo_profile_option(p)
    add_foxglove_options(p)
    add_robot_option(p)
    p.set_defaults(func=cmd_robot)


def add_bus_plan(add: Add) -> None:
    p = add("bus-plan", "the highest loop rate of the servo bus and the traffic that achieves it")
    add_robot_option(p)
    p.add_argument("--baud", type=int, default=1_000_000, help="bps (default %(default)s)")
    add_adapter_options(p)
    p.add_argument("--touch", choices=TOUCH_MODES, default="all", help="whose joint-1 load a tick reads")
    p.add_argument(
        "--positions",
        type=int,
        default=None,
        help="position reads a tick (default 1); with --rate the most a tick, as bring-up's (default 4)",
    )
    p.add_argument(
        "--rate",
        type=float,
        default=None,
        help="Hz: the plan bring-up uses at this rate (the hold budget: a lower rate, or its refusal)",
    )
    p.add_argument("--check", action="store_true", help="time the plan on `hexcpg emulate` (wall clock, ~3 s)")
    p.set_defaults(func=cmd_bus_plan)
