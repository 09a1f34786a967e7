"""The bus's traffic plan and its timing model: what a tick costs, from packet sizes.

Protocol 1.0 is half duplex and has no sync read: a tick is one SYNC_WRITE of the 24
goals (no reply), then one READ transaction after another, each of which the client
must wait for. On the wall clock a READ costs::

    instruction bytes + status bytes   (10 bits a byte, 8N1)   -- the wire
  + the servo's return delay           (2 us a unit, 0 after configure)
  + the USB adapter's latency          (FTDI: its latency timer, >= 1 ms)

and a write the client does not wait for costs only its bytes. :class:`TrafficPlan` is one
tick's traffic; :func:`best_plan` finds the highest loop rate a robot, baud and adapter
allow and the traffic that achieves it (``hexcpg bus-plan``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, ClassVar, Protocol, runtime_checkable

from ..errors import HexcpgError, ParameterError
from ..legs import N_LEGS
from .wire_time import ADAPTER_LATENCY_S, MAX_LATENCY_S, packet_time_s

# Packet sizes, bytes (Protocol 1.0: FF FF ID LEN INST/ERR params CHK = 6 + params).
PACKET_OVERHEAD_BYTES = 6
READ_REQUEST_BYTES = PACKET_OVERHEAD_BYTES + 2  # params: address, length
N_SERVOS = 4 * N_LEGS
GOAL_BYTES = 2  # goal_position, 2 bytes a servo
# SYNC_WRITE: params = address, data length, then (ID + data) for each servo


def sync_write_bytes(n_servos: int) -> int:
    """Bytes of a SYNC_WRITE of ``n_servos`` goal positions (its header, address and length, then
    each servo's ID and goal)."""
    return PACKET_OVERHEAD_BYTES + 2 + n_servos * (1 + GOAL_BYTES)


SYNC_WRITE_BYTES = sync_write_bytes(N_SERVOS)  # the thesis's 24 servos


POSITION_READ_BYTES = 2  # present_position
TOUCH_READ_BYTES = 6  # present_position, speed, load (36..41): joint 1's angle and load in one READ
TOUCH_MODES = ("all", "swing", "none")
# Legs whose touch matters at once, per mode: "swing" reads the legs in swing, at most
# three at a time in the gaits hexcpg walks (tripod; the tetrapod and wave lift fewer).
TOUCH_LEGS = {"all": N_LEGS, "swing": N_LEGS // 2, "none": 0}
RATE_MARGIN = 0.95  # plan a tick to fill at most 95 % of its period (jitter of the host)
POSITIONS_PER_TICK = 4  # bring-up's most position reads a tick (round-robin: all 24 every 6 ticks)


def adapter_latency_s(latency_ms: float | None, adapter: str = "none") -> float:
    """The latency, s, that ``--latency-ms`` or ``--adapter`` ask for (one of them)."""
    if latency_ms is None:
        return ADAPTER_LATENCY_S[adapter]
    ms = latency_ms
    if not (math.isfinite(ms) and 0.0 <= ms <= MAX_LATENCY_S * 1e3):
        raise ParameterError("--latency-ms", ms, f"a latency in 0..{MAX_LATENCY_S * 1e3:g} ms")
    if adapter != "none" and not math.isclose(ms * 1e-3, ADAPTER_LATENCY_S[adapter]):
        preset_ms = ADAPTER_LATENCY_S[adapter] * 1e3
        raise ParameterError("--latency-ms", ms, f"given alone: --adapter {adapter} already sets {preset_ms:g} ms")
    return ms * 1e-3


@dataclass(frozen=True)
class BusModel:
    """The wire and the adapter: ``baud`` bps (8N1), ``latency_s`` the adapter's latency
    per reply, ``return_delay_s`` the servo's (0 after :meth:`DynamixelBus.configure`)."""

    baud: float
    latency_s: float = 0.0
    return_delay_s: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.baud) and self.baud > 0):
            raise ParameterError("baud", self.baud, "a bit rate > 0 bps")
        if not (math.isfinite(self.latency_s) and 0.0 <= self.latency_s <= MAX_LATENCY_S):
            raise ParameterError("latency", self.latency_s, f"0..{MAX_LATENCY_S * 1e3:g} ms")

    def write_s(self, n_bytes: int) -> float:
        """A write the client does not wait for: its bytes."""
        return packet_time_s(n_bytes, self.baud)

    def read_s(self, n_data: int) -> float:
        """A READ of ``n_data`` bytes, request sent to checked reply on the client."""
        wire = packet_time_s(READ_REQUEST_BYTES + PACKET_OVERHEAD_BYTES + n_data, self.baud)
        return wire + self.return_delay_s + self.latency_s

    def calibrated(self, read_s: float) -> BusModel:
        """This bus with what a measured 2-byte READ (``read_s``, request to checked reply on the
        wall clock) takes beyond the model counted as adapter latency: the host's own delay per
        READ (its USB or pty stack, its process wake-ups), which packet sizes cannot know."""
        if not math.isfinite(read_s):
            return self
        latency = self.latency_s + max(read_s - self.read_s(POSITION_READ_BYTES), 0.0)
        return replace(self, latency_s=min(latency, MAX_LATENCY_S))


class UnwatchedError(HexcpgError):
    """No traffic plan reads every servo often enough: ``best`` is the plan that comes closest,
    ``interval_s`` the longest time it leaves a servo unread, ``max_interval_s`` what was asked
    (``best``: a :class:`TrafficPlan`, or a :class:`~.plan2.SyncReadPlan`)."""

    def __init__(self, best: Any, period_s: float, max_interval_s: float):
        self.best, self.max_interval_s = best, max_interval_s
        self.interval_s = best.read_interval_s(period_s)
        super().__init__(
            f"the bus cannot read every servo within {max_interval_s * 1e3:.0f} ms at any rate up to "
            f"{1 / period_s:.0f} Hz: reading "
            f"{best.positions} position(s) a tick with touch {best.touch} leaves one unread for "
            f"{self.interval_s * 1e3:.0f} ms ({best.tick_s * 1e3:.1f} ms a tick, "
            f"{best.model.latency_s * 1e3:.2f} ms a READ beyond the wire)"
        )

    def refusal(self, hold_budget_s: float | None) -> str:
        """Bring-up's one-line reason to refuse (``hexcpg bus-plan --rate`` says the same)."""
        return (
            f"{self}, so a silent servo would not hold the robot within the "
            f"{(hold_budget_s or 0.0) * 1e3:.0f} ms hold budget: it needs a faster bus, adapter or host"
        )


@runtime_checkable
class BusPlan(Protocol):
    """A control tick's traffic and its cost, as the robot's backend asks of it on either protocol:
    :class:`TrafficPlan` (Protocol 1.0: a READ a servo, round-robin) and
    :class:`~.plan2.SyncReadPlan` (Protocol 2.0: one SYNC_READ of every servo)."""

    @property
    def model(self) -> BusModel: ...

    @property
    def touch(self) -> str: ...

    @property
    def positions(self) -> int: ...

    @property
    def touch_reads(self) -> int: ...

    @property
    def refresh_ticks(self) -> float: ...

    @property
    def tick_s(self) -> float: ...

    @property
    def wire_s(self) -> float: ...

    @property
    def max_rate_hz(self) -> float: ...

    def items(self) -> list[tuple[str, int, int, float]]: ...

    @property
    def bytes_per_tick(self) -> int: ...

    def read_interval_s(self, period_s: float) -> float: ...

    @property
    def fits_to_bus(self) -> bool:
        """Whether the plan is fitted to the bus time measured (at bring-up, and again when the bus
        runs slower than planned): a READ a servo is; a SYNC_READ of every servo is the same at every rate."""
        ...

    def fit(self, period_s: float, max_positions: int = ..., max_interval_s: float = ...) -> BusPlan: ...

    def for_period(
        self,
        period_s: float,
        max_interval_s: float = ...,
        say: Callable[[str], None] = ...,
        *,
        max_positions: int = ...,
        hold_budget_s: float | None = ...,
        when: str = ...,
    ) -> BusPlan:
        """The plan bring-up uses at ``period_s`` (and ``hexcpg bus-plan --rate`` reports), each
        change from what was asked said as one line to ``say``; :class:`UnwatchedError` where no
        rate reads every servo within ``max_interval_s``."""
        ...

    def calibrated(self, tick_s: float) -> BusPlan:
        """This plan on a bus whose tick of this traffic measured ``tick_s`` s (wall clock), the
        time beyond the plan counted as adapter latency (a NaN ``tick_s``: this plan)."""
        ...

    def batches(self, legs: list[int], pairs: list[tuple[int, int]]) -> list[tuple[list[int], list[tuple[int, int]]]]:
        """A tick's reads (joint 1's position and load of ``legs``, the positions of ``pairs``) as
        the ``read_state`` calls that make them, in order."""
        ...

    def as_dict(self) -> dict: ...


class EmulatorChecks(Protocol):
    """The timings ``hexcpg bus-plan --check`` runs on the emulator, one for each kind of plan
    (:mod:`.plan_check`): a plan calls its own (:meth:`ReportedPlan.emulator_check`), so that the
    caller picks none."""

    def measure_rate(self, plan: TrafficPlan, robot: Any, *, robot_path: str | None = None) -> dict[str, Any]: ...

    def measure_sync_read_rate(self, plan: Any, robot: Any, robot_spec: str | None) -> dict[str, Any]: ...


class ReportedPlan(BusPlan, Protocol):
    """A :class:`BusPlan` with what ``hexcpg bus-plan`` (:func:`~.bus_plan.bus_plan`) reports of it
    beyond the plan's table, each plan its own: :class:`TrafficPlan` (touch reads and position
    reads asked for, 24 servos) and :class:`~.plan2.SyncReadPlan` (every servo a tick)."""

    def check_robot(self, robot: Any) -> None:
        """Refuse (ParameterError) a robot this plan cannot count the traffic of."""
        ...

    def bring_up_plan(
        self,
        period_s: float,
        positions: int | None,
        max_interval_s: float,
        hold_budget_s: float,
        say: Callable[[str], None],
    ) -> ReportedPlan:
        """The plan bring-up uses at ``period_s`` (:meth:`BusPlan.for_period`) with ``positions``
        (``--positions``: None is bring-up's default) position reads a tick at most."""
        ...

    def report_fields(self) -> tuple[dict[str, Any], list[str]]:
        """The report's further JSON fields and lines of text (none, or the rates of other reads)."""
        ...

    def emulator_check(self, robot: Any, robot_spec: str | None, checks: EmulatorChecks) -> tuple[dict[str, Any], str]:
        """This plan's traffic timed on the emulator of ``robot_spec`` (``checks``' timing of this
        kind of plan, wall clock): its JSON and its line."""
        ...


def max_positions(positions: int | None) -> int:
    """``--positions`` with ``--rate``: the most position reads a tick, as the backend's
    ``positions_per_tick`` (default :data:`POSITIONS_PER_TICK`, as ``hexcpg robot``)."""
    if positions is None:
        return POSITIONS_PER_TICK
    if positions < 1:
        allowed = f"an integer in 1..{N_SERVOS} with --rate (every servo is watched)"
        raise ParameterError("--positions", positions, allowed)
    return int(positions)


def check_tick_reads(touch: str, positions: int) -> None:
    """Refuse (ParameterError, naming the values allowed) the reads a tick is asked for whatever
    the protocol reads: ``touch`` one of :data:`TOUCH_MODES`, ``positions`` in 0..24."""
    if touch not in TOUCH_MODES:
        raise ParameterError("touch", touch, f"one of {', '.join(TOUCH_MODES)}")
    if not (isinstance(positions, int) and 0 <= positions <= N_SERVOS):
        raise ParameterError("positions", positions, f"an integer in 0..{N_SERVOS}")


@dataclass(frozen=True)
class TrafficPlan:
    """One control tick's traffic on the bus, and what it costs.

    Per tick: one SYNC_WRITE of the ``n_servos`` goals (sent without waiting; the thesis's
    robot has 24), one READ of joint 1's position, speed and load for each leg whose touch is
    read (``touch``: every leg, the legs in swing, or none), and ``positions`` READs of present
    positions, round-robin over the rest. ``str(plan)`` prints the table.
    """

    model: BusModel
    touch: str = "all"
    positions: int = 1
    n_servos: int = N_SERVOS
    fits_to_bus: ClassVar[bool] = True  # fitted to the bus time measured (BusPlan.fits_to_bus)

    def __post_init__(self) -> None:
        check_tick_reads(self.touch, self.positions)
        if not (isinstance(self.n_servos, int) and N_LEGS <= self.n_servos <= N_SERVOS and self.n_servos % N_LEGS == 0):
            raise ParameterError(
                "n_servos", self.n_servos, f"a whole number of servos a leg for {N_LEGS} legs, at most {N_SERVOS}"
            )
        if self.positions > self.n_servos:
            raise ParameterError("positions", self.positions, f"an integer in 0..{self.n_servos} (the robot's servos)")

    @property
    def touch_reads(self) -> int:
        """Touch reads a tick (the most at once, for "swing")."""
        return TOUCH_LEGS[self.touch]

    def items(self) -> list[tuple[str, int, int, float]]:
        """(what, count, bytes each, s each) of a tick's packets."""
        m = self.model
        write = sync_write_bytes(self.n_servos)
        rows = [(f"SYNC_WRITE {self.n_servos} goals", 1, write, m.write_s(write))]
        touch_bytes = READ_REQUEST_BYTES + PACKET_OVERHEAD_BYTES + TOUCH_READ_BYTES
        pos_bytes = READ_REQUEST_BYTES + PACKET_OVERHEAD_BYTES + POSITION_READ_BYTES
        if self.touch_reads:
            rows.append(
                (
                    f"READ joint-1 position+load ({self.touch})",
                    self.touch_reads,
                    touch_bytes,
                    m.read_s(TOUCH_READ_BYTES),
                )
            )
        if self.positions:
            rows.append(("READ position (round-robin)", self.positions, pos_bytes, m.read_s(POSITION_READ_BYTES)))
        return rows

    @property
    def bytes_per_tick(self) -> int:
        return sum(n * b for _, n, b, _ in self.items())

    @property
    def tick_s(self) -> float:
        """s, the tick's bus time: wire, return delays and the adapter's latency per READ."""
        return sum(n * t for _, n, _, t in self.items())

    @property
    def wire_s(self) -> float:
        """s, the tick's bytes alone on the wire."""
        return packet_time_s(self.bytes_per_tick, self.model.baud)

    @property
    def max_rate_hz(self) -> float:
        """The highest loop rate this traffic allows, Hz (the bus busy all the time)."""
        return 1.0 / self.tick_s

    @property
    def rest_servos(self) -> int:
        """Servos read by the round-robin position reads: every servo, but joint 1's where every
        leg's touch READ reads it (with its load) every tick."""
        return self.n_servos - (self.touch_reads if self.touch == "all" else 0)

    @property
    def refresh_ticks(self) -> float:
        """Ticks to read every servo's position once (joint 1's come with the touch reads)."""
        return math.inf if not self.positions else math.ceil(self.rest_servos / self.positions)

    def period_s(self, period_s: float) -> float:
        """s, the tick this plan runs at when asked for ``period_s``: the period, or the plan's
        own bus time over the margin where that is longer (the ticks overrun)."""
        return max(period_s, self.tick_s / RATE_MARGIN)

    def read_interval_s(self, period_s: float) -> float:
        """s, the longest time from the start of one read of a servo to the start of its next,
        ticks at ``period_s`` (:meth:`period_s`): ``refresh_ticks`` ticks, and one tick's bus
        time more where the round-robin does not divide the servos evenly (a servo's read then
        moves within the tick). Joint 1 with touch on every leg: one tick."""
        tick = self.period_s(period_s)
        if not self.positions:
            return math.inf
        uneven = self.rest_servos % self.positions != 0
        return self.refresh_ticks * tick + (self.tick_s if uneven else 0.0)

    def calibrated(self, tick_s: float) -> TrafficPlan:
        """This plan on a bus whose tick of this traffic measured ``tick_s`` (wall clock): what
        it took beyond the plan shared among the READs as adapter latency (the host's own delay
        per READ, and its SYNC_WRITE's, which packet sizes cannot know)."""
        reads = self.touch_reads + self.positions
        if not (math.isfinite(tick_s) and reads):
            return self
        latency = self.model.latency_s + max(tick_s - self.tick_s, 0.0) / reads
        return replace(self, model=replace(self.model, latency_s=min(latency, MAX_LATENCY_S)))

    def fit(self, period_s: float, max_positions: int = N_SERVOS, max_interval_s: float = math.inf) -> TrafficPlan:
        """This plan's touch reads and at least one position read a tick (never none: a servo
        not read is a servo not watched).

        At ``period_s``: the most position reads, up to ``max_positions``, whose tick fits the
        period (with the margin), and more where fewer would leave a servo unread for longer
        than ``max_interval_s`` (:meth:`read_interval_s`). Where no plan fits the period so, the
        plan that reads every servo within ``max_interval_s`` at the highest rate (its tick is
        longer than the period: the loop runs at its ``max_rate_hz`` or less). Raises
        :class:`UnwatchedError` when no rate reads every servo within ``max_interval_s``.
        """
        budget = RATE_MARGIN * period_s
        trials = [replace(self, positions=k) for k in range(1, self.rest_servos + 1)]
        fitting = [t for t in trials if t.tick_s <= budget]
        watched = [t for t in fitting if t.read_interval_s(period_s) <= max_interval_s]
        if watched:
            most = min(max(max_positions, 1), fitting[-1].positions)
            return max(watched[0], replace(self, positions=most), key=lambda t: t.positions)
        slower = [t for t in trials if t.read_interval_s(period_s) <= max_interval_s]
        if not slower:
            best = min(trials, key=lambda t: t.read_interval_s(period_s))
            raise UnwatchedError(best, period_s, max_interval_s)
        return min(slower, key=lambda t: t.period_s(period_s))

    def for_period(
        self,
        period_s: float,
        max_interval_s: float = math.inf,
        say: Callable[[str], None] = lambda line: None,
        *,
        max_positions: int = N_SERVOS,
        hold_budget_s: float | None = None,
        when: str = "",
    ) -> TrafficPlan:
        """This plan's touch reads on its bus at ``period_s``, as :func:`plan_for_period` fits them."""
        return plan_for_period(
            replace(self, positions=0), period_s, max_positions, max_interval_s, hold_budget_s, say, when
        )

    def batches(self, legs: list[int], pairs: list[tuple[int, int]]) -> list[tuple[list[int], list[tuple[int, int]]]]:
        """One READ at a time: a lost servo holds at once, not after the tick's other reads."""
        return [([i], []) for i in legs] + [([], [p]) for p in pairs]

    def as_dict(self) -> dict:
        return {
            "baud": self.model.baud,
            "latency_ms": self.model.latency_s * 1e3,
            "touch": self.touch,
            "touch_reads_per_tick": self.touch_reads,
            "positions_per_tick": self.positions,
            "bytes_per_tick": self.bytes_per_tick,
            "wire_ms_per_tick": self.wire_s * 1e3,
            "bus_ms_per_tick": self.tick_s * 1e3,
            "max_rate_hz": self.max_rate_hz,
            "ticks_to_refresh_all_positions": self.refresh_ticks,
        }

    def __str__(self) -> str:
        return traffic_table(self, "traffic")

    def check_robot(self, robot: Any) -> None:
        """Refuse a robot of another number of servos than the plan's SYNC_WRITE and reads count."""
        if robot.servo_id.size != self.n_servos:
            raise ParameterError("--robot", robot.servo_id.size, f"a robot of {self.n_servos} servos (this plan's)")

    def bring_up_plan(
        self,
        period_s: float,
        positions: int | None,
        max_interval_s: float,
        hold_budget_s: float,
        say: Callable[[str], None],
    ) -> TrafficPlan:
        """:func:`plan_for_period` with this plan's touch reads and at most ``positions`` position
        reads (:func:`max_positions`: at least one, every servo is watched)."""
        most = max_positions(positions)
        return self.for_period(period_s, max_interval_s, say, max_positions=most, hold_budget_s=hold_budget_s)

    def report_fields(self) -> tuple[dict[str, Any], list[str]]:
        """``max_rate_hz_by_touch``: the highest rate of each touch mode with this plan's position reads."""
        modes = {m: replace(self, touch=m).max_rate_hz for m in TOUCH_MODES}
        line = "highest rate by touch reads: " + ", ".join(f"{m} {hz:.1f} Hz" for m, hz in modes.items())
        return {"max_rate_hz_by_touch": modes}, [line]

    def emulator_check(self, robot: Any, robot_spec: str | None, checks: EmulatorChecks) -> tuple[dict[str, Any], str]:
        """:func:`~.plan_check.measure_rate`, beside the rate predicted with the READ time measured at bring-up."""
        c = checks.measure_rate(self, robot, robot_path=robot_spec)
        line = (
            f"measured on the emulator (wall clock): {c['measured_hz']:.1f} Hz, "
            f"{c['measured_over_predicted']:.3f} x the prediction from packet sizes; "
            f"{c['measured_over_predicted_at_bring_up']:.3f} x the {c['predicted_at_bring_up_hz']:.1f} Hz "
            f"predicted with the READ time measured at bring-up ({c['bring_up_read_ms']:.3f} ms)"
        )
        return c, line


def traffic_table(plan: Any, title: str) -> str:
    """A plan's packets a tick as a table (``plan``: a :class:`TrafficPlan` or a
    :class:`~hexcpg.hardware.plan2.SyncReadPlan`), headed "``title`` per tick at ..."."""
    m = plan.model
    lines = [
        f"{title} per tick at {m.baud:g} bps, adapter latency {m.latency_s * 1e3:g} ms"
        f", return delay {m.return_delay_s * 1e6:g} us:",
        f"  {'packet':42s} {'n':>3s} {'bytes':>6s} {'ms each':>8s} {'ms':>7s}",
    ]
    for what, n, b, t in plan.items():
        lines.append(f"  {what:42s} {n:3d} {b:6d} {t * 1e3:8.3f} {n * t * 1e3:7.3f}")
    lines.append(
        f"  {'total':42s} {'':3s} {plan.bytes_per_tick:6d} {'':8s} {plan.tick_s * 1e3:7.3f}"
        f"  (wire alone {plan.wire_s * 1e3:.3f} ms) -> at most {plan.max_rate_hz:.1f} Hz"
    )
    return "\n".join(lines)


def best_plan(model: BusModel, touch: str = "all", positions: int = 1) -> TrafficPlan:
    """The traffic of ``hexcpg bus-plan``: ``touch`` reads and ``positions`` reads a tick."""
    return TrafficPlan(model, touch, positions)


def plan_for_period(
    asked: TrafficPlan,
    period_s: float,
    max_positions: int,
    max_interval_s: float = math.inf,
    hold_budget_s: float | None = None,
    say: Callable[[str], None] = lambda line: None,
    when: str = "",
) -> TrafficPlan:
    """The tick's traffic that bring-up (:class:`~.backend.DynamixelBackend`) plans, and
    ``hexcpg bus-plan --rate`` reports, on ``asked.model`` at ``period_s``: the touch reads asked
    for (the legs in swing where all six alone do not fit the period) and the position reads
    :meth:`TrafficPlan.fit` gives, at most ``max_positions`` unless more are needed to read every
    servo within ``max_interval_s`` (the hold budget ``hold_budget_s`` less the watchdog's time
    to tell a silent servo). Each change from what was asked is said as one line to ``say``
    (``when``: " from now on" after bring-up). Raises :class:`UnwatchedError` where no rate
    reads every servo in time (bring-up then refuses, :meth:`UnwatchedError.refusal`)."""
    model = asked.model
    alone = replace(asked, positions=0)
    if alone.touch == "all" and alone.tick_s > RATE_MARGIN * period_s:
        swing = replace(alone, touch="swing")
        # the legs in swing only where that runs faster: under the hold budget it reads all 24
        # positions by round-robin, which can cost more than the six touch reads it saves
        if _faster(swing, alone, period_s, max_positions, max_interval_s):
            say(
                f"the bus needs {alone.tick_s * 1e3:.1f} ms a tick to read all six legs' loads "
                f"({alone.max_rate_hz:.0f} Hz at most, {model.latency_s * 1e3:.2f} ms a READ beyond the wire); "
                f"reading the legs in swing only{when} ({swing.max_rate_hz:.0f} Hz at most)"
            )
            alone = swing
    plan = alone.fit(period_s, max_positions, max_interval_s)
    if plan.tick_s > period_s:
        fewest = alone.fit(period_s, max_positions)  # without the hold budget
        why = (
            f" to read every servo within {max_interval_s * 1e3:.0f} ms (a silent one holds the robot within the "
            f"{hold_budget_s * 1e3:.0f} ms hold budget)"
            if hold_budget_s is not None and plan.positions > fewest.positions
            else ""
        )
        more = " or more (fewer legs in swing at once)" if plan.touch == "swing" else ""
        say(
            f"the bus needs {plan.tick_s * 1e3:.1f} ms a tick{why}, with {plan.positions} position "
            f"read(s): the loop will run at {plan.max_rate_hz:.0f} Hz{more}, not {1 / period_s:.0f} Hz "
            "(ticks overrun)"
        )
    return plan


def _faster(a: TrafficPlan, b: TrafficPlan, period_s: float, max_positions: int, max_interval_s: float) -> bool:
    """Whether touch plan ``a`` fitted at ``period_s`` runs strictly faster than ``b`` (one that
    reads no servo in time never does; either is faster than one that cannot)."""

    def tick(t: TrafficPlan) -> float:
        try:
            return t.fit(period_s, max_positions, max_interval_s).period_s(period_s)
        except UnwatchedError:
            return math.inf

    return tick(a) < tick(b) or (tick(b) == math.inf and tick(a) < math.inf)


def rate_plans(model: BusModel, rate_hz: float) -> dict[str, TrafficPlan]:
    """For each touch mode, the plan with the most position reads that fits ``rate_hz``."""
    return {mode: TrafficPlan(model, mode, 0).fit(1.0 / rate_hz) for mode in TOUCH_MODES}


def legs_for(plan: TrafficPlan) -> list[int]:
    """The legs whose touch a timed tick reads: every leg, three (a tripod's swing), none."""
    return list(range(plan.touch_reads))


__all__ = [
    "POSITIONS_PER_TICK",
    "BusModel",
    "EmulatorChecks",
    "ReportedPlan",
    "TrafficPlan",
    "UnwatchedError",
    "adapter_latency_s",
    "best_plan",
    "check_tick_reads",
    "legs_for",
    "max_positions",
    "packet_time_s",
    "plan_for_period",
    "rate_plans",
]
