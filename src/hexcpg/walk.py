"""A kinematic six-leg walk and what it achieves (duty factors, stability, tracking, speed).

:func:`kinematic_walk` builds a :class:`~hexcpg.walker.Walker` for a gait and preset,
runs it for some cycles and summarises the run in a :class:`WalkResult`. The body is
not simulated here: its speed is the one it would have if the stance feet did not slip
(a least-squares fit of a planar body twist to the stance feet's motion).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from .control.tracking import TrackingParams
from .cpg.gaits import gait_network, gait_spec
from .errors import ParameterError
from .legs import LEG_NAMES
from .mapping import MappingParams, mapping_preset
from .robot import Robot, load_robot
from .stability import StabilityTrace, stability_trace
from .walker import DEFAULT_CONTROL_HZ, Tick, WalkLog, Walker, run

# Default lift of the shipped mapping: 30 mm at the CPG's peak. Table 5.2's k_z = 0.05
# lifts 42 mm and asks the feet to rise faster than AX-12As can (thesis-notes M3).
DEFAULT_LIFT_GAIN_M = 0.03
EXPORT_SUFFIXES = (".csv", ".npz")


@dataclass(frozen=True)
class WalkResult:
    """A kinematic walk, measured over its cycles after the first.

    Attributes
    ----------
    gait, preset, law : what ran.  period_s : the CPG cycle.  cycles : cycles measured.
    designed_duty_factor : the gait's.  duty_factor : leg name -> measured fraction on
        the ground.
    stability : the stance feet's static stability along the heading, COG at the body
        centre (thesis 2.5).
    tracking_error_max_m : max foot error over all legs.
    body_speed_mps, yaw_rate_rad_s : the body twist the stance feet imply.
    saturated_ticks, unreachable_ticks, invalid_ticks : summed over legs.
    log : every tick.
    """

    gait: str
    preset: str
    law: str
    period_s: float
    cycles: int
    designed_duty_factor: float
    duty_factor: dict
    stability: StabilityTrace
    tracking_error_max_m: float
    body_speed_mps: float
    yaw_rate_rad_s: float
    saturated_ticks: int
    unreachable_ticks: int
    invalid_ticks: int
    log: WalkLog

    def to_dict(self) -> dict:
        return {"gait": self.gait, "preset": self.preset, "law": self.law, "period_s": self.period_s,
                "cycles": self.cycles, "designed_duty_factor": self.designed_duty_factor,
                "duty_factor": self.duty_factor,
                "stability_margin_min_m": self.stability.margin_min_m,
                "statically_stable": self.stability.statically_stable,
                "tracking_error_max_m": self.tracking_error_max_m,
                "body_speed_mps": self.body_speed_mps, "yaw_rate_rad_s": self.yaw_rate_rad_s,
                "saturated_ticks": self.saturated_ticks, "unreachable_ticks": self.unreachable_ticks,
                "invalid_ticks": self.invalid_ticks}


def walk_mapping(preset: str, **changes) -> MappingParams:
    """The mapping of a walk preset; "default" lifts :data:`DEFAULT_LIFT_GAIN_M`."""
    if preset == "default":
        changes.setdefault("lift_gain_m", DEFAULT_LIFT_GAIN_M)
    return mapping_preset(preset, **changes)


def make_walker(gait: str, preset: str = "default", law: str = "pinv", control_hz: float = DEFAULT_CONTROL_HZ,
                mapping: MappingParams | None = None, robot: Robot | None = None,
                x0: np.ndarray | None = None):
    """A walker (and its first state) for a named gait and preset."""
    if not np.isfinite(control_hz) or control_hz <= 0:
        raise ParameterError("control_hz", control_hz, "> 0 Hz")
    robot = robot or load_robot()
    spec = gait_spec(gait, preset)
    tracking = TrackingParams(law=law, dt=1.0 / control_hz)
    return Walker.create(robot, gait_network(gait, preset), spec.duty_factor, mapping or walk_mapping(preset),
                         tracking, x0=x0)


def body_twist(foot: np.ndarray, stance: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Per tick, the planar body velocity (T-1, 2) and yaw rate (T-1,) the stance feet imply.

    A foot fixed on the ground moves in the body frame as ``dp = -(v + omega z x p) dt``;
    the feet in stance at both ends of a tick give a least-squares (v, omega). Ticks with
    fewer than two such feet give NaN.
    """
    both = stance[1:] & stance[:-1]
    dp = (foot[1:, :, :2] - foot[:-1, :, :2]) / dt
    p = 0.5 * (foot[1:, :, :2] + foot[:-1, :, :2])
    v = np.full((len(dp), 2), np.nan)
    w = np.full(len(dp), np.nan)
    for k in range(len(dp)):
        idx = np.flatnonzero(both[k])
        if idx.size < 2:
            continue
        a = np.zeros((2 * idx.size, 3))
        a[0::2, 0], a[1::2, 1] = 1.0, 1.0
        a[0::2, 2], a[1::2, 2] = -p[k, idx, 1], p[k, idx, 0]
        sol = np.linalg.lstsq(a, -dp[k, idx].reshape(-1), rcond=None)[0]
        v[k], w[k] = sol[:2], sol[2]
    return v, w


def summarise_walk(walker: Walker, log: WalkLog, gait: str, preset: str, skip_cycles: int = 1) -> WalkResult:
    """A :class:`WalkResult` of ``log``, leaving out its first ``skip_cycles`` cycles."""
    period, dt = walker.calibration.period_s, walker.tracking.dt
    start = int(round(skip_cycles * period / dt))
    n_cyc = int(np.floor((len(log.t) - start) * dt / period + 0.01))
    if n_cyc < 1:
        raise ParameterError("cycles", len(log.t) * dt / period, f">= {skip_cycles + 1} for a measurement")
    window = slice(start, min(len(log.t), start + int(round(n_cyc * period / dt))))
    stance = ~log.swing[window]
    duty = {name: float(np.mean(stance[:, i])) for i, name in enumerate(LEG_NAMES)}
    feet = log.foot[window]
    stab = stability_trace(feet[:, :, :2], stance, (0.0, 0.0), walker.mapping.heading_rad)
    v, w = body_twist(feet, stance, dt)
    ok = np.isfinite(w)
    err = np.linalg.norm(log.error[window], axis=-1)
    return WalkResult(gait=gait, preset=preset, law=walker.tracking.law, period_s=period, cycles=n_cyc,
                      designed_duty_factor=walker.calibration.duty_factor, duty_factor=duty, stability=stab,
                      tracking_error_max_m=float(np.nanmax(err)),
                      body_speed_mps=float(np.linalg.norm(np.mean(v[ok], axis=0))) if ok.any() else 0.0,
                      yaw_rate_rad_s=float(np.mean(w[ok])) if ok.any() else 0.0,
                      saturated_ticks=int(log.saturated[window].sum()),
                      unreachable_ticks=int(log.unreachable[window].sum()),
                      invalid_ticks=int(log.invalid[window].sum()), log=log)


def kinematic_walk(gait: str, preset: str = "default", cycles: int = 6, law: str = "pinv",
                   mapping: MappingParams | None = None, control_hz: float = DEFAULT_CONTROL_HZ,
                   on_tick: Callable[[Tick], None] | None = None) -> WalkResult:
    """Walk ``cycles`` CPG cycles (the first is not measured)."""
    if int(cycles) != cycles or cycles < 2:
        raise ParameterError("cycles", cycles, "a whole number >= 2 (the first cycle is not measured)")
    walker, state = make_walker(gait, preset, law, control_hz, mapping)
    n = int(round(cycles * walker.calibration.period_s * control_hz))
    _, log = run(walker, state, n, on_tick)
    return summarise_walk(walker, log, gait, preset)


def _csv_header() -> list[str]:
    cols = ["t_s"] + [f"y_{leg}" for leg in LEG_NAMES] + [f"swing_{leg}" for leg in LEG_NAMES]
    cols += [f"q{j + 1}_{leg}_rad" for leg in LEG_NAMES for j in range(4)]
    cols += [f"{a}_{leg}_target_m" for leg in LEG_NAMES for a in "xyz"]
    cols += [f"{a}_{leg}_foot_m" for leg in LEG_NAMES for a in "xyz"]
    return cols + [f"saturated_{leg}" for leg in LEG_NAMES]


def _csv_row(tk: Tick) -> list:
    return ([f"{tk.t:.6f}"] + [f"{v:.6g}" for v in tk.y] + [int(s) for s in tk.swing]
            + [f"{v:.9g}" for v in tk.q.ravel()] + [f"{v:.9g}" for v in tk.target.ravel()]
            + [f"{v:.9g}" for v in tk.foot.ravel()] + [int(s) for s in tk.saturated])


class TelemetryCSV:
    """Writes one CSV row per tick and flushes it, so a crash keeps what ran.

    Use as ``on_tick`` of :func:`hexcpg.walker.run`, inside a ``with`` block.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)

    def __enter__(self) -> "TelemetryCSV":
        self._file = self.path.open("w", newline="")
        self._writer = csv.writer(self._file)
        self._writer.writerow(_csv_header())
        self._file.flush()
        return self

    def __call__(self, tk: Tick) -> None:
        self._writer.writerow(_csv_row(tk))
        self._file.flush()

    def __exit__(self, *exc) -> None:
        self._file.close()


def export_log(log: WalkLog, path: str | Path) -> Path:
    """Write a log as CSV (one row per tick) or NPZ (every array), by the file's suffix."""
    p = Path(path)
    if p.suffix not in EXPORT_SUFFIXES:
        raise ParameterError("export", str(p), f"a file ending in {' or '.join(EXPORT_SUFFIXES)}")
    if p.suffix == ".npz":
        np.savez(p, leg_names=np.array(LEG_NAMES), **{k: getattr(log, k) for k in WalkLog.__dataclass_fields__})
        return p
    with TelemetryCSV(p) as out:
        for k in range(len(log.t)):
            out(Tick(**{f: getattr(log, f)[k] for f in WalkLog.__dataclass_fields__}))
    return p


