"""A robot description of your own without hand-editing from nothing (``hexcpg robots
--template 3-joint|4-joint`` and ``hexcpg robots --check my.toml``).

:func:`template_text` is a shipped description (the PhantomX-class 3-joint robot, or the
thesis's 4-joint one) with a header saying what to fill in; every key keeps the comment that
says its units and meaning. :func:`check_robot` loads a description through the one validator
(:func:`hexcpg.robot.load_robot`: any fault is one line naming the key and what is allowed) and
measures what a walk will meet: the leg's reach, the default stroke and lift
(:mod:`hexcpg.locomotion.scaling`), and the stand's static stability margin with all six feet
down and with either tripod (L1 R2 L3, or R1 L2 R3) alone (:func:`hexcpg.stability.margins`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from importlib import resources
from typing import Any

import numpy as np

from .errors import ParameterError
from .legs import LEG_NAMES
from .robot import Robot, load_robot

TEMPLATES = {"3-joint": "phantomx_ax12a.toml", "4-joint": "default_robot.toml"}  # shipped files they start from
TRIPODS = (("L1", "R2", "L3"), ("R1", "L2", "R3"))  # the tripod gait's two triples

TEMPLATE_HEADER = """\
# A hexcpg robot description to fill in ({kind} legs), from the shipped {source}.
# Measure your robot and replace every value: [body] the mount spacing and mass, [leg] the
# DH rows (metres, degrees), the stand pose and the joint limits, [servos] the model, IDs,
# directions and zeros (hexcpg scan, hexcpg setup-ids and hexcpg calibrate find and write
# the last three: docs/bring-up.md). Check it with: hexcpg robots --check THIS.toml
"""


def template_text(kind: str) -> str:
    """The commented description to start from for ``kind`` legs ("3-joint" or "4-joint")."""
    if kind not in TEMPLATES:
        raise ParameterError("--template", kind, f"one of {', '.join(TEMPLATES)}")
    source = TEMPLATES[kind]
    body = (resources.files("hexcpg.data") / source).read_text()
    return TEMPLATE_HEADER.format(kind=kind, source=source) + "#\n" + body


@dataclass(frozen=True)
class RobotCheck:
    """What :func:`check_robot` measured of a description."""

    name: str
    joints_per_leg: int
    reach_m: float  # the stand's foot distance from its hip, horizontally (L1)
    max_reach_m: float  # every link stretched
    stand_height_m: float
    default_step_length_m: float
    default_lift_m: float
    stand_margin_m: float  # all six feet down, along the heading (body x)
    tripod_margin_m: float  # the worse tripod alone
    source: str

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def summary(self) -> str:
        return (
            f"{self.source}: valid; {self.name}, {self.joints_per_leg} joints a leg; reach {1e3 * self.reach_m:.1f} mm "
            f"at the stand ({1e3 * self.max_reach_m:.1f} mm stretched), stands {1e3 * self.stand_height_m:.1f} mm; "
            f"default stroke {1e3 * self.default_step_length_m:.1f} mm and lift {1e3 * self.default_lift_m:.1f} mm; "
            f"static margin {1e3 * self.stand_margin_m:.1f} mm on six feet, {1e3 * self.tripod_margin_m:.1f} mm "
            "on a tripod" + ("" if self.tripod_margin_m > 0 else " (NOT statically stable on a tripod)")
        )


def stand_margins(robot: Robot) -> tuple[float, float]:
    """m, the stand's longitudinal static margin on six feet and on the worse tripod alone."""
    from .kinematics.body import standing_feet
    from .stability import margins

    feet_xy = standing_feet(robot)[:, :2]
    six = margins(feet_xy, np.ones(len(LEG_NAMES), dtype=bool)).longitudinal_m
    tripods = [margins(feet_xy, np.array([name in t for name in LEG_NAMES])).longitudinal_m for t in TRIPODS]
    return float(six), float(min(tripods))


def check_robot(path: str) -> RobotCheck:
    """Load and measure the description at ``path`` (ConfigError, one line, if it is not valid)."""
    from .kinematics.body import max_reach_m, standing_feet
    from .locomotion.walker import walk_mapping

    robot = load_robot(path)
    mapping = walk_mapping("default", robot)
    foot = standing_feet(robot)[0] - robot.mount_xyz[0]
    six, tripod = stand_margins(robot)
    return RobotCheck(
        name=robot.name,
        joints_per_leg=robot.n_joints,
        reach_m=float(np.hypot(foot[0], foot[1])),
        max_reach_m=max_reach_m(robot),
        stand_height_m=float(-standing_feet(robot)[:, 2].max()),  # the hips above the lowest foot
        default_step_length_m=mapping.step_length_m,
        default_lift_m=mapping.lift_gain_m,
        stand_margin_m=six,
        tripod_margin_m=tripod,
        source=str(path),
    )


__all__ = ["TEMPLATES", "RobotCheck", "check_robot", "stand_margins", "template_text"]
