"""Default stroke and lift for any robot, scaled from the thesis robot's by reach and servo speed.

The thesis tuned its stroke (Table 5.2: r = 70 mm) and hexcpg its lift (30 mm,
:data:`~hexcpg.locomotion.walker.DEFAULT_LIFT_GAIN_M`) for one leg of 24 AX-12As. A robot
with other legs or servos gets both multiplied by

    scale = (reach / reach_thesis) x min(1, speed / speed_AX-12A)

* ``reach`` (m) is the stretched leg's length, :func:`hexcpg.kinematics.body.max_reach_m`
  (the sum of ``|a| + |d|`` over its DH rows): a step is a share of what the leg spans, so
  geometrically similar legs take similar steps (0.3247 m for the thesis leg).
* ``speed`` (rad/s) is the slowest joint servo's no-load speed from the catalogue: a swing
  returns the foot over the stroke and lifts it in the same swing time, so a slower servo
  needs a proportionally shorter stroke and lower lift to keep up. A faster servo does not
  lengthen the step (the leg's workspace, not the servo, bounds it then).

For the thesis robot the scale is exactly 1 (the same DH rows and servos), so its defaults
are unchanged. ``hexcpg robots --json`` prints each shipped robot's scale and defaults.
"""

from __future__ import annotations

from ..kinematics.body import max_reach_m
from ..kinematics.dh import thesis_dh_rows
from ..robot import DEFAULT_SERVO_MODEL, Robot
from ..servos import servo_model

# m, the thesis leg stretched (Table 2.4 rows, Table 5.3 lengths), summed as
# hexcpg.kinematics.body.max_reach_m sums a robot's: 0.067 + 0.0605 + (0.0225 + 0.062) + 0.1127.
THESIS_LEG_REACH_M = float(sum(abs(a) + abs(d) for d, a, _ in thesis_dh_rows()))
# rad/s, the thesis robot's servo's no-load speed (its AX-12A's catalogue entry: Table 2.1, 59 rpm)
THESIS_NO_LOAD_SPEED_RAD_S = servo_model(DEFAULT_SERVO_MODEL).no_load_speed_rad_s


def slowest_servo_rad_s(robot: Robot) -> float:
    """rad/s, the lowest no-load speed among the leg's joint servos (catalogue entries)."""
    return min(servo_model(name).no_load_speed_rad_s for name in robot.servo_models)


def stroke_scale(robot: Robot) -> float:
    """The factor on the thesis robot's stroke and lift for ``robot`` (module docstring); 1 for the thesis robot."""
    reach = max_reach_m(robot) / THESIS_LEG_REACH_M
    speed = min(1.0, slowest_servo_rad_s(robot) / THESIS_NO_LOAD_SPEED_RAD_S)
    return reach * speed


__all__ = ["THESIS_LEG_REACH_M", "THESIS_NO_LOAD_SPEED_RAD_S", "slowest_servo_rad_s", "stroke_scale"]
