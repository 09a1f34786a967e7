"""``hexcpg emulate`` as library code: the robot's servos on a pseudo-terminal, backed or not
by the MuJoCo twin, until a duration or Ctrl-C; and its entry point for another process.

This module composes :mod:`hexcpg.hardware` (the emulator, its pacer and IMU pty) and
:mod:`hexcpg.sim` (the twin) without either importing the other. ``python -m hexcpg.emulation
OPTIONS`` (one JSON object of :class:`EmulateOptions`' fields) is what
:class:`hexcpg.hardware.emulate_process.EmulatorProcess` runs: it prints the device path (and
the twin's IMU device), serves, and at SIGTERM prints :meth:`EmulateResult.to_dict` as JSON.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import HexcpgError, ParameterError

if TYPE_CHECKING:
    from .hardware.emulator import Emulator
    from .hardware.scramble import HandsChannel, Scramble
    from .robot import Robot
    from .sim.twin import MujocoPlant


@dataclass(frozen=True)
class EmulateOptions:
    """What ``hexcpg emulate`` serves (its options, by the same names; SI units but ``poll_ms``)."""

    robot: str | None = None  # a shipped robot's name or a description file (None: the default)
    baud: int = 1_000_000
    latency_s: float = 0.0  # the USB adapter's, added to each reply
    duration_s: float | None = None  # None: until Ctrl-C (or SIGTERM)
    relayed: bool = False
    poll_ms: float = 0.0
    faults: str | None = None
    sim: bool = False  # back the servos with the MuJoCo twin
    terrain: str = "flat"
    seed: int = 0
    truth_log: str | None = None
    config: str | None = None
    servo_profile: str | None = None
    scramble: int | None = None
    truth: str | None = None
    servos_as: str | None = None
    hands: str | None = None

    def check(self) -> None:
        """Refuse what cannot be served, before anything starts."""
        from .hardware.emulator import MAX_POLL_S
        from .outputs import check_output_file

        if not (math.isfinite(self.poll_ms) and 0.0 <= self.poll_ms <= MAX_POLL_S * 1e3):
            raise ParameterError("--poll-ms", self.poll_ms, f"a polling time in 0..{MAX_POLL_S * 1e3:g} ms")
        if (self.truth_log or self.config or self.servo_profile) and not self.sim:
            what = self.truth_log or self.config or self.servo_profile
            raise ParameterError("--truth-log/--config/--servo-profile", what, "used with --sim (the MuJoCo twin)")
        if self.truth_log:
            check_output_file(self.truth_log, "--truth-log", (".csv",))


@dataclass(frozen=True)
class EmulateResult:
    """The bus's statistics and timing (``bus``); with the twin, its terrain and ground truth
    by the metric names of ``hexcpg sim``."""

    bus: dict[str, Any]
    terrain: str | None = None
    truth: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        if self.truth is None:
            return self.bus
        return {"terrain": self.terrain, "truth": self.truth, "bus": self.bus}

    def summary(self) -> str:
        """The twin's truth ("" without the twin)."""
        from .sim.run import truth_lines

        if self.truth is None:
            return ""
        if not self.truth["walked"]:
            return f"twin on {self.terrain}: the servos did not walk; fell: {self.truth['fell']}"
        return truth_lines(f"twin on {self.terrain}", self.truth)


def emulated_robot(opts: EmulateOptions) -> tuple[Robot, Scramble | None]:
    """The robot whose servos are served, as they really are: ``servos_as`` a truth file's horns
    and directions (IDs set up), ``scramble`` a robot out of the box (its truth written first)."""
    from .outputs import check_output_file, write_bytes_atomic
    from .shipped_robots import resolve_robot

    robot = resolve_robot(opts.robot)
    if opts.servos_as:
        from .hardware.scramble import scramble_from_dict
        from .inputs import parse_json, read_text

        if opts.scramble is not None:
            raise ParameterError("--servos-as", opts.servos_as, "left out with --scramble (which draws them)")
        text = read_text(opts.servos_as, "--servos-as")
        drawn = scramble_from_dict(parse_json(text, opts.servos_as), robot, opts.servos_as)
        return drawn.truth_robot(robot), None
    if opts.scramble is None:
        if opts.truth:
            raise ParameterError("--truth", opts.truth, "used with --scramble SEED")
        return robot, None
    from .hardware.scramble import scramble

    if opts.relayed:
        raise ParameterError("--relayed", True, "left out with --scramble (its servos hear one baud rate each)")
    if opts.truth:
        check_output_file(opts.truth, "--truth", (".json",))
    drawn = scramble(robot, opts.scramble)
    if opts.truth:
        write_bytes_atomic(opts.truth, (json.dumps(drawn.to_dict(), indent=1) + "\n").encode())
    return drawn.truth_robot(robot), drawn


def serve_emulation(opts: EmulateOptions, announce: Callable[[list[str], str], None]) -> EmulateResult:
    """Serve ``opts`` until its duration, Ctrl-C or SIGTERM (KeyboardInterrupt), then measure.

    ``announce(devices, line)`` is told the device paths (the bus, then the twin's IMU) and a
    line that says what is served, once the emulator is up.
    """
    from .hardware.emulate_process import BusClockPacer, ImuPty
    from .hardware.emulator import parse_faults, robot_emulator

    opts.check()
    robot, scrambled = emulated_robot(opts)
    faults = parse_faults(opts.faults) if opts.faults else None
    walk = None
    if opts.config:
        from .locomotion.config import load_config

        walk = load_config(opts.config)
    plant = _plant(opts, robot)
    imu = ImuPty(plant) if plant is not None else None
    emulator = robot_emulator(
        robot,
        baud=opts.baud,
        faults=faults,
        plant=plant,
        realtime=plant is None,
        latency_s=opts.latency_s,
        relayed=opts.relayed,
        poll_s=opts.poll_ms * 1e-3,
        line_baud=scrambled is not None,
    )
    if scrambled is not None:
        scrambled.apply(emulator)
    # With the twin, a pacer lets the physics follow the wall clock between packets (the
    # emulator's own realtime mode would catch up only when the next bytes arrive).
    with emulator as emu:
        pacer = BusClockPacer(emu) if plant is not None else None
        hands = None
        try:  # a stop signal as soon as the device is out (even while announcing it) ends the serving
            # everything it serves is up before its devices are announced: a client that starts as
            # the path is printed finds the hands' socket too (a calibration did not, once numba's
            # import no longer delayed it)
            hands = _hands(opts, emu, robot)
            announce([emu.device] + ([imu.device] if imu else []), _serving_line(opts, robot, emu.device, imu))
            _serve_until_end(opts, hands)
        except KeyboardInterrupt:
            pass
        finally:
            if hands is not None:
                hands.close()
            if imu is not None:
                imu.stop()
            if pacer is not None:
                pacer.stop()
        bus = dataclasses.asdict(emu.stats())
        bus["timing"] = dataclasses.asdict(emu.timing())
    if plant is None:
        return EmulateResult(bus)
    return EmulateResult(bus, plant.terrain.spec, twin_truth(plant, robot, walk, opts.truth_log))


def _plant(opts: EmulateOptions, robot: Robot) -> MujocoPlant | None:
    if not opts.sim:
        return None
    from .sim.profile import load_profile
    from .sim.twin import MujocoPlant

    profile = load_profile(opts.servo_profile) if opts.servo_profile else None
    return MujocoPlant(robot, opts.terrain, seed=opts.seed, profile=profile)


def _serving_line(opts: EmulateOptions, robot: Robot, device: str, imu: Any) -> str:
    from .servos import robot_protocol

    kinds = ", ".join(
        f"{n} {m}" for m, n in Counter(robot.servo_models[j] for _i, j in np.ndindex(robot.servo_id.shape)).items()
    )
    return (
        f"emulating {kinds} (Protocol {robot_protocol(robot):.1f}) at {opts.baud} bps on {device}"
        f"{f' (MuJoCo twin; IMU frames on {imu.device})' if imu else ''}; Ctrl-C stops"
    )


def _hands(opts: EmulateOptions, emu: Emulator, robot: Robot) -> HandsChannel | None:
    """The owner's hands' socket (``hands`` SOCKET), listening, or None."""
    if not opts.hands:
        return None
    from .hardware.scramble import HandsChannel

    return HandsChannel(opts.hands, emu, robot)


def _serve_until_end(opts: EmulateOptions, hands: HandsChannel | None) -> None:
    """Wait for the duration (or Ctrl-C), serving the owner's hands meanwhile."""
    end = None if opts.duration_s is None else time.monotonic() + opts.duration_s
    while end is None or time.monotonic() < end:
        hands.serve_for(0.1) if hands else time.sleep(0.1)


def twin_truth(plant: MujocoPlant, robot: Robot, walk: Any, truth_log: str | None) -> dict[str, Any]:
    """The twin's ground truth at the emulator's exit, by the metric names of ``hexcpg sim``
    (``walk``: the walk the client ran, for the ideal speed; None: the default walk)."""
    from .locomotion.config import WalkConfig
    from .locomotion.controller import Controller
    from .sim.run import WalkRef
    from .sim.twin import truth_summary, walking_window, write_truth_log

    log, wall = plant.truth.log()
    walk = replace(walk or WalkConfig(), sag_compensation=False)  # the reference's stroke and period only
    ref = WalkRef.of(Controller(walk, robot))
    truth = truth_summary(log, plant.terrain, robot, ref, walking_window(log, ref.period_s))
    if truth_log:
        write_truth_log(truth_log, log, wall)
    return truth


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m hexcpg.emulation OPTIONS``: serve, print the device path(s), and at the end
    the result as one JSON line; an error is one line on stderr, exit 2."""
    from .io.signals import raise_on_stop_signals
    from .outputs import json_safe

    args = list(sys.argv[1:] if argv is None else argv)
    try:
        if len(args) != 1:
            raise HexcpgError("usage: python -m hexcpg.emulation '{\"baud\": 1000000, ...}'")
        opts = EmulateOptions(**json.loads(args[0]))

        def announce(devices: list[str], line: str) -> None:
            print("\n".join(devices), flush=True)
            sys.stderr.write(f"hexcpg: {line}\n")
            sys.stderr.flush()

        raise_on_stop_signals()  # SIGTERM ends the emulation like Ctrl-C: the twin's truth is still reported
        res = serve_emulation(opts, announce)
    except (HexcpgError, TypeError, ValueError) as exc:
        sys.stderr.write(f"hexcpg: error: {exc}\n")
        return 2
    except KeyboardInterrupt as exc:  # a stop signal before the emulator was up: 128 + its number
        from .io.signals import signal_exit_code, signal_of

        sys.stderr.write("hexcpg: interrupted\n")
        return signal_exit_code(signal_of(exc))
    print(json.dumps(json_safe(res.to_dict())), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
