"""The Protocol 2.0 tick's traffic and its timing model, from packet sizes (Sync Read).

A Protocol 2.0 tick (:class:`~.driver.DynamixelBus`, :class:`~.tick_reads.SyncReadAll`) is one
SYNC_WRITE of the N goals (no reply) and one SYNC_READ of the feedback block (present load, velocity, position) of all N
servos, whose statuses follow each other with no request in between::

    SYNC_WRITE  = 14 + N x (1 + 4)          bytes  (header 4, ID, LEN 2, INST, address 2, length 2, CRC 2)
    SYNC_READ   = 14 + N                    bytes  (the same, then the N IDs)
    statuses    = N x (11 + block)          bytes  (header 4, ID, LEN 2, 0x55, ERR, data, CRC 2)
    tick        = all bytes x 10 / baud  +  N x return delay  +  one adapter latency (the read's)

(e-manual, Protocol 2.0, "Sync Read" and "Sync Write"; byte stuffing is left out: the goal
and feedback values of a walking robot hold no FF FF FD.) Every position and every load is
read every tick, so there is nothing to choose: the plan is the same at every rate, and the
rate the wire allows is ``1 / tick``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, ClassVar

from . import protocol2 as p2
from .plan import BusModel, EmulatorChecks, UnwatchedError, traffic_table
from .wire_time import MAX_LATENCY_S, packet_time_s

GOAL_BYTES = 4  # X-series goal_position, 4 bytes (hexcpg/data/servos.toml)
FEEDBACK_BLOCK_BYTES = 10  # X-series present_load .. present_position, 126..135 (tick_reads.FEEDBACK_REGISTERS)
SYNC_OVERHEAD_BYTES = p2.HEADER_ID_LENGTH + 1 + 4 + p2.CRC_BYTES  # + instruction, address 2, length 2


@dataclass(frozen=True)
class SyncReadPlan:
    """One Protocol 2.0 control tick's traffic for ``n_servos`` servos, and what it costs.

    Attributes as :class:`~.plan.TrafficPlan`'s where they apply: ``touch`` is always
    "all" and ``positions`` every servo but the joint-1 ones (read with their loads).
    """

    model: BusModel
    n_servos: int = 18
    n_legs: int = 6
    block_bytes: int = FEEDBACK_BLOCK_BYTES
    goal_bytes: int = GOAL_BYTES
    touch: str = "all"
    fits_to_bus: ClassVar[bool] = False  # the same traffic at every rate (BusPlan.fits_to_bus)

    @property
    def positions(self) -> int:
        return self.n_servos - self.n_legs

    @property
    def touch_reads(self) -> int:
        return self.n_legs

    @property
    def refresh_ticks(self) -> float:
        return 1.0

    def items(self) -> list[tuple[str, int, int, float]]:
        """(what, count, bytes each, s each) of a tick's packets."""
        m, n = self.model, self.n_servos
        write = SYNC_OVERHEAD_BYTES + n * (1 + self.goal_bytes)
        request = SYNC_OVERHEAD_BYTES + n
        status = p2.status_length(self.block_bytes)
        return [
            (f"SYNC_WRITE {n} goals", 1, write, m.write_s(write)),
            (f"SYNC_READ {self.block_bytes} bytes x {n}", 1, request, packet_time_s(request, m.baud) + m.latency_s),
            ("  status (load, velocity, position)", n, status, packet_time_s(status, m.baud) + m.return_delay_s),
        ]

    @property
    def bytes_per_tick(self) -> int:
        return sum(n * b for _, n, b, _ in self.items())

    @property
    def tick_s(self) -> float:
        return sum(n * t for _, n, _, t in self.items())

    @property
    def wire_s(self) -> float:
        return packet_time_s(self.bytes_per_tick, self.model.baud)

    @property
    def max_rate_hz(self) -> float:
        return 1.0 / self.tick_s

    def read_interval_s(self, period_s: float) -> float:
        """s, from the start of one read of a servo to its next: every tick's SYNC_READ reads them
        all, ticks at ``period_s`` or at the plan's own bus time where that is longer (they overrun)."""
        return max(period_s, self.tick_s)

    def fit(self, period_s: float, max_positions: int = 0, max_interval_s: float = math.inf) -> SyncReadPlan:
        """The same plan: a SYNC_READ reads every servo, whatever the period. Raises
        :class:`~.plan.UnwatchedError` where its ticks leave a servo unread longer than
        ``max_interval_s``."""
        if self.read_interval_s(period_s) > max_interval_s:
            raise UnwatchedError(self, period_s, max_interval_s)
        return self

    def for_period(
        self,
        period_s: float,
        max_interval_s: float = math.inf,
        say: Callable[[str], None] = lambda line: None,
        *,
        max_positions: int = 0,
        hold_budget_s: float | None = None,
        when: str = "",
    ) -> SyncReadPlan:
        """The plan bring-up uses at ``period_s``, and ``hexcpg bus-plan --rate`` reports: this one
        (:meth:`fit`), the loop's lower rate said as one line to ``say`` where a tick outlasts the period
        (``max_positions``, ``hold_budget_s`` and ``when`` change nothing: every servo is read a tick)."""
        plan = self.fit(period_s, 0, max_interval_s)
        if plan.tick_s > period_s:
            say(
                f"the bus needs {plan.tick_s * 1e3:.1f} ms a tick: the loop will run at "
                f"{plan.max_rate_hz:.0f} Hz, not {1 / period_s:.0f} Hz (ticks overrun)"
            )
        return plan

    def calibrated(self, tick_s: float) -> SyncReadPlan:
        """This plan on a bus whose tick measured ``tick_s`` (wall clock): what it took beyond the
        plan counted as the SYNC_READ's adapter latency, so that :attr:`tick_s` is the tick measured
        where that is longer (a NaN ``tick_s``: this plan). :class:`~.plan.BusPlan`'s, as
        :meth:`~.plan.TrafficPlan.calibrated`; the backend never calls it (``fits_to_bus`` False:
        the same traffic at every rate)."""
        if not math.isfinite(tick_s):
            return self
        latency = self.model.latency_s + max(tick_s - self.tick_s, 0.0)
        return replace(self, model=replace(self.model, latency_s=min(latency, MAX_LATENCY_S)))

    def batches(self, legs: list[int], pairs: list[tuple[int, int]]) -> list[tuple[list[int], list[tuple[int, int]]]]:
        """One SYNC_READ reads them all."""
        return [(legs, pairs)]

    def as_dict(self) -> dict:
        return {
            "protocol": 2.0,
            "baud": self.model.baud,
            "latency_ms": self.model.latency_s * 1e3,
            "servos": self.n_servos,
            "touch": self.touch,
            "touch_reads_per_tick": self.touch_reads,
            "positions_per_tick": self.n_servos,
            "bytes_per_tick": self.bytes_per_tick,
            "wire_ms_per_tick": self.wire_s * 1e3,
            "bus_ms_per_tick": self.tick_s * 1e3,
            "max_rate_hz": self.max_rate_hz,
            "ticks_to_refresh_all_positions": self.refresh_ticks,
        }

    def __str__(self) -> str:
        return traffic_table(self, "Protocol 2.0 traffic")

    def check_robot(self, robot: Any) -> None:
        """Any number of servos: the plan counts the robot's own (``n_servos``)."""

    def bring_up_plan(
        self,
        period_s: float,
        positions: int | None,
        max_interval_s: float,
        hold_budget_s: float,
        say: Callable[[str], None],
    ) -> SyncReadPlan:
        """:meth:`for_period` (``positions`` changes nothing: one SYNC_READ reads every servo)."""
        return self.for_period(period_s, max_interval_s, say, hold_budget_s=hold_budget_s)

    def report_fields(self) -> tuple[dict[str, Any], list[str]]:
        """None: the touch reads asked for change nothing."""
        return {}, []

    def emulator_check(self, robot: Any, robot_spec: str | None, checks: EmulatorChecks) -> tuple[dict[str, Any], str]:
        """:func:`~.plan_check.measure_sync_read_rate`."""
        c = checks.measure_sync_read_rate(self, robot, robot_spec)
        line = (
            f"measured on the emulator (wall clock): {c['measured_hz']:.1f} Hz, "
            f"{c['measured_over_predicted']:.3f} x the prediction"
        )
        return c, line


def plan_for(robot: Any, model: BusModel) -> SyncReadPlan:
    """The Protocol 2.0 plan of ``robot``'s servos on the bus ``model``."""
    return SyncReadPlan(model, n_servos=int(robot.servo_id.size), n_legs=int(robot.servo_id.shape[0]))


__all__ = ["SyncReadPlan", "plan_for"]
