"""What ``hexcpg robot`` reports of a run on a bus (or the dry run): the loop's timing beside
the backend's own counts (communication errors, tolerated reads, bad IMU frames, what bring-up
changed), read from whatever of them the backend has."""

from __future__ import annotations

from typing import Any

from ..errors import ParameterError
from .loop import RunResult


def check_imu_request(dry_run: bool, imu_port: str | None, attitude_control: bool) -> None:
    """Refused, not ignored: a walk that seems to read an IMU must read one (the dry run reads none)."""
    if dry_run and imu_port:
        raise ParameterError(
            "--imu-port", imu_port, "left out with --dry-run: the dry run reads no IMU (a --port walk reads it)"
        )
    if attitude_control and (dry_run or not imu_port):
        raise ParameterError(
            "--attitude-control",
            True,
            "an IMU to level the body with: the dry run reads none (hexcpg sim, or --port DEV --imu-port DEV)"
            if dry_run
            else "an IMU to level the body with: add --imu-port DEV",
        )


def robot_run_report(rep: RunResult, backend: Any, duration_s: float, with_imu: bool) -> tuple[dict[str, Any], str]:
    """The run's JSON and its first line of summary (``with_imu``: the IMU's bad frames too)."""
    d = rep.to_dict()
    d["comm_errors"] = getattr(backend, "comm_errors", 0)
    d["tolerated_reads"] = getattr(backend, "tolerated_reads", 0)
    d["imu_bad_frames"] = getattr(backend, "imu_bad_frames", 0)
    d["hold_latency_s"] = getattr(backend, "hold_latency_s", None)
    changed = getattr(backend, "changed", {})
    d["bringup_changed"] = {reg: {str(k): v for k, v in c.items()} for reg, c in changed.items()}
    line = (
        f"{rep.ticks} ticks at {rep.achieved_hz:.1f} Hz (target {rep.rate_hz:g}), jitter "
        f"{rep.jitter_ms:.2f} ms, {rep.overruns} overruns ({rep.lost_ticks} ticks lost to them in the "
        f"{duration_s:g} s; longest tick {d['tick_ms_max'] or 0:.1f} ms, longest gap between ticks "
        f"{rep.interval_ms_max:.1f} ms), {d['comm_errors']} communication errors "
        f"({d['tolerated_reads']} failed reads tolerated)"
        + (f", {d['imu_bad_frames']} bad IMU frames" if with_imu else "")
    )
    return d, line


def bring_up_lines(backend: Any) -> str:
    """One line for each register bring-up set (and left set: the next run finds them ready)."""
    return "".join(
        f"\n  bring-up set {reg.replace('_', ' ')} on servos {', '.join(map(str, c))} (they had "
        f"{', '.join(sorted(set(map(str, c.values()))))}; left so: the next run finds them ready)"
        for reg, c in getattr(backend, "changed", {}).items()
        if c
    )
