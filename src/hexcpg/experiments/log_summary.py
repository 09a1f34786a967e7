"""What ``hexcpg log`` says of a telemetry log: its ticks, gaits and duty factors, measured
as a walk's metrics are (whole CPG cycles after the first, :mod:`.kinematic_walk`)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from ..io.telemetry import TelemetryLog
from .kinematic_walk import duty_factors, measurement_window


@dataclass(frozen=True)
class LogSummary:
    """A log's summary: ``period_s`` None where it holds under two CPG cycles (then the duty
    factors count every tick, and ``cycles_measured`` is 0)."""

    ticks: int
    duration_s: float
    gaits: list[str]
    period_s: float | None
    cycles_measured: int
    duty_factor: dict[str, float]
    duty_factor_every_tick: dict[str, float]
    measured_joints: bool
    imu: bool
    margin_min_m: float | None
    note: str | None

    def to_dict(self) -> dict[str, object]:
        return dict(self.__dict__)

    def summary(self) -> str:
        duty = ", ".join(f"{k} {v:.3f}" for k, v in self.duty_factor.items())
        over = (
            f"the {self.cycles_measured} whole cycles of {self.period_s:.4g} s (estimated from the swing onsets) "
            "after the first"
            if self.period_s is not None
            else "every tick (under two CPG cycles)"
        )
        return (
            f"{self.ticks} ticks, {self.duration_s:.2f} s, gaits {' -> '.join(self.gaits)}\n"
            f"  duty factor over {over}: {duty}"
        )


def summarise_log(lg: TelemetryLog) -> LogSummary:
    """The summary of ``lg``: the duty factors as the walk's metrics count them."""
    period, cycles, window = lg.period_s(), 0, slice(0, len(lg.t))
    if period is not None and len(lg.t) >= 2:
        try:
            window, cycles = measurement_window(len(lg.t), float(lg.t[1] - lg.t[0]), period)
        except ParameterError:  # under two cycles: every tick, and said so
            period = None
    return LogSummary(
        ticks=len(lg.t),
        duration_s=float(lg.t[-1] - lg.t[0]) if len(lg.t) else 0.0,
        gaits=list(dict.fromkeys(lg.gait)),
        period_s=period,
        cycles_measured=cycles,
        duty_factor=duty_factors(lg.swing[window]),
        duty_factor_every_tick=lg.duty_factor(),
        measured_joints=bool(np.isfinite(lg.q_meas).any()),
        imu=bool(np.isfinite(lg.rpy).any()),
        margin_min_m=float(np.nanmin(lg.margin_m)) if np.isfinite(lg.margin_m).any() else None,
        note=lg.note or None,
    )


def check_conversion(src: str | Path, dst: str | Path) -> None:
    """A conversion goes to the other format (.csv <-> .mcap)."""
    if Path(dst).suffix == Path(src).suffix:
        raise ParameterError("--to", str(dst), f"the other format than {src}'s (.csv <-> .mcap)")
