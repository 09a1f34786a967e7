"""The robot runner: bring-up, a safe start, the fixed-rate walking loop, a clean stop.

:func:`run_robot` drives any :class:`ServoBus` (the real :class:`~.driver.DynamixelBus`,
or :class:`DryRunBus`) with the same :class:`~hexcpg.walker.Walker` and feedback as the
simulation. Every tick it reads the six joint-1 loads (touch detection) and a few
positions round-robin, runs the feedback, ticks the walker, and sends the 24 goals in
one SYNC_WRITE. Telemetry goes to a CSV file, one row per tick, flushed every tick.

Safety: bring-up refuses to start when a servo is missing; the start moves slowly from
where the servos are to the stand; a watchdog holds the robot (stops commanding motion)
on a communication loss; and the ``finally`` block always returns to the stand and,
if asked, turns the torque off.
"""

from __future__ import annotations

import csv
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Protocol

import numpy as np

from ..control.feedback import FeedbackGains, feedback_init, feedback_step
from ..errors import HexcpgError
from ..legs import LEG_NAMES, N_LEGS
from ..sim.sensors import touch_direction_step
from ..walker import Walker, WalkerState
from .ax12a import ServoError
from .driver import AX12A_MODEL_NUMBER, CommError, DriverError
from .imu import ImuReader

POSITIONS_PER_TICK = 4  # round-robin: all 24 every 6 ticks
STAND_SPEED_RAD_S = 0.5  # safe start and stop
WATCHDOG_ERRORS = 1  # a tick whose reads failed after the driver's retries: hold


class ServoBus(Protocol):
    """What the runner needs of a servo bus (radians in, radians and N m out); ``errors``
    counts the communication errors it has met."""

    errors: int

    def ping_all(self) -> dict[int, int | None]: ...
    def configure(self) -> None: ...
    def torque(self, on: bool) -> None: ...
    def set_speed(self, rad_s: float) -> None: ...
    def write_goals(self, q: np.ndarray) -> np.ndarray: ...
    def read_positions(self, pairs=None) -> dict: ...
    def read_loads(self, joint: int = 0) -> np.ndarray: ...
    def close(self) -> None: ...


class BringUpError(HexcpgError):
    """Servos are missing or are not AX-12As; nothing was moved."""

    def __init__(self, problems: list[str]):
        self.problems = problems
        super().__init__("refusing to start: " + "; ".join(problems))


class Clock(Protocol):
    def now(self) -> float: ...
    def sleep_until(self, t: float) -> None: ...


class WallClock:
    """Real time (the hardware)."""

    def __init__(self) -> None:
        self._t0 = time.perf_counter()

    def now(self) -> float:
        return time.perf_counter() - self._t0

    def sleep_until(self, t: float) -> None:
        delay = t - self.now()
        if delay > 0:
            time.sleep(delay)


class DryRunBus:
    """A bus without a port: goals are recorded and echoed back as positions."""

    def __init__(self, robot) -> None:
        from .driver import ServoMap

        self.map = ServoMap.of(robot)
        self.q = np.tile(robot.standing_q, (N_LEGS, 1))
        self.errors = 0

    def ping_all(self):
        return {int(s): AX12A_MODEL_NUMBER for s in self.map.ids.ravel()}

    def configure(self) -> None:
        pass

    def torque(self, on: bool) -> None:
        pass

    def set_speed(self, rad_s: float) -> None:
        pass

    def write_goals(self, q):
        ticks = self.map.to_ticks(q)  # the same checks as the real bus
        self.q = self.map.to_rad(ticks)
        return ticks

    def read_positions(self, pairs=None):
        pairs = pairs if pairs is not None else [(i, j) for i in range(N_LEGS) for j in range(4)]
        return {(i, j): float(self.q[i, j]) for i, j in pairs}

    def read_loads(self, joint: int = 0):
        return np.zeros(N_LEGS)

    def close(self) -> None:
        pass


@dataclass(frozen=True)
class RunReport:
    """How a run went: ticks, timing, errors, and why it ended."""

    ticks: int
    rate_hz: float
    achieved_hz: float
    jitter_ms: float
    overruns: int
    comm_errors: int
    held: bool
    reason: str
    failed_servo: str | None = None
    tick_ms: list = field(default_factory=list, repr=False)

    def to_dict(self) -> dict:
        return {"ticks": self.ticks, "rate_hz": self.rate_hz, "achieved_hz": self.achieved_hz,
                "jitter_ms": self.jitter_ms, "overruns": self.overruns, "comm_errors": self.comm_errors,
                "held": self.held, "reason": self.reason, "failed_servo": self.failed_servo}


def bring_up(bus: ServoBus) -> None:
    """Ping every servo of the description; raise :class:`BringUpError` naming the missing."""
    found = bus.ping_all()
    if found and all(m is None for m in found.values()):
        baud = getattr(bus, "baud", "this")
        raise BringUpError([f"no servo answers at {baud} bps: check the baud rate (AX-12A factory "
                            "default 1000000), the port and the power"])
    problems = []
    for sid, model in found.items():
        where = bus.map.where(sid)
        if model is None:
            problems.append(f"servo {sid} ({where}) does not answer")
        elif model != AX12A_MODEL_NUMBER:
            problems.append(f"servo {sid} ({where}) is model {model}, not an AX-12A ({AX12A_MODEL_NUMBER})")
    if problems:
        raise BringUpError(problems)


def _move_slowly(bus: ServoBus, clock: Clock, q_from: np.ndarray, q_to: np.ndarray, dt: float,
                 speed: float = STAND_SPEED_RAD_S) -> None:
    """Interpolate the goals from ``q_from`` to ``q_to`` at ``speed`` rad/s at most."""
    span = float(np.max(np.abs(q_to - q_from)))
    n = max(1, int(math.ceil(span / (speed * dt))))
    t = clock.now()
    for k in range(1, n + 1):
        bus.write_goals(q_from + (q_to - q_from) * k / n)
        t += dt
        clock.sleep_until(t)


class Telemetry:
    """CSV telemetry, one row per tick, flushed every tick (a crash keeps what ran)."""

    def __init__(self, path: str | Path | None):
        self.path = Path(path) if path else None
        self._file = None

    def __enter__(self) -> "Telemetry":
        if self.path:
            self._file = self.path.open("w", newline="")
            self._w = csv.writer(self._file)
            self._w.writerow(["t_s", "tick_ms", "overrun", "comm_errors", "held"]
                             + [f"q{j + 1}_{leg}_cmd_rad" for leg in LEG_NAMES for j in range(4)]
                             + [f"q{j + 1}_{leg}_meas_rad" for leg in LEG_NAMES for j in range(4)]
                             + [f"load1_{leg}_nm" for leg in LEG_NAMES] + [f"touch_{leg}" for leg in LEG_NAMES]
                             + ["imu_roll_rad", "imu_pitch_rad", "imu_yaw_rad"])
            self._file.flush()
        return self

    def row(self, t, tick_ms, overrun, errors, held, q_cmd, q_meas, load1, touch, rpy) -> None:
        if self._file:
            self._w.writerow([f"{t:.4f}", f"{tick_ms:.3f}", int(overrun), errors, int(held)]
                             + [f"{v:.5f}" for v in q_cmd.ravel()] + [f"{v:.5f}" for v in q_meas.ravel()]
                             + [f"{v:.4f}" for v in load1] + [int(b) for b in touch]
                             + [f"{v:.5f}" for v in rpy])
            self._file.flush()

    def __exit__(self, *exc) -> None:
        if self._file:
            self._file.close()


def run_robot(bus: ServoBus, walker: Walker, state: WalkerState, duration_s: float,
              imu: ImuReader | None = None, telemetry: str | Path | None = None, clock: Clock | None = None,
              attitude_control: bool = False, torque_off_at_end: bool = False,
              on_tick: Callable[[int], None] | None = None,
              positions_per_tick: int = POSITIONS_PER_TICK) -> RunReport:
    """Bring up, stand, walk for ``duration_s``, stand again; always leave the servos safe."""
    clock = clock or WallClock()
    dt = walker.tracking.dt
    bring_up(bus)
    bus.configure()
    stand = state.q.copy()
    q_meas = np.full((N_LEGS, 4), np.nan)
    q_meas_d = bus.read_positions()
    for (i, j), v in q_meas_d.items():
        q_meas[i, j] = v
    bus.set_speed(0.0)
    bus.torque(True)
    _move_slowly(bus, clock, np.where(np.isfinite(q_meas), q_meas, stand), stand, dt)
    gains = FeedbackGains(attitude=attitude_control, heading=imu is not None)
    first = imu.latest() if imu is not None else None
    fs = feedback_init(float(first.rpy[2]) if first is not None else 0.0)
    touch = np.zeros(N_LEGS, bool)
    rpy = np.zeros(3)
    n = int(round(duration_s / dt))
    tick_ms, starts, overruns, held, reason, failed = [], [], 0, False, "completed", None
    bad_ticks = 0
    rr = [(i, j) for i in range(N_LEGS) for j in range(4)]
    k = 0
    q_cmd = stand.copy()
    t_next = clock.now()
    try:
        with Telemetry(telemetry) as log:
            for k in range(n):
                t0 = clock.now()
                starts.append(t0)
                errors_before = bus.errors
                try:
                    load1 = bus.read_loads(0)
                    pairs = [rr[(k * positions_per_tick + m) % len(rr)] for m in range(positions_per_tick)]
                    for (i, j), v in bus.read_positions(pairs).items():
                        q_meas[i, j] = v
                    bad_ticks = 0
                except (CommError, ServoError) as exc:
                    bad_ticks += 1
                    load1 = np.zeros(N_LEGS)
                    if bad_ticks >= WATCHDOG_ERRORS or isinstance(exc, ServoError):
                        held, reason = True, f"watchdog hold: {exc}"
                        failed = str(exc)
                        log.row(t0, 0.0, False, bus.errors - errors_before, True, q_cmd, q_meas,
                                load1, touch, rpy)
                        break
                touch = touch_direction_step(load1, touch)
                if imu is not None:
                    sample = imu.latest()
                    if sample is not None:
                        rpy = sample.rpy
                fs, state, ov = feedback_step(gains, fs, walker, state, rpy, touch, dt)
                state, _ = walker.tick(state, feet0=ov.feet0, stroke=ov.stroke)
                q_cmd = state.q
                bus.write_goals(q_cmd)
                spent = (clock.now() - t0) * 1e3
                over = spent > dt * 1e3
                overruns += int(over)
                tick_ms.append(spent)
                log.row(t0, spent, over, bus.errors - errors_before, False, q_cmd, q_meas, load1,
                        touch, rpy)
                if on_tick is not None:
                    on_tick(k)
                t_next += dt
                if clock.now() < t_next:
                    clock.sleep_until(t_next)
                else:
                    t_next = clock.now()
            else:
                k = n
    except KeyboardInterrupt:
        reason = "stopped by the user"
    finally:
        try:
            if not held:  # a held robot stays where it is; otherwise back to the stand, slowly
                _move_slowly(bus, clock, q_cmd, stand, dt)
            if torque_off_at_end:
                bus.torque(False)
        except (CommError, ServoError, DriverError):
            pass
    times = np.array(tick_ms) if tick_ms else np.zeros(1)
    intervals = np.diff(starts) if len(starts) > 1 else np.array([dt])
    return RunReport(ticks=len(tick_ms), rate_hz=1.0 / dt, achieved_hz=float(1.0 / np.mean(intervals)),
                     jitter_ms=float(np.std(intervals) * 1e3), overruns=overruns, comm_errors=int(bus.errors),
                     held=held, reason=reason, failed_servo=failed, tick_ms=list(times))
