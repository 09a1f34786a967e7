"""The sim-to-real gap: two logs of the same commands, side by side (``hexcpg compare A B``).

For each log, from its own columns (any backend's :class:`~hexcpg.io.telemetry.TelemetryLog`):
each joint's tracking RMS (measured - commanded) and lag (the shift of the commanded
trajectory that best matches the measured one), each leg's duty factor from its touch
detector and its touchdown times, the IMU's roll and pitch RMS and its heading drift (yaw
rate), and the walking speed from the legs' odometry (the measured joints of the legs in planned
stance, as late as the joints lag their commands: :mod:`hexcpg.kinematics.odometry`; a log has
no body velocity). Between them:
each joint's RMS gap (A's measured - B's measured), each leg's touchdown offset, the speed's
ratio. The logs must have the same joints and ticks (the same commands).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..io.telemetry import TelemetryLog
from ..kinematics.odometry import leg_odometry, speed_along
from ..legs import LEG_NAMES
from ..robot import Robot, load_robot

MAX_LAG_S = 0.2  # the lag is looked for from 0 to 200 ms
COMMAND_MATCH_RAD = 0.02  # the two logs' commands agree to ~4 AX-12A ticks (a feedback walk's may differ a little)


@dataclass(frozen=True)
class LogSide:
    """One log's figures: (6, n) tracking RMS rad and lag s; per leg duty factor and touchdowns."""

    tracking_rms_rad: np.ndarray
    lag_s: np.ndarray
    duty_factor: np.ndarray
    touchdowns_s: tuple[np.ndarray, ...]
    roll_rms_deg: float
    pitch_rms_deg: float
    heading_drift_deg_per_s: float
    speed_mps: float = math.nan  # along the walk's heading, from the legs' odometry, after the first cycle


@dataclass(frozen=True)
class Comparison:
    """Two logs side by side, and the gap between them."""

    a: LogSide
    b: LogSide
    gap_rms_rad: np.ndarray  # (6, n) A's measured - B's measured
    touchdown_offset_s: np.ndarray  # (6,) median B - A, NaN where a leg never touched down in one
    duration_s: float
    speed_note: str = ""  # why there is no speed (the robot's kinematics are not the logs')

    def summary(self, a: str, b: str, wrote: list[Path]) -> str:
        """One paragraph: the mean gap, each log's tracking and lag."""
        ta, tb = float(np.mean(self.a.tracking_rms_rad)), float(np.mean(self.b.tracking_rms_rad))
        la, lb = float(np.median(self.a.lag_s)), float(np.median(self.b.lag_s))
        speed = f"speed (leg odometry) {1e3 * self.a.speed_mps:.1f} / {1e3 * self.b.speed_mps:.1f} mm/s"
        return (
            f"{a} vs {b} ({self.duration_s:.1f} s): mean joint gap {1e3 * float(np.mean(self.gap_rms_rad)):.1f} mrad; "
            f"tracking RMS {1e3 * ta:.1f} / {1e3 * tb:.1f} mrad, median lag {1e3 * la:.0f} / {1e3 * lb:.0f} ms; "
            + (self.speed_note or speed)
            + "".join(f"\nwrote {w}" for w in wrote)
        )

    @property
    def speed_ratio(self) -> float:
        """B's speed over A's (NaN where A's is not positive)."""
        return self.b.speed_mps / self.a.speed_mps if self.a.speed_mps > 0 else math.nan

    def to_dict(self) -> dict[str, object]:
        def side(s: LogSide) -> dict[str, object]:
            return {
                "tracking_rms_rad": _by_joint(s.tracking_rms_rad),
                "lag_s": _by_joint(s.lag_s),
                "tracking_rms_rad_mean": float(np.mean(s.tracking_rms_rad)),
                "lag_s_median": float(np.median(s.lag_s)),
                "duty_factor": dict(zip(LEG_NAMES, map(float, s.duty_factor), strict=True)),
                "roll_rms_deg": s.roll_rms_deg,
                "pitch_rms_deg": s.pitch_rms_deg,
                "heading_drift_deg_per_s": s.heading_drift_deg_per_s,
                "speed_mps": s.speed_mps,
            }

        return {
            "duration_s": self.duration_s,
            "a": side(self.a),
            "b": side(self.b),
            "gap_rms_rad": _by_joint(self.gap_rms_rad),
            "gap_rms_rad_mean": float(np.mean(self.gap_rms_rad)),
            "touchdown_offset_s": dict(zip(LEG_NAMES, map(float, self.touchdown_offset_s), strict=True)),
            "speed_ratio": self.speed_ratio,
            **({"speed_note": self.speed_note} if self.speed_note else {}),
        }


def _by_joint(a: np.ndarray) -> dict[str, float]:
    return {f"{leg}_j{j + 1}": float(a[i, j]) for i, leg in enumerate(LEG_NAMES) for j in range(a.shape[1])}


def _joints(log: TelemetryLog) -> int:
    return int(np.isfinite(log.q_cmd).all(axis=(0, 1)).sum())


def _lag_s(cmd: np.ndarray, meas: np.ndarray, dt: float) -> float:
    """s, the delay d (whole ticks) minimising RMS(meas[t] - cmd[t - d])."""
    best, lag = math.inf, 0.0
    for d in range(int(MAX_LAG_S / dt) + 1):
        e = meas[d:] - cmd[: len(cmd) - d]
        r = float(np.mean(e**2)) if e.size else math.inf
        if r < best:
            best, lag = r, d * dt
    return lag


def _lags(log: TelemetryLog, n: int, dt: float) -> np.ndarray:
    """(6, n) s: each joint's lag of its measured angle behind its command (:func:`_lag_s`)."""
    cmd, meas = log.q_cmd[:, :, :n], log.q_meas[:, :, :n]
    return np.array([[_lag_s(cmd[:, i, j], meas[:, i, j], dt) for j in range(n)] for i in range(len(LEG_NAMES))])


def odometry_speed(log: TelemetryLog, robot: Robot, lag_s: float | None = None) -> float:
    """m/s along the walk's heading from the legs' odometry, from the end of the first CPG cycle
    (the start-up) to the log's end; NaN without a cycle's log. Its feet on the ground are the
    planned stance (the log's swing flags) ``lag_s`` later, by default the joints' median tracking
    lag (:func:`_lag_s`): the feet follow the commands that late, and the plan's own stance put a
    lagging robot's wave 29 % slow (the hidden twin of ``benchmarks/bench_identify.py``: 110 ms).
    The touch detector's stance was no better: 8-12 % slow on the 3-joint PhantomX."""
    period = log.period_s()
    start = int(np.searchsorted(log.t, log.t[0] + period)) if period else 0
    if start >= len(log.t) - 1:
        return math.nan
    n, dt = robot.n_joints, float(np.median(np.diff(log.t)))
    if lag_s is None:
        lag_s = float(np.median(_lags(log, n, dt)))
    planned = ~np.nan_to_num(log.swing).astype(bool)
    d = min(int(round(lag_s / dt)), len(planned) - 1)
    stance = np.concatenate([np.repeat(planned[:1], d, axis=0), planned[: len(planned) - d]]) if d > 0 else planned
    odo = leg_odometry(robot, log.q_meas[:, :, :n], stance)
    heading = float(log.heading_rad[start]) if np.isfinite(log.heading_rad[start]) else 0.0
    return speed_along(log.t, odo, heading, start)


def side(log: TelemetryLog, n: int, robot: Robot | None = None) -> LogSide:
    dt = float(np.median(np.diff(log.t)))
    cmd, meas = log.q_cmd[:, :, :n], log.q_meas[:, :, :n]
    rms = np.sqrt(np.mean((meas - cmd) ** 2, axis=0))
    lag = _lags(log, n, dt)
    touch = log.touch.astype(bool)
    downs = tuple(log.t[1:][touch[1:, i] & ~touch[:-1, i]] for i in range(len(LEG_NAMES)))
    rpy = np.degrees(log.rpy)
    has_imu = bool(np.isfinite(rpy).all())
    yaw = np.unwrap(log.rpy[:, 2]) if has_imu else None
    drift = float(np.degrees(np.polyfit(log.t, yaw, 1)[0])) if yaw is not None else math.nan
    return LogSide(
        rms,
        lag,
        touch.mean(axis=0),
        downs,
        float(np.sqrt(np.mean(rpy[:, 0] ** 2))) if has_imu else math.nan,
        float(np.sqrt(np.mean(rpy[:, 1] ** 2))) if has_imu else math.nan,
        drift,
        odometry_speed(log, robot, float(np.median(lag))) if robot is not None else math.nan,
    )


def compare_logs(
    a: TelemetryLog, b: TelemetryLog, where_a: str, where_b: str, robot: Robot | None = None
) -> Comparison:
    """The gap between two logs of the same commands on ``robot`` (default: the shipped one, whose
    kinematics give the legs' odometry); refused where they are not that."""
    robot = robot if robot is not None else load_robot()
    n = _joints(a)
    for log, where in ((a, where_a), (b, where_b)):
        if not np.isfinite(log.q_meas[:, :, :n]).all():
            raise ConfigError(
                where, "q_meas", "no measured joints (a kinematic walk?): compare needs sim or robot logs"
            )
    if _joints(b) != n:
        raise ConfigError(where_b, "joints", f"{_joints(b)} joints a leg, {where_a} has {n}: the logs must match")
    odometry = robot if n == robot.n_joints else None  # another robot's kinematics would give a wrong speed
    k = min(len(a.t), len(b.t))
    if k < 10:
        raise ConfigError(where_b, "t_s", f"{k} ticks in common: compare needs at least 10")
    a, b = _head(a, k), _head(b, k)
    off = float(np.max(np.abs(a.q_cmd[:, :, :n] - b.q_cmd[:, :, :n])))
    if off > COMMAND_MATCH_RAD:
        raise ConfigError(
            where_b, "q_cmd", f"commands differ from {where_a}'s by {off:.3f} rad: two logs of the same commands"
        )
    sa, sb = side(a, n, odometry), side(b, n, odometry)
    gap = np.sqrt(np.mean((a.q_meas[:, :, :n] - b.q_meas[:, :, :n]) ** 2, axis=0))
    offs = np.array([_touchdown_offset(sa.touchdowns_s[i], sb.touchdowns_s[i]) for i in range(len(LEG_NAMES))])
    note = "" if odometry else f"no speed: the logs have {n} joints a leg, {robot.name} {robot.n_joints} (--robot)"
    return Comparison(sa, sb, gap, offs, float(k * np.median(np.diff(a.t))), note)


def _touchdown_offset(ta: np.ndarray, tb: np.ndarray) -> float:
    """s, the median of each of B's touchdowns minus A's nearest."""
    if not ta.size or not tb.size:
        return math.nan
    return float(np.median([t - ta[np.argmin(np.abs(ta - t))] for t in tb]))


def _head(log: TelemetryLog, k: int) -> TelemetryLog:
    from dataclasses import fields, replace

    cut = {f.name: getattr(log, f.name)[:k] for f in fields(log) if f.name not in ("extra", "gait")}
    return replace(log, **cut, gait=log.gait[:k])


def write_report(cmp: Comparison, a: TelemetryLog, b: TelemetryLog, names: tuple[str, str], folder: Path) -> list[Path]:
    """``folder/index.html`` (the tables) and ``folder/joints.png`` (every joint, A over B)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..outputs import atomic_output, write_bytes_atomic

    n = cmp.a.tracking_rms_rad.shape[1]
    k = len(a.t) if len(a.t) <= len(b.t) else len(b.t)
    fig, axes = plt.subplots(len(LEG_NAMES), n, figsize=(3 * n, 10), sharex=True, squeeze=False)
    for i, leg in enumerate(LEG_NAMES):
        for j in range(n):
            ax = axes[i, j]
            ax.plot(a.t[:k], a.q_cmd[:k, i, j], "k:", lw=0.8, label="command")
            ax.plot(a.t[:k], a.q_meas[:k, i, j], lw=1.0, label=names[0])
            ax.plot(b.t[:k], b.q_meas[:k, i, j], lw=1.0, label=names[1])
            ax.set_title(f"{leg}_j{j + 1}: gap {1e3 * cmp.gap_rms_rad[i, j]:.1f} mrad", fontsize=8)
    axes[0, 0].legend(fontsize=7)
    folder.mkdir(parents=True, exist_ok=True)
    png = folder / "joints.png"
    with atomic_output(png) as tmp:
        fig.savefig(tmp, dpi=80)
    plt.close(fig)
    d: Any = cmp.to_dict()  # nested dicts of floats
    rows = "".join(
        f"<tr><td>{j}</td><td>{1e3 * d['a']['tracking_rms_rad'][j]:.1f}</td><td>{1e3 * d['a']['lag_s'][j]:.0f}</td>"
        f"<td>{1e3 * d['b']['tracking_rms_rad'][j]:.1f}</td><td>{1e3 * d['b']['lag_s'][j]:.0f}</td>"
        f"<td>{1e3 * d['gap_rms_rad'][j]:.1f}</td></tr>"
        for j in d["gap_rms_rad"]
    )
    legs = "".join(
        f"<tr><td>{leg}</td><td>{d['a']['duty_factor'][leg]:.3f}</td><td>{d['b']['duty_factor'][leg]:.3f}</td>"
        f"<td>{1e3 * d['touchdown_offset_s'][leg]:.0f}</td></tr>"
        for leg in LEG_NAMES
    )
    body = (
        f"<!doctype html><meta charset='utf-8'><title>hexcpg compare</title><h1>{names[0]} vs {names[1]}</h1>"
        f"<p>{d['duration_s']:.2f} s; mean gap {1e3 * d['gap_rms_rad_mean']:.1f} mrad; roll RMS "
        f"{d['a']['roll_rms_deg']:.2f} / {d['b']['roll_rms_deg']:.2f} deg, pitch RMS {d['a']['pitch_rms_deg']:.2f} / "
        f"{d['b']['pitch_rms_deg']:.2f} deg, heading drift {d['a']['heading_drift_deg_per_s']:.3f} / "
        f"{d['b']['heading_drift_deg_per_s']:.3f} deg/s; "
        + (
            d["speed_note"]
            if "speed_note" in d
            else f"speed from the legs' odometry {1e3 * d['a']['speed_mps']:.1f} / {1e3 * d['b']['speed_mps']:.1f} "
            f"mm/s (B / A {d['speed_ratio']:.3f})"
        )
        + "</p>"
        "<table><tr><th>joint</th><th>A RMS mrad</th><th>A lag ms</th><th>B RMS mrad</th><th>B lag ms</th>"
        f"<th>gap mrad</th></tr>{rows}</table>"
        "<table><tr><th>leg</th><th>A duty</th><th>B duty</th><th>touchdown B - A, ms</th></tr>"
        f"{legs}</table><img src='joints.png' alt='joints'>"
    )
    html = write_bytes_atomic(folder / "index.html", body.encode())
    return [html, png]
