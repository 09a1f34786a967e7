"""Every shipped robot walks in MuJoCo: issue 12's goals, measured from ground truth.

For each robot and gait, :func:`robot_walk` runs the default walk (the robot's own
default stroke and lift, :mod:`hexcpg.locomotion.scaling`) for :data:`GOAL_DURATION_S`
on flat ground, and with attitude control on a :data:`GOAL_SLOPE_DEG` slope (uphill
along the walk). A flat walk meets the goals when it does not fall, reaches at least
:data:`MIN_SPEED_RATIO` of the kinematic ideal speed (stroke / (duty x period)) and
drifts at most :data:`MAX_HEADING_DRIFT_DEG_PER_M`; a slope walk when it does not fall.

``python benchmarks/sim_robots.py`` prints the whole table (18 walks, ~1 min on a quiet
core); the tests run a subset.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from ..cpg.gaits import GAIT_NAMES
from ..shipped_robots import SHIPPED_ROBOTS, shipped_robot
from ..sim.run import SimConfig, SimResult, simulate_walk

# Issue 12, "Every shipped robot walks in MuJoCo".
GOAL_DURATION_S = 30.0
MIN_SPEED_RATIO = 0.9
MAX_HEADING_DRIFT_DEG_PER_M = 2.0
GOAL_SLOPE_DEG = 10.0
TERRAINS = ("flat", f"slope:{GOAL_SLOPE_DEG:g}")


@dataclass(frozen=True)
class RobotWalk:
    """One robot's walk in one gait on one terrain, and whether it meets the goals."""

    robot: str
    gait: str
    terrain: str
    attitude_control: bool
    fell: bool
    fell_at_s: float | None
    speed_mps: float
    ideal_speed_mps: float
    speed_ratio: float
    heading_drift_deg_per_m: float
    body_height_m: float
    pitch_rms_deg: float
    torque_clamp_share: float

    @property
    def flat(self) -> bool:
        return self.terrain == "flat"

    @property
    def meets_goals(self) -> bool:
        if not self.flat:
            return not self.fell
        return (
            not self.fell
            and self.speed_ratio >= MIN_SPEED_RATIO
            and self.heading_drift_deg_per_m <= MAX_HEADING_DRIFT_DEG_PER_M
        )

    def to_dict(self) -> dict[str, object]:
        return {**self.__dict__, "meets_goals": self.meets_goals}

    @classmethod
    def of(cls, robot: str, result: SimResult) -> RobotWalk:
        w = result.config.walk
        return cls(
            robot=robot,
            gait=w.gait,
            terrain=result.config.terrain,
            attitude_control=w.attitude_control,
            fell=result.fell,
            fell_at_s=result.fell_at_s,
            speed_mps=result.speed_mps,
            ideal_speed_mps=result.ideal_speed_mps,
            speed_ratio=result.speed_ratio,
            heading_drift_deg_per_m=result.heading_drift_deg_per_m,
            body_height_m=result.body_height_m,
            pitch_rms_deg=result.pitch_rms_deg,
            torque_clamp_share=result.torque_clamp_share,
        )


def robot_walk(robot: str, gait: str, terrain: str = "flat", duration_s: float = GOAL_DURATION_S) -> RobotWalk:
    """The shipped ``robot``'s default walk in ``gait`` on ``terrain`` (attitude control off
    the flat), measured."""
    cfg = SimConfig.of(terrain=terrain, gait=gait, duration_s=duration_s, attitude_control=terrain != "flat")
    return RobotWalk.of(robot, simulate_walk(cfg, shipped_robot(robot)))


def every_robot_walks(
    robots: Iterable[str] = tuple(SHIPPED_ROBOTS),
    gaits: Iterable[str] = GAIT_NAMES,
    terrains: Iterable[str] = TERRAINS,
    duration_s: float = GOAL_DURATION_S,
) -> tuple[RobotWalk, ...]:
    """:func:`robot_walk` for every robot x terrain x gait."""
    gaits, terrains = tuple(gaits), tuple(terrains)
    return tuple(robot_walk(r, g, t, duration_s) for r in robots for t in terrains for g in gaits)


def walk_table(rows: Iterable[RobotWalk]) -> str:
    """A Markdown table of the walks (what docs/ quotes)."""
    lines = [
        "| robot | terrain | gait | fell | speed (m/s) | ideal (m/s) | ratio | drift (deg/m) | clamp share | goals |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        terrain = r.terrain + (" + attitude" if r.attitude_control else "")
        fell = f"at {r.fell_at_s:.1f} s" if r.fell else "no"
        lines.append(
            f"| {r.robot} | {terrain} | {r.gait} | {fell} | {r.speed_mps:.4f} | {r.ideal_speed_mps:.4f} | "
            f"{r.speed_ratio:.3f} | {r.heading_drift_deg_per_m:.2f} | {r.torque_clamp_share:.4f} | "
            f"{'met' if r.meets_goals else 'MISSED'} |"
        )
    return "\n".join(lines)


__all__ = [
    "RobotWalk",
    "robot_walk",
    "every_robot_walks",
    "walk_table",
    "GOAL_DURATION_S",
    "MIN_SPEED_RATIO",
    "MAX_HEADING_DRIFT_DEG_PER_M",
    "GOAL_SLOPE_DEG",
]
