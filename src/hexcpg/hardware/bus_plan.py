"""``hexcpg bus-plan`` as library code: the highest loop rate of a robot's bus and its traffic,
from packet sizes (the robot's plan, :func:`~.tick_reads.robot_traffic_plan`: :mod:`.plan` on
Protocol 1.0, :mod:`.plan2` on Protocol 2.0), what bring-up plans at a rate (the hold budget,
:mod:`.backend`), and optionally the plan timed on the emulator. What the two plans report
differently each says itself (:class:`~.plan.ReportedPlan`): here is one path for both."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from ..errors import HexcpgError, ParameterError
from . import plan_check
from .plan import RATE_MARGIN, BusModel, BusPlan, UnwatchedError
from .tick_reads import robot_traffic_plan


@dataclass
class BusPlanReport:
    """What ``bus-plan`` found: ``data`` (its JSON) and ``lines`` (its text)."""

    data: dict[str, Any] = field(default_factory=dict)
    lines: list[str] = field(default_factory=list)

    def summary(self) -> str:
        return "\n".join(self.lines)


def robot_hold(period_s: float) -> dict[str, float]:
    """The hold budget that ``hexcpg robot``'s bring-up plans with at ``period_s``: ``hold_budget_s``
    (:data:`~.backend.HOLD_BUDGET_S`), ``detect_s`` (the watchdog's time to tell a silent servo
    with the driver's default reply timeout and retries, :func:`~.backend.watchdog_detect_s`) and
    ``max_interval_s``, the longest a servo may go unread (the one less the other)."""
    from types import SimpleNamespace

    from .backend import HOLD_BUDGET_S, watchdog_detect_s
    from .driver import DEFAULT_RETRIES, reply_timeout_ms_for

    bus = SimpleNamespace(reply_timeout_ms=reply_timeout_ms_for(), retries=DEFAULT_RETRIES)
    detect = watchdog_detect_s(bus, period_s)
    return {"hold_budget_s": HOLD_BUDGET_S, "detect_s": detect, "max_interval_s": HOLD_BUDGET_S - detect}


def check_request(robot: Any, baud: int, positions: int | None, rate_hz: float | None) -> None:
    """Refuse a baud the robot's servos do not speak, more position reads than servos, a rate
    off (0, 1000] Hz."""
    from .codec import codec_for

    bauds = codec_for(robot).bauds
    if baud not in bauds:
        raise ParameterError("--baud", baud, f"one of {', '.join(map(str, bauds))} bps")
    servos = int(robot.servo_id.size)
    if positions is not None and not (0 <= positions <= servos):
        raise ParameterError("--positions", positions, f"an integer in 0..{servos} (the robot's servos)")
    if rate_hz is not None and not (math.isfinite(rate_hz) and 0 < rate_hz <= 1000):
        raise ParameterError("--rate", rate_hz, "a loop rate in (0, 1000] Hz")


def bus_plan(
    robot: Any,
    model: BusModel,
    touch: str = "all",
    positions: int | None = None,
    rate_hz: float | None = None,
    check: bool = False,
    robot_spec: str | None = None,
) -> BusPlanReport:
    """The plan of ``robot``'s bus ``model``: the tick's traffic and the rate it allows (``touch``,
    ``positions`` reads a tick; Protocol 2.0 reads every servo in one SYNC_READ); with ``rate_hz``
    the plan bring-up uses at that rate (or its refusal); with ``check`` the plan timed on the
    emulator of ``robot_spec`` (wall clock)."""
    plan = robot_traffic_plan(robot, model, touch, 1 if positions is None else positions)
    plan.check_robot(robot)
    notes: list[str] = []
    hold: dict[str, float] = {}
    if rate_hz is not None:  # what bring-up plans at this rate, or its refusal
        hold = robot_hold(1.0 / rate_hz)
        try:
            plan = plan.bring_up_plan(
                1.0 / rate_hz, positions, hold["max_interval_s"], hold["hold_budget_s"], notes.append
            )
        except UnwatchedError as exc:
            raise HexcpgError(f"at {rate_hz:g} Hz bring-up refuses: {exc.refusal(hold['hold_budget_s'])}") from None
    fields, lines = plan.report_fields()
    rep = BusPlanReport({"plan": plan.as_dict(), **fields}, [str(plan)])
    if rate_hz is not None:
        rate_report(rate_hz, plan, hold, notes, rep)
    rep.lines.extend(lines)
    if check:
        rep.data["check"], line = plan.emulator_check(robot, robot_spec, plan_check)
        rep.lines.append(line)
    return rep


def rate_report(rate_hz: float, plan: BusPlan, hold: dict[str, float], notes: list[str], rep: BusPlanReport) -> None:
    """``bus-plan --rate``'s lines and JSON: what bring-up says, and the rate the loop runs at."""
    period_s = 1.0 / rate_hz
    fits = plan.tick_s <= RATE_MARGIN * period_s
    loop_hz = rate_hz if plan.tick_s <= period_s else plan.max_rate_hz
    interval_s = plan.read_interval_s(period_s)
    rep.lines.extend(f"bring-up says: {note}" for note in notes)
    rep.lines.append(
        f"at {rate_hz:g} Hz: the loop runs at {loop_hz:.0f} Hz with {plan.positions} position read(s) a tick; "
        f"every servo read within {interval_s * 1e3:.0f} ms (at most {hold['max_interval_s'] * 1e3:.0f} ms: the "
        f"{hold['hold_budget_s'] * 1e3:.0f} ms hold budget less {hold['detect_s'] * 1e3:.0f} ms to tell a silent servo)"
    )
    rep.data.update(
        rate_hz=rate_hz,
        fits=fits,
        loop_rate_hz=loop_hz,
        bring_up_says=notes,
        read_interval_ms=interval_s * 1e3,
        max_read_interval_ms=hold["max_interval_s"] * 1e3,
        hold_budget_ms=hold["hold_budget_s"] * 1e3,
        watchdog_detect_ms=hold["detect_s"] * 1e3,
    )


__all__ = ["BusPlanReport", "bus_plan", "check_request", "rate_report", "robot_hold"]
