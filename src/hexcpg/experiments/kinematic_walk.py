"""A kinematic six-leg walk and what it achieves (duty factors, stability, tracking, speed).

:func:`kinematic_walk` runs the controller on the kinematic backend through the one loop,
runs it for some cycles and summarises the run in a :class:`WalkResult`. The body is
not simulated here: its speed is the one it would have if the stance feet did not slip
(a least-squares fit of a planar body twist to the stance feet's motion).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ParameterError
from ..io.kinematic import KinematicBackend
from ..io.loop import CommandSource, Observer, RunResult, run
from ..io.signals import StopRequested
from ..legs import LEG_NAMES
from ..locomotion.config import WalkConfig
from ..locomotion.controller import Action, Controller, Observation
from ..locomotion.tick_pack import TickView
from ..locomotion.walker import DEFAULT_CONTROL_HZ, Tick, Walker, WalkLog
from ..outputs import atomic_output
from ..robot import Robot, load_robot
from ..stability import StabilityTrace, stability_trace


@dataclass(frozen=True)
class WalkResult:
    """A kinematic walk, measured over its cycles after the first.

    Attributes
    ----------
    gait, preset, law : what ran.  period_s : the CPG cycle.  cycles : cycles measured.
    designed_duty_factor : the gait's.  duty_factor : leg name -> measured fraction on
        the ground.
    stability : the stance feet's static stability along the heading, COG at the body
        centre (thesis 2.5).
    tracking_error_max_m : max foot error over all legs.
    body_speed_mps, yaw_rate_rad_s : the body twist the stance feet imply.
    saturated_ticks, unreachable_ticks, invalid_ticks : summed over legs.
    log : every tick.
    """

    gait: str
    preset: str
    law: str
    period_s: float
    cycles: int
    designed_duty_factor: float
    duty_factor: dict[str, float]
    stability: StabilityTrace
    tracking_error_max_m: float
    body_speed_mps: float
    yaw_rate_rad_s: float
    saturated_ticks: int
    unreachable_ticks: int
    invalid_ticks: int
    log: WalkLog

    def to_dict(self) -> dict[str, object]:
        return {
            "gait": self.gait,
            "preset": self.preset,
            "law": self.law,
            "period_s": self.period_s,
            "cycles": self.cycles,
            "designed_duty_factor": self.designed_duty_factor,
            "duty_factor": self.duty_factor,
            "stability_margin_min_m": self.stability.margin_min_m,
            "statically_stable": self.stability.statically_stable,
            "tracking_error_max_m": self.tracking_error_max_m,
            "body_speed_mps": self.body_speed_mps,
            "yaw_rate_rad_s": self.yaw_rate_rad_s,
            "saturated_ticks": self.saturated_ticks,
            "unreachable_ticks": self.unreachable_ticks,
            "invalid_ticks": self.invalid_ticks,
        }


def body_twist(foot: np.ndarray, stance: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Per tick, the planar body velocity (T-1, 2) and yaw rate (T-1,) the stance feet imply.

    A foot fixed on the ground moves in the body frame as ``dp = -(v + omega z x p) dt``;
    the feet in stance at both ends of a tick give a least-squares (v, omega). Ticks with
    fewer than two such feet give NaN.
    """
    both = stance[1:] & stance[:-1]
    dp = (foot[1:, :, :2] - foot[:-1, :, :2]) / dt
    p = 0.5 * (foot[1:, :, :2] + foot[:-1, :, :2])
    v = np.full((len(dp), 2), np.nan)
    w = np.full(len(dp), np.nan)
    for k in range(len(dp)):
        idx = np.flatnonzero(both[k])
        if idx.size < 2:
            continue
        a = np.zeros((2 * idx.size, 3))
        a[0::2, 0], a[1::2, 1] = 1.0, 1.0
        a[0::2, 2], a[1::2, 2] = -p[k, idx, 1], p[k, idx, 0]
        sol = np.linalg.lstsq(a, -dp[k, idx].reshape(-1), rcond=None)[0]
        v[k], w[k] = sol[:2], sol[2]
    return v, w


def measurement_window(n_ticks: int, dt: float, period_s: float, skip_cycles: int = 1) -> tuple[slice, int]:
    """The ticks a walk is measured over: whole CPG cycles after the first ``skip_cycles``.

    Returns the slice and the number of cycles in it; ParameterError if not one whole cycle.
    """
    start = int(round(skip_cycles * period_s / dt))
    n_cyc = int(np.floor((n_ticks - start) * dt / period_s + 0.01))
    if n_cyc < 1:
        raise ParameterError("cycles", n_ticks * dt / period_s, f">= {skip_cycles + 1} for a measurement")
    return slice(start, min(n_ticks, start + int(round(n_cyc * period_s / dt)))), n_cyc


def duty_factors(swing: np.ndarray) -> dict[str, float]:
    """Leg name -> the fraction of the ticks of ``swing`` (T, 6) on which the leg is on the ground."""
    stance = ~np.asarray(swing, dtype=bool)
    return {name: float(np.mean(stance[:, i])) for i, name in enumerate(LEG_NAMES)}


def summarise_walk(
    walker: Walker, log: WalkLog, gait: str, preset: str, skip_cycles: int = 1, heading_rad: float | None = None
) -> WalkResult:
    """A :class:`WalkResult` of ``log``, leaving out its first ``skip_cycles`` cycles."""
    period, dt = walker.calibration.period_s, walker.tracking.dt
    window, n_cyc = measurement_window(len(log.t), dt, period, skip_cycles)
    stance = ~log.swing[window]
    duty = duty_factors(log.swing[window])
    feet = log.foot[window]
    heading = walker.mapping.heading_rad if heading_rad is None else heading_rad
    stab = stability_trace(feet[:, :, :2], stance, (0.0, 0.0), heading)
    v, w = body_twist(feet, stance, dt)
    ok = np.isfinite(w)
    err = np.linalg.norm(log.error[window], axis=-1)
    return WalkResult(
        gait=gait,
        preset=preset,
        law=walker.tracking.law,
        period_s=period,
        cycles=n_cyc,
        designed_duty_factor=walker.calibration.duty_factor,
        duty_factor=duty,
        stability=stab,
        tracking_error_max_m=float(np.nanmax(err)),
        body_speed_mps=float(np.linalg.norm(np.mean(v[ok], axis=0))) if ok.any() else 0.0,
        yaw_rate_rad_s=float(np.mean(w[ok])) if ok.any() else 0.0,
        saturated_ticks=int(log.saturated[window].sum()),
        unreachable_ticks=int(log.unreachable[window].sum()),
        invalid_ticks=int(log.invalid[window].sum()),
        log=log,
    )


class Recorder:
    """Observer: keeps every tick the controller computed, for :func:`summarise_walk`."""

    def __init__(self) -> None:
        self.ticks: list[Tick | TickView] = []

    def on_tick(self, k: int, obs: Observation, action: Action) -> None:
        self.ticks.append(action.tick)

    def close(self) -> None:
        pass

    def log(self) -> WalkLog:
        return WalkLog.stack(self.ticks)


def check_no_imu(cfg: WalkConfig) -> None:
    """The ideal backend has no IMU: a walk with attitude control is refused (before the robot is read)."""
    if cfg.attitude_control:
        raise ParameterError(
            "--attitude-control", True, "a backend with an IMU: hexcpg sim, or hexcpg robot --imu-port"
        )


def check_measurable(cfg: WalkConfig, controller: Controller) -> None:
    """A walk to summarise lasts two CPG cycles at least: the first is not measured."""
    period = controller.walker.calibration.period_s
    if cfg.duration_s < 2 * period - 1e-9:
        raise ParameterError(
            "--duration", cfg.duration_s, f">= {2 * period:g} s (two CPG cycles: the first is not measured)"
        )


def kinematic_walk(
    gait: str = "tripod",
    preset: str = "default",
    cycles: int = 6,
    law: str = "pinv",
    control_hz: float = DEFAULT_CONTROL_HZ,
    config: WalkConfig | None = None,
    robot: Robot | None = None,
    observers: Iterable[Observer] = (),
    sources: Iterable[CommandSource] = (),
    **changes: Any,
) -> WalkResult:
    """Walk the ideal robot for ``cycles`` CPG cycles (the first is not measured).

    The walk runs through the one loop (:func:`hexcpg.io.loop.run`) on the
    :class:`~hexcpg.io.kinematic.KinematicBackend`; ``changes`` are
    :class:`WalkConfig` fields (``heading_rad``, ``yaw_rate_rad_s``, ``step_length_m``,
    ...). A ``config`` given is used as it is (its duration included).
    """
    if config is None and (int(cycles) != cycles or cycles < 2):
        raise ParameterError("cycles", cycles, "a whole number >= 2 (the first cycle is not measured)")
    cfg = config or WalkConfig(gait=gait, preset=preset, law=law, control_hz=control_hz, **changes).open_loop()
    robot = robot or load_robot()
    controller = Controller(cfg, robot)
    duration = cfg.duration_s if config is not None else cycles * controller.walker.calibration.period_s
    rec = Recorder()
    r = run(KinematicBackend(robot, controller.dt), controller, duration, [rec, *observers], sources)
    if r.signal is not None:  # a walk a stop signal cut short is no result: the stop goes on to the caller
        raise StopRequested(r.signal)
    return summarise_walk(controller.walker, rec.log(), cfg.gait, cfg.preset, heading_rad=controller.heading_rad)


@dataclass(frozen=True)
class MeasuredWalk:
    """``hexcpg walk``'s walk: the loop's ``run``, every tick (``log``) and what it achieved
    (``measured``), or why it could not be measured (a stop signal cut it short of a cycle)."""

    run: RunResult
    log: WalkLog
    measured: WalkResult | ParameterError

    @property
    def unmeasured(self) -> ParameterError | None:
        """Why the walk could not be measured, or None."""
        return self.measured if isinstance(self.measured, ParameterError) else None

    @property
    def result(self) -> WalkResult:
        """The walk measured; raises :attr:`unmeasured` where it could not be."""
        if isinstance(self.measured, ParameterError):
            raise self.measured
        return self.measured


def measured_walk(
    cfg: WalkConfig,
    robot: Robot,
    make_observers: Callable[[int], Sequence[Observer]] = lambda ticks: (),
    sources: Iterable[CommandSource] = (),
) -> MeasuredWalk:
    """``cfg`` on the kinematic backend through the one loop, as ``hexcpg walk`` runs it: checked
    first (:func:`check_measurable`), then the ``make_observers(ticks)`` (logs, a progress bar)
    are made; on the main thread a stop signal (SIGINT, SIGTERM, SIGHUP) ends the walk between
    two ticks (:func:`~hexcpg.io.signals.main_thread_signals`, the previous handlers back at its
    end), and the walk it cut short is measured where it holds a cycle."""
    from ..io.signals import main_thread_signals

    controller = Controller(cfg, robot)
    check_measurable(cfg, controller)
    rec = Recorder()
    ticks = int(round(cfg.duration_s * cfg.control_hz))
    with main_thread_signals() as signals:  # a stop signal ends the walk between two ticks
        backend = KinematicBackend(robot, controller.dt)
        r = run(backend, controller, cfg.duration_s, [rec, *make_observers(ticks)], sources, signals=signals)
    log = rec.log()
    try:
        res = summarise_walk(controller.walker, log, cfg.gait, cfg.preset, heading_rad=controller.heading_rad)
    except ParameterError as exc:
        if r.signal is None:
            raise
        return MeasuredWalk(r, log, exc)  # stopped early
    return MeasuredWalk(r, log, res)


def printed_weights_walk(gait: str, cycles: int = 4, robot: Robot | None = None) -> WalkResult:
    """The thesis's printed coupling matrix (eqs. 5.1-5.3) through hexcpg's default
    (duty-factor) mapping: which stability problems are the matrix's, not the mapping's
    (notes S1, S2). A direct walker run: the controller takes only named presets."""
    from ..locomotion.walker import make_walker, run_ticks, walk_mapping

    walker, state = make_walker(gait, "thesis", mapping=walk_mapping("default"), robot=robot)
    n_ticks = int(round(cycles * walker.calibration.period_s / walker.tracking.dt))
    _, log = run_ticks(walker, state, n_ticks)
    return summarise_walk(walker, log, gait, "thesis")


def export_log(log: WalkLog, path: str | Path) -> Path:
    """Write every array of a log to an ``.npz`` file (the per-tick CSV is ``--log``)."""
    p = Path(path)
    if p.suffix != ".npz":
        raise ParameterError("export", str(p), "a file ending in .npz (per-tick CSV: --log FILE.csv)")
    with atomic_output(p) as tmp:
        np.savez(tmp, leg_names=np.array(LEG_NAMES), **{k: getattr(log, k) for k in WalkLog.__dataclass_fields__})
    return p
