"""A traffic plan timed on the emulator (``hexcpg bus-plan --check``): the plan's ticks run back to
back through the real driver against the emulator in its own process, paced to the wall clock,
beside what the plan predicts from packet sizes (:mod:`.plan`, :mod:`.plan2`)."""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any

from ..legs import N_LEGS
from .emulator import DEFAULT_BAUD_BPS
from .plan import TrafficPlan, legs_for
from .plan2 import SyncReadPlan

CHECK_DURATION_S = 2.0  # s of planned traffic timed on the emulator by `bus-plan --check`


def measure_rate(
    plan: TrafficPlan, robot: Any, duration_s: float = CHECK_DURATION_S, robot_path: str | None = None
) -> dict[str, Any]:
    """Run ``plan``'s traffic back to back on the emulator (its own process,
    :class:`~.emulate_process.EmulatorProcess`, paced to the wall clock, with the plan's baud and
    adapter latency) for ``duration_s``; the loop rate
    the client reaches on the wall clock, beside the predicted one: ``measured_hz`` from
    the median tick (robust to the stalls of a shared machine), ``mean_hz`` from the total.

    The emulator stands for the servos and the adapter; the client is the real driver
    (:class:`~.driver.DynamixelBus`) with nothing else to do, so this is the bus's limit.
    """
    import numpy as np

    from .driver import DynamixelBus
    from .emulate_process import EmulatorProcess, last_json

    model = plan.model
    options: dict[str, Any] = {"baud": int(model.baud), "latency_s": model.latency_s, "duration_s": duration_s + 30}
    # off 1 Mbps the servos stay at theirs; the link runs at the plan's baud
    options.update(relayed=model.baud != DEFAULT_BAUD_BPS, robot=robot_path)
    with EmulatorProcess(options) as emu:
        bus = DynamixelBus(emu.device, robot, baud=int(model.baud), latency_ms=60.0)
        try:
            bus.ping_all()
            bus.configure()
            bus.read_positions()  # as DynamixelBackend fits its plan at bring-up: the 24 READs after configure
            bring_up_read_s = bus.timing(reads=plan.n_servos).read_median_s
            q = np.asarray(robot.standing_q, dtype=float)
            q = np.tile(q, (6, 1)) if q.ndim == 1 else q
            legs = legs_for(plan)
            rest = [(i, j) for i in range(N_LEGS) for j in range(4) if not (j == 0 and plan.touch == "all")]
            starts, k = [], 0
            t0 = time.perf_counter()
            while time.perf_counter() - t0 < duration_s:
                starts.append(time.perf_counter())
                bus.write_goals(q)
                bus.read_state(legs, [rest[(k + m) % len(rest)] for m in range(plan.positions)])
                k += plan.positions
            starts.append(time.perf_counter())
            bus.write_goals(q)  # closes the last tick's timing
            timing = bus.timing()
        finally:
            bus.close()
        _, tail = emu.stop()  # SIGTERM ends the emulation as Ctrl-C does: it prints its statistics
    emu_timing = last_json(tail).get("timing") or {}
    periods = np.diff(starts)
    measured = 1.0 / float(np.median(periods))
    calibrated = replace(plan, model=model.calibrated(bring_up_read_s))
    return {
        "measured_hz": measured,
        "mean_hz": len(periods) / float(np.sum(periods)),
        "predicted_hz": plan.max_rate_hz,
        "measured_over_predicted": measured / plan.max_rate_hz,
        "bring_up_read_ms": bring_up_read_s * 1e3,
        "predicted_at_bring_up_hz": calibrated.max_rate_hz,
        "measured_over_predicted_at_bring_up": measured / calibrated.max_rate_hz,
        "ticks": len(periods),
        "bus_tick_median_ms": timing.tick_median_s * 1e3,
        "read_median_ms": timing.read_median_s * 1e3,
        "bytes_per_tick_counted": timing.bytes_per_tick,
        "errors": timing.errors,
        "emulator_processing_median_ms": (emu_timing.get("processing_median_s") or math.nan) * 1e3,
        "emulator_lateness_median_ms": (emu_timing.get("lateness_median_s") or math.nan) * 1e3,
    }


def measure_sync_read_rate(
    plan: SyncReadPlan, robot: Any, robot_spec: str | None, duration_s: float = CHECK_DURATION_S
) -> dict[str, Any]:
    """Run ``plan``'s traffic back to back (the goals, then the feedback of every servo by one
    SYNC_READ) on the emulator of ``robot_spec`` (its own process,
    :class:`~.emulate_process.EmulatorProcess`, paced to the wall clock, the plan's baud and adapter
    latency) for ``duration_s``, through :class:`~.driver.DynamixelBus` (Protocol 2.0):
    the loop rate the client reaches on the wall clock (median tick), beside the predicted one."""
    import numpy as np

    from .driver import DynamixelBus
    from .emulate_process import EmulatorProcess

    model = plan.model
    options = {"robot": robot_spec, "baud": int(model.baud), "latency_s": model.latency_s}
    with EmulatorProcess({**options, "duration_s": duration_s + 30}) as emu:
        bus = DynamixelBus(emu.device, robot, baud=int(model.baud), latency_ms=60.0)
        try:
            bus.ping_all()
            bus.configure()
            q = np.tile(np.asarray(robot.standing_q, dtype=float), (robot.servo_id.shape[0], 1))
            legs = list(range(robot.servo_id.shape[0]))
            rest = [(i, j) for i in legs for j in range(1, robot.n_joints)]
            starts = []
            t0 = time.perf_counter()
            while time.perf_counter() - t0 < duration_s:
                starts.append(time.perf_counter())
                bus.write_goals(q)
                bus.read_state(legs, rest)
            starts.append(time.perf_counter())
            bus.write_goals(q)  # closes the last tick's timing
            timing = bus.timing()
        finally:
            bus.close()
    measured = 1.0 / float(np.median(np.diff(starts)))
    return {
        "measured_hz": measured,
        "predicted_hz": plan.max_rate_hz,
        "measured_over_predicted": measured / plan.max_rate_hz,
        "ticks": len(starts) - 1,
        "bytes_per_tick_counted": timing.bytes_per_tick,
        "bus_tick_median_ms": timing.tick_median_s * 1e3,
        "errors": timing.errors,
    }


__all__ = ["CHECK_DURATION_S", "measure_rate", "measure_sync_read_rate"]
