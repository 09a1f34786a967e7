"""Issue 23, items 2 and 8: every joint is watched, and the hold budget is asserted, never skipped.

A silent servo of joint 2, 3 or 4 holds the robot within the hold budget through the 1 ms
adapter with touch on all six legs. The wall clock of a shared 2-core machine is too noisy
for a bound of 100 ms, so the figure is measured on the bus model's clock: the real driver
sends its real bytes to the emulator (``hexcpg.hardware.emulator``), and every transaction
costs the time ``hexcpg.hardware.plan.BusModel`` gives it through that adapter (a READ its
bytes plus 1 ms, a SYNC_WRITE its bytes, a try a silent servo does not answer the real
reply timeout, 18 ms). The backend fits its plan on that clock as it does on the wall clock
(``fits_plan``), and its watchdog times a servo's failures on it (``watch_clock``).
The Protocol 2.0 servos' Bus Watchdog is checked on the emulator's bus clock.
"""

import numpy as np
import pytest

from hexcpg.hardware.backend import HOLD_BUDGET_S, BringUpError, DynamixelBackend, watchdog_detect_s
from hexcpg.hardware.driver import ADAPTER_LATENCY_MS, BusTiming, DynamixelBus
from hexcpg.hardware.emulator import Emulator, KinematicPlant
from hexcpg.hardware.plan import POSITION_READ_BYTES, SYNC_WRITE_BYTES, TOUCH_READ_BYTES, BusModel
from hexcpg.hardware.wire_time import ADAPTER_LATENCY_S
from hexcpg.io.loop import run
from hexcpg.locomotion.config import WalkConfig
from hexcpg.locomotion.controller import Controller
from hexcpg.robot import load_robot
from hexcpg.servo_units import ServoMap

# on the bus model's clock, not the wall clock: runs in the parallel part
ROBOT = load_robot()
REAL_TIMEOUT_S = (2 * ADAPTER_LATENCY_MS + 2) / 1e3  # the driver's reply timeout on the robot: 18 ms
FTDI = BusModel(1_000_000, ADAPTER_LATENCY_S["ftdi"])  # the 1 ms adapter
PATIENT_LATENCY_MS = 60.0  # the in-process emulator's replies outlast this process's stalls (wall clock)


class ModelClock:
    """The bus model's time, s: advanced by :class:`ModelledBus` for each transaction, and by
    the pacer's waits. ``fits_plan``: the backend fits its traffic to it as to the wall clock."""

    fits_plan = True

    def __init__(self) -> None:
        self.t = 0.0

    def now(self) -> float:
        return self.t

    def sleep_until(self, t: float) -> None:
        self.t = max(self.t, t)


class ModelledBus:
    """A :class:`DynamixelBus` (real bytes, real emulator) whose transactions cost the bus model's
    time on ``clock``: each READ of a tick one by one, a failed one ``tries`` x the real reply
    timeout. ``answered[pair]`` is when a servo's last answer came; ``last_read_end`` when the
    last tick's reads ended (the watchdog judges them then)."""

    def __init__(self, inner: DynamixelBus, model: BusModel, clock: ModelClock, timeout_s: float = REAL_TIMEOUT_S):
        self._inner, self._model, self._clock = inner, model, clock
        self.reply_timeout_ms = timeout_s * 1e3  # what the backend's watchdog model reads
        self.answered: dict[tuple[int, int], float] = {}
        self.last_read_end = 0.0
        self._ticks: list[float] = []
        self._read_times_s: list[float] = []
        self._busy, self._tick_reads = 0.0, 0

    def __getattr__(self, name):
        return getattr(self._inner, name)

    def watch_clock(self) -> float:
        return self._clock.t

    def _spend(self, dt: float) -> None:
        self._clock.t += dt
        self._busy += dt

    def write_goals(self, q):
        if self._tick_reads:
            self._ticks.append(self._busy)
        self._busy, self._tick_reads = 0.0, 0
        ticks = self._inner.write_goals(q)
        self._spend(self._model.write_s(SYNC_WRITE_BYTES))
        return ticks

    def _one(self, pair, load, retries, failures):
        tries = (retries or {}).get(pair, self._inner.retries) + 1
        failed: dict = {}
        t0 = self._clock.t
        legs, positions = ([pair[0]], []) if load else ([], [pair])
        loads, q = self._inner.read_state(legs, positions, retries, failed)
        if failed:
            exc, _ = failed[pair]
            self._spend(tries * self.reply_timeout_ms * 1e-3)
            if failures is None:
                raise exc
            failures[pair] = (exc, t0)  # begun at t0 on this clock (watch_clock)
            return loads, {}
        self._spend(self._model.read_s(TOUCH_READ_BYTES if load else POSITION_READ_BYTES))
        self._read_times_s.append(self._clock.t - t0)
        self._tick_reads += 1
        self.answered[pair] = self._clock.t
        return loads, q

    def read_state(self, load_legs, positions, retries=None, failures=None):
        loads, angles = np.full(6, np.nan), {}
        for i in load_legs:
            got, q = self._one((i, 0), True, retries, failures)
            loads[i] = got[i]
            angles.update(q)
        for pair in positions:
            if pair[1] == 0 and pair[0] in load_legs:
                continue
            angles.update(self._one(pair, False, retries, failures)[1])
        self.last_read_end = self._clock.t
        return loads, angles

    def timing(self, last=None, reads=None) -> BusTiming:
        ticks = np.array(self._ticks[-last:] if last else self._ticks)
        reads_s = np.array(self._read_times_s[-reads:] if reads else self._read_times_s)

        def q(a, f):
            return float(np.quantile(a, f)) if a.size else float("nan")

        return BusTiming(
            ticks=len(ticks),
            tick_median_s=q(ticks, 0.5),
            tick_p90_s=q(ticks, 0.9),
            tick_max_s=q(ticks, 1.0),
            read_median_s=q(reads_s, 0.5),
            reads_per_tick=float("nan"),
            bytes_per_tick=float("nan"),
            stale=0,
            errors=self._inner.errors,
        )


class CutTheNextRead:
    """From walking tick ``after`` on, the first servo of ``joint`` read in a tick goes silent at
    once (the worst moment: just after its answer, the longest until it is read again)."""

    def __init__(self, emu, bus: ModelledBus, joint: int, after: int):
        self.emu, self.bus, self.joint, self.after = emu, bus, joint, after
        self.cut: tuple[int, float] | None = None  # (servo ID, model time it went silent)
        self._seen: dict[tuple[int, int], float] = {}

    def on_tick(self, k, obs, action):
        fresh = {p: t for p, t in self.bus.answered.items() if self._seen.get(p) != t}
        self._seen.update(fresh)
        if self.cut is None and k >= self.after:
            pairs = sorted((t, p) for p, t in fresh.items() if p[1] == self.joint)
            if pairs:
                t, (i, j) = pairs[0]
                sid = int(ROBOT.servo_id[i, j])
                self.emu.disconnect(sid)
                self.cut = (sid, t)

    def close(self):
        pass


def _cut_walk(joint: int, after: int = 30, **kw):
    """A walk through the modelled 1 ms adapter, touch on all six legs, a servo of ``joint`` cut
    at the worst moment: (backend, run result, cut servo, s from its last answer to the hold)."""
    controller = Controller(WalkConfig(), ROBOT)
    clock = ModelClock()
    with Emulator() as emu:
        inner = DynamixelBus(emu.device, ROBOT, latency_ms=PATIENT_LATENCY_MS)
        bus = ModelledBus(inner, FTDI, clock)
        cut = CutTheNextRead(emu, bus, joint, after)
        backend = DynamixelBackend(bus, ROBOT, controller.dt, clock=clock, touch="all", **kw)
        try:
            rep = run(backend, controller, 5.0, [cut])
        finally:
            inner.close()
    assert cut.cut is not None, rep
    sid, silent_from = cut.cut
    return backend, rep, sid, bus.last_read_end - silent_from


@pytest.mark.parametrize("joint", [0, 1, 2, 3])  # joints 1 to 4 (0-based)
def test_a_silent_servo_of_any_joint_holds_within_the_hold_budget_through_the_1_ms_adapter(joint, capsys):
    backend, rep, sid, held_after_s = _cut_walk(joint)
    err = capsys.readouterr().err
    plan = backend.plan
    # the plan kept touch on all six legs, reads positions, and says why the loop runs slower
    assert plan.touch == "all" and plan.positions >= 1, (plan, err)
    assert "to read every servo within" in err and "the loop will run at" in err and len(err.splitlines()) == 1, err
    assert rep.held and rep.failed == f"servo {sid}" and rep.stopped_in == "walk", rep
    # the budget: from the servo's last answer to the hold, on the bus model's clock
    assert held_after_s <= HOLD_BUDGET_S, (held_after_s, plan)
    # and what the plan promised: the longest a servo goes unread, plus the watchdog's time to tell
    detect = watchdog_detect_s(backend.bus, backend.dt_s)
    assert held_after_s <= plan.read_interval_s(backend.dt_s) + detect + 1e-9, (held_after_s, plan)


def test_without_the_hold_budget_the_same_cut_is_caught_too_late(capsys):
    # the planted defect: the plan of before (as many positions as fit 100 Hz: one a tick, all
    # 18 of joints 2-4 every 18 ticks) leaves the same cut unheld far past the budget, and the
    # measurement above says so
    backend, rep, sid, held_after_s = _cut_walk(2, hold_budget_s=None)
    assert backend.plan.touch == "all" and backend.plan.positions == 1
    assert rep.held and rep.failed == f"servo {sid}"
    assert held_after_s > 2 * HOLD_BUDGET_S, held_after_s


def test_a_bus_that_cannot_watch_every_servo_in_time_refuses_before_anything_moves(capsys):
    # 4 ms of adapter latency: even every servo read every tick leaves one unread too long. The
    # refusal comes from the bus time measured at bring-up, after the torque came on at the goals
    # where the servos were: they hold there, and are not taken to the stand (the stop did take
    # them there, 2026-12-25: 412/612 ticks to 512, with "refusing to start")
    controller = Controller(WalkConfig(), ROBOT)
    clock = ModelClock()
    ids = [int(s) for s in ServoMap.of(ROBOT).ids.ravel()]
    stand = ServoMap.of(ROBOT).to_ticks(controller.q_stand).ravel()
    away = {sid: int(t) + (60 if k % 2 else -60) for k, (sid, t) in enumerate(zip(ids, stand))}
    with Emulator(plant=KinematicPlant(ids, away)) as emu:
        inner = DynamixelBus(emu.device, ROBOT, latency_ms=PATIENT_LATENCY_MS)
        bus = ModelledBus(inner, BusModel(1_000_000, 4e-3), clock)
        backend = DynamixelBackend(bus, ROBOT, controller.dt, clock=clock)
        try:
            with pytest.raises(BringUpError, match="cannot read every servo within .* ms at any rate") as refused:
                run(backend, controller, 1.0)
            emu.idle(0.0)  # every byte sent taken
            goals = {sid: emu.register(sid, "goal_position") for sid in ids}
            torque = {emu.register(sid, "torque_enable") for sid in ids}
        finally:
            inner.close()
    said = str(refused.value)
    assert len(said.splitlines()) == 1 and "hold budget" in said and "hold where they stood (torque on)" in said
    assert goals == away and torque == {1}  # nothing moved: holding where they were


# --- Protocol 2.0: the servos' own Bus Watchdog -------------------------------------------------


def _x_bus(emu, robot):
    from hexcpg.hardware.driver import bus_for

    return bus_for(emu.device, robot, latency_ms=PATIENT_LATENCY_MS)


def test_x_series_servos_stop_when_the_host_goes_silent_and_hold_until_cleared():
    """The backend's bring-up turns every servo's Bus Watchdog on (200 ms); a host that then stops
    talking (frozen, or dead) leaves them stopped where they were, on the emulator's bus clock,
    refusing goals until the watchdog is cleared; a host that talks every tick never trips it."""
    from hexcpg.hardware.backend import BUS_WATCHDOG_RAW, BUS_WATCHDOG_UNIT_S
    from hexcpg.hardware.emulator import EmulatorClock, robot_emulator
    from hexcpg.shipped_robots import resolve_robot

    robot = resolve_robot("xl430-hexapod")
    ids = [int(s) for s in robot.servo_id.ravel()]
    with robot_emulator(robot) as emu:
        bus = _x_bus(emu, robot)
        try:
            controller = Controller(WalkConfig(), robot)
            backend = DynamixelBackend(bus, robot, controller.dt, clock=EmulatorClock(emu))
            backend.start(controller.q_stand)  # to the stand; the walk's first read turns the watchdog on
            emu.idle(1.0)  # standing idle before the walk (hexcpg serve) is not a host gone silent
            bus.read_position(0, 0)  # a reply: the emulator has taken in every write sent before it
            assert {emu.register(s, "bus_watchdog") for s in ids} == {0}
            backend.read()
            bus.read_position(0, 0)
            assert {emu.register(s, "bus_watchdog") for s in ids} == {BUS_WATCHDOG_RAW}
            for _ in range(50):  # 0.5 s of ticks: every one talks to every servo within 10 ms
                backend.read()
                backend.command(controller.q_stand)
                backend.advance()
            bus.read_position(0, 0)
            assert {emu.register(s, "bus_watchdog") for s in ids} == {BUS_WATCHDOG_RAW}
            # a goal 0.3 rad away, then the host freezes: the servos stop on their own
            away = controller.q_stand + 0.3 * np.sign(robot.upper - controller.q_stand)
            backend.command(np.clip(away, robot.lower, robot.upper))
            bus.read_position(0, 0)
            emu.idle(BUS_WATCHDOG_RAW * BUS_WATCHDOG_UNIT_S + 0.02)
            stopped = {s: emu.register(s, "present_position") for s in ids}
            assert {emu.register(s, "bus_watchdog") for s in ids} == {0xFF}  # -1: Bus Watchdog Error
            assert {s: emu.register(s, "goal_position") for s in ids} == stopped
            emu.idle(1.0)  # and stay stopped: no goal moves them
            assert {s: emu.register(s, "present_position") for s in ids} == stopped
            # the host back after its freeze: it holds, saying why, and does not command
            with pytest.raises(Exception, match="bus watchdog"):
                backend.read()
            # the next bring-up clears a tripped watchdog, or no goal would be taken
            again = DynamixelBackend(bus, robot, controller.dt, clock=EmulatorClock(emu))
            again.start(controller.q_stand)
            again.read()
            bus.read_position(0, 0)
            assert {emu.register(s, "bus_watchdog") for s in ids} == {BUS_WATCHDOG_RAW}
            emu.idle(0.01)
            again.stop(hold=False)  # the way back to the stand sends nothing: the watchdog goes off first
            bus.read_position(0, 0)  # a reply: the emulator has taken in every write sent before it
            assert {emu.register(s, "bus_watchdog") for s in ids} == {0}
            emu.idle(2.0)
            back = bus.read_positions()
        finally:
            bus.close()
    stand = np.asarray(controller.q_stand)
    assert max(abs(back[(i, j)] - stand[i, j]) for i in range(6) for j in range(robot.n_joints)) < 0.01


class StallOnce:
    """At walking tick ``at``, the host stalls ``stall_s`` on the emulator's bus clock (a frozen
    process: the bus hears nothing, the servos go on to the last goal)."""

    def __init__(self, emu, at: int, stall_s: float):
        self.emu, self.at, self.stall_s = emu, at, stall_s

    def on_tick(self, k, obs, action):
        if k == self.at:
            self.emu.idle(self.stall_s)

    def close(self):
        pass


@pytest.mark.parametrize("stall_s", [0.5 * HOLD_BUDGET_S, 1.5 * HOLD_BUDGET_S])
def test_a_host_stall_past_the_hold_budget_ends_in_a_hold_on_protocol_1(stall_s):
    """Protocol 1.0 servos have no Bus Watchdog: a host that stalls mid-walk (between two ticks)
    past the hold budget holds when it comes back, saying so, rather than walk on from wherever
    the servos went meanwhile; a stall within the budget is ridden out. On the bus clock."""
    from hexcpg.hardware.emulator import EmulatorClock

    controller = Controller(WalkConfig(), ROBOT)
    with Emulator() as emu:
        bus = DynamixelBus(emu.device, ROBOT, latency_ms=PATIENT_LATENCY_MS)
        try:
            backend = DynamixelBackend(bus, ROBOT, controller.dt, clock=EmulatorClock(emu))
            rep = run(backend, controller, 1.0, [StallOnce(emu, 20, stall_s)])
        finally:
            bus.close()
    if stall_s > HOLD_BUDGET_S:
        assert (rep.ending, rep.failed) == ("hold", "host"), rep
        assert "hold budget" in rep.reason and rep.ticks < 30, rep
    else:
        assert (rep.ending, rep.failed) == ("stand", None), rep
        assert rep.ticks >= 95, rep


@pytest.mark.parametrize("robot_name", ["thesis-hexapod", "xl430-hexapod"])
def test_a_robot_idle_at_its_stand_between_walks_is_not_a_host_gone_silent(robot_name):
    """``hexcpg serve`` brings the robot up once, then it stands idle until a page walks it, and
    again between walks: the host's watch (and the X-series Bus Watchdog) arm at each walk's
    first read, so two walks after seconds of idling both run, and the second is watched too
    (a stall in it holds). On the emulator's bus clock."""
    from hexcpg.hardware.driver import bus_for
    from hexcpg.hardware.emulator import EmulatorClock, robot_emulator
    from hexcpg.shipped_robots import resolve_robot

    robot = resolve_robot(robot_name)
    with robot_emulator(robot) as emu:
        bus = bus_for(emu.device, robot, latency_ms=PATIENT_LATENCY_MS)
        try:
            controller = Controller(WalkConfig(duration_s=0.5), robot)
            backend = DynamixelBackend(bus, robot, controller.dt, clock=EmulatorClock(emu))
            backend.start(controller.q_stand)
            backend.start = lambda q: None  # started once, as serve's LiveBackend does
            emu.idle(2.0)
            first = run(backend, controller, 0.5)
            emu.idle(2.0)
            controller = Controller(WalkConfig(duration_s=0.5), robot)
            second = run(backend, controller, 0.5, [StallOnce(emu, 20, 1.5 * HOLD_BUDGET_S)])
        finally:
            bus.close()
    assert (first.ending, first.failed) == ("stand", None) and first.ticks >= 45, first  # a tick or two lost
    assert (second.ending, second.failed) == ("hold", "host"), second


def test_a_present_position_outside_its_models_ticks_holds_the_robot(monkeypatch):
    """A reply whose position is no tick of its model (a multi-turn servo, a corrupt reply that
    passed its checksum) is a bus fault: the walk ends in a hold, not as bad input at the stand."""
    from hexcpg.errors import ParameterError
    from hexcpg.hardware.emulator import EmulatorClock
    from hexcpg.servo_units import ServoMap

    real, calls = ServoMap.tick_to_rad, [0]

    def after_a_while(self, leg, joint, tick, checked=True):
        calls[0] += 1
        return real(self, leg, joint, 5000 if calls[0] > 400 else tick, checked)

    controller = Controller(WalkConfig(), ROBOT)
    with Emulator() as emu:
        bus = DynamixelBus(emu.device, ROBOT, latency_ms=PATIENT_LATENCY_MS)
        try:
            backend = DynamixelBackend(bus, ROBOT, controller.dt, clock=EmulatorClock(emu))
            monkeypatch.setattr(ServoMap, "tick_to_rad", after_a_while)
            rep = run(backend, controller, 2.0)
        finally:
            bus.close()
    with pytest.raises(ParameterError):
        real(bus.units, 0, 0, 5000)  # the planted tick is out of range
    assert (rep.ending, rep.failed) == ("hold", "bus") and "5000" in rep.reason, rep
