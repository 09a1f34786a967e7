"""``hexcpg bus-plan`` as library code: the highest loop rate of a robot's bus and its traffic,
from packet sizes (:mod:`.plan`, Protocol 1.0; :mod:`.plan2`, Protocol 2.0), what bring-up plans
at a rate (the hold budget, :mod:`.backend`), and optionally the plan timed on the emulator."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from ..errors import HexcpgError, ParameterError
from .plan import (
    N_SERVOS,
    RATE_MARGIN,
    TOUCH_MODES,
    BusModel,
    TrafficPlan,
    UnwatchedError,
    plan_for_period,
)
from .plan_check import measure_rate, measure_sync_read_rate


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
    if positions is not None and not (0 <= positions <= N_SERVOS):
        raise ParameterError("--positions", positions, f"an integer in 0..{N_SERVOS}")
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
    from ..servos import robot_protocol

    if robot_protocol(robot) == 2.0:  # one SYNC_READ a tick: hexcpg.hardware.plan2
        return _bus_plan2(robot, model, rate_hz, check, robot_spec)
    if robot.servo_id.size != N_SERVOS:
        raise ParameterError("--robot", robot.servo_id.size, f"a robot of {N_SERVOS} servos")
    notes: list[str] = []
    hold: dict[str, float] = {}
    if rate_hz is not None:
        hold = robot_hold(1.0 / rate_hz)
        asked = TrafficPlan(model, touch, 0)
        try:
            most, budget_s = max_positions(positions), hold["hold_budget_s"]
            plan = plan_for_period(asked, 1.0 / rate_hz, most, hold["max_interval_s"], budget_s, notes.append)
        except UnwatchedError as exc:
            raise HexcpgError(f"at {rate_hz:g} Hz bring-up refuses: {exc.refusal(hold['hold_budget_s'])}") from None
    else:
        plan = TrafficPlan(model, touch, 1 if positions is None else positions)
    modes = {m: TrafficPlan(model, m, plan.positions).max_rate_hz for m in TOUCH_MODES}
    rep = BusPlanReport({"plan": plan.as_dict(), "max_rate_hz_by_touch": modes}, [str(plan)])
    if rate_hz is not None:
        rate_report(rate_hz, plan, hold, notes, rep)
    rep.lines.append("highest rate by touch reads: " + ", ".join(f"{m} {hz:.1f} Hz" for m, hz in modes.items()))
    if check:
        c = measure_rate(plan, robot, robot_path=robot_spec)
        rep.data["check"] = c
        rep.lines.append(
            f"measured on the emulator (wall clock): {c['measured_hz']:.1f} Hz, "
            f"{c['measured_over_predicted']:.3f} x the prediction from packet sizes; "
            f"{c['measured_over_predicted_at_bring_up']:.3f} x the {c['predicted_at_bring_up_hz']:.1f} Hz "
            f"predicted with the READ time measured at bring-up ({c['bring_up_read_ms']:.3f} ms)"
        )
    return rep


def _bus_plan2(
    robot: Any, model: BusModel, rate_hz: float | None, check: bool, robot_spec: str | None
) -> BusPlanReport:
    """``bus-plan`` for a Protocol 2.0 robot (``touch``/``positions`` change nothing: one SYNC_READ
    reads every servo); with ``rate_hz``, the rate bring-up runs the loop at, or its refusal."""
    from .plan2 import plan_for

    plan = plan_for(robot, model)
    rep = BusPlanReport({"plan": plan.as_dict()}, [str(plan)])
    if rate_hz is not None:  # what bring-up plans at this rate: the same traffic, or its refusal
        hold = robot_hold(1.0 / rate_hz)
        notes: list[str] = []
        try:
            plan.for_period(1.0 / rate_hz, hold["max_interval_s"], notes.append)
        except UnwatchedError as exc:
            raise HexcpgError(f"at {rate_hz:g} Hz bring-up refuses: {exc.refusal(hold['hold_budget_s'])}") from None
        rate_report(rate_hz, plan, hold, notes, rep)
    if check:
        c = measure_sync_read_rate(plan, robot, robot_spec)  # type: ignore[arg-type]
        rep.data["check"] = c
        rep.lines.append(
            f"measured on the emulator (wall clock): {c['measured_hz']:.1f} Hz, "
            f"{c['measured_over_predicted']:.3f} x the prediction"
        )
    return rep


def max_positions(positions: int | None) -> int:
    """``--positions`` with ``--rate``: the most position reads a tick, as the backend's
    ``positions_per_tick`` (default its :data:`~.backend.POSITIONS_PER_TICK`, as ``hexcpg robot``)."""
    from .backend import POSITIONS_PER_TICK

    if positions is None:
        return POSITIONS_PER_TICK
    if positions < 1:
        allowed = f"an integer in 1..{N_SERVOS} with --rate (every servo is watched)"
        raise ParameterError("--positions", positions, allowed)
    return int(positions)


def rate_report(rate_hz: float, plan: Any, hold: dict[str, float], notes: list[str], rep: BusPlanReport) -> None:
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


__all__ = ["BusPlanReport", "bus_plan", "check_request", "max_positions", "rate_report", "robot_hold"]
