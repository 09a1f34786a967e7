"""The Dynamixel backend: the real robot (or ``hexcpg emulate``) behind the one loop.

:class:`DynamixelBackend` implements :class:`hexcpg.io.backend.Backend` over a
:class:`ServoBus` (the real :class:`~.driver.DynamixelBus`). Each tick it reads the six
joint-1 loads (touch detection) and a few positions round-robin, and the IMU's latest
frame; a command is the 24 goals in one SYNC_WRITE; :meth:`advance` waits for the wall
clock (or the emulator's bus clock).

Safety (docs/safety.md): :meth:`start` refuses to move when a servo is missing or is not
an AX-12A (:class:`BringUpError`), sets the status return level and return delay it needs
whatever it finds (and reports what it changed), then moves slowly from where the servos
are to the stand. A read that fails after the driver's retries is tolerated until the
servo's failures have lasted :data:`SERVO_LOST_BUDGET_S`; then, or on a servo's alarm, a
lost bus or a stale IMU, a :class:`~hexcpg.io.backend.BackendFault` makes the loop hold
(stop commanding motion). :meth:`stop` returns slowly to the stand unless holding and, if
asked, turns the torque off; a failure of either is a :class:`~hexcpg.io.loop.StopFailed`.
Every bus transaction runs inside ``signals.critical`` (:mod:`hexcpg.io.signals`), so a
stop signal never cuts one short.
"""

from __future__ import annotations

import math
import sys
import termios
import time
from dataclasses import replace
from typing import Protocol

import numpy as np

from ..ax12a import ServoError, ServoMap
from ..errors import HexcpgError
from ..io.backend import BackendFault
from ..io.clock import Pacer, WallClock
from ..io.imu import ImuReader
from ..io.kinematic import check_command
from ..io.loop import STAND_SPEED_RAD_S, StopFailed, move_to
from ..io.signals import NoSignals, StopSignals
from ..legs import N_LEGS
from ..locomotion.controller import Observation
from ..locomotion.tick_kernel import feet_kernel
from ..servos import servo_catalogue, servo_model
from .driver import CommError, DriverError
from .plan import RATE_MARGIN, BusModel, TrafficPlan, _legs_for
from .plan2 import SyncReadPlan

# what a bus that went away raises: the SDK's errors, pyserial's (OSError) and termios's (a tcflush)
BUS_ERRORS = (DriverError, ServoError, OSError, termios.error)

POSITIONS_PER_TICK = 4  # round-robin: all 24 every 6 ticks
FAILING_SERVO_RETRIES = 0  # a servo already failing is asked once a tick, so the tick goes on
IMU_FRAME_PERIOD_S = 0.01  # the mySen-M sends 100 frames a second (thesis Fig. 2.10)
IMU_BRINGUP_PERIODS = 3  # no valid frame within 3 periods at bring-up: not the IMU's port
IMU_STALE_PERIODS = 3  # issue 11: no new frame for 3 periods mid-run: the IMU is lost, hold
# every 50 ticks the plan is checked against the bus time measured in them, and at least every
# 50 periods of wall time: --duration is wall time, and a bus too slow for the plan leaves fewer ticks
REFIT_TICKS = 50
BRINGUP_TICKS = 20  # ticks of the touch reads timed at bring-up (0.2 s at 100 Hz), before the plan is fitted
SWING_LIFT_M = 0.005  # a foot commanded 5 mm above its stance height is in swing (its touch matters)
# a stop waits this much longer than span / speed for the servos to reach the stand: the speed
# register's unit rounds the speed (AX-12A 0.0116 rad/s a unit: 2 % at 0.5 rad/s), and a loaded
# servo lags its profile
STAND_WAIT_MARGIN = 1.25
# The watchdog's hold budget. A servo whose reads fail (after the driver's retries) is
# lost once two reads in a row have failed and its failures have lasted this long (wall
# clock, from the start of the first); until then its last value stands, and it is read
# again every tick, with one try. Reasoning: the hold must come within 100 ms of a servo
# going silent (issue 11). A silent servo fails its first read in 3 tries x (2 x 8 + 2) ms
# = 54 ms (driver.ADAPTER_LATENCY_MS) and its second in 18 ms: lost <= 10 ms (until a
# joint-1 servo is read: every tick) + 72 ms = 82 ms after it went quiet. Noise garbles
# replies but the servo answers: at 5 % corruption a read fails its 3 tries once in 8000,
# and to last 50 ms its failures must go on for several ticks (1 in 20 each), which does
# not happen; a stall of the host shorter than ~70 ms no longer holds the robot.
SERVO_LOST_BUDGET_S = 0.050


class ServoBus(Protocol):
    """What the backend needs of a servo bus (radians in, radians and N m out); ``errors``
    counts the communication errors it has met."""

    errors: int
    map: ServoMap

    def ping_all(self) -> dict[int, int | None]: ...
    def answers_ping(self, servo_id: int) -> bool: ...
    def answer_reads(self, ids: list[int]) -> None: ...
    def configure(self) -> dict[str, dict[int, int]]: ...
    def reset_port(self) -> None: ...
    def torque(self, on: bool) -> None: ...
    def set_speed(self, rad_s: float) -> None: ...
    def write_goals(self, q: np.ndarray) -> np.ndarray: ...
    def read_positions(self, pairs: list[tuple[int, int]] | None = None) -> dict[tuple[int, int], float]: ...
    def read_load(self, leg: int, joint: int = 0, retries: int | None = None) -> float: ...
    def read_position(self, leg: int, joint: int, retries: int | None = None) -> float: ...
    def read_loads(self, joint: int = 0) -> np.ndarray: ...
    def read_state(
        self,
        load_legs: list[int],
        positions: list[tuple[int, int]],
        retries: dict[tuple[int, int], int] | None = None,
        failures: dict[tuple[int, int], tuple[CommError, float]] | None = None,
    ) -> tuple[np.ndarray, dict[tuple[int, int], float]]: ...
    def close(self) -> None: ...


class BringUpError(HexcpgError):
    """Servos are missing or are not the models the description names; nothing was moved."""

    def __init__(self, problems: list[str]):
        self.problems = problems
        super().__init__("refusing to start: " + "; ".join(problems))


def expected_models(robot) -> dict[int, int]:
    """{servo ID: the model number its joint's servo model has} (:mod:`hexcpg.servos`)."""
    numbers = [servo_model(m).model_number for m in robot.servo_models]
    return {int(sid): numbers[j] for (_i, j), sid in np.ndenumerate(robot.servo_id)}


def _model_name(number: int) -> str:
    names = [m.name for m in servo_catalogue().values() if m.model_number == number]
    return f"{number} ({names[0]})" if names else f"{number} (not in hexcpg.servos)"


def bring_up(bus: ServoBus, robot=None) -> list[int]:
    """Ping every servo of the description; raise :class:`BringUpError` naming the missing and
    those whose model number is not the one ``robot``'s description names for their joint
    (default: the thesis's AX-12As).

    A servo that answers a bare PING but no READ is at status return level 0: it is set to
    level 1 (EEPROM) and asked again. Returns the IDs so changed.
    """
    found = bus.ping_all()
    mute = [sid for sid, model in found.items() if model is None and bus.answers_ping(sid)]
    if mute:
        bus.answer_reads(mute)
        found.update({sid: m for sid, m in bus.ping_all().items() if sid in mute})
    if found and all(m is None for m in found.values()):
        baud = getattr(bus, "baud", "this")
        raise BringUpError(
            [
                f"no servo answers at {baud} bps: check the baud rate (AX-12A factory "
                "default 1000000, X-series 57600), the port, the power and the protocol"
            ]
        )
    if robot is None:
        from ..robot import load_robot

        robot = load_robot()
    expected = expected_models(robot)
    problems = []
    for sid, model in found.items():
        where = bus.map.where(sid)
        want = expected.get(sid)
        if model is None:
            problems.append(f"servo {sid} ({where}) does not answer")
        elif want is not None and model != want:
            problems.append(
                f"servo {sid} ({where}) is model {_model_name(model)}, the description names {_model_name(want)}"
            )
    if problems:
        raise BringUpError(problems)
    return mute


class DynamixelBackend:
    """24 servos on a bus, paced to ``clock`` (default: the wall clock).

    Parameters
    ----------
    bus : the servo bus.  robot : its description.  dt_s : s, the control period.
    imu : an IMU reader, or None.  clock : ``now()`` / ``sleep_until(t)``.
    positions_per_tick : at most this many position reads per tick, round-robin.
    torque_off_at_end : turn the torque off after the stop.
    signals : the process's :class:`~hexcpg.io.signals.StopSignals` (default: none owned).
    touch : whose joint-1 load is read each tick: "all" legs, the legs in "swing"
        (commanded above their stance height), or "none".

    The tick's traffic is a :class:`~.plan.TrafficPlan` (``self.plan``). On the wall clock
    it is fitted at :meth:`start` to the control period with the bus time measured there
    (the READs after configuration, then :data:`BRINGUP_TICKS` ticks of the touch reads;
    at most ``positions_per_tick`` position reads); when the touch reads asked for do not
    fit, it falls back to "swing" and says so on stderr, naming the rate the bus allows, and
    the rate the loop will run at where even that does not fit. The plan decides which reads a tick makes; the
    watchdog judges each of them, servo by servo (a failing servo is read every tick).

    Attributes (for the summary)
    ----------
    changed : what bring-up changed in the servos' EEPROM, ``{register: {servo ID: old value}}``.
    tolerated_reads : reads that failed after their retries and were tolerated (noise).
    imu_bad_frames : IMU frames dropped for a bad checksum or fields.
    hold_latency_s : for a servo declared lost, s from the start of its first failed read
        to the hold (wall clock).
    """

    name = "dynamixel"
    realtime = True

    def __init__(
        self,
        bus: ServoBus,
        robot,
        dt_s: float,
        imu: ImuReader | None = None,
        clock=None,
        positions_per_tick: int = POSITIONS_PER_TICK,
        torque_off_at_end: bool = False,
        signals: StopSignals | NoSignals | None = None,
        touch: str = "all",
    ):
        self.bus, self.robot, self.dt_s, self.imu = bus, robot, float(dt_s), imu
        self.clock = clock or WallClock()
        self._pacer = Pacer(dt_s, self.clock)
        self.positions_per_tick = int(positions_per_tick)
        self.torque_off_at_end = torque_off_at_end
        self.signals = signals if signals is not None else NoSignals()
        baud = float(getattr(bus, "baud", 1_000_000))
        self.plan: TrafficPlan | SyncReadPlan = TrafficPlan(BusModel(baud), touch, self.positions_per_tick)
        self._swinging = np.zeros(N_LEGS, bool)
        # the swing test's forward kinematics, built once (it runs every tick the plan reads swing legs)
        self._dh = np.array([[row.d_m, row.a_m, row.alpha_rad] for row in robot.dh], dtype=float)
        self._feet_buf = np.empty((N_LEGS, 3))
        self._checked_k, self._check_due = 0, float("inf")  # the plan's last check: tick, and when the next is due
        self._feet_stand: np.ndarray | None = None
        self._n_joints = int(robot.n_joints)
        if getattr(bus, "protocol", 1.0) == 2.0:  # one SYNC_READ a tick reads every servo
            self.plan = SyncReadPlan(BusModel(baud), n_servos=N_LEGS * self._n_joints)
        self._rr = [(i, j) for i in range(N_LEGS) for j in range(self._n_joints)]
        self._k = 0
        self.q_meas = np.full((N_LEGS, self._n_joints), np.nan)
        # joint-1 loads, N m, each leg's last reading held (as q_meas holds positions): 0 before
        # the first, inside the touch detector's deadband, so it keeps its state until then
        self.load1_meas = np.zeros(N_LEGS)
        self.last_command: np.ndarray | None = None
        self._stand: np.ndarray | None = None
        self._stopping = False
        self._signals_at_stop = 0
        self._failing: dict[tuple[int, int], tuple[float, int]] = {}  # (leg, joint) -> (since, reads)
        self._imu_last: object = None  # the newest IMU frame (a reader hands the same one until another comes)
        self._imu_fresh_at = 0.0  # backend clock when it arrived
        self.changed: dict[str, dict[int, int]] = {}
        self.tolerated_reads = 0
        self.hold_latency_s: float | None = None

    def start(self, q_stand: np.ndarray) -> None:
        stand = check_command(self.robot, q_stand).copy()
        crit = self.signals.critical
        try:
            with crit:
                mute = bring_up(self.bus, self.robot)
            if self.imu is not None:
                self._check_imu()
            with crit:
                self.changed = self.bus.configure()
                self.changed["status_return_level"].update(dict.fromkeys(mute, 0))
                for (i, j), v in self.bus.read_positions().items():
                    self.q_meas[i, j] = v
        except BUS_ERRORS as exc:  # nothing has moved yet: a refusal
            raise BringUpError([str(exc)]) from None
        # goals where the servos are (inside the limits) before the torque comes on: nothing jumps
        here = np.clip(np.where(np.isfinite(self.q_meas), self.q_meas, stand), self.robot.lower, self.robot.upper)
        try:
            with crit:
                self.last_command = here
                self.bus.write_goals(here)
                self._stand = stand  # from the first goal on, a stop returns to the stand
                self.bus.set_speed(0.0)
                self.bus.torque(True)
        except BUS_ERRORS as exc:
            raise BackendFault(f"bring-up: {exc}", failed="bus") from None
        self._feet_stand = self._feet_z(stand).copy()  # _feet_z returns a view of a reused buffer
        if self._on_wall_clock:
            self._fit_plan(here)
        move_to(self, here, stand)
        self._imu_fresh_at = self.clock.now()
        self._checked_k, self._check_due = self._k, self.clock.now() + REFIT_TICKS * self.dt_s
        self._pacer.reset()

    @property
    def _on_wall_clock(self) -> bool:
        """The period is wall time (the robot, or ``hexcpg emulate``): the plan is fitted to
        it. On the emulator's bus clock the period is bus time, and the plan is as asked."""
        return isinstance(self.clock, WallClock)

    def _feet_z(self, q: np.ndarray) -> np.ndarray:
        """(6,) m, body-frame foot heights at joint angles ``q`` (compiled forward kinematics)."""
        r = self.robot
        return feet_kernel(self._dh, r.mount_rot, r.mount_xyz, np.asarray(q, dtype=float), self._feet_buf)[:, 2]

    def _fit_plan(self, here: np.ndarray) -> None:
        """Fit the tick's traffic to the period, from the bus time measured at bring-up: every
        servo's position read once the servos answer without their factory return delay (0.5 ms), then
        :data:`BRINGUP_TICKS` ticks of the touch reads asked for, holding ``here`` (nothing moves)."""
        if isinstance(self.plan, SyncReadPlan):
            if self.plan.tick_s > self.dt_s:
                sys.stderr.write(
                    f"hexcpg: the bus needs {self.plan.tick_s * 1e3:.1f} ms a tick: the loop will run at "
                    f"{self.plan.max_rate_hz:.0f} Hz, not {1 / self.dt_s:.0f} Hz (ticks overrun)\n"
                )
            return
        timing = getattr(self.bus, "timing", None)
        if timing is None:
            return
        n_servos = int(self.bus.map.ids.size)  # the positions just read, one a servo
        model = self.plan.model.calibrated(timing(reads=n_servos).read_median_s)  # beyond the wire: adapter, host
        touch = TrafficPlan(model, self.plan.touch, 0)
        legs = _legs_for(touch)
        try:
            with self.signals.critical:
                for _ in range(BRINGUP_TICKS):
                    self.bus.write_goals(here)
                    self.bus.read_state(legs, [], failures={})  # a failing servo is the watchdog's, later
                self.bus.write_goals(here)  # ends the last tick's timing
        except BUS_ERRORS as exc:
            raise BackendFault(f"bring-up: {exc}", failed="bus") from None
        model = touch.calibrated(timing(last=BRINGUP_TICKS).tick_median_s).model
        plan = TrafficPlan(model, self.plan.touch, 0).fit(self.dt_s, self.positions_per_tick)
        if plan.tick_s > RATE_MARGIN * self.dt_s and plan.touch == "all":  # as _check_budget judges it
            swing = TrafficPlan(model, "swing", 0).fit(self.dt_s, self.positions_per_tick)
            sys.stderr.write(
                f"hexcpg: the bus needs {plan.tick_s * 1e3:.1f} ms a tick to read all six legs' loads "
                f"({plan.max_rate_hz:.0f} Hz at most, {model.latency_s * 1e3:.2f} ms a READ beyond the wire); "
                f"reading the legs in swing only ({swing.max_rate_hz:.0f} Hz at most)\n"
            )
            plan = swing
        if plan.tick_s > self.dt_s:
            more = " or more (fewer legs in swing at once)" if plan.touch == "swing" else ""
            sys.stderr.write(
                f"hexcpg: the bus needs {plan.tick_s * 1e3:.1f} ms a tick: the loop will run at "
                f"{plan.max_rate_hz:.0f} Hz{more}, not {1 / self.dt_s:.0f} Hz (ticks overrun)\n"
            )
        self.plan = plan

    def _check_budget(self) -> None:
        """Read the legs in swing only, and say so, once the bus's measured time a tick (the
        median of the last ticks) leaves the period no room: the host can be slower than the
        READs measured at bring-up."""
        timing = getattr(self.bus, "timing", None)
        if timing is None or self.plan.touch != "all" or isinstance(self.plan, SyncReadPlan):
            return
        measured = timing(REFIT_TICKS)
        busy = measured.tick_median_s
        if np.isfinite(busy) and busy > RATE_MARGIN * self.dt_s:
            swing = replace(self.plan, touch="swing")
            sys.stderr.write(
                f"hexcpg: the bus took {busy * 1e3:.1f} ms a tick (median of the last {measured.ticks}), more than "
                f"{RATE_MARGIN:.0%} of the {self.dt_s * 1e3:g} ms period, to read all six legs' loads "
                f"({1 / busy:.0f} Hz at most); reading the legs in swing only from now on\n"
            )
            self.plan = swing

    def _check_imu(self) -> None:
        """Refuse to start (nothing has moved) unless the IMU port delivers a valid frame in time."""
        if self.imu is None:
            return
        wait_s = IMU_BRINGUP_PERIODS * IMU_FRAME_PERIOD_S
        deadline = time.monotonic() + wait_s
        while True:
            try:
                if self.imu.latest() is not None:
                    return
            except (HexcpgError, OSError) as exc:
                raise BringUpError([f"the IMU port cannot be read ({exc})"]) from None
            if time.monotonic() >= deadline:
                bad = getattr(self.imu, "bad_frames", 0)
                raise BringUpError(
                    [
                        f"no valid IMU frame within {1e3 * wait_s:.0f} ms ({IMU_BRINGUP_PERIODS} frame "
                        f"periods; {bad} bad frames): is --imu-port the IMU's port, sending $IMU frames?"
                    ]
                )
            time.sleep(0.002)

    def _judge(self, pair: tuple[int, int], exc: CommError, t0: float) -> None:
        """A read of ``pair`` that failed after its tries, begun at ``t0`` (perf_counter):
        tolerated (its last value stands) until the servo's failures have lasted
        :data:`SERVO_LOST_BUDGET_S` over two reads or more; then a :class:`BackendFault`."""
        since, reads = self._failing.get(pair, (t0, 0))
        reads += 1
        self._failing[pair] = (since, reads)
        failing_s = time.perf_counter() - since
        if failing_s >= SERVO_LOST_BUDGET_S and reads >= 2:
            self.hold_latency_s = failing_s
            raise BackendFault(
                f"{exc} (failing for {1e3 * failing_s:.0f} ms, {reads} reads)", failed=f"servo {exc.servo_id}"
            )
        self.tolerated_reads += 1

    def read(self) -> Observation:
        if self._on_wall_clock and (self._k - self._checked_k >= REFIT_TICKS or self.clock.now() >= self._check_due):
            self._checked_k, self._check_due = self._k, self.clock.now() + REFIT_TICKS * self.dt_s
            self._check_budget()
        plan = self.plan
        if plan.touch == "all":
            legs = list(range(N_LEGS))
        elif plan.touch == "swing":
            legs = [int(i) for i in np.flatnonzero(self._swinging)]
        else:
            legs = []
        rr = [p for p in self._rr if p[1] != 0] if plan.touch == "all" else self._rr
        n = plan.positions
        pairs = [rr[(self._k * n + m) % len(rr)] for m in range(min(n, len(rr)))]
        # a failing servo is read every tick (with one try), whatever the plan, until it answers or is lost
        pairs += [p for p in self._failing if p not in pairs and not (p[1] == 0 and p[0] in legs)]
        retries = dict.fromkeys(self._failing, FAILING_SERVO_RETRIES)
        failures: dict[tuple[int, int], tuple[CommError, float]] = {}
        try:
            with self.signals.critical:
                load1, q = self.bus.read_state(legs, pairs, retries, failures)
        except ServoError as exc:
            raise BackendFault(str(exc), failed=str(exc)) from None
        except BUS_ERRORS as exc:
            raise BackendFault(f"the bus: {exc}", failed="bus") from None
        for (i, j), v in q.items():
            self.q_meas[i, j] = v
            self._failing.pop((i, j), None)  # it answered: the streak is over
        for pair, (failure, t0) in failures.items():
            self._judge(pair, failure, t0)
        read = np.isfinite(load1)
        self.load1_meas[read] = load1[read]
        load = np.full((N_LEGS, self._n_joints), np.nan)
        load[:, 0] = self.load1_meas
        rpy = None
        if self.imu is not None:
            rpy = self._read_imu()
        return Observation(t_s=self.clock.now(), q=self.q_meas.copy(), load=load, rpy=rpy)

    def _read_imu(self) -> np.ndarray | None:
        assert self.imu is not None
        try:
            sample = self.imu.latest()
        except (HexcpgError, OSError) as exc:
            raise BackendFault(f"IMU: {exc}", failed="imu") from None
        now = self.clock.now()
        if sample is not None and sample is not self._imu_last:  # a frame arrived
            self._imu_last, self._imu_fresh_at = sample, now
        stale_s = now - self._imu_fresh_at
        if stale_s > IMU_STALE_PERIODS * IMU_FRAME_PERIOD_S:
            raise BackendFault(
                f"IMU: no new frame for {1e3 * stale_s:.0f} ms (more than {IMU_STALE_PERIODS} frame periods of "
                f"{1e3 * IMU_FRAME_PERIOD_S:.0f} ms; {self.imu_bad_frames} bad frames)",
                failed="imu",
            )
        return None if sample is None else np.asarray(sample.rpy, dtype=float)

    @property
    def imu_bad_frames(self) -> int:
        return int(getattr(self.imu, "bad_frames", 0)) if self.imu is not None else 0

    def command(self, q: np.ndarray) -> None:
        if self._stopping and len(self.signals.received) > self._signals_at_stop:
            raise BackendFault("a stop signal on the way to the stand: holding where it is", failed="signal")
        q = check_command(self.robot, q)
        try:
            with self.signals.critical:
                self.bus.write_goals(q)  # the bus converts (and checks) again
        except BUS_ERRORS as exc:
            raise BackendFault(f"goals not sent: {exc}", failed="bus") from None
        self.last_command = q.copy()
        if self.plan.touch == "swing" and self._feet_stand is not None:
            self._swinging = self._feet_z(q) - self._feet_stand > SWING_LIFT_M

    def advance(self) -> None:
        self._k += 1
        self._pacer.wait()

    def now(self) -> float:
        return self.clock.now()

    def stop(self, hold: bool) -> str:
        """Back to the stand (unless ``hold``) and, if asked, the torque off.

        A second stop signal on the way holds where the robot is; a failed return or torque
        off raises :class:`~hexcpg.io.loop.StopFailed` naming it, with the ending reached.
        """
        self._stopping = True
        # from here a signal no longer interrupts: one that comes on the way to the stand holds
        self._signals_at_stop = len(self.signals.received)
        self.signals.disarm()
        ending, problems = "hold", []
        try:
            with self.signals.critical:
                self.bus.reset_port()  # a transaction an exception cut short must not block the stop
        except BUS_ERRORS as exc:
            problems.append(f"the port could not be reset ({exc})")
        if not hold and self._stand is not None and self.last_command is not None:
            try:
                ending = self._to_stand()
            except BackendFault as exc:
                if exc.failed != "signal":
                    problems.append(f"the return to the stand failed ({exc.reason}); holding")
            except BUS_ERRORS as exc:
                problems.append(f"the return to the stand failed ({exc}); holding")
        if self.torque_off_at_end and self._stand is not None:
            try:
                with self.signals.critical:
                    self.bus.torque(False)
            except BUS_ERRORS as exc:
                problems.append(f"the torque could not be turned off ({exc})")
        if problems:
            raise StopFailed(ending, "; ".join(problems))
        return ending

    def _to_stand(self) -> str:
        """The stand's goals at once, the servos' own moving speed taking the legs there.

        The commands are at the stand within a tick of the stop (the dashboard's stop within
        100 ms, issue 13), the legs move at ``STAND_SPEED_RAD_S`` as with the ramp the start uses,
        and a host that dies on the way leaves the servos going on to the stand. A second
        signal on the way holds: the goals become where the servos are.
        """
        assert self._stand is not None and self.last_command is not None
        span = float(np.max(np.abs(self._stand - self.last_command)))
        try:
            with self.signals.critical:
                self.bus.set_speed(STAND_SPEED_RAD_S)
                self.bus.write_goals(self._stand)
        except BUS_ERRORS as exc:
            raise BackendFault(f"goals not sent: {exc}", failed="bus") from None
        self.last_command = self._stand.copy()
        for _ in range(max(1, math.ceil(STAND_WAIT_MARGIN * span / (STAND_SPEED_RAD_S * self.dt_s)))):
            if len(self.signals.received) > self._signals_at_stop:
                if self._hold_here():
                    raise BackendFault("a stop signal on the way to the stand: holding where it is", failed="signal")
                self._signals_at_stop = len(self.signals.received)  # not read: they go on to the stand
            self.advance()
        return "stand"

    def _hold_here(self) -> bool:
        """Goals where the servos are; False (they go on to the stand) if they cannot be read."""
        try:
            with self.signals.critical:
                here = self.bus.read_positions()
        except BUS_ERRORS:
            return False
        assert self.last_command is not None  # the stop's goals went out (_to_stand)
        q = self.last_command.copy()
        for (i, j), v in here.items():
            q[i, j] = v
        try:
            q = check_command(self.robot, np.clip(q, self.robot.lower, self.robot.upper))
            with self.signals.critical:
                self.bus.write_goals(q)
        except (*BUS_ERRORS, HexcpgError):
            return False
        self.last_command = q
        return True

    @property
    def comm_errors(self) -> int:
        return int(self.bus.errors)

    def close(self) -> None:
        self.bus.close()
        if self.imu is not None:
            self.imu.close()
