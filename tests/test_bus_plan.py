"""The traffic plan: its packet sizes are the real packets', the driver sends what it plans,
and the backend reads loads only where the plan says (and says so when they do not fit)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from hexcpg.errors import ParameterError
from hexcpg.hardware import protocol1 as p1
from hexcpg.hardware.backend import DynamixelBackend
from hexcpg.hardware.driver import DynamixelBus
from hexcpg.hardware.emulator import Emulator, EmulatorClock
from hexcpg.hardware.plan import BusModel, TrafficPlan, plan_for_period
from hexcpg.io.loop import run
from hexcpg.locomotion.config import WalkConfig
from hexcpg.locomotion.controller import Controller
from hexcpg.robot import load_robot

# the tests marked wallclock are timed on the wall clock (a real-time emulator, or its own process): they
# run alone, after the parallel part; the others are arithmetic of the plan, or walks on the emulator's
# bus clock (EmulatorClock), in process
wallclock = pytest.mark.wallclock

ROBOT = load_robot()
TEST_LATENCY_MS = 60.0  # the driver's timeout allowance: a loaded machine stalls the emulator thread
# NO_BUDGET: on the wall clock with that reply timeout (122 ms a try) no plan holds a silent servo
# within the 100 ms hold budget, so bring-up would refuse; these tests are of the plan's fit to
# the period (the hold budget's are tests/test_every_joint_watched.py's, on the bus model's clock)


def test_plan_sizes_are_the_real_packets():
    plan = TrafficPlan(BusModel(1_000_000), "all", 2)
    sync = p1.sync_write_packet(30, 2, {i: b"\x00\x02" for i in range(1, 25)})
    touch = p1.read_packet(1, 36, 6) + p1.status_packet(1, 0, bytes(6))
    pos = p1.read_packet(1, 36, 2) + p1.status_packet(1, 0, bytes(2))
    assert plan.bytes_per_tick == len(sync) + 6 * len(touch) + 2 * len(pos)
    # at 1 Mbps a byte is 10 us; 1 ms of adapter latency is paid once per READ
    late = TrafficPlan(BusModel(1_000_000, 1e-3), "all", 2)
    assert late.tick_s - plan.tick_s == pytest.approx(8 * 1e-3)
    assert "SYNC_WRITE" in str(plan) and f"{plan.max_rate_hz:.1f} Hz" in str(plan)


def test_fit_takes_the_most_positions_that_fit():
    model = BusModel(1_000_000, 1e-3)
    plan = TrafficPlan(model, "all", 0).fit(0.010)
    assert plan.tick_s <= 0.95 * 0.010 < TrafficPlan(model, "all", plan.positions + 1).tick_s
    no_latency = TrafficPlan(BusModel(1_000_000), "all", 0).fit(0.010, 4)
    assert no_latency.positions == 4 and no_latency.tick_s <= 0.95 * 0.010  # at most the 4 asked
    with pytest.raises(ParameterError, match="touch"):
        TrafficPlan(model, "some")


def _walk(emu, duration_s=1.0, robot=ROBOT, **kw):
    controller = Controller(WalkConfig(), robot)
    bus = DynamixelBus(emu.device, robot, latency_ms=TEST_LATENCY_MS)
    backend = DynamixelBackend(bus, robot, controller.dt, clock=EmulatorClock(emu), **kw)
    try:
        rep = run(backend, controller, duration_s)
    finally:
        bus.close()
    return rep, backend, bus.timing()


def test_the_driver_sends_what_the_plan_counts():
    with Emulator() as emu:
        rep, backend, timing = _walk(emu, positions_per_tick=2)
    plan = backend.plan
    assert rep.reason == "completed" and plan.touch == "all" and plan.positions == 2
    # bytes counted by the driver (sent and received) against the plan's: only a retried or
    # stale packet can add to it, and there were none
    assert timing.errors == 0 and timing.stale == 0
    assert timing.bytes_per_tick == pytest.approx(plan.bytes_per_tick, rel=0.01)
    assert timing.reads_per_tick == pytest.approx(plan.touch_reads + plan.positions, rel=0.01)


def test_an_18_servo_robot_s_plan_counts_its_own_servos():
    # a Protocol 1.0 robot of 3-joint legs: 18 goals a SYNC_WRITE and 12 servos for the round-robin
    # (joint 1's come with the touch reads), as its bus sends; bus-plan plans it (it refused any
    # robot but 24 servos)
    from hexcpg.hardware.bus_plan import bus_plan
    from hexcpg.hardware.emulator import robot_emulator
    from hexcpg.shipped_robots import shipped_robot

    robot = shipped_robot("phantomx-mx28")
    with robot_emulator(robot) as emu:
        rep, backend, timing = _walk(emu, robot=robot, positions_per_tick=2)
    plan = backend.plan
    assert rep.reason == "completed" and plan.n_servos == 18 and plan.rest_servos == 12, plan
    assert timing.errors == 0 and timing.stale == 0
    assert timing.bytes_per_tick == pytest.approx(plan.bytes_per_tick, rel=0.01)
    assert plan.refresh_ticks == 6 and "SYNC_WRITE 18 goals" in str(plan)
    report = bus_plan(robot, BusModel(1_000_000), rate_hz=100.0)
    assert report.data["plan"]["positions_per_tick"] >= 1 and "18 goals" in report.summary()
    with pytest.raises(ParameterError, match="0..18"):
        TrafficPlan(BusModel(1_000_000), "none", 19, n_servos=18)


def test_swing_reads_only_the_legs_in_swing():
    with Emulator() as emu:
        rep, backend, timing = _walk(emu, duration_s=2.0, positions_per_tick=1, touch="swing")
    assert rep.reason == "completed" and backend.plan.touch == "swing"
    touch_reads = timing.reads_per_tick - 1
    # a tripod lifts three legs at a time, for about half the cycle each (duty factor ~0.5):
    # between one and three touch reads a tick on average, never the six of "all"
    assert 1.0 <= touch_reads <= 3.0, touch_reads


@wallclock
def test_bring_up_says_when_all_six_loads_do_not_fit(capsys):
    # 2 ms of adapter latency: six touch reads are 6 x 2.2 ms + 0.8 ms = 14 ms > 10 ms
    with Emulator(realtime=True, latency_s=2e-3) as emu:
        controller = Controller(WalkConfig(), ROBOT)
        bus = DynamixelBus(emu.device, ROBOT, latency_ms=TEST_LATENCY_MS)
        backend = DynamixelBackend(bus, ROBOT, controller.dt, hold_budget_s=None)  # see NO_BUDGET
        try:
            backend.start(controller.q_stand)
        finally:
            bus.close()
    err = capsys.readouterr().err
    assert backend.plan.touch == "swing"
    assert "to read all six legs' loads" in err and "Hz at most" in err
    assert np.isfinite(backend.plan.max_rate_hz)


@wallclock
def test_bring_up_names_the_rate_the_loop_will_run_at(capsys):
    """4 ms of adapter latency: six touch reads are 0.8 + 6 x 4.2 = 26 ms, the three of a tripod's
    swing 13.4 ms, both over the 10 ms period. Bring-up says so and names the rate from its timed
    ticks (three legs in swing: the slowest ticks), and the loop holds at least 90 % of it (a
    named rate above what the loop holds fails it), short of the 100 Hz asked."""
    import re

    with Emulator(realtime=True, latency_s=4e-3) as emu:
        controller = Controller(WalkConfig(), ROBOT)
        bus = DynamixelBus(emu.device, ROBOT, latency_ms=TEST_LATENCY_MS)
        backend = DynamixelBackend(bus, ROBOT, controller.dt, hold_budget_s=None)  # see NO_BUDGET
        try:
            rep = run(backend, controller, 2.0)
        finally:
            bus.close()
    err = capsys.readouterr().err
    named = re.search(r"the loop will run at (\d+) Hz or more", err)
    assert rep.reason == "completed" and backend.plan.touch == "swing" and named, err
    assert 0.9 * float(named.group(1)) <= rep.achieved_hz < 100.0, (rep.achieved_hz, err)


@wallclock
def test_the_planned_rate_is_the_rate_measured_on_the_emulator():
    """The planner's rate from packet sizes against the loop rate the real driver reaches on
    `hexcpg emulate` (its own process, paced to the wall clock). 9600 bps: a READ is
    17-21 ms on the wire, so the host's own delays (0.2-0.9 ms a transaction measured on
    a loaded 2-core machine) stay within a few per cent; the median tick is used, as a
    stall of the shared machine is not the bus."""
    from hexcpg.hardware.plan_check import measure_rate

    plan = TrafficPlan(BusModel(9600), "all", 1)
    check = measure_rate(plan, ROBOT, duration_s=3.0)
    assert check["errors"] == 0 and check["ticks"] >= 10
    assert check["bytes_per_tick_counted"] == plan.bytes_per_tick
    assert check["measured_over_predicted"] == pytest.approx(1.0, abs=0.10), check


def _bring_up_plan(latency_s: float, period_s: float = 0.010):
    """What bring-up (``DynamixelBackend``'s plan choice, as ``hexcpg robot`` builds it: the
    driver's default reply timeout and retries, 4 position reads a tick asked, the 100 ms hold
    budget) plans on a bus of exactly ``latency_s`` a READ beyond the wire (its calibration then
    changes nothing): (the plan or the BringUpError, what it said on stderr). No port: the plan
    is arithmetic on the bus model."""
    import contextlib
    import io
    from types import SimpleNamespace

    from hexcpg.hardware.backend import BringUpError
    from hexcpg.hardware.driver import DEFAULT_RETRIES, reply_timeout_ms_for

    bus = SimpleNamespace(
        baud=1_000_000,
        reply_timeout_ms=reply_timeout_ms_for(),
        retries=DEFAULT_RETRIES,
        traffic_plan=lambda touch, positions: TrafficPlan(BusModel(1_000_000), touch, positions),
    )
    backend = DynamixelBackend(bus, ROBOT, period_s)  # the robot's defaults: positions_per_tick, hold budget
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        try:
            got = backend._choose_plan(TrafficPlan(BusModel(1_000_000, latency_s), "all", 0), "")
        except BringUpError as exc:
            got = exc
    return got, err.getvalue()


def test_bus_plan_reports_the_plan_bring_up_uses(capsys):
    """``bus-plan --rate 100`` and bring-up agree: through the 1 ms adapter with touch on all six
    legs the same lowered rate, position reads and one-line reason; at 4 ms the same refusal
    (exit 2, one line). In process, on the bus model: no emulator, no wall clock."""
    import json

    from hexcpg.cli import main
    from hexcpg.hardware.backend import HOLD_BUDGET_S, BringUpError

    assert main(["bus-plan", "--adapter", "ftdi", "--rate", "100", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    plan, said = _bring_up_plan(1e-3)
    assert isinstance(plan, TrafficPlan), plan
    assert d["plan"]["touch"] == plan.touch == "all"
    assert d["plan"]["positions_per_tick"] == plan.positions
    assert d["plan"]["max_rate_hz"] == pytest.approx(plan.max_rate_hz)
    assert d["bring_up_says"] == [said.strip().removeprefix("hexcpg: ")] and len(said.splitlines()) == 1
    # what that plan is, from the plan's own arithmetic: the loop slower than asked, every servo
    # read within the hold budget less the watchdog's 54 ms (3 tries of 18 ms)
    assert not d["fits"] and d["loop_rate_hz"] == pytest.approx(plan.max_rate_hz) and 50 < d["loop_rate_hz"] < 100
    assert d["watchdog_detect_ms"] == pytest.approx(54.0) and d["hold_budget_ms"] == HOLD_BUDGET_S * 1e3
    assert d["read_interval_ms"] == pytest.approx(plan.read_interval_s(0.010) * 1e3)
    assert d["read_interval_ms"] <= d["max_read_interval_ms"]
    assert "the loop will run at" in said and f"{plan.max_rate_hz:.0f} Hz" in said
    # the planted defect: the plan bus-plan gave before (the most reads that fit 100 Hz, no hold
    # budget) is one position read a tick at 100 Hz, and the comparison above tells it apart
    unbudgeted = TrafficPlan(BusModel(1_000_000, 1e-3), "all", 0).fit(0.010)
    assert unbudgeted.positions != d["plan"]["positions_per_tick"]
    assert unbudgeted.read_interval_s(0.010) * 1e3 > d["max_read_interval_ms"]

    # 4 ms a READ: no rate reads every servo in time; both refuse, with the same reason
    assert main(["bus-plan", "--latency-ms", "4", "--rate", "100"]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    refused, _ = _bring_up_plan(4e-3)
    assert isinstance(refused, BringUpError), refused
    assert len(err) == 1 and not captured.out, err
    reason = str(refused).removeprefix("refusing to start: ")
    assert err[0] == f"hexcpg: error: at 100 Hz bring-up refuses: {reason}"
    assert "hold budget" in reason and "cannot read every servo within 46 ms" in reason


def test_bus_plan_of_protocol_2_applies_the_hold_budget_too(capsys):
    """The X-series robot's one SYNC_READ a tick: at 115200 bps (44.6 ms a tick) the loop runs
    slower and says so; at 57600 bps a tick (89 ms) leaves a servo unread past the hold budget
    less the watchdog's 54 ms, and bring-up and bus-plan both refuse."""
    import json

    from hexcpg.cli import main
    from hexcpg.hardware.bus_plan import robot_hold
    from hexcpg.hardware.plan import UnwatchedError
    from hexcpg.hardware.plan2 import SyncReadPlan

    assert main(["bus-plan", "--robot", "xl430-hexapod", "--baud", "115200", "--rate", "100", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    plan = SyncReadPlan(BusModel(115200))
    assert d["loop_rate_hz"] == pytest.approx(plan.max_rate_hz) and not d["fits"]
    assert d["bring_up_says"] and "the loop will run at 22 Hz, not 100 Hz" in d["bring_up_says"][0]
    assert main(["bus-plan", "--robot", "xl430-hexapod", "--baud", "57600", "--rate", "100"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bring-up refuses" in err[0] and "hold budget" in err[0], err
    with pytest.raises(UnwatchedError):
        SyncReadPlan(BusModel(57600)).for_period(0.010, robot_hold(0.010)["max_interval_s"])


def test_bus_plan_cli(capsys):
    from hexcpg.cli import main

    assert main(["bus-plan", "--rate", "100", "--json"]) == 0
    import json

    d = json.loads(capsys.readouterr().out)
    plan = TrafficPlan(BusModel(1_000_000), "all", 0).fit(0.01, 4, 0.046)
    assert d["fits"] and d["plan"]["positions_per_tick"] == plan.positions
    assert d["plan"]["max_rate_hz"] == pytest.approx(plan.max_rate_hz)
    for argv in (
        ["--baud", "1234"],
        ["--positions", "99"],
        ["--rate", "0"],
        ["--latency-ms", "-3"],
        ["--positions", "0", "--rate", "100"],
    ):
        assert main(["bus-plan", *argv]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and argv[0] in err[0], err


@wallclock
def test_a_bus_that_becomes_slow_falls_back_to_swing_and_says_so(capsys):
    """All six touch reads fit at bring-up (no adapter latency); then every status takes 3 ms
    more (0.8 + 6 x 3.2 ms > 10 ms): within the next check the backend reads the legs in swing
    only and says so on stderr, naming the rate it measured."""
    with Emulator(realtime=True) as emu:
        controller = Controller(WalkConfig(), ROBOT)
        bus = DynamixelBus(emu.device, ROBOT, latency_ms=TEST_LATENCY_MS)
        backend = DynamixelBackend(bus, ROBOT, controller.dt, hold_budget_s=None)  # see NO_BUDGET
        slow = _SlowAfterStart(backend, emu, 3e-3)
        try:
            rep = run(slow, controller, 1.6)
        finally:
            bus.close()
    err = capsys.readouterr().err
    assert rep.reason == "completed"
    assert slow.touch_at_start == "all" and backend.plan.touch == "swing", err
    assert "reading the legs in swing only from now on" in err and "Hz at most" in err


class _SlowAfterStart:
    """The backend, with the emulator's adapter latency raised once bring-up is done."""

    def __init__(self, backend, emu, latency_s):
        self._b, self._emu, self._latency_s = backend, emu, latency_s
        self.touch_at_start = None

    def __getattr__(self, name):
        return getattr(self._b, name)

    def start(self, q_stand):
        self._b.start(q_stand)
        self.touch_at_start = self._b.plan.touch
        self._emu.latency_s = self._latency_s  # read by the emulator's thread at every status


@pytest.mark.parametrize("latency_ms", [0.0, 1.0, 2.0, 16.0])
@pytest.mark.parametrize("touch", ["all", "swing", "none"])
def test_a_fitted_plan_never_leaves_a_joint_unread(latency_ms, touch):
    # issue 23: through the 1 ms adapter with touch on all six legs the fit used to give 0 position
    # reads a tick (joints 2-4 never read, a silent femur never held the robot); now at least one,
    # even where not one fits the period (the loop then runs slower: the plan's max_rate_hz)
    plan = TrafficPlan(BusModel(1_000_000, latency_ms * 1e-3), touch, 0).fit(0.010)
    assert plan.positions >= 1 and np.isfinite(plan.read_interval_s(0.010))
    fits = TrafficPlan(BusModel(1_000_000, latency_ms * 1e-3), touch, 1).tick_s <= 0.95 * 0.010
    assert (plan.tick_s <= 0.95 * 0.010) == fits


def test_a_plan_reads_every_servo_within_the_interval_asked_or_says_it_cannot():
    from hexcpg.hardware.plan import UnwatchedError

    ftdi = BusModel(1_000_000, 1e-3)
    # 46 ms: the 100 ms hold budget less the 54 ms a silent servo takes to tell (3 tries of 18 ms)
    plan = TrafficPlan(ftdi, "all", 0).fit(0.010, 4, 0.046)
    assert plan.touch == "all" and plan.read_interval_s(0.010) <= 0.046
    # not at 100 Hz: the loop runs at the plan's rate, the fastest that reads every servo in time
    assert plan.tick_s > 0.95 * 0.010 and 50 <= plan.max_rate_hz < 100
    faster = [TrafficPlan(ftdi, "all", k) for k in range(1, 19) if TrafficPlan(ftdi, "all", k).tick_s < plan.tick_s]
    assert all(p.read_interval_s(0.010) > 0.046 for p in faster)
    # a servo's read interval is what the round-robin gives: 18 servos of joints 2-4 over 9 a tick
    assert plan.read_interval_s(0.010) == pytest.approx(math.ceil(18 / plan.positions) * plan.tick_s / 0.95)
    # where there is room at 100 Hz (no adapter latency), more than the 4 asked where 4 leave a
    # servo unread too long (5 ticks + its move within the tick)
    quick = TrafficPlan(BusModel(1_000_000), "all", 0).fit(0.010, 4, 0.046)
    assert quick.positions > 4 and quick.tick_s <= 0.95 * 0.010 and quick.read_interval_s(0.010) <= 0.046
    with pytest.raises(UnwatchedError, match="cannot read every servo within 20 ms at any rate"):
        TrafficPlan(ftdi, "all", 0).fit(0.010, 4, 0.020)


# (bps, ms a READ beyond the wire): touch on all six legs faster, or the only one watched; then
# the legs in swing faster (500 kbps, 230400 bps)
@pytest.mark.parametrize("baud, latency_ms", [(1_000_000, 1.28), (1_000_000, 1.6), (500_000, 1.0), (230400, 0.2)])
def test_bring_up_reads_the_legs_in_swing_only_where_that_runs_faster(baud, latency_ms):
    """Where the six touch reads alone overrun the tick, bring-up may read only the legs in swing;
    under the hold budget that plan reads all 24 positions by round-robin, so it is taken only
    where it runs faster than touch on every leg (a loaded host's 1.28 ms a READ: 28 Hz with all
    six legs against 25 Hz in swing, issue 23), never slower."""
    from hexcpg.hardware.plan import RATE_MARGIN, UnwatchedError, plan_for_period

    model = BusModel(baud, latency_ms / 1e3)
    period, interval = 0.01, 0.046  # 100 Hz; the 100 ms hold budget less 54 ms to tell a silent servo
    assert TrafficPlan(model, "all", 0).tick_s > RATE_MARGIN * period  # the six touch reads alone do not fit
    chosen = plan_for_period(TrafficPlan(model, "all", 0), period, 4, interval, 0.1)

    def tick(touch):
        try:
            return TrafficPlan(model, touch, 0).fit(period, 4, interval).period_s(period)
        except UnwatchedError:  # no rate reads every servo in time with this touch
            return math.inf

    each = {t: tick(t) for t in ("all", "swing")}
    assert chosen.period_s(period) == min(each.values()), (chosen, each)
    assert chosen.touch == min(each, key=lambda t: (each[t], t != "all"))
    assert chosen.read_interval_s(period) <= interval
    assert math.isfinite(max(each.values())) == (latency_ms != 1.6)  # each case's other plan


def test_both_protocols_plans_are_the_one_plan_the_backend_asks_for():
    # hardware.plan.BusPlan: what DynamixelBackend uses of a tick's plan, declared once (mypy holds
    # the types; this, that neither plan lacks a member)
    from hexcpg.hardware.plan import BusModel, BusPlan, TrafficPlan
    from hexcpg.hardware.plan2 import SyncReadPlan

    for plan in (TrafficPlan(BusModel(1_000_000.0)), SyncReadPlan(BusModel(1_000_000.0))):
        assert isinstance(plan, BusPlan), type(plan).__name__
        fitted = plan.fit(0.01)
        assert isinstance(fitted, BusPlan) and fitted.tick_s <= 0.01 and fitted.bytes_per_tick > 0


def test_what_the_backend_asks_of_either_plan_differs_only_in_the_plan():
    """What bring-up does with a plan is the plan's to say (no protocol branch in the backend):
    a READ a servo is fitted to the measured bus and read one READ at a time; a SYNC_READ is the
    same at every rate and reads a tick in one call; either, calibrated to a tick it measured
    longer than planned, counts the difference as latency (and changes nothing on a NaN)."""
    from hexcpg.hardware.plan import BusModel, TrafficPlan
    from hexcpg.hardware.plan2 import SyncReadPlan

    p1_plan, p2_plan = TrafficPlan(BusModel(1_000_000.0), "all", 2), SyncReadPlan(BusModel(1_000_000.0))
    assert p1_plan.fits_to_bus and not p2_plan.fits_to_bus
    legs, pairs = [0, 1], [(2, 1), (3, 2)]
    assert p1_plan.batches(legs, pairs) == [([0], []), ([1], []), ([], [(2, 1)]), ([], [(3, 2)])]
    assert p2_plan.batches(legs, pairs) == [(legs, pairs)]
    assert p2_plan.for_period(0.05, max_positions=4, hold_budget_s=0.1, when=" from now on") == p2_plan
    assert p1_plan.for_period(0.05, max_positions=4) == plan_for_period(replace(p1_plan, positions=0), 0.05, 4)
    for plan in (p1_plan, p2_plan):
        slower = plan.calibrated(plan.tick_s + 0.002)
        assert slower.tick_s == pytest.approx(plan.tick_s + 0.002) and slower.model.latency_s > plan.model.latency_s
        assert plan.calibrated(float("nan")) == plan


def test_a_robots_plan_is_its_buss_and_says_what_bus_plan_reports_of_it():
    """``bus-plan`` has one path (no protocol branch): the robot's plan is the one its bus's tick
    reads give (tick_reads.robot_traffic_plan, the same choice as the driver's), and what the
    report shows beyond the table is the plan's to say (plan.ReportedPlan)."""
    from hexcpg.hardware.driver import bus_for
    from hexcpg.hardware.emulator import robot_emulator
    from hexcpg.hardware.plan2 import SyncReadPlan
    from hexcpg.hardware.tick_reads import robot_traffic_plan
    from hexcpg.shipped_robots import resolve_robot

    xl430, ax18 = resolve_robot("xl430-hexapod"), resolve_robot("phantomx-ax18a")
    model = BusModel(1_000_000.0)
    p1_plan, p2_plan = robot_traffic_plan(ROBOT, model, "swing", 3), robot_traffic_plan(xl430, model, "none", 0)
    assert p1_plan == TrafficPlan(model, "swing", 3)
    assert p2_plan == SyncReadPlan(model, n_servos=18, n_legs=6)
    for robot in (ROBOT, xl430):  # the bus's own plan: the same choice, on its baud
        with robot_emulator(robot) as emu:
            bus = bus_for(emu.device, robot, latency_ms=TEST_LATENCY_MS)
            try:
                assert bus.traffic_plan("swing", 2) == robot_traffic_plan(robot, BusModel(bus.baud), "swing", 2)
            finally:
                bus.close()
    p2_plan.check_robot(xl430)
    with pytest.raises(ParameterError, match="24 servos"):
        p1_plan.check_robot(ax18)
    fields, lines = p1_plan.report_fields()
    assert set(fields) == {"max_rate_hz_by_touch"} and lines[0].startswith("highest rate by touch reads: ")
    assert p2_plan.report_fields() == ({}, [])
    with pytest.raises(ParameterError, match="--positions"):  # every servo is watched: a READ a tick at least
        p1_plan.bring_up_plan(0.01, 0, math.inf, 0.1, print)
    assert p2_plan.bring_up_plan(0.01, 0, math.inf, 0.1, print) == p2_plan  # positions change nothing
