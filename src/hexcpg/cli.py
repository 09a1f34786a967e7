"""The ``hexcpg`` command line: parse, call the library, print or plot.

Every command prints a human summary, or one JSON object with ``--json``. Errors are
one line on stderr with exit code 2.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

import numpy as np

from . import __version__
from .errors import HexcpgError
from .hardware.plan import add_adapter_options, register_bus_plan
from .optimize.cli import add_optimize_parser
from .outputs import json_safe

if TYPE_CHECKING:
    import mujoco

    from .cpg.oscillator import KimuraParams
    from .hardware.emulator import AX12Emulator
    from .hardware.scramble import Scramble
    from .io.backend import Backend
    from .io.foxglove_live import FoxgloveServer
    from .io.loop import Observer, RunResult
    from .io.ros2_topics import BasePose
    from .io.signals import StopSignals
    from .locomotion.config import CommandStream, WalkConfig
    from .robot import Robot
    from .sim.backend import MujocoBackend
    from .sim.profile import ServoProfile
    from .sim.twin import MujocoPlant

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


class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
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


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args: object, **kwargs: object) -> None:
        kwargs.setdefault("formatter_class", _HelpFormatter)
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message: str) -> NoReturn:  # one line, exit 2
        sys.stderr.write(f"hexcpg: error: {message} (see 'hexcpg --help')\n")
        raise SystemExit(2)


def _finite(name: str) -> Callable[[str], float]:
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{name} must be finite, got {text!r}")
        return value

    return parse


def _whole(name: str, lo: int, hi: int | None = None, why: str = "") -> Callable[[str], int]:
    """An argparse type: a whole number in [lo, hi]; the error names the option and the range."""
    allowed = f"a whole number >= {lo}" if hi is None else f"a whole number in {lo}..{hi}"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be {allowed}, got {text!r}") from None
        if value < lo or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(f"{name} must be {allowed}{why}, got {text!r}")
        return value

    return parse


_seed = _whole("--seed", 0)  # numpy's generators take seeds >= 0


def _positive(name: str) -> Callable[[str], float]:
    """An argparse type: a finite number > 0."""
    finite = _finite(name)

    def parse(text: str) -> float:
        value = finite(text)
        if value <= 0:
            raise argparse.ArgumentTypeError(f"{name} must be > 0, got {text!r}")
        return value

    return parse


def _emit(args: argparse.Namespace, data: Mapping[str, object], summary: str) -> None:
    """Print the summary (or ``data`` as JSON), with the output files written ("wrote")."""
    wrote = _written(args)
    if args.json:
        print(json.dumps(json_safe({**data, "wrote": wrote} if wrote else data)))
    else:
        print(summary + "".join(f"\nwrote {path} ({size:,} bytes)" for path, size in wrote.items()))


def _written(args: argparse.Namespace) -> dict[str, int]:
    """The output files of the command's options that exist now: path -> bytes."""
    out = {}
    for dest in _OUTPUT_OPTIONS:
        value = getattr(args, dest, None)
        for path in value if isinstance(value, list) else [value] if value else []:  # --log may come twice
            if Path(path).is_file():
                out[str(path)] = Path(path).stat().st_size
    return out


def _progress(desc: str, enabled: bool) -> Callable[[float, float], None]:
    """A 0-100 % bar on stderr, drawn at the first update (so input refused first draws none)."""
    from tqdm import tqdm

    bars: list[tqdm] = []

    def update(done: float, total: float) -> None:
        if not enabled:
            return
        if not bars:
            bars.append(tqdm(total=100, desc=desc, unit="%", leave=False, file=sys.stderr))
        bar = bars[0]
        bar.n = int(100 * done / total)
        bar.refresh()
        if done >= total:
            bar.close()

    return update


def _close_bars() -> None:
    """Clear every open tqdm bar (tqdm's own registry), so an error starts a clean line."""
    tqdm_mod = sys.modules.get("tqdm")
    if tqdm_mod is not None:
        for bar in list(getattr(tqdm_mod.tqdm, "_instances", ())):
            bar.close()


def _params(args: argparse.Namespace) -> KimuraParams:
    from .cpg.oscillator import KimuraParams

    return KimuraParams(tau=args.tau, tau_prime=args.tau_prime, beta=args.beta, u0=args.u0, w_fe=args.wfe)


def cmd_oscillator(args: argparse.Namespace) -> None:
    from .cpg.analysis import measure_oscillation
    from .cpg.network import CPGNetwork, simulate
    from .cpg.oscillator import initial_state
    from .cpg.theory import matsuoka_period_s, predicts_oscillation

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
    _emit(args, data, summary)


def _x0(seed: int | None) -> np.ndarray | None:
    from .cpg.oscillator import initial_state

    return None if seed is None else initial_state(6, np.random.default_rng(seed))


def cmd_gait(args: argparse.Namespace) -> None:
    from .cpg.gaits import gait_network, gait_spec
    from .cpg.network import simulate
    from .cpg.report import analyse_run, long_run, single_amplitude, transient_exceeds_limit
    from .cpg.theory import run_length_s

    if args.sequence:
        from .cpg.gaits import GaitSpec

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
        progress=_progress(f"{args.gait} ({args.preset})", not args.json),
    )
    rep = analyse_run(tr, spec, single_amplitude(net), args.gait, args.preset)
    data, after = rep.to_dict(), ""
    # what the notes measure (G6): the motion after a transient past the health limit
    lr = long_run(net, x0=_x0(args.seed)) if transient_exceeds_limit(rep) else None
    if lr is not None:
        data["long_run"] = lr.to_dict()
        after = f"\n  its {float(tr.t[-1]):.0f} s run passed the health limit; the long run, {lr.describe()}"
    if args.plot:
        from .plotting import plot_network_output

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
    _emit(args, data, summary)


def cmd_sweep(args: argparse.Namespace) -> None:
    from .cpg.sweep import sweep

    res = sweep(args.param, args.values, progress=_progress(f"sweep {args.param}", not args.json))
    if args.plot:
        from .plotting import plot_sweep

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
    _emit(args, res.to_dict(), "\n".join(lines))


def cmd_tune(args: argparse.Namespace) -> None:
    from .cpg.gaits import gait_network
    from .cpg.tuning import tune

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
    _emit(args, data, summary)
    if not r.converged:
        raise SystemExit(1)


def cmd_transition(args: argparse.Namespace) -> None:
    from .cpg.transition import transition

    r = transition(args.from_gait, args.to_gait, args.preset, x0=_x0(args.seed))
    if args.plot:
        from .plotting import plot_network_output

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
    _emit(args, data, summary)


def cmd_map(args: argparse.Namespace) -> None:
    from .cpg.oscillator import KimuraParams
    from .cpg.sweep import oscillation_map
    from .cpg.theory import oscillation_bounds

    beta = np.linspace(args.beta_min, args.beta_max, args.n)
    w_fe = np.linspace(args.wfe_min, args.wfe_max, args.n)
    bar = _progress("oscillation map", not args.json)
    m = oscillation_map(list(beta), list(w_fe), progress=lambda i, n: bar(i, n))
    if args.plot:
        from .plotting import plot_oscillation_map

        bounds = np.array([oscillation_bounds(KimuraParams(beta=b)) for b in beta])
        plot_oscillation_map(beta, w_fe, m.period_s, bounds[:, 0], bounds[:, 1], args.plot)
    data = {
        "beta": beta.tolist(),
        "w_fe": w_fe.tolist(),
        "oscillates": m.oscillates.tolist(),
        "predicted": m.predicted.tolist(),
        "agreement": m.agreement,
    }
    _emit(
        args,
        data,
        f"{m.oscillates.sum()} of {m.oscillates.size} grid points oscillate; "
        f"Matsuoka's conditions agree at {100 * m.agreement:.1f} % of them",
    )


def cmd_track(args: argparse.Namespace) -> None:
    from .experiments.tracking_scenario import SCENARIO_DT_S, track_section_5_3
    from .locomotion.tracking import TrackingParams

    dt = SCENARIO_DT_S if args.dt is None else args.dt
    tracking = TrackingParams(law=args.law, dt=dt, gain=args.gain, null_gain=args.k0)
    res = track_section_5_3(tracking=tracking, robot=_robot(args))
    if args.plot:
        from .plotting import plot_tracking_log

        lg = res.log
        plot_tracking_log(
            lg, args.plot, leg=res.leg, title=f"Section 5.3, one leg (L1), law {res.law}, dt {res.dt_s:g} s"
        )
    d = res.to_dict()
    _emit(
        args,
        d,
        f"Section 5.3 with the {res.law} law (dt {res.dt_s:g} s): converges in "
        f"{res.converge_time_s:.3f} s (thesis 0.3 s); retract |e| <= "
        f"{1e3 * res.retract_error_max_m:.4f} mm (thesis 0.5 mm); |theta3| <= "
        f"{res.joint3_max_abs_rad:.2e} rad; {res.saturated_ticks} saturated ticks"
        + ("" if res.meets_thesis else "; does NOT meet the thesis's figures"),
    )


def _robot(args: argparse.Namespace) -> Robot:
    from .robot import require_four_joint_legs
    from .robots import resolve_robot

    robot = resolve_robot(args.robot)
    # the kinematic walk, MuJoCo and the hardware path (robot, emulate without --sim) take 3-joint legs too
    hardware = args.command == "robot" or (args.command == "emulate" and not args.sim)
    if args.command not in ("export", "walk", "sim", "log") and not hardware:
        require_four_joint_legs(robot, f"hexcpg {args.command}{' --sim' if args.command == 'emulate' else ''}")
    return robot


def _walk_setup(args: argparse.Namespace) -> tuple[WalkConfig, list[CommandStream]]:
    """The shared walking options -> (validated config, command sources, telemetry); before anything moves."""
    from .locomotion.config import CommandStream, config_from_args

    cfg = config_from_args(args)
    _check_walk_budget(args, cfg)
    sources = [CommandStream(sys.stdin.fileno())] if args.commands == "-" else []
    return cfg, sources


def _observers(
    args: argparse.Namespace,
    progress_ticks: int = 0,
    robot: Robot | None = None,
    foxglove: FoxgloveServer | None = None,
    with_streams: bool = True,
) -> list[Observer]:
    """The telemetry logs (``--log``, CSV or MCAP) and the live Foxglove stream (unless not
    ``with_streams``: ``hexcpg sim`` builds them from its backend), and a progress bar of
    ``progress_ticks`` ticks (0: none)."""
    out: list[Observer] = _streams(args, robot, foxglove) if with_streams else []
    if progress_ticks and not args.json:
        out.append(_TickBar(f"{args.command} {progress_ticks:,} ticks", progress_ticks))
    return out


def _streams(
    args: argparse.Namespace,
    robot: Robot | None,
    foxglove: FoxgloveServer | None,
    paced: bool = False,
    base_pose: BasePose | None = None,
) -> list[Observer]:
    """The ``--log`` files and the ``--foxglove`` stream of a walk (``base_pose``: the
    simulation's ground truth of the body, for ``odom -> base_link``)."""
    from .io.ros2_bag import log_observer
    from .io.telemetry import TickMargins

    margin = TickMargins()  # each tick's stability margin computed once for all of them
    out: list[Observer] = [log_observer(p, robot or _robot(args), base_pose, margin) for p in args.log or []]
    if foxglove is not None:
        from .io.foxglove_live import FoxgloveLive

        out.append(FoxgloveLive(foxglove, robot or _robot(args), base_pose, paced, margin))
    return out


class _TickBar:
    """Observer: a progress bar of the walk's ticks, drawn on stderr from the first tick."""

    def __init__(self, desc: str, ticks: int) -> None:
        self.update = _progress(desc, True)
        self.ticks = ticks

    def on_tick(self, k: int, obs: object, action: object) -> None:
        if k % 50 == 0 or k + 1 == self.ticks:
            self.update(k + 1, self.ticks)

    def close(self) -> None:
        self.update(self.ticks, self.ticks)  # closes (and clears) the bar


def _catch_sigterm() -> None:
    """SIGTERM and SIGHUP (a closed terminal) stop a walk as Ctrl-C does: at the stand."""
    from .io.signals import raise_on_stop_signals

    raise_on_stop_signals()


def _exit_of(r: RunResult) -> None:
    """The exit code of a run, after its summary (docs/safety.md): 4 where the stop itself
    failed, 3 for a watchdog hold (or a robot run's other holds), 128 + the signal's number
    for a run a stop signal ended (SIGINT 130, SIGTERM 143, SIGHUP 129), at the stand or in a
    hold alike (the summary says which); otherwise the command goes on (0)."""
    from .io.signals import signal_exit_code

    if r.stop_failed:
        sys.stderr.write(f"hexcpg: the stop failed: {r.stop_failed}\n")
        raise SystemExit(4)
    if r.signal is not None:
        raise SystemExit(signal_exit_code(r.signal))
    if r.held:
        raise SystemExit(3)


def _run_line(r: RunResult) -> str:
    return (
        f"  {r.ticks} ticks ({r.duration_s:g} s) on {r.backend}; {r.reason}; "
        f"ended {'in a HOLD' if r.held else 'at the stand'}"
        + (f"; {r.rejected} commands rejected" if r.rejected else "")
    )


def cmd_walk(args: argparse.Namespace) -> None:
    from .errors import ParameterError
    from .experiments.kinematic_walk import Recorder, export_log, summarise_walk
    from .io.kinematic import KinematicBackend
    from .io.loop import run
    from .io.signals import StopSignals
    from .locomotion.controller import Controller

    cfg, sources = _walk_setup(args)
    if cfg.attitude_control:
        raise ParameterError(
            "--attitude-control", True, "a backend with an IMU: hexcpg sim, or hexcpg robot --imu-port"
        )
    robot = _robot(args)
    controller = Controller(cfg, robot)
    period = controller.walker.calibration.period_s
    if cfg.duration_s < 2 * period - 1e-9:
        raise ParameterError(
            "--duration", cfg.duration_s, f">= {2 * period:g} s (two CPG cycles: the first is not measured)"
        )
    rec = Recorder()
    _catch_sigterm()
    ticks = int(round(cfg.duration_s * cfg.control_hz))
    with StopSignals() as signals:  # a stop signal ends the walk between two ticks
        r = run(
            KinematicBackend(robot, controller.dt),
            controller,
            cfg.duration_s,
            [rec, *_observers(args, ticks, robot)],
            sources,
            signals=signals,
        )
    log = rec.log()
    try:
        res = summarise_walk(controller.walker, log, cfg.gait, cfg.preset, heading_rad=controller.heading_rad)
    except ParameterError:
        if r.signal is None:
            raise
        _emit(args, {"run": r.to_dict()}, _run_line(r) + " (too short to measure a cycle)")  # stopped early
        _exit_of(r)
        raise
    if args.export:
        export_log(log, args.export)
    if args.plot:
        from .plotting import plot_footfall

        title = f"{cfg.gait} gait ({cfg.preset}): feet on the ground"
        plot_footfall(log.t, log.swing, args.plot, title=title, period_s=res.period_s)
    d = {**res.to_dict(), "run": r.to_dict()}
    fidelity = ""
    if not cfg.schedule:  # one gait: how it keeps to its design (docs/thesis-notes.md S4)
        from .experiments.fidelity import fidelity_of

        f = fidelity_of(res)
        d["fidelity"] = f.to_dict()
        fidelity = (
            f"  legs in the air at most {f.max_lifted} (designed {f.designed_lifted}; {f.ticks_over} of "
            f"{f.ticks} ticks over); ideal schedule's margin {1e3 * f.ideal_margin_m:.1f} mm "
            f"(walk / ideal {f.margin_ratio:.3f})\n"
        )
    duty = ", ".join(f"{k} {v:.3f}" for k, v in res.duty_factor.items())
    _emit(
        args,
        d,
        f"{cfg.gait} gait, {cfg.preset} preset, {res.law} law, {res.cycles} cycles measured\n"
        f"  duty factor (designed {res.designed_duty_factor:.3f}): {duty}\n"
        f"  stability margin min {1e3 * res.stability.margin_min_m:.1f} mm -> "
        f"{'statically stable' if res.stability.statically_stable else 'NOT statically stable'}\n"
        f"{fidelity}"
        f"  tracking error max {1e3 * res.tracking_error_max_m:.3f} mm; "
        f"{res.saturated_ticks} saturated leg-ticks, {res.unreachable_ticks} unreachable\n"
        f"  body speed {res.body_speed_mps:.4f} m/s, yaw rate {res.yaw_rate_rad_s:.4f} rad/s\n" + _run_line(r),
    )
    _exit_of(r)


def _servo_profile(args: argparse.Namespace) -> ServoProfile | None:
    """``--servo-profile F``, validated (none: the model as built, the default profile's constants)."""
    from .sim.profile import load_profile

    path = getattr(args, "servo_profile", None)
    return load_profile(path) if path else None


def add_servo_profile_option(p: argparse.ArgumentParser) -> None:
    """``--servo-profile F`` of every command that runs the MuJoCo twin (read by :func:`_servo_profile`)."""
    p.add_argument(
        "--servo-profile",
        metavar="F.toml",
        default=None,
        help="servo profile: ramp, damping, friction, armature, backlash, delay, torque scale per servo model "
        "(docs/identify.md) (default: the shipped profile, the twin's constants)",
    )


def cmd_identify(args: argparse.Namespace) -> None:
    from .identify.fit import identify
    from .identify.replay import read_log, replay_input
    from .outputs import check_output_file, write_bytes_atomic
    from .sim.profile import profile_toml

    out = check_output_file(args.out, "--out", (".toml",))
    robot = _robot(args)
    data = replay_input(read_log(args.log), robot, args.log)
    res = identify(data, robot, per_joint=args.per_joint, workers=args.workers, max_iterations=args.iterations)
    write_bytes_atomic(out, profile_toml(res.profile, res.header(args.log)).encode())
    _emit(args, {**res.to_dict(), "profile": str(out)}, res.summary(args.log, str(out)))


def cmd_compare(args: argparse.Namespace) -> None:
    from .identify.compare import compare_logs, write_report
    from .identify.replay import read_log

    a, b = read_log(args.a), read_log(args.b)
    cmp = compare_logs(a, b, args.a, args.b)
    wrote = write_report(cmp, a, b, (Path(args.a).name, Path(args.b).name), Path(args.out)) if args.out else []
    _emit(args, {**cmp.to_dict(), "report": [str(w) for w in wrote]}, cmp.summary(args.a, args.b, wrote))


def _add_identify_parsers(add: Callable[[str, str], argparse.ArgumentParser]) -> None:
    """``identify`` and ``compare`` (issue 28: hexcpg.identify)."""
    p = add("identify", "fit a servo profile to a telemetry log by replaying its commands in MuJoCo")
    p.add_argument("log", help="telemetry log of sim, robot or the twin (--log FILE.csv or .mcap)")
    p.add_argument(
        "--robot", metavar="NAME|TOML", default=None, help="shipped robot or description file (default thesis-hexapod)"
    )
    p.add_argument("--out", metavar="FILE.toml", required=True, help="the identified servo profile")
    p.add_argument("--per-joint", action="store_true", help="one row per joint (j1..jn) rather than per servo model")
    p.add_argument("--workers", type=int, default=2, help="processes for the replays (default 2)")
    p.add_argument("--iterations", type=int, default=15, help="least-squares iterations (default 15)")
    p.set_defaults(func=cmd_identify)
    p = add("compare", "the sim-to-real gap: two logs of the same commands side by side (HTML, PNG)")
    p.add_argument("a", help="the first log (e.g. the robot's)")
    p.add_argument("b", help="the second log (e.g. its commands replayed in sim)")
    p.add_argument("--out", metavar="DIR", default=None, help="write index.html and joints.png here")
    p.set_defaults(func=cmd_compare, output_folders=(("out", "--out"),))


def cmd_sim(args: argparse.Namespace) -> None:
    from .sim.video import ensure_offscreen_gl, every_n_ticks

    if args.video:
        ensure_offscreen_gl()  # before mujoco is imported
    from .io.signals import StopSignals
    from .sim.run import SimConfig, simulate_walk

    walk, sources = _walk_setup(args)
    video_fps = args.video_fps  # frames recorded for --video / --viewer
    cfg = SimConfig(
        walk=walk,
        terrain=args.terrain,
        seed=args.seed,
        video_fps=video_fps if (args.video or args.viewer) else None,
        servo_profile=_servo_profile(args),
    )
    robot = _robot(args)
    from .io.foxglove_live import foxglove_server
    from .io.loop import Fanout
    from .sim.base_pose import base_pose

    fox = foxglove_server(args.foxglove, args.foxglove_public, robot)  # a port in use is refused before anything moves

    def streams(backend: MujocoBackend, n: int) -> Observer:  # the logs and Foxglove, with the truth
        return Fanout(_streams(args, robot, fox, True, base_pose(backend)))

    _catch_sigterm()
    ticks = int(round(walk.duration_s * walk.control_hz))
    try:
        with StopSignals() as signals:  # a stop signal ends the walk between two ticks
            res = simulate_walk(
                cfg,
                robot,
                observers=_observers(args, ticks, with_streams=False),
                sources=sources,
                probes=[streams],
                report_signal=True,
                signals=signals,
            )
    finally:
        if fox is not None:
            fox.stop()
    log = res.log
    if args.plot:
        from .plotting import plot_sim_log

        plot_sim_log(log, args.plot, title=f"{walk.gait} gait on {res.to_dict()['terrain']} ({walk.duration_s:g} s)")
    if args.video or args.viewer:
        from .sim.mjcf import build_model, parse_terrain

        model = build_model(robot, parse_terrain(args.terrain), args.seed)
        fps = walk.control_hz / every_n_ticks(walk.control_hz, video_fps)
        if args.video:
            from .sim.video import render_video

            width, height = args.video_size
            render_video(model, log.frames, args.video, fps=fps, width=width, height=height)
        if args.viewer:
            _view(model, log.frames, fps)
    d = {**res.to_dict(), "run": res.run.to_dict()}
    _emit(
        args,
        d,
        _truth_lines(f"{walk.gait} gait on {d['terrain']}", d) + f"; realtime factor "
        f"{res.realtime_factor:.0f}x\n" + _run_line(res.run),
    )
    _exit_of(res.run)


def _view(model: mujoco.MjModel, frames: np.ndarray, fps: float) -> None:
    """Replay recorded frames in MuJoCo's interactive viewer (needs a desktop)."""
    import os
    import time as _time

    from .errors import HexcpgError

    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise HexcpgError("--viewer needs a desktop (no DISPLAY); use --video FILE.mp4 instead")
    import mujoco
    import mujoco.viewer

    data = mujoco.MjData(model)
    with mujoco.viewer.launch_passive(model, data) as viewer:
        for q in frames:
            if not viewer.is_running():
                break
            data.qpos[:] = q
            mujoco.mj_forward(model, data)
            viewer.sync()
            _time.sleep(1.0 / fps)


def cmd_emulate(args: argparse.Namespace) -> None:
    from collections import Counter

    from .errors import ParameterError
    from .hardware.emulator import MAX_POLL_S, parse_faults
    from .hardware.emulator2 import robot_emulator
    from .hardware.plan import adapter_latency_s
    from .servos import robot_protocol

    latency_s = adapter_latency_s(args)
    if not (math.isfinite(args.poll_ms) and 0.0 <= args.poll_ms <= MAX_POLL_S * 1e3):
        raise ParameterError("--poll-ms", args.poll_ms, f"a polling time in 0..{MAX_POLL_S * 1e3:g} ms")
    robot, scrambled = _scrambled(args, _robot(args))
    faults = parse_faults(args.faults) if args.faults else None
    if (args.truth_log or args.config or args.servo_profile) and not args.sim:
        what = args.truth_log or args.config or args.servo_profile
        raise ParameterError("--truth-log/--config/--servo-profile", what, "used with --sim (the MuJoCo twin)")
    if args.truth_log:
        _check_output(args.truth_log, "--truth-log", (".csv",))
    walk = None
    if args.config:
        from .locomotion.config import load_config

        walk = load_config(args.config)
    plant = None
    if args.sim:
        from .sim.twin import MujocoPlant

        plant = MujocoPlant(robot, args.terrain, seed=args.seed, profile=_servo_profile(args))
    imu = _ImuPty(plant) if plant is not None else None
    emulator = robot_emulator(
        robot,
        baud=args.baud,
        faults=faults,
        plant=plant,
        realtime=plant is None,
        latency_s=latency_s,
        relayed=args.relayed,
        poll_s=args.poll_ms * 1e-3,
        line_baud=scrambled is not None,
    )
    if scrambled is not None:
        scrambled.apply(emulator)
    _catch_sigterm()  # SIGTERM ends the emulation like Ctrl-C: the twin's truth is still reported
    # With the twin, a pacer lets the physics follow the wall clock between packets (the
    # emulator's own realtime mode would catch up only when the next bytes arrive).
    with emulator as emu:
        pacer = _Pacer(emu) if plant is not None else None
        print(emu.device, flush=True)
        if imu is not None:
            print(imu.device, flush=True)  # the twin's IMU: the second line
        kinds = ", ".join(
            f"{n} {m}" for m, n in Counter(robot.servo_models[j] for _i, j in np.ndindex(robot.servo_id.shape)).items()
        )
        sys.stderr.write(
            f"hexcpg: emulating {kinds} (Protocol {robot_protocol(robot):.1f}) at {args.baud} bps on {emu.device}"
            f"{f' (MuJoCo twin; IMU frames on {imu.device})' if imu else ''}; Ctrl-C stops\n"
        )
        sys.stderr.flush()
        try:
            _serve_until_end(args, emu, robot)
        except KeyboardInterrupt:
            pass
        finally:
            if imu is not None:
                imu.stop()
            if pacer is not None:
                pacer.stop()
        import dataclasses

        bus = dataclasses.asdict(emu.stats())
        bus["timing"] = dataclasses.asdict(emu.timing())
    if plant is None:
        if args.json:
            print(json.dumps(json_safe(bus)))
        return
    _twin_exit(args, plant, robot, walk, bus)


def _scrambled(args: argparse.Namespace, robot: Robot) -> tuple[Robot, Scramble | None]:
    """emulate --scramble SEED [--truth F.json]: the servos as they really are (the true zeros and
    directions; the description is the owner's) and what was drawn, its truth written first."""
    from .errors import ParameterError

    if args.servos_as:  # the servos' horns and directions as a truth file says, their IDs set up
        from .hardware.scramble import scramble_from_dict
        from .inputs import parse_json, read_text

        if args.scramble is not None:
            raise ParameterError("--servos-as", args.servos_as, "left out with --scramble (which draws them)")
        text = read_text(args.servos_as, "--servos-as")
        drawn = scramble_from_dict(parse_json(text, args.servos_as), robot, args.servos_as)
        return drawn.truth_robot(robot), None
    if args.scramble is None:
        if args.truth:
            raise ParameterError("--truth", args.truth, "used with --scramble SEED")
        return robot, None
    from .hardware.scramble import scramble
    from .outputs import write_bytes_atomic

    if args.relayed:
        raise ParameterError("--relayed", True, "left out with --scramble (its servos hear one baud rate each)")
    if args.truth:
        _check_output(args.truth, "--truth", (".json",))
    drawn = scramble(robot, args.scramble)
    if args.truth:
        write_bytes_atomic(args.truth, (json.dumps(drawn.to_dict(), indent=1) + "\n").encode())
    return drawn.truth_robot(robot), drawn


def _serve_until_end(args: argparse.Namespace, emu: AX12Emulator, robot: Robot) -> None:
    """emulate's wait for --duration (or Ctrl-C), serving the owner's hands (``--hands SOCKET``) meanwhile."""
    import time as _time

    from .hardware.scramble import HandsChannel

    hands = HandsChannel(args.hands, emu, robot) if args.hands else None
    try:
        end = None if args.duration is None else _time.monotonic() + args.duration
        while end is None or _time.monotonic() < end:
            hands.serve_for(0.1) if hands else _time.sleep(0.1)
    finally:
        if hands is not None:
            hands.close()


def cmd_scan(args: argparse.Namespace) -> None:
    from .hardware.scan import against, format_table, parse_bauds, parse_ids, plan_scan, scan
    from .robots import resolve_robot

    protocols = (1.0, 2.0) if args.protocol is None else (float(args.protocol),)
    bauds = parse_bauds(args.bauds) if args.bauds else None
    plan = plan_scan(protocols, bauds, parse_ids(args.ids), args.latency_ms)
    robot = resolve_robot(args.robot) if args.robot else None
    result = scan(args.port, plan, _progress("scan", not args.json))
    if robot is not None:
        result = against(result, robot)
    _emit(args, result.to_dict(), format_table(result))


def cmd_setup_ids(args: argparse.Namespace) -> None:
    from .hardware.setup_ids import answer_source, setup_ids
    from .robots import resolve_robot

    robot = resolve_robot(args.robot)
    ask, expected = answer_source(args.answers)
    res = setup_ids(robot, args.port, ask, args.baud, args.latency_ms, expected_prompts=expected)
    _emit(args, res.to_dict(), res.summary())


def cmd_calibrate(args: argparse.Namespace) -> None:
    from .hardware.calibrate import run_calibration
    from .hardware.setup_ids import answer_source
    from .robots import resolve_robot

    robot = resolve_robot(args.robot)
    _check_output(args.out, "--out", (".toml",))
    ask, expected = answer_source(args.answers)
    run = run_calibration(robot, args.port, args.out, ask, args.baud, args.latency_ms, expected_prompts=expected)
    _emit(args, {**run.to_dict(), "out": args.out}, run.summary(args.out))


TWIN_SPEED_RATIO_MIN = 0.9  # issue 17: the twin walks at least 0.9 x what hexcpg sim measures
TWIN_HEADING_DRIFT_MAX_DEG_PER_M = 2.0


def cmd_twin_check(args: argparse.Namespace) -> None:
    """Start the twin (``hexcpg emulate --sim``), walk ``hexcpg robot``'s path against it through
    the real driver and IMU reader, then judge the twin's truth against ``hexcpg sim``."""
    import subprocess
    import tempfile
    import time as _time

    from .errors import HexcpgError
    from .hardware.backend import DynamixelBackend
    from .hardware.driver import DynamixelBus
    from .hardware.imu import SerialImuReader
    from .io.loop import run
    from .io.signals import StopSignals
    from .locomotion.controller import Controller
    from .sim.mjcf import parse_terrain
    from .sim.run import SimConfig, WalkRef, simulate_walk
    from .sim.twin import TRUTH_DT_S, read_truth_log, truth_summary

    cfg, sources = _walk_setup(args)
    terrain = parse_terrain(args.terrain)
    if args.truth_log:
        _check_output(args.truth_log, "--truth-log", (".csv",))
    robot = _robot(args)
    profile = _servo_profile(args)  # checked before the twin starts
    controller = Controller(cfg, robot)  # checked before the twin starts
    observers = _observers(args, robot=robot)

    class WallTicks:  # the machine's monotonic clock at each tick, to line the twin's truth up
        def __init__(self) -> None:
            self.wall: list[float] = []

        def on_tick(self, k: int, obs: object, action: object) -> None:
            self.wall.append(_time.monotonic())

        def close(self) -> None:
            pass

    ticks = WallTicks()
    with tempfile.TemporaryDirectory(prefix="hexcpg-twin-") as tmp:
        truth_csv = Path(tmp) / "truth.csv"
        argv = [
            sys.executable,
            "-m",
            "hexcpg.cli",
            "emulate",
            "--sim",
            "--terrain",
            terrain.spec,
            "--duration",
            str(cfg.duration_s + 120.0),
            "--truth-log",
            str(truth_csv),
        ]
        if args.robot:
            argv += ["--robot", args.robot]
        if args.faults:
            argv += ["--faults", args.faults]
        if args.servo_profile:
            argv += ["--servo-profile", args.servo_profile]
        if args.servos_as:
            argv += ["--servos-as", args.servos_as]
        err_path = Path(tmp) / "emulate.err"
        _catch_sigterm()  # from here on SIGTERM stops the walk at the stand and the twin with it
        with err_path.open("w") as err_file:
            # its own session: a Ctrl-C meant for the walk must not stop the twin under it
            emu = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=err_file, text=True, start_new_session=True)

        def twin_error(what: str) -> HexcpgError:
            tail = err_path.read_text().strip().splitlines()[-1:] if err_path.exists() else []
            return HexcpgError(f"the twin {what}" + (f": {tail[0]}" if tail else ""))

        try:
            device = (emu.stdout.readline() if emu.stdout else "").strip()
            imu_device = (emu.stdout.readline() if emu.stdout else "").strip()
            if not device.startswith("/dev/") or not imu_device.startswith("/dev/"):
                raise twin_error("did not start")
            bus = DynamixelBus(device, robot)
            try:
                imu = SerialImuReader(imu_device)
            except BaseException:
                bus.close()
                raise
            with StopSignals() as signals:  # a stop signal waits for the bus transaction, and the tick, under way
                # the twin's emulator pays its physics on the bus (~0.9 ms a READ against the wire's
                # 0.16 ms): the hold budget's plan, sized to that, would slow the walk below the
                # 100 Hz the twin checks (93 Hz, 6 position reads); the twin is no servo to hold
                backend = DynamixelBackend(bus, robot, controller.dt, imu=imu, signals=signals, hold_budget_s=None)
                try:
                    rep = run(backend, controller, cfg.duration_s, [*observers, ticks], sources, signals=signals)
                finally:
                    backend.close()
        finally:
            emu.terminate()
            try:
                emu.communicate(timeout=30)
            except subprocess.TimeoutExpired:
                emu.kill()
                emu.communicate()
        if emu.returncode != 0 or not truth_csv.exists():
            raise twin_error(f"ended with exit code {emu.returncode} and no ground truth")
        log, wall = read_truth_log(truth_csv)
    ref = WalkRef.of(controller)
    if len(ticks.wall) >= 2:  # the walk's own ticks, one CPG cycle in, on the shared clock
        w0, w1 = ticks.wall[0] + ref.period_s, ticks.wall[-1]
        window = slice(int(np.searchsorted(wall, w0)), int(np.searchsorted(wall, w1)))
    else:
        window = slice(0, 0)
    truth = truth_summary(log, terrain, robot, ref, window)
    if args.truth_log and ticks.wall:  # the truth of the walk, on the controller's clock
        from dataclasses import replace as _replace

        from .sim.twin import write_truth_log

        keep = slice(int(np.searchsorted(wall, ticks.wall[0])), int(np.searchsorted(wall, ticks.wall[-1])) + 1)
        sub = {
            f: getattr(log, f)[keep]
            for f in (
                "t",
                "base_pos",
                "rpy",
                "imu_rpy",
                "com",
                "foot_pos",
                "foot_vel",
                "contact",
                "swing",
                "load",
                "q_cmd",
                "q_meas",
            )
        }
        sub["t"] = wall[keep] - ticks.wall[0]
        write_truth_log(args.truth_log, _replace(log, **sub), wall[keep])
    sim = simulate_walk(SimConfig(walk=cfg, terrain=terrain.spec, servo_profile=profile), robot).to_dict()
    walked = bool(truth.get("walked")) and not truth["fell"] and rep.ending == "stand"
    sim_speed = float(sim["speed_mps"])  # type: ignore[arg-type]  # to_dict's values are numbers here
    ratio = float(truth["speed_mps"]) / sim_speed if truth.get("walked") and sim_speed > 0 else math.nan
    passed = (
        walked
        and ratio >= TWIN_SPEED_RATIO_MIN
        and float(truth["heading_drift_deg_per_m"]) <= TWIN_HEADING_DRIFT_MAX_DEG_PER_M
    )
    verdict = {"walked": walked, "speed_vs_sim": ratio, "passed": bool(passed)}
    d = {
        "robot": rep.to_dict(),
        "twin": truth,
        "sim": {k: sim[k] for k in ("speed_mps", "heading_drift_deg_per_m", "fell", "duty_factor")},
        "verdict": verdict,
        "truth_dt_s": TRUTH_DT_S,
        "criteria": {
            "speed_vs_sim_min": TWIN_SPEED_RATIO_MIN,
            "heading_drift_max_deg_per_m": TWIN_HEADING_DRIFT_MAX_DEG_PER_M,
        },
    }
    if args.log:
        d["twin_truth_rows"] = len(log.t)
    summary = _run_line(rep) + "\n"
    if truth.get("walked"):
        summary += _truth_lines(f"the twin's truth ({terrain.spec})", truth) + "\n"
        summary += (
            f"  hexcpg sim, same walk: {sim['speed_mps']:.4f} m/s -> the twin walks "
            f"{verdict['speed_vs_sim']:.3f} x it (at least {TWIN_SPEED_RATIO_MIN}); drift limit "
            f"{TWIN_HEADING_DRIFT_MAX_DEG_PER_M} deg/m\n"
        )
    summary += "PASSED" if verdict["passed"] else "FAILED"
    _emit(args, d, summary)
    _exit_of(rep)  # a stopped walk says so first: its verdict is of a walk cut short
    if not verdict["passed"]:
        raise SystemExit(1)


def _twin_exit(args: argparse.Namespace, plant: MujocoPlant, robot: Robot, walk: WalkConfig | None, bus: dict) -> None:
    """The twin's ground truth at the emulator's exit, by the metric names of ``hexcpg sim``."""
    from .locomotion.config import WalkConfig
    from .locomotion.controller import Controller
    from .sim.run import WalkRef
    from .sim.twin import truth_summary, walking_window, write_truth_log

    log, wall = plant.truth.log()
    ref = WalkRef.of(Controller(walk or WalkConfig(), robot))
    truth = truth_summary(log, plant.terrain, robot, ref, walking_window(log, ref.period_s))
    if args.truth_log:
        write_truth_log(args.truth_log, log, wall)
    d = {"terrain": plant.terrain.spec, "truth": truth, "bus": bus}
    if args.json:
        print(json.dumps(json_safe(d)), flush=True)
        return
    if not truth["walked"]:
        print(f"twin on {plant.terrain.spec}: the servos did not walk; fell: {truth['fell']}", flush=True)
        return
    print(_truth_lines(f"twin on {plant.terrain.spec}", truth), flush=True)


def _truth_lines(title: str, m: dict) -> str:
    """The ground-truth summary that ``sim``, ``emulate --sim`` and ``twin-check`` print."""
    fell = f"FELL at {m['fell_at_s']:.1f} s" if m["fell"] else "did not fall"
    # each joint's servo's stall torque (the twin's AX-12A where a truth does not say)
    clamp = "/".join(f"{nm:g}" for nm in sorted(set(m.get("stall_torque_nm") or [1.5])))
    return (
        f"{title}, {m['duration_s']:g} s measured: {fell}\n"
        f"  speed {m['speed_mps']:.4f} m/s = {m['speed_ratio']:.3f} x the kinematic {m['ideal_speed_mps']:.4f}\n"
        f"  heading drift {m['heading_drift_deg_per_m']:.2f} deg/m, "
        f"lateral drift {m['lateral_drift_m']:.3f} m\n"
        f"  roll rms/max {m['roll_rms_deg']:.2f}/{m['roll_max_deg']:.2f} deg, "
        f"pitch rms/max {m['pitch_rms_deg']:.2f}/{m['pitch_max_deg']:.2f} deg\n"
        f"  foot slip {m['foot_slip_mps']:.4f} m/s; peak torque {m['torque_max_nm']:.2f} N m, "
        f"{100 * m['torque_clamp_share']:.2f} % of joint-ticks at the {clamp} N m clamp"
    )


def _check_output(path: str, option: str, suffixes: tuple[str, ...]) -> None:
    """An output path must end in one of ``suffixes`` and be writable where it is."""
    from .outputs import check_output_file

    check_output_file(path, option, suffixes)


# argparse dest -> the option of every output file; its suffixes: hexcpg.outputs.
_OUTPUT_OPTIONS = {
    "plot": "--plot",
    "video": "--video",
    "export": "--export",
    "log": "--log",
    "truth_log": "--truth-log",
    "urdf": "--urdf",
    "to": "--to",
    "ros2_control_yaml": "--ros2-control-yaml",
}


def _output_suffixes(dest: str) -> tuple[str, ...]:
    """The suffixes an output option accepts (matplotlib's formats only when --plot is given)."""
    from .outputs import CSV_SUFFIXES, EXPORT_SUFFIXES, VIDEO_SUFFIXES, figure_suffixes

    if dest == "plot":
        return figure_suffixes()
    if dest in ("log", "to"):
        from .io.ros2_bag import LOG_SUFFIXES

        return LOG_SUFFIXES
    if dest == "ros2_control_yaml":
        return (".yaml", ".yml")
    return {"video": VIDEO_SUFFIXES, "export": EXPORT_SUFFIXES, "urdf": (".urdf",)}.get(dest, CSV_SUFFIXES)


def _check_outputs(args: argparse.Namespace) -> None:
    """Every output path of the command, checked before any work starts (hexcpg.outputs). The
    folders a command names in ``output_folders`` ((dest, option) pairs: demo, reproduce and
    optimize ``--out``, export ``--mjcf``) are checked as folders, and ``args.replaced`` gets
    each non-empty one with the names a rerun replaces (not optimize's ``--resume``, which goes on there)."""
    from .outputs import check_output_dir

    for dest, option in _OUTPUT_OPTIONS.items():
        value = getattr(args, dest, None)
        for path in value if isinstance(value, list) else [value] if value else []:  # --log may come twice
            _check_output(path, option, _output_suffixes(dest))
    if isinstance(getattr(args, "log", None), list):
        from .io.ros2_bag import check_log_paths

        check_log_paths(args.log)
    args.replaced = []
    for dest, option in getattr(args, "output_folders", ()):  # set by the command
        folder = getattr(args, dest, None)
        if folder and not getattr(args, "resume", False):
            names = check_output_dir(folder, option)
            if names:
                args.replaced.append((folder, names))


# Sizes and times that cannot fit are refused before any work, with the limit named. The
# per-unit costs were measured with `/usr/bin/time -f "%e s %M KB" hexcpg ...` (2 cores,
# 2026-12-15); each limit keeps a run near or under 1-2 GB of memory.
MAX_OSCILLATOR_STEPS = 50_000_000  # oscillator records every step: ~24 B a step -> ~1.2 GB
MAX_GAIT_CYCLES = 3_000  # gait at 2 ms samples: ~0.3 MB a 2 s cycle -> ~1 GB, ~11 s
MAX_MAP_N = 1_000  # map: ~0.36 ms a grid point -> 1e6 points in ~6 min
MAX_TRACK_STEPS = 200_000  # track: ~4.5 KB a step -> ~0.9 GB, ~20 s (--dt 1e-5 on its 2 s cycle)
MAX_TRACK_DT_S = 0.01  # one 100 Hz control tick: 200 samples on the 2 s cycle
MAX_LOOP_TICKS = 20_000_000  # robot / twin-check: the loop's 24 B a tick -> 480 MB (55 h at 100 Hz)
# The walk's own limits (period, heading, yaw rate, ...) are hexcpg.locomotion.config.LIMITS:
# WalkConfig and every Command check them, whichever source they come from.


def _check_budget(args: argparse.Namespace) -> None:
    """Refuse a run whose memory or time cannot fit, naming the option and its limit."""
    from .cpg.oscillator import DEFAULT_DT_S
    from .errors import ParameterError

    if args.command == "oscillator" and args.dt > 0 and args.duration > 0:
        steps = args.duration / args.dt
        if steps > MAX_OSCILLATOR_STEPS:
            limit = f"at most {MAX_OSCILLATOR_STEPS:.0e} steps (about 1.2 GB of samples)"
            if args.dt < DEFAULT_DT_S:
                raise ParameterError(
                    "--dt",
                    args.dt,
                    f">= {args.duration / MAX_OSCILLATOR_STEPS:g} s for --duration {args.duration:g}: {limit}",
                )
            raise ParameterError(
                "--duration", args.duration, f"<= {MAX_OSCILLATOR_STEPS * args.dt:g} s at --dt {args.dt:g}: {limit}"
            )
    if args.command == "track" and args.dt is not None:
        lo = 2.0 / MAX_TRACK_STEPS  # the scenario's one 2 s cycle
        if not lo <= args.dt <= MAX_TRACK_DT_S:
            raise ParameterError(
                "--dt", args.dt, f"in [{lo:g}, {MAX_TRACK_DT_S:g}] s (at most {MAX_TRACK_STEPS:,} steps, about 1 GB)"
            )
    if args.command == "transition" and args.from_gait == args.to_gait:
        raise ParameterError("TO", args.to_gait, f"a gait other than FROM ({args.from_gait})")
    if args.command == "map" and (args.beta_min < 0 or args.wfe_min < 0):
        option, value = ("--beta-min", args.beta_min) if args.beta_min < 0 else ("--wfe-min", args.wfe_min)
        raise ParameterError(option, value, ">= 0 (eq. 3.2's adaptation and mutual inhibition gains)")
    if args.command == "map" and args.beta_min >= args.beta_max:
        raise ParameterError("--beta-max", args.beta_max, f"> --beta-min ({args.beta_min:g})")
    if args.command == "map" and args.wfe_min >= args.wfe_max:
        raise ParameterError("--wfe-max", args.wfe_max, f"> --wfe-min ({args.wfe_min:g})")


def _check_walk_budget(args: argparse.Namespace, cfg: WalkConfig) -> None:
    """The walk's ticks (duration x rate) must fit in memory, and its schedule in its duration (the
    numbers themselves are checked by WalkConfig and Command against config.LIMITS)."""
    from .errors import ParameterError
    from .locomotion.config import MAX_RECORDED_TICKS

    limit = MAX_RECORDED_TICKS if args.command in ("walk", "sim") else MAX_LOOP_TICKS
    ticks = cfg.duration_s * cfg.control_hz
    if ticks > limit:
        raise ParameterError(
            "--duration",
            cfg.duration_s,
            f"<= {limit / cfg.control_hz:g} s at --rate {cfg.control_hz:g} Hz "
            f"(hexcpg {args.command} keeps at most {limit:,} ticks in memory)",
        )
    late = [c.t_s for c in cfg.schedule if c.t_s is not None and c.t_s >= cfg.duration_s]
    if late:
        option = "--transitions" if args.transitions else "--script" if args.script else "--config"
        raise ParameterError(option, late[0], f"a time inside the walk, < --duration ({cfg.duration_s:g} s)")


PACER_MAX_STEP_S = 0.01


class _Pacer:
    """Advances an emulator's bus clock (and its plant) to the wall clock every 5 ms."""

    def __init__(self, emu: AX12Emulator) -> None:
        import threading
        import time as _time

        self._stop = threading.Event()
        t0 = _time.monotonic() - emu.time_s

        def pace() -> None:
            while not self._stop.wait(0.005):
                lag = (_time.monotonic() - t0) - emu.time_s
                while lag > 0:  # in steps of 10 ms at most, so packets are served in between
                    step = min(lag, PACER_MAX_STEP_S)
                    emu.idle(step)
                    lag -= step

        self._thread = threading.Thread(target=pace, daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(1.0)


class _ImuPty:
    """$IMU frames of the twin's true attitude on a pseudo-terminal, at 100 Hz (wall)."""

    def __init__(self, plant: MujocoPlant) -> None:
        import os
        import threading
        import tty

        from .hardware.imu import format_frame

        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.device = os.ttyname(self._slave)
        self._stop = threading.Event()

        def pump() -> None:
            while not self._stop.wait(0.01):
                t, rpy = plant.rpy()
                try:
                    os.write(self._master, format_frame(t, rpy))
                except OSError:
                    break

        self._thread = threading.Thread(target=pump, daemon=True)
        self._thread.start()

    def stop(self) -> None:
        import os

        self._stop.set()
        self._thread.join(1.0)
        os.close(self._master)
        os.close(self._slave)


def cmd_robot(args: argparse.Namespace) -> None:
    from .errors import ParameterError
    from .io.dryrun import DryRunBackend
    from .io.loop import run
    from .io.signals import StopSignals
    from .locomotion.controller import Controller

    cfg, sources = _walk_setup(args)
    if args.dry_run and args.imu_port:  # refused, not ignored: a walk that seems to read an IMU must read one
        raise ParameterError(
            "--imu-port", args.imu_port, "left out with --dry-run: the dry run reads no IMU (a --port walk reads it)"
        )
    if cfg.attitude_control and (args.dry_run or not args.imu_port):
        raise ParameterError(
            "--attitude-control",
            True,
            "an IMU to level the body with: the dry run reads none (hexcpg sim, or --port DEV --imu-port DEV)"
            if args.dry_run
            else "an IMU to level the body with: add --imu-port DEV",
        )
    robot = _robot(args)
    controller = Controller(cfg, robot)  # every scheduled change is checked before anything moves
    from .io.foxglove_live import foxglove_server

    fox = foxglove_server(args.foxglove, args.foxglove_public, robot)  # a port in use is refused before anything moves
    backend: Backend
    with StopSignals() as signals:  # from here on a stop signal waits for the bus transaction under way
        if args.dry_run:
            backend = DryRunBackend(robot, controller.dt)
        else:
            backend = _robot_backend(args, robot, controller.dt, signals)
        try:
            rep = run(backend, controller, cfg.duration_s, _observers(args, 0, robot, fox), sources, signals=signals)
        finally:
            signals.disarm()  # the summary comes out whatever arrives now
            backend.close()
            if fox is not None:
                fox.stop()
        d = rep.to_dict()
        d["comm_errors"] = getattr(backend, "comm_errors", 0)
        d["tolerated_reads"] = getattr(backend, "tolerated_reads", 0)
        d["imu_bad_frames"] = getattr(backend, "imu_bad_frames", 0)
        d["hold_latency_s"] = getattr(backend, "hold_latency_s", None)
        changed = getattr(backend, "changed", {})
        d["bringup_changed"] = {reg: {str(k): v for k, v in c.items()} for reg, c in changed.items()}
        _emit(
            args,
            d,
            f"{rep.ticks} ticks at {rep.achieved_hz:.1f} Hz (target {rep.rate_hz:g}), jitter "
            f"{rep.jitter_ms:.2f} ms, {rep.overruns} overruns ({rep.lost_ticks} ticks lost to them in the "
            f"{cfg.duration_s:g} s; longest tick {d['tick_ms_max'] or 0:.1f} ms, longest gap between ticks "
            f"{rep.interval_ms_max:.1f} ms), {d['comm_errors']} communication errors "
            f"({d['tolerated_reads']} failed reads tolerated)"
            + (f", {d['imu_bad_frames']} bad IMU frames" if args.imu_port else "")
            + "\n"
            + _run_line(rep)
            + "".join(
                f"\n  bring-up set {reg.replace('_', ' ')} on servos {', '.join(map(str, c))} (they had "
                f"{', '.join(sorted(set(map(str, c.values()))))}; left so: the next run finds them ready)"
                for reg, c in changed.items()
                if c
            ),
        )
    _exit_of(rep)


def _robot_backend(args: argparse.Namespace, robot: Robot, dt: float, signals: StopSignals) -> Backend:
    """The bus and the IMU of ``hexcpg robot``, opened and checked before anything moves."""
    from .errors import ParameterError
    from .hardware.backend import DynamixelBackend
    from .hardware.driver2 import bus_for

    if not args.port:
        raise ParameterError("--port", None, "a serial device (or --dry-run)")
    if not (0 < args.imu_baud <= 4_000_000):
        raise ParameterError("--imu-baud", args.imu_baud, "a bit rate in 1..4000000 bps, e.g. 115200")
    if args.imu_port and Path(args.imu_port).resolve() == Path(args.port).resolve():
        raise ParameterError("--imu-port", args.imu_port, "a device other than the servo bus's --port")
    bus = bus_for(args.port, robot, baud=args.baud)
    imu = None
    try:
        if args.imu_port:
            from .hardware.imu import SerialImuReader

            imu = SerialImuReader(args.imu_port, args.imu_baud)
    except BaseException:
        bus.close()
        raise
    return DynamixelBackend(bus, robot, dt, imu=imu, torque_off_at_end=args.torque_off, signals=signals)


def cmd_log(args: argparse.Namespace) -> None:
    from .errors import ParameterError
    from .experiments.kinematic_walk import duty_factors, measurement_window
    from .io.ros2_bag_reader import read_log

    if args.to:
        from .io.ros2_bag_reader import convert_log

        if Path(args.to).suffix == Path(args.file).suffix:
            raise ParameterError("--to", args.to, f"the other format than {args.file}'s (.csv <-> .mcap)")
        lg, _ = convert_log(args.file, args.to, _robot(args))
    else:
        lg = read_log(args.file)  # a telemetry CSV or a hexcpg ROS 2 bag
    if lg.note:
        sys.stderr.write(f"hexcpg: {args.file}: {lg.note}\n")
    # the duty factors as the walk's metrics count them: whole cycles after the first
    period, cycles, window = lg.period_s(), 0, slice(0, len(lg.t))
    if period is not None and len(lg.t) >= 2:
        try:
            window, cycles = measurement_window(len(lg.t), float(lg.t[1] - lg.t[0]), period)
        except ParameterError:  # under two cycles: every tick, and said so
            period = None
    if args.plot:
        from .plotting import plot_footfall

        plot_footfall(lg.t, lg.swing, args.plot, title=f"{Path(args.file).name}: feet on the ground", period_s=period)
    gaits = list(dict.fromkeys(lg.gait))
    duty_factor = duty_factors(lg.swing[window])
    d = {
        "ticks": len(lg.t),
        "duration_s": float(lg.t[-1] - lg.t[0]) if len(lg.t) else 0.0,
        "gaits": gaits,
        "period_s": period,
        "cycles_measured": cycles,
        "duty_factor": duty_factor,
        "duty_factor_every_tick": lg.duty_factor(),
        "measured_joints": bool(np.isfinite(lg.q_meas).any()),
        "imu": bool(np.isfinite(lg.rpy).any()),
        "margin_min_m": float(np.nanmin(lg.margin_m)) if np.isfinite(lg.margin_m).any() else None,
        "note": lg.note or None,
        "written": args.to,
    }
    duty = ", ".join(f"{k} {v:.3f}" for k, v in duty_factor.items())
    over = (
        f"the {cycles} whole cycles of {period:.4g} s (estimated from the swing onsets) after the first"
        if period is not None
        else "every tick (under two CPG cycles)"
    )
    _emit(
        args,
        d,
        f"{d['ticks']} ticks, {d['duration_s']:.2f} s, gaits {' -> '.join(gaits)}\n  duty factor over {over}: {duty}",
    )


def cmd_reproduce(args: argparse.Namespace) -> None:
    from .sim.video import ensure_offscreen_gl

    ensure_offscreen_gl()  # the report has a video still; before mujoco is imported
    from .experiments.reproduce import run_reproduce

    out = run_reproduce(Path(args.out), quick=args.quick, progress=not args.json)
    _emit(
        args,
        out,
        f"wrote {args.out}/index.html and thesis-notes.html: {out['n_claims']} claims ("
        + ", ".join(f"{n} {v}" for v, n in out["counts"].items())
        + f"), {len(out['figures'])} figures, {out['elapsed_s']:.0f} s",
    )


def cmd_demo(args: argparse.Namespace) -> None:
    from .sim.video import ensure_offscreen_gl

    ensure_offscreen_gl()  # the demo renders a video; before mujoco is imported
    from .experiments.demo import run_demo

    out = run_demo(Path(args.out), progress=not args.json, video_size=args.video_size, video_fps=args.video_fps)
    failed = out["failed"]
    _emit(
        args,
        out,
        f"wrote {len(out['files'])} files to {args.out}: "
        + ", ".join(out["files"])
        + "".join(f"\n  FAILED: {f}" for f in failed),
    )
    if failed:  # the figures and metrics are there, but the demo is not complete
        sys.stderr.write(f"hexcpg: error: {len(failed)} output(s) failed: {'; '.join(failed)}\n")
        raise SystemExit(1)


def build_parser() -> argparse.ArgumentParser:
    from .cpg.gaits import GAIT_NAMES, PRESET_NAMES
    from .cpg.oscillator import (
        DEFAULT_DT_S,
        INTEGRATORS,
        THESIS_BETA,
        THESIS_TAU_PRIME_S,
        THESIS_TAU_S,
        THESIS_U0,
        THESIS_W_FE,
    )
    from .cpg.sweep import SWEEP_PARAMS
    from .export.command import add_export_parser
    from .robots import add_robots_parser
    from .serve.cli import add_foxglove_options, add_serve_parser

    parser = _Parser(
        prog="hexcpg",
        description="Walk a six-legged robot with a CPG network.",
        epilog="Run 'hexcpg COMMAND --help' for each command's options and an example.",
    )
    parser.add_argument("--version", action="version", version=f"hexcpg {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def add(name: str, help_: str) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_, description=help_, epilog=f"example: {EXAMPLES[name]}")
        p.add_argument("--json", action="store_true", help="print one JSON object")
        return p

    p = add("oscillator", "period and amplitude of one Kimura oscillator (eq. 3.2)")
    p.add_argument("--tau", type=_finite("--tau"), default=THESIS_TAU_S, help="s (default %(default)s)")
    p.add_argument(
        "--tau-prime", type=_finite("--tau-prime"), default=THESIS_TAU_PRIME_S, help="s (default %(default)s)"
    )
    p.add_argument("--beta", type=_finite("--beta"), default=THESIS_BETA, help="(default %(default)s)")
    p.add_argument("--u0", type=_finite("--u0"), default=THESIS_U0, help="(default %(default)s)")
    p.add_argument("--wfe", type=_finite("--wfe"), default=THESIS_W_FE, help="(default %(default)s)")
    p.add_argument("--method", choices=INTEGRATORS, default="euler", help="fixed-step integrator")
    p.add_argument("--dt", type=_finite("--dt"), default=DEFAULT_DT_S, help="s (default %(default)s)")
    p.add_argument("--duration", type=_finite("--duration"), default=30.0, help="s (default %(default)s)")
    p.set_defaults(func=cmd_oscillator)

    p = add("gait", "simulate a gait network and report what it really produces")
    p.add_argument("gait", choices=GAIT_NAMES)
    p.add_argument("--preset", choices=PRESET_NAMES, default="default", help="CPG preset")
    p.add_argument("--seed", type=_seed, default=None, help="random initial state (default: Table 5.1's)")
    p.add_argument(
        "--sequence",
        metavar="LEGS",
        default=None,
        help="design your own gait: groups in swing order, comma-separated, legs of a group "
        "joined by '+', e.g. L3,L2,L1,R3,R2,R1 or L1+R2,L3+R1,L2+R3",
    )
    p.add_argument(
        "--cycles",
        type=_whole("--cycles", 1, MAX_GAIT_CYCLES, " (about 1 GB of samples)"),
        default=30,
        help="cycles to simulate (default %(default)s)",
    )
    p.add_argument("--plot", metavar="FILE", help="write the six outputs (like Figs. 5.1-5.3)")
    p.set_defaults(func=cmd_gait)

    p = add("sweep", "single-parameter analysis of one oscillator (thesis Ch. 3.2)")
    p.add_argument("param", choices=SWEEP_PARAMS)
    p.add_argument("values", nargs="+", type=_finite("value"))
    p.add_argument("--plot", metavar="FILE", help="output vs time, one trace per value (Figs. 3.2-3.6)")
    p.set_defaults(func=cmd_sweep)

    p = add("tune", "parameters that give a target period (and amplitude)")
    p.add_argument("--period", type=_finite("--period"), required=True, help="target period, s")
    p.add_argument("--amplitude", type=_finite("--amplitude"), default=None, help="target peak of y")
    p.add_argument("--gait", choices=GAIT_NAMES, default=None, help="tune a coupled gait network")
    p.add_argument("--preset", choices=PRESET_NAMES, default="default", help="CPG preset")
    p.set_defaults(func=cmd_tune)

    p = add("transition", "switch gaits while running and measure the settling")
    p.add_argument("from_gait", choices=GAIT_NAMES, metavar="FROM")
    p.add_argument("to_gait", choices=GAIT_NAMES, metavar="TO")
    p.add_argument("--preset", choices=PRESET_NAMES, default="default", help="CPG preset")
    p.add_argument("--seed", type=_seed, default=None, help="random initial state (default: Table 5.1's)")
    p.add_argument("--plot", metavar="FILE", help="the six outputs around the switch")
    p.set_defaults(func=cmd_transition)

    p = add("map", "where the oscillator oscillates over (beta, w_fe), against Matsuoka's conditions")
    p.add_argument("--beta-min", type=_finite("--beta-min"), default=0.0, help="adaptation gain, lowest")
    p.add_argument("--beta-max", type=_finite("--beta-max"), default=10.0, help="adaptation gain, highest")
    p.add_argument("--wfe-min", type=_finite("--wfe-min"), default=0.0, help="mutual inhibition, lowest")
    p.add_argument("--wfe-max", type=_finite("--wfe-max"), default=6.0, help="mutual inhibition, highest")
    p.add_argument(
        "--n", type=_whole("--n", 2, MAX_MAP_N, " (about 6 min of work)"), default=25, help="grid points per axis"
    )
    p.add_argument("--plot", metavar="FILE", help="period over the grid, with Matsuoka's bounds")
    p.set_defaults(func=cmd_map)

    from .locomotion.tracking import LAWS

    p = add("track", "one leg tracks one 2 s tripod cycle (thesis Section 5.3)")
    p.add_argument("--law", choices=LAWS, default="thesis", help="tracking law (default %(default)s)")
    p.add_argument("--dt", type=_finite("--dt"), default=None, help="sample time, s (default 1e-4)")
    p.add_argument("--gain", type=_finite("--gain"), default=None, help="K = gain * I (default: per law)")
    p.add_argument("--k0", type=_finite("--k0"), default=None, help="null-space gain k0, 1/s")
    p.add_argument(
        "--robot", metavar="NAME|TOML", default=None, help="shipped robot or description file (default thesis-hexapod)"
    )
    p.add_argument("--plot", metavar="FILE", help="errors, joint velocities and angles, foot path")
    p.set_defaults(func=cmd_track)

    from .locomotion.config import add_walk_options

    p = add("walk", "a kinematic six-leg walk: duty factors, stability, tracking, speed")
    add_walk_options(p)
    p.add_argument(
        "--robot", metavar="NAME|TOML", default=None, help="shipped robot or description file (default thesis-hexapod)"
    )
    p.add_argument("--export", metavar="FILE.npz", help="every array of the walk")
    p.add_argument("--plot", metavar="FILE", help="footfall diagram")
    p.set_defaults(func=cmd_walk)

    p = add("sim", "walk the robot in MuJoCo physics and measure it from ground truth")
    add_walk_options(p)
    add_servo_profile_option(p)
    p.add_argument("--terrain", default="flat", help="flat, slope:DEG[:DIR_DEG] or rough:HEIGHT_M (default flat)")
    p.add_argument("--seed", type=_seed, default=0, help="terrain and sensor noise seed")
    p.add_argument(
        "--robot", metavar="NAME|TOML", default=None, help="shipped robot or description file (default thesis-hexapod)"
    )
    from .sim.video import add_video_options

    add_video_options(p)
    p.add_argument("--viewer", action="store_true", help="replay in MuJoCo's interactive viewer (desktop)")
    p.add_argument("--plot", metavar="FILE", help="path, attitude, contacts and torques")
    add_foxglove_options(p)
    p.set_defaults(func=cmd_sim)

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
    p.add_argument("--baud", type=_whole("--baud", 1), default=1_000_000, help="bit rate, bps")
    p.add_argument("--duration", type=_positive("--duration"), default=None, help="s (default: until Ctrl-C)")
    p.add_argument("--seed", type=_seed, default=0, help="the twin's terrain seed (with --sim)")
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
    p.add_argument(
        "--robot", metavar="NAME|TOML", default=None, help="shipped robot or description file (default thesis-hexapod)"
    )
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
        type=_seed,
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

    p = add("scan", "which servos answer on a port: protocol, baud rate, ID, model, state (reads only)")
    p.add_argument("--port", required=True, help="the serial device, e.g. /dev/ttyUSB0")
    p.add_argument("--protocol", choices=("1", "2"), default=None, help="one protocol (default both)")
    p.add_argument("--bauds", default=None, help="rates to try, e.g. 1M,57600 (default each protocol's standard rates)")
    p.add_argument("--ids", default="0-30", help="IDs to ask, e.g. 0-30 or 1,3,5-8")
    p.add_argument("--latency-ms", type=float, default=8.0, help="USB adapter latency allowed in each reply, ms")
    p.add_argument("--robot", metavar="NAME|TOML", default=None, help="name the description's servos that are silent")
    p.set_defaults(func=cmd_scan)

    p = add("setup-ids", "give factory-fresh servos the description's IDs and baud rate, one at a time (resumable)")
    p.add_argument("--robot", metavar="NAME|TOML", required=True, help="the description whose IDs to give")
    p.add_argument("--port", required=True, help="the serial device, e.g. /dev/ttyUSB0")
    p.add_argument("--baud", type=_whole("--baud", 1), default=1_000_000, help="the rate to leave every servo at, bps")
    p.add_argument("--answers", metavar="FILE|-", default=None, help="one answer a prompt: ok (or empty), skip, quit")
    p.add_argument("--latency-ms", type=float, default=8.0, help="USB adapter latency allowed in each reply, ms")
    p.set_defaults(func=cmd_setup_ids)

    p = add("calibrate", "measure each servo's zero and direction by hand, write the description, check the stand")
    p.add_argument("--robot", metavar="NAME|TOML", required=True, help="the description to calibrate")
    p.add_argument("--port", required=True, help="the serial device, e.g. /dev/ttyUSB0")
    p.add_argument("--out", metavar="FILE.toml", required=True, help="the calibrated description (written atomically)")
    p.add_argument("--baud", type=_whole("--baud", 1), default=1_000_000, help="the servos' rate, bps")
    p.add_argument("--answers", metavar="FILE|-", default=None, help="one answer a prompt: ok (or empty), quit")
    p.add_argument("--latency-ms", type=float, default=8.0, help="USB adapter latency allowed in each reply, ms")
    p.set_defaults(func=cmd_calibrate)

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
    p.add_argument(
        "--robot", metavar="NAME|TOML", default=None, help="shipped robot or description file (default thesis-hexapod)"
    )
    p.set_defaults(func=cmd_twin_check)

    p = add("robot", "walk the real robot (or the emulator) through the Dynamixel bus")
    add_walk_options(p)
    p.add_argument("--port", default=None, help="serial device of the servo bus")
    p.add_argument("--baud", type=_whole("--baud", 1), default=1_000_000, help="bit rate, bps")
    p.add_argument("--dry-run", action="store_true", help="compute, check and log the commands without a port")
    p.add_argument("--imu-port", default=None, help="serial device of the IMU ($IMU frames)")
    p.add_argument("--imu-baud", type=_whole("--imu-baud", 1), default=115200, help="bit rate, bps")
    p.add_argument("--torque-off", action="store_true", help="turn the torque off at the end")
    add_foxglove_options(p)
    p.add_argument(
        "--robot", metavar="NAME|TOML", default=None, help="shipped robot or description file (default thesis-hexapod)"
    )
    p.set_defaults(func=cmd_robot)

    register_bus_plan(add)

    p = add("log", "summarise and plot a telemetry log written by walk, sim or robot")
    p.add_argument("file", help="the --log file: a telemetry CSV or a hexcpg ROS 2 bag (.mcap)")
    p.add_argument("--plot", metavar="FILE", help="footfall diagram")
    p.add_argument(
        "--to", metavar="FILE.mcap|FILE.csv", default=None, help="convert the log to the other format (by the suffix)"
    )
    p.add_argument(
        "--robot",
        metavar="NAME|TOML",
        default=None,
        help="with --to FILE.mcap: the robot that walked it, for the bag's URDF and TF (default thesis-hexapod)",
    )
    p.set_defaults(func=cmd_log)

    p = add("reproduce", "regenerate the thesis's results and check its claims in one HTML report")
    p.add_argument("--out", default="hexcpg-report", help="output folder (default %(default)s)")
    p.add_argument("--quick", action="store_true", help="shorter simulations (for CI)")
    p.set_defaults(func=cmd_reproduce, output_folders=(("out", "--out"),))

    add_serve_parser(add("serve", "a live dashboard in the browser: the robot in 3D, CPG, gait, attitude; controls"))
    add_export_parser(add)
    add_robots_parser(add)

    p = add("demo", "the main job: simulate the default gaits and write figures and metrics.json")
    p.add_argument("--out", default="hexcpg-out", help="output folder (default %(default)s)")
    from .sim.video import add_video_format_options

    add_video_format_options(p)
    p.set_defaults(func=cmd_demo, output_folders=(("out", "--out"),))

    add_optimize_parser(add)
    _add_identify_parsers(add)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args: argparse.Namespace | None = None
    try:
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # argparse: --help, --version (0) or its one-line error (2)
            return int(exc.code or 0)
        _check_outputs(args)  # every output path, before any work (hexcpg.outputs)
        _check_budget(args)  # sizes and times that cannot fit, before any work
        for folder, names in args.replaced:
            sys.stderr.write(
                f"hexcpg: {folder} is not empty ({len(names)} entries): files of the same names there are replaced\n"
            )
        args.func(args)
    except HexcpgError as exc:
        _close_bars()
        sys.stderr.write(f"hexcpg: error: {_as_typed(parser, args, exc)}\n")
        return 2
    except KeyboardInterrupt as exc:  # outside a walk (a walk ends at the stand and reports it)
        from .io.signals import signal_exit_code, signal_of

        _close_bars()
        sys.stderr.write("hexcpg: interrupted\n")
        return signal_exit_code(signal_of(exc))
    except BrokenPipeError:  # e.g. `hexcpg ... --json | head`: the reader left; nothing more to say
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except Exception as exc:  # a bug, not the user's input: one line, exit 1 (HEXCPG_DEBUG=1: the traceback)
        import os

        if os.environ.get(DEBUG_ENV) == "1":
            raise
        _close_bars()
        message = " ".join(str(exc).split())  # one line, whatever the message holds
        sys.stderr.write(
            f"hexcpg: internal error: {type(exc).__name__}: {message} (set {DEBUG_ENV}=1 for the traceback)\n"
        )
        return 1
    return 0


DEBUG_ENV = "HEXCPG_DEBUG"  # =1: an internal error shows its traceback instead of one line


# Library parameter names -> the CLI option that sets them, so an error names what the user typed.
_OPTION_OF_PARAMETER = {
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


def _as_typed(parser: argparse.ArgumentParser, args: argparse.Namespace | None, exc: HexcpgError) -> str:
    """The error's message, with a library parameter renamed to the option the user typed."""
    from .errors import ParameterError

    if not isinstance(exc, ParameterError) or args is None or exc.name.startswith("-"):
        return str(exc)
    option = _OPTION_OF_PARAMETER.get(exc.name)
    sub = _subparser(parser, args.command)
    if option is None or sub is None or option not in sub._option_string_actions:
        return str(exc)
    return str(ParameterError(option, exc.value, exc.allowed))


def _subparser(parser: argparse.ArgumentParser, command: str) -> argparse.ArgumentParser | None:
    for action in parser._subparsers._group_actions if parser._subparsers else ():
        if isinstance(action, argparse._SubParsersAction):
            found: argparse.ArgumentParser | None = action.choices.get(command)
            return found
    return None


if __name__ == "__main__":
    raise SystemExit(main())
