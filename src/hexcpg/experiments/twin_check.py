"""``hexcpg twin-check`` as library code: ``hexcpg robot``'s path walked against the MuJoCo twin,
judged by the twin's ground truth against ``hexcpg sim``'s walk.

The twin runs in a process of its own (:class:`~hexcpg.hardware.emulate_process.EmulatorProcess`,
``sim``), the walk here through the real driver and IMU reader, so neither backend imports the
other. The steps are pure where they can be: :func:`walk_window` lines the walk's ticks up with
the truth on the machine's monotonic clock, :func:`truth_of_walk` slices the truth to the walk on
the controller's clock, :func:`judge` applies the criteria.
"""

from __future__ import annotations

import math
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import HexcpgError

if TYPE_CHECKING:
    from ..io.loop import Observer, RunResult
    from ..locomotion.config import WalkConfig
    from ..robot import Robot
    from ..sim.profile import ServoProfile
    from ..sim.run import SimLog

TWIN_SPEED_RATIO_MIN = 0.9  # issue 17: the twin walks at least 0.9 x what hexcpg sim measures
TWIN_HEADING_DRIFT_MAX_DEG_PER_M = 2.0
# The host's pace: s of the controller's clock per s of wall time while the walk is judged. A
# tick the host could not start on time is not skipped but late (the loop's overrun), so the gait
# runs slower on the wall clock and so does the twin: the speed is judged per s of the
# controller's clock, and a host under this pace cannot judge the walk (the twin's physics and
# the robot's loop share its cores: a loaded 2-core CI machine kept 0.85, a quiet one 0.97).
TWIN_PACE_MIN = 0.8
TWIN_EXTRA_S = 120.0  # the twin outlives the walk by this much (bring-up, the stand, the summary)
TRUTH_FIELDS = ("t", "base_pos", "rpy", "imu_rpy", "com", "foot_pos", "foot_vel", "contact", "swing", "load")


class WallTicks:
    """Observer: the machine's monotonic clock at each tick, to line the twin's truth up."""

    def __init__(self) -> None:
        self.wall: list[float] = []

    def on_tick(self, k: int, obs: object, action: object) -> None:
        self.wall.append(time.monotonic())

    def close(self) -> None:
        pass


def walk_window(wall: np.ndarray, tick_wall: Sequence[float], period_s: float) -> slice:
    """The truth's rows (``wall``: their monotonic times) during the walk's own ticks, one CPG
    cycle in (an empty slice for a walk of under two ticks)."""
    if len(tick_wall) < 2:
        return slice(0, 0)
    w0, w1 = tick_wall[0] + period_s, tick_wall[-1]
    return slice(int(np.searchsorted(wall, w0)), int(np.searchsorted(wall, w1)))


def truth_of_walk(log: SimLog, wall: np.ndarray, tick_wall: Sequence[float]) -> tuple[SimLog, np.ndarray]:
    """The truth from the walk's first tick to its last, ``t`` on the controller's clock (0 at the
    first tick), and those rows' monotonic times."""
    keep = slice(int(np.searchsorted(wall, tick_wall[0])), int(np.searchsorted(wall, tick_wall[-1])) + 1)
    sub = {f: getattr(log, f)[keep] for f in (*TRUTH_FIELDS, "q_cmd", "q_meas")}
    sub["t"] = wall[keep] - tick_wall[0]
    return replace(log, **sub), wall[keep]


def host_pace(tick_wall: Sequence[float], period_s: float, dt_s: float) -> float:
    """s of the controller's clock per s of wall time over the ticks :func:`walk_window` judges
    (from one CPG cycle in): 1 where every tick started on time; NaN for too short a walk."""
    t = np.asarray(tick_wall, dtype=float)
    if len(t) < 2:
        return math.nan
    k0 = int(np.searchsorted(t, t[0] + period_s))
    span = float(t[-1] - t[k0]) if k0 < len(t) - 1 else 0.0
    return (len(t) - 1 - k0) * dt_s / span if span > 0 else math.nan


def judge(truth: dict[str, Any], sim_speed_mps: float, ending: str, pace: float = 1.0) -> dict[str, Any]:
    """The verdict: the twin walked (no fall, the walk ended at the stand), at least
    :data:`TWIN_SPEED_RATIO_MIN` x the simulation's speed per s of the controller's clock
    (``pace``: :func:`host_pace`), within the heading drift limit, on a host that kept at least
    :data:`TWIN_PACE_MIN` of real time."""
    walked = bool(truth.get("walked")) and not truth["fell"] and ending == "stand"
    ok = truth.get("walked") and sim_speed_mps > 0 and math.isfinite(pace) and pace > 0
    wall_ratio = float(truth["speed_mps"]) / sim_speed_mps if ok else math.nan
    ratio = wall_ratio / pace if ok else math.nan
    passed = (
        walked
        and pace >= TWIN_PACE_MIN
        and ratio >= TWIN_SPEED_RATIO_MIN
        and float(truth["heading_drift_deg_per_m"]) <= TWIN_HEADING_DRIFT_MAX_DEG_PER_M
    )
    return {
        "walked": walked,
        "speed_vs_sim": ratio,
        "speed_vs_sim_wall": wall_ratio,
        "host_pace": pace,
        "passed": bool(passed),
    }


@dataclass(frozen=True)
class TwinCheckResult:
    """The walk (``run``), the twin's truth over it, the simulation's walk and the verdict."""

    run: RunResult
    truth: dict[str, Any]
    sim: dict[str, Any]
    verdict: dict[str, Any]
    terrain: str
    truth_rows: int

    @property
    def passed(self) -> bool:
        return bool(self.verdict["passed"])

    def to_dict(self, with_rows: bool = False) -> dict[str, Any]:
        from ..sim.twin import TRUTH_DT_S

        d = {
            "robot": self.run.to_dict(),
            "twin": self.truth,
            "sim": {k: self.sim[k] for k in ("speed_mps", "heading_drift_deg_per_m", "fell", "duty_factor")},
            "verdict": self.verdict,
            "truth_dt_s": TRUTH_DT_S,
            "criteria": {
                "speed_vs_sim_min": TWIN_SPEED_RATIO_MIN,
                "heading_drift_max_deg_per_m": TWIN_HEADING_DRIFT_MAX_DEG_PER_M,
                "host_pace_min": TWIN_PACE_MIN,
            },
        }
        if with_rows:
            d["twin_truth_rows"] = self.truth_rows
        return d

    def summary(self, run_line: str) -> str:
        from ..sim.run import truth_lines

        out = run_line + "\n"
        if self.truth.get("walked"):
            out += truth_lines(f"the twin's truth ({self.terrain})", self.truth) + "\n"
            out += (
                f"  hexcpg sim, same walk: {self.sim['speed_mps']:.4f} m/s -> the twin walks "
                f"{self.verdict['speed_vs_sim']:.3f} x it per s of the controller's clock (at least "
                f"{TWIN_SPEED_RATIO_MIN}); drift limit {TWIN_HEADING_DRIFT_MAX_DEG_PER_M} deg/m\n"
                f"  the host kept {self.verdict['host_pace']:.3f} of real time (at least {TWIN_PACE_MIN}): "
                f"{self.verdict['speed_vs_sim_wall']:.3f} x the simulation's speed on the wall clock\n"
            )
        return out + ("PASSED" if self.passed else "FAILED")


@dataclass(frozen=True)
class TwinSpec:
    """The twin to start: the options its ``emulate --sim`` takes (``robot``: the name or file)."""

    robot: str | None = None
    terrain: str = "flat"
    faults: str | None = None
    servo_profile: str | None = None
    servos_as: str | None = None


def twin_check(
    cfg: WalkConfig,
    robot: Robot,
    twin: TwinSpec,
    profile: ServoProfile | None = None,
    observers: Sequence[Observer] = (),
    sources: Sequence[Any] = (),
    truth_log: str | None = None,
) -> TwinCheckResult:
    """Start the twin, walk ``cfg`` against it through the real driver and IMU reader (a stop
    signal waits for the bus transaction, and the tick, under way), then judge its truth against
    ``hexcpg sim``'s walk of ``cfg`` (``profile``: the servo profile both use)."""
    from ..locomotion.controller import Controller
    from ..sim.model import parse_terrain
    from ..sim.profile import sag_compensation
    from ..sim.run import SimConfig, WalkRef, simulate_walk
    from ..sim.twin import read_truth_log, truth_summary, write_truth_log

    terrain = parse_terrain(twin.terrain)
    controller = Controller(cfg, robot, sag=sag_compensation(cfg, robot, profile))  # checked before the twin starts
    ticks = WallTicks()
    with tempfile.TemporaryDirectory(prefix="hexcpg-twin-") as tmp:
        truth_csv = Path(tmp) / "truth.csv"
        run = _walk_on_twin(cfg, robot, controller, twin, terrain.spec, truth_csv, [*observers, ticks], sources)
        log, wall = read_truth_log(truth_csv, robot.n_joints)
    ref = WalkRef.of(controller)
    truth = truth_summary(log, terrain, robot, ref, walk_window(wall, ticks.wall, ref.period_s))
    if truth_log and ticks.wall:  # the truth of the walk, on the controller's clock
        write_truth_log(truth_log, *truth_of_walk(log, wall, ticks.wall))
    sim = simulate_walk(SimConfig(walk=cfg, terrain=terrain.spec, servo_profile=profile), robot).to_dict()
    pace = host_pace(ticks.wall, ref.period_s, controller.dt)
    verdict = judge(truth, float(sim["speed_mps"]), run.ending, pace)  # type: ignore[arg-type]
    return TwinCheckResult(run, truth, sim, verdict, terrain.spec, len(log.t))


def _walk_on_twin(
    cfg: WalkConfig,
    robot: Robot,
    controller: Any,
    twin: TwinSpec,
    terrain: str,
    truth_csv: Path,
    observers: Sequence[Observer],
    sources: Sequence[Any],
) -> RunResult:
    """The twin in its own process and session (a Ctrl-C meant for the walk must not stop the twin
    under it), the walk against it; the twin's truth is in ``truth_csv`` once it has ended."""
    from ..hardware.emulate_process import EmulatorProcess, EmulatorStartError, tail_line

    options = {"sim": True, "terrain": terrain, "duration_s": cfg.duration_s + TWIN_EXTRA_S}
    options.update(truth_log=str(truth_csv), robot=twin.robot, faults=twin.faults)
    options.update(servo_profile=twin.servo_profile, servos_as=twin.servos_as)
    err_path = truth_csv.with_name("emulate.err")

    def twin_error(what: str) -> HexcpgError:
        tail = tail_line(err_path)
        return HexcpgError(f"the twin {what}" + (f": {tail}" if tail else ""))

    with err_path.open("w") as err_file:
        try:
            emu = EmulatorProcess(options, stderr=err_file, new_session=True, imu=True)
        except EmulatorStartError:
            raise twin_error("did not start") from None
    try:
        run = _walk(cfg, robot, controller, emu.device, emu.imu_device, observers, sources)
    finally:
        code, _ = emu.stop(timeout_s=30)
    if code != 0 or not truth_csv.exists():
        raise twin_error(f"ended with exit code {code} and no ground truth")
    return run


def _walk(
    cfg: WalkConfig,
    robot: Robot,
    controller: Any,
    device: str,
    imu_device: str,
    observers: Sequence[Observer],
    sources: Sequence[Any],
) -> RunResult:
    from ..hardware.backend import DynamixelBackend
    from ..hardware.driver import bus_for
    from ..hardware.imu import SerialImuReader
    from ..io.loop import run
    from ..io.signals import StopSignals

    bus = bus_for(device, robot)  # the robot's protocol
    try:
        imu = SerialImuReader(imu_device)
    except BaseException:
        bus.close()
        raise
    with StopSignals() as signals:  # a stop signal waits for the bus transaction, and the tick, under way
        # the twin's emulator pays its physics on the bus (~0.9 ms a READ against the wire's
        # 0.16 ms): the hold budget's plan, sized to that, would slow the walk below the
        # 100 Hz the twin checks (93 Hz, 6 position reads); the twin is no servo to hold
        backend = DynamixelBackend(bus, robot, controller.dt, imu=imu, signals=signals, hold_budget_s=None)
        try:
            return run(backend, controller, cfg.duration_s, list(observers), list(sources), signals=signals)
        finally:
            backend.close()
