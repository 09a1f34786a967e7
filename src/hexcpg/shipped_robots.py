"""The shipped robots, and ``--robot NAME|FILE.toml`` wherever a robot is taken.

A shipped robot is a description file in ``hexcpg/data`` under a name;
:func:`resolve_robot` takes such a name or the path of a TOML file of your own.
``hexcpg robots`` lists the shipped ones.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from types import MappingProxyType

from .errors import ConfigError
from .legs import N_LEGS
from .robot import Robot, load_robot, parse_robot

# name -> file in hexcpg/data. The thesis's robot is the default (thesis Ch. 2).
SHIPPED_ROBOTS: Mapping[str, str] = MappingProxyType(
    {
        "thesis-hexapod": "default_robot.toml",
        "phantomx-ax12a": "phantomx_ax12a.toml",
        "phantomx-ax18a": "phantomx_ax18a.toml",
        "phantomx-mx28": "phantomx_mx28.toml",
        "xl430-hexapod": "xl430_hexapod.toml",
    }
)
DEFAULT_ROBOT = "thesis-hexapod"
ROBOT_FORMS = "a shipped robot's name (see 'hexcpg robots') or a FILE.toml"


def shipped_robot(name: str) -> Robot:
    """The shipped robot ``name``; ConfigError names the shipped ones (and the nearest)."""
    if name not in SHIPPED_ROBOTS:
        near = difflib.get_close_matches(name, tuple(SHIPPED_ROBOTS), n=1)
        hint = f"did you mean {near[0]!r}? " if near else ""
        raise ConfigError("--robot", name, f"no such robot; {hint}give {ROBOT_FORMS}: {', '.join(SHIPPED_ROBOTS)}")
    import tomllib

    file = SHIPPED_ROBOTS[name]
    text = (resources.files("hexcpg.data") / file).read_text()
    return parse_robot(tomllib.loads(text), f"<hexcpg>/{file}")


def resolve_robot(spec: str | Path | None) -> Robot:
    """The robot for ``--robot``: None (the default), a shipped robot's name, or a TOML file.

    A value ending in ``.toml`` or naming an existing file is a file; anything else is a name.
    """
    if spec is None:
        return shipped_robot(DEFAULT_ROBOT)
    text = str(spec)
    if text.endswith(".toml") or Path(text).is_file() or "/" in text:
        return load_robot(text)
    return shipped_robot(text)


def stand_height_m(robot: Robot) -> float:
    """m, the hips' height above the lowest foot at the stand pose."""
    from .kinematics.body import standing_feet

    return float(-standing_feet(robot)[:, 2].max())


def robot_summary(name: str, robot: Robot) -> dict[str, object]:
    """What ``hexcpg robots`` shows of one robot (with its default stroke and lift, hexcpg.locomotion.scaling)."""
    from .locomotion.scaling import stroke_scale
    from .locomotion.walker import walk_mapping

    models = sorted(set(robot.servo_models))
    mapping = walk_mapping("default", robot)
    return {
        "name": name,
        "legs": N_LEGS,
        "joints_per_leg": len(robot.dh),
        "servos": {m: robot.servo_models.count(m) * N_LEGS for m in models},
        "total_mass_kg": robot.total_mass_kg,
        "stand_height_m": stand_height_m(robot),
        "stroke_scale": stroke_scale(robot),
        "default_step_length_m": mapping.step_length_m,
        "default_lift_m": mapping.lift_gain_m,
        "source": robot.source,
    }


def robot_line(name: str, robot: Robot) -> str:
    """One line of ``hexcpg robots``: legs, joints, servos, mass, stand height, default stroke and lift."""
    from .locomotion.walker import walk_mapping

    mapping = walk_mapping("default", robot)
    servos = ", ".join(f"{robot.servo_models.count(m) * N_LEGS} x {m}" for m in sorted(set(robot.servo_models)))
    return (
        f"{name}: {N_LEGS} legs x {len(robot.dh)} joints, {servos}, {robot.total_mass_kg:.3f} kg, "
        f"stands {1e3 * stand_height_m(robot):.1f} mm, default stroke {1e3 * mapping.step_length_m:.1f} mm "
        f"and lift {1e3 * mapping.lift_gain_m:.1f} mm ({robot.source})"
    )
