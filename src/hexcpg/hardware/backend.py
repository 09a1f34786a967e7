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
from typing import TYPE_CHECKING, Protocol

import numpy as np

from ..errors import HexcpgError, ParameterError
from ..io.backend import BackendFault, check_command
from ..io.clock import Pacer, WallClock
from ..io.imu import ImuReader
from ..io.loop import STAND_SPEED_RAD_S, StopFailed, move_to
from ..io.signals import NoSignals, StopSignals
from ..legs import N_LEGS
from ..locomotion.controller import Observation
from ..locomotion.tick_kernel import feet_kernel
from ..servo_units import ServoMap
from ..servos import servo_catalogue, servo_model
from .bus_errors import ServoError
from .driver import CommError, DriverError
from .plan import POSITIONS_PER_TICK, RATE_MARGIN, BusPlan, TrafficPlan, UnwatchedError, legs_for

if TYPE_CHECKING:
    from ..robot import Robot

# what a bus that went away raises: the SDK's errors, pyserial's (OSError) and termios's (a tcflush)
BUS_ERRORS = (DriverError, ServoError, OSError, termios.error)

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
# The hold budget (issue 11): a servo that goes silent holds the robot within 100 ms, whichever
# joint it drives (issue 23: joints 2-4 too). The traffic plan reads every servo often enough
# for it (HOLD_BUDGET_S less the watchdog's time to tell a silent servo, watchdog_detect_s).
HOLD_BUDGET_S = 0.100
# The watchdog. A servo whose reads fail (after the driver's retries) is lost once its
# failures have lasted this long (the bus's watch clock, the wall's: from the start of its first failed read); until
# then its last value stands, and it is read again every tick, with one try. A silent servo
# fails its read's 3 tries in 3 x (2 x 8 + 2) ms = 54 ms (driver.ADAPTER_LATENCY_MS): lost at
# that read, 54 ms after it began. Noise garbles replies, and a garbled reply fails a try at
# once (a READ's ~1 ms, not the 18 ms timeout): to last 50 ms, a servo's failures must go on
# for several ticks in a row (1 in 20 each at 5 % corruption, after a read's 3 tries failed,
# once in 8000), which does not happen. A stall of the host fails one try, not three.
SERVO_LOST_BUDGET_S = 0.050
# Protocol 2.0: the servos' own Bus Watchdog (X-series address 98, 20 ms a unit; e-manual): a
# servo with its torque on that hears no instruction packet for this long stops and takes no
# new goal until it is cleared. The loop talks to every servo every tick (10 ms); twice the
# hold budget leaves a loaded host's stalls to the host's own check (DynamixelBackend.read).
BUS_WATCHDOG_RAW = 10  # x 20 ms = 200 ms
BUS_WATCHDOG_UNIT_S = 0.020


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
    def traffic_plan(self, touch: str, positions: int) -> BusPlan: ...
    @property
    def has_bus_watchdog(self) -> bool: ...
    def set_bus_watchdog(self, raw: int) -> None: ...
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


def watchdog_detect_s(bus, period_s: float) -> float:
    """s, from the start of a silent servo's first failed read to the hold: its tries, each a
    full reply timeout (``bus.reply_timeout_ms``, ``bus.retries``), then, where they last less
    than :data:`SERVO_LOST_BUDGET_S`, a read with one try each tick (``period_s``) until they do."""
    timeout_s = float(getattr(bus, "reply_timeout_ms", 18.0)) * 1e-3
    first = (int(getattr(bus, "retries", 2)) + 1) * timeout_s
    if first >= SERVO_LOST_BUDGET_S:
        return first
    more = math.ceil((SERVO_LOST_BUDGET_S - first) / timeout_s)
    return first + more * (period_s + (FAILING_SERVO_RETRIES + 1) * timeout_s)


def _say(line: str) -> None:
    """One line of the backend's on stderr."""
    sys.stderr.write(f"hexcpg: {line}\n")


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
    hold_budget_s : a silent servo holds the robot within this long (default
        :data:`HOLD_BUDGET_S`); the plan reads every servo often enough for it, or bring-up
        refuses. None: no bound (a test whose reply timeout outlasts a loaded machine's stalls).

    The tick's traffic is the bus's :class:`~.plan.BusPlan` (``self.plan``, its ``traffic_plan``: a
    :class:`~.plan.TrafficPlan` on Protocol 1.0, a :class:`~.plan2.SyncReadPlan` on 2.0, the same at
    every rate and only checked against the hold budget). A TrafficPlan, on the wall clock, is
    fitted at :meth:`start` to the control period with the bus time measured there
    (the READs after configuration, then :data:`BRINGUP_TICKS` ticks of the touch reads;
    ``positions_per_tick`` position reads, fewer where they do not fit, and more where fewer
    would leave a servo unread for longer than the hold budget allows); when the touch reads
    asked for do not fit, it falls back to "swing" and says so on stderr, naming the rate the
    bus allows, and the rate the loop will run at where even that, or reading every servo in
    time, does not fit. Where no rate reads every servo in time, :meth:`start` refuses. The
    plan decides which reads a tick makes; the watchdog judges each of them, servo by servo
    (a failing servo is read every tick). On Protocol 2.0 the servos' own Bus Watchdog is
    on while the loop commands them (:data:`BUS_WATCHDOG_RAW`).

    Attributes (for the summary)
    ----------
    changed : what bring-up changed in the servos' EEPROM, ``{register: {servo ID: old value}}``.
    tolerated_reads : reads that failed after their retries and were tolerated (noise).
    imu_bad_frames : IMU frames dropped for a bad checksum or fields.
    hold_latency_s : for a servo declared lost, s from the start of its first failed read
        to the hold (on the bus's ``watch_clock``, the wall clock).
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
        hold_budget_s: float | None = HOLD_BUDGET_S,
    ):
        if not (isinstance(positions_per_tick, int) and positions_per_tick >= 1):
            raise ParameterError("positions_per_tick", positions_per_tick, "an integer >= 1 (every servo is watched)")
        if hold_budget_s is not None and not (math.isfinite(hold_budget_s) and hold_budget_s > 0):
            raise ParameterError("hold_budget_s", hold_budget_s, "a time > 0 s, or None")
        self.hold_budget_s = hold_budget_s
        self.bus, self.robot, self.dt_s, self.imu = bus, robot, float(dt_s), imu
        self.clock = clock or WallClock()
        self._pacer = Pacer(dt_s, self.clock)
        self.positions_per_tick = int(positions_per_tick)
        self.torque_off_at_end = torque_off_at_end
        self.signals = signals if signals is not None else NoSignals()
        self.plan: BusPlan = bus.traffic_plan(touch, self.positions_per_tick)  # as the bus's protocol reads
        self._swinging = np.zeros(N_LEGS, bool)
        # the swing test's forward kinematics, built once (it runs every tick the plan reads swing legs)
        self._dh = np.array([[row.d_m, row.a_m, row.alpha_rad] for row in robot.dh], dtype=float)
        self._feet_buf = np.empty((N_LEGS, 3))
        self._checked_k, self._check_due = 0, float("inf")  # the plan's last check: tick, and when the next is due
        self._feet_stand: np.ndarray | None = None
        self._n_joints = int(robot.n_joints)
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
        self._bus_watchdog = False  # Protocol 2.0: the servos' Bus Watchdog is on
        self._talked_at = 0.0  # backend clock at the end of the last tick's bus transactions
        self._watch_host = False  # the walk is on: a host silent past the hold budget holds
        self._arm_pending = False  # the next read begins a walk: _arm_walk

    def start(self, q_stand: np.ndarray) -> None:
        stand = check_command(self.robot, q_stand).copy()
        crit = self.signals.critical
        detect = watchdog_detect_s(self.bus, self.dt_s)
        if self._on_wall_clock and self.hold_budget_s is not None and detect >= self.hold_budget_s:
            raise BringUpError(
                [
                    f"a silent servo takes {detect * 1e3:.0f} ms to tell (its reads' tries, each a "
                    f"{getattr(self.bus, 'reply_timeout_ms', 0):g} ms reply timeout), not within the "
                    f"{self.hold_budget_s * 1e3:.0f} ms hold budget"
                ]
            )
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
                if self.bus.has_bus_watchdog:  # one a previous run left triggered refuses every goal until cleared
                    self._set_bus_watchdog(0)
                self.last_command = here
                self.bus.write_goals(here)
                self._stand = stand  # from the first goal on, a stop returns to the stand
                self.bus.set_speed(0.0)
                self.bus.torque(True)
        except BUS_ERRORS as exc:
            raise BackendFault(f"bring-up: {exc}", failed="bus") from None
        self._feet_stand = self._feet_z(stand).copy()  # _feet_z returns a view of a reused buffer
        if self._on_wall_clock:
            try:
                self._fit_plan(here)
            except BringUpError as exc:
                raise self._holding_refusal(exc) from None
        move_to(self, here, stand)
        self._talked_at = self.clock.now()
        self._arm_pending = True  # the walk's first read arms the host's watch (_arm_walk)
        self._imu_fresh_at = self.clock.now()
        self._checked_k, self._check_due = self._k, self.clock.now() + REFIT_TICKS * self.dt_s
        self._pacer.reset()

    def _holding_refusal(self, refusal: BringUpError) -> BringUpError:
        """A refusal after the torque came on (the bus time measured at bring-up leaves no plan):
        no stop takes the servos to a stand they never left for. They hold at their goals where
        they stood (``here``), torque on, as a robot a previous run left standing must (its torque
        is not known to have been off), and the refusal says so."""
        self._stand = None
        return BringUpError([*refusal.problems, "the servos hold where they stood (torque on)"])

    @property
    def _on_wall_clock(self) -> bool:
        """The period is wall time (the robot, or ``hexcpg emulate``): the plan is fitted to
        it. On the emulator's bus clock the period is bus time, and the plan is as asked. A
        clock that says ``fits_plan`` (a bus model's, in the tests) is treated as wall time."""
        return isinstance(self.clock, WallClock) or bool(getattr(self.clock, "fits_plan", False))

    def _watch_now(self) -> float:
        """Now, on the clock of the start times the bus gives its failed reads (``read_state``'s
        ``failures``): ``bus.watch_clock()`` where the bus has one, else ``time.perf_counter()``."""
        clock = getattr(self.bus, "watch_clock", None)
        return float(clock()) if callable(clock) else time.perf_counter()

    def _feet_z(self, q: np.ndarray) -> np.ndarray:
        """(6,) m, body-frame foot heights at joint angles ``q`` (compiled forward kinematics)."""
        r = self.robot
        return feet_kernel(self._dh, r.mount_rot, r.mount_xyz, np.asarray(q, dtype=float), self._feet_buf)[:, 2]

    def _fit_plan(self, here: np.ndarray) -> None:
        """Fit the tick's traffic to the period, from the bus time measured at bring-up: every
        servo's position read once the servos answer without their factory return delay (0.5 ms), then
        :data:`BRINGUP_TICKS` ticks of the touch reads asked for, holding ``here`` (nothing moves)."""
        if not self.plan.fits_to_bus:  # the same traffic at every rate: only its refusal to check
            self.plan = self._choose_plan(self.plan, "")
            return
        timing = getattr(self.bus, "timing", None)
        if timing is None:
            return
        n_servos = int(self.bus.map.ids.size)  # the positions just read, one a servo
        model = self.plan.model.calibrated(timing(reads=n_servos).read_median_s)  # beyond the wire: adapter, host
        touch = TrafficPlan(model, self.plan.touch, 0, n_servos=n_servos)
        legs = legs_for(touch)
        try:
            with self.signals.critical:
                for _ in range(BRINGUP_TICKS):
                    self.bus.write_goals(here)
                    self.bus.read_state(legs, [], failures={})  # a failing servo is the watchdog's, later
                self.bus.write_goals(here)  # ends the last tick's timing
        except BUS_ERRORS as exc:
            raise BackendFault(f"bring-up: {exc}", failed="bus") from None
        self.plan = self._choose_plan(touch.calibrated(timing(last=BRINGUP_TICKS).tick_median_s), "")

    def _max_interval_s(self) -> float:
        """s, the longest a servo may go unread: the hold budget less the watchdog's time to
        tell a silent servo (no bound without a budget)."""
        if self.hold_budget_s is None:
            return math.inf
        return self.hold_budget_s - watchdog_detect_s(self.bus, self.dt_s)

    def _choose_plan(self, plan: BusPlan, when: str) -> BusPlan:
        """``plan``'s traffic at the period (its ``for_period``: :func:`~.plan.plan_for_period` on
        Protocol 1.0, as ``hexcpg bus-plan --rate`` reports it): every servo read within
        :meth:`_max_interval_s`; each change from what was asked said on one line of stderr
        (``when``: " from now on" after bring-up). Raises :class:`BringUpError` where no rate
        reads every servo in time."""
        try:
            return plan.for_period(
                self.dt_s,
                self._max_interval_s(),
                _say,
                max_positions=self.positions_per_tick,
                hold_budget_s=self.hold_budget_s,
                when=when,
            )
        except UnwatchedError as exc:
            raise BringUpError([exc.refusal(self.hold_budget_s)]) from None

    def _check_budget(self) -> None:
        """Fit the plan again, and say so, once the bus's measured time a tick (the median of
        the last ticks) leaves the plan's period no room: the host can be slower than the READs
        measured at bring-up. A bus too slow to read every servo in time holds the robot."""
        timing, plan = getattr(self.bus, "timing", None), self.plan
        if timing is None or not plan.fits_to_bus:  # a SYNC_READ's plan has no fit to redo
            return
        measured = timing(REFIT_TICKS)
        busy = measured.tick_median_s
        # the plan's room: 95 % of the period, or its own tick and 5 % where it is slower than asked
        room = max(RATE_MARGIN * self.dt_s, plan.tick_s / RATE_MARGIN)
        if not (np.isfinite(busy) and busy > room):
            return
        sys.stderr.write(
            f"hexcpg: the bus took {busy * 1e3:.1f} ms a tick (median of the last {measured.ticks}), more than "
            f"the {room * 1e3:.1f} ms the plan has room for ({1 / busy:.0f} Hz at most); fitting the plan again\n"
        )
        try:
            self.plan = self._choose_plan(plan.calibrated(busy), " from now on")
        except BringUpError as exc:
            raise BackendFault(str(exc).removeprefix("refusing to start: "), failed="bus") from None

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
        """A read of ``pair`` that failed after its tries, begun at ``t0`` (:meth:`_watch_now`'s clock):
        tolerated (its last value stands) until the servo's failures have lasted
        :data:`SERVO_LOST_BUDGET_S`; then a :class:`BackendFault`."""
        since, reads = self._failing.get(pair, (t0, 0))
        reads += 1
        self._failing[pair] = (since, reads)
        failing_s = self._watch_now() - since
        if failing_s >= SERVO_LOST_BUDGET_S:
            self.hold_latency_s = failing_s
            raise BackendFault(
                f"{exc} (failing for {1e3 * failing_s:.0f} ms, {reads} reads)", failed=f"servo {exc.servo_id}"
            )
        self.tolerated_reads += 1

    def _set_bus_watchdog(self, raw: int) -> None:
        """The X-series (:meth:`~.driver.DynamixelBus.set_bus_watchdog`): every servo's Bus Watchdog."""
        self.bus.set_bus_watchdog(raw)

    def _check_host_silence(self) -> None:
        """Hold once the host has been silent between two ticks (a stall: a frozen process, a
        swapped-out page, a debugger) past the hold budget, on either protocol: the servos went
        on to the last goal meanwhile, and a walk that resumes from there would jerk; on
        Protocol 2.0 past the servos' Bus Watchdog too, where they have stopped and refuse goals
        until it is cleared (a hold budget of None keeps only that one)."""
        silent_s = self.clock.now() - self._talked_at
        if self._bus_watchdog and silent_s >= BUS_WATCHDOG_RAW * BUS_WATCHDOG_UNIT_S:
            raise BackendFault(
                f"the host sent nothing for {silent_s * 1e3:.0f} ms, past the servos' bus watchdog "
                f"({BUS_WATCHDOG_RAW * BUS_WATCHDOG_UNIT_S * 1e3:.0f} ms): they have stopped",
                failed="host",
            )
        if self._watch_host and self.hold_budget_s is not None and silent_s >= self.hold_budget_s:
            raise BackendFault(
                f"the host sent nothing for {silent_s * 1e3:.0f} ms, past the "
                f"{self.hold_budget_s * 1e3:.0f} ms hold budget: holding",
                failed="host",
            )

    def _arm_walk(self) -> None:
        """The walk begins (its first read): from now on a host silent past the hold budget holds,
        and on Protocol 2.0 the servos' Bus Watchdog is on (the walk talks to every servo every
        tick; it works with the torque on only, e-manual). Not at bring-up: a robot that stands
        idle before its walk (``hexcpg serve``, between two walks) is not a host gone silent.
        :meth:`stop` turns both off and leaves them to the next walk's first read."""
        self._arm_pending = False
        if self.bus.has_bus_watchdog:
            try:
                with self.signals.critical:
                    self._set_bus_watchdog(0)  # one a hold left on, tripped since, refuses every goal
                    self._set_bus_watchdog(BUS_WATCHDOG_RAW)
            except BUS_ERRORS as exc:
                raise BackendFault(f"the bus watchdog not armed: {exc}", failed="bus") from None
            self._bus_watchdog = True
        self._talked_at = self.clock.now()
        self._watch_host = self.hold_budget_s is not None

    def read(self) -> Observation:
        if self._arm_pending:
            self._arm_walk()
        self._check_host_silence()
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
        for batch_legs, batch_pairs in plan.batches(legs, pairs):  # a READ a servo, or one SYNC_READ
            failures: dict[tuple[int, int], tuple[CommError, float]] = {}
            try:
                with self.signals.critical:
                    load1, q = self.bus.read_state(batch_legs, batch_pairs, retries, failures)
            except ServoError as exc:
                raise BackendFault(str(exc), failed=str(exc)) from None
            except BUS_ERRORS as exc:
                raise BackendFault(f"the bus: {exc}", failed="bus") from None
            except ParameterError as exc:  # a present position outside its model's ticks: not to be walked on
                raise BackendFault(f"a servo's reply: {exc}", failed="bus") from None
            self._talked_at = self.clock.now()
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
        self._check_host_silence()
        try:
            with self.signals.critical:
                self.bus.write_goals(q)  # the bus converts (and checks) again
        except BUS_ERRORS as exc:
            raise BackendFault(f"goals not sent: {exc}", failed="bus") from None
        self._talked_at = self.clock.now()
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
        self._watch_host = False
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
        self._arm_pending = True  # a next walk (hexcpg serve) arms the watch again at its first read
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
                if self._bus_watchdog:  # the wait sends nothing: the servos go on to the stand on their own
                    self._set_bus_watchdog(0)
                    self._bus_watchdog = False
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


def open_robot_backend(
    port: str | None,
    robot: Robot,
    dt: float,
    *,
    baud: int = 1_000_000,
    imu_port: str | None = None,
    imu_baud: int = 115200,
    torque_off: bool = False,
    signals: StopSignals | None = None,
) -> DynamixelBackend:
    """The bus and the IMU of ``hexcpg robot``, their ports checked and opened before anything moves
    (the bus closed again where the IMU fails to open)."""
    from pathlib import Path

    from .driver import bus_for

    if not port:
        raise ParameterError("--port", None, "a serial device (or --dry-run)")
    if not (0 < imu_baud <= 4_000_000):
        raise ParameterError("--imu-baud", imu_baud, "a bit rate in 1..4000000 bps, e.g. 115200")
    if imu_port and Path(imu_port).resolve() == Path(port).resolve():
        raise ParameterError("--imu-port", imu_port, "a device other than the servo bus's --port")
    bus = bus_for(port, robot, baud=baud)
    imu = None
    try:
        if imu_port:
            from .imu import SerialImuReader

            imu = SerialImuReader(imu_port, imu_baud)
    except BaseException:
        bus.close()
        raise
    return DynamixelBackend(bus, robot, dt, imu=imu, torque_off_at_end=torque_off, signals=signals)
