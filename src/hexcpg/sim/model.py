"""The robot and its scenes as MuJoCo compiles them, generated from the robot description.

:func:`robot_spec` is the export's robot (:mod:`hexcpg.export.mjcf`, built with
:class:`mujoco.MjSpec`: a free body and six legs of 3 or 4 bodies, one per DH row, each
joint's servo from the catalogue) with what only the simulation needs: solver caps, the
feet's contact stiffness and the sensors. :func:`add_terrain` puts a ground under it:
flat, an inclined plane, or a seeded heightfield. :func:`build_model` compiles both; the
simulation and ``hexcpg export --mjcf`` so run one model.

The 24.2 kg battery of Table 2.3 cannot ride on a robot of 24 AX-12As (1.5 N m each);
the model is powered through a tether, so the battery is not on board.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from ..errors import ConfigError, ParameterError
from ..export import mjcf as export_mjcf
from ..export.geometry import BODY_NAME, joint_names
from ..export.mjcf import standing_height_m as standing_height_m  # the base at the stand (re-exported)
from ..legs import LEG_NAMES
from ..robot import Robot

# 5 ms: two physics steps per 100 Hz tick. The servo (kp 10 N m/rad on ~6e-3 kg m^2)
# rings at ~40 rad/s, so omega dt = 0.2; contacts use solref 0.01 = 2 dt, MuJoCo's
# minimum. Walking speed and height agree with 2 ms to 0.1 mm/s and 0.1 mm (measured).
TIMESTEP_S = export_mjcf.TIMESTEP_S
FOOT_SOLREF_S = 0.01
# Newton solver caps (MuJoCo's defaults are 100 and 50): the walk's speed, height and
# slope speed are unchanged to 0.1 mm/s with them, and it runs ~15 % faster (measured).
SOLVER_ITERATIONS = 20
SOLVER_LS_ITERATIONS = 8
FLOOR_RGBA = [0.25, 0.3, 0.4, 1.0]  # multiplies the grid's checker texture
BASE_BODY = "base"  # the free body and its box: the export's "body", renamed as the simulation has always named it
# Rough terrain: a square heightfield this wide (m) with cells this size (m).
ROUGH_SIZE_M = 12.0
ROUGH_CELL_M = 0.04
ROUGH_CORRELATION_M = 0.08  # bump width (smoothing length)
MAX_SLOPE_DEG = 45.0  # steeper than this the servos cannot hold the robot; 90 is a wall


@dataclass(frozen=True)
class Terrain:
    """A scene's ground: ``flat``, ``slope`` (angle, uphill direction) or ``rough``."""

    kind: str = "flat"
    slope_rad: float = 0.0
    direction_rad: float = 0.0
    bump_height_m: float = 0.0

    @property
    def spec(self) -> str:
        if self.kind == "slope":
            return f"slope:{math.degrees(self.slope_rad):g}:{math.degrees(self.direction_rad):g}"
        if self.kind == "rough":
            return f"rough:{self.bump_height_m:g}"
        return "flat"

    def height(self, x: float, y: float) -> float:
        """Nominal ground height at (x, y) (the plane; 0 for rough terrain's mean)."""
        if self.kind != "slope":
            return 0.0
        u = math.cos(self.direction_rad) * x + math.sin(self.direction_rad) * y
        return u * math.tan(self.slope_rad)


TERRAIN_FORMS = "flat, slope:DEG[:DIR_DEG] or rough:HEIGHT_M"


def parse_terrain(spec: str) -> Terrain:
    """``flat``, ``slope:DEG[:DIR_DEG]`` (uphill towards DIR, 0 = +x) or ``rough:HEIGHT_M``."""
    parts = str(spec).strip().lower().split(":")
    try:
        nums = [float(v) for v in parts[1:]]
    except ValueError:
        raise ParameterError("terrain", spec, TERRAIN_FORMS) from None
    if parts == ["flat"]:
        return Terrain()
    if parts[0] == "slope" and len(nums) in (1, 2):
        deg, direction = nums[0], (nums[1] if len(nums) == 2 else 0.0)
        if not (math.isfinite(deg) and math.isfinite(direction)) or not 0.0 <= deg < 90.0:
            raise ParameterError("terrain", spec, "slope:DEG with 0 <= DEG < 90 (degrees)")
        if deg > MAX_SLOPE_DEG:
            raise ParameterError(
                "terrain", spec, f"slope:DEG with DEG <= {MAX_SLOPE_DEG:g} (the servos cannot hold more)"
            )
        return Terrain("slope", math.radians(deg), math.radians(direction))
    if parts[0] == "rough" and len(nums) == 1:
        h = nums[0]
        if not math.isfinite(h) or not 0.0 < h <= 0.1:
            raise ParameterError("terrain", spec, "rough:HEIGHT_M with 0 < HEIGHT_M <= 0.1 (metres)")
        return Terrain("rough", bump_height_m=h)
    raise ParameterError("terrain", spec, TERRAIN_FORMS)


def robot_spec(robot: Robot) -> mujoco.MjSpec:
    """The robot as the simulation runs it: the export's :func:`hexcpg.export.mjcf.robot_spec`
    (bodies from the DH rows, each joint's servo from the catalogue) with the solver caps,
    the feet's contact stiffness and the sensors (joint angles, actuator torques, foot
    touch, the IMU's orientation, rate and acceleration)."""
    if not (np.all(np.isfinite(robot.mount_xyz)) and robot.total_mass_kg > 0):
        raise ConfigError(robot.source, "robot", "cannot build a model from non-finite mounts or zero mass")
    spec = export_mjcf.robot_spec(robot)
    spec.body(BODY_NAME).name = spec.geom(BODY_NAME).name = BASE_BODY
    spec.option.iterations = SOLVER_ITERATIONS
    spec.option.ls_iterations = SOLVER_LS_ITERATIONS
    joints = joint_names(robot)
    for leg in LEG_NAMES:
        spec.geom(f"{leg}_foot").solref = [FOOT_SOLREF_S, 1.0]
    obj, sens = mujoco.mjtObj, mujoco.mjtSensor
    for jn in joints:
        spec.add_sensor(name=f"{jn}_pos", type=sens.mjSENS_JOINTPOS, objtype=obj.mjOBJ_JOINT, objname=jn)
    for jn in joints:
        spec.add_sensor(name=f"{jn}_load", type=sens.mjSENS_ACTUATORFRC, objtype=obj.mjOBJ_ACTUATOR, objname=jn)
    for leg in LEG_NAMES:
        spec.add_sensor(name=f"{leg}_touch", type=sens.mjSENS_TOUCH, objtype=obj.mjOBJ_SITE, objname=f"{leg}_foot")
    for name, kind in (
        ("imu_quat", sens.mjSENS_FRAMEQUAT),
        ("imu_gyro", sens.mjSENS_GYRO),
        ("imu_acc", sens.mjSENS_ACCELEROMETER),
    ):
        spec.add_sensor(name=name, type=kind, objtype=obj.mjOBJ_SITE, objname="imu")
    return spec


def robot_xml(robot: Robot) -> str:
    """The simulation's robot as MJCF (:func:`robot_spec`, written by :func:`hexcpg.export.mjcf.spec_xml`)."""
    return export_mjcf.spec_xml(robot_spec(robot))


def rough_heights(bump_height_m: float, seed: int, n: int) -> np.ndarray:
    """(n, n) heights in [0, 1] x ``bump_height_m``: smoothed seeded noise, max - min = bump."""
    rng = np.random.default_rng(seed)
    z = rng.normal(size=(n, n))
    width = max(1, int(round(ROUGH_CORRELATION_M / ROUGH_CELL_M)))
    kernel = np.ones(2 * width + 1) / (2 * width + 1)
    for axis in (0, 1):
        z = np.apply_along_axis(lambda v: np.convolve(np.pad(v, width, mode="wrap"), kernel, "valid"), axis, z)
    z = (z - z.min()) / (z.max() - z.min())
    return z


def add_terrain(spec: mujoco.MjSpec, terrain: Terrain, seed: int = 0) -> None:
    """Put ``terrain``'s ground (a geom ``floor``), a light and the view settings into ``spec``."""
    export_mjcf.add_scenery(spec)
    spec.visual.headlight.diffuse = [0.7, 0.7, 0.7]
    spec.visual.headlight.ambient = [0.4, 0.4, 0.4]
    spec.visual.headlight.specular = [0.1, 0.1, 0.1]
    spec.visual.global_.offwidth, spec.visual.global_.offheight = 1280, 960
    # the floor's tint: the colour the scene's floor has always had (the videos' contrast is tuned to it)
    floor = spec.worldbody.add_geom(name="floor", material="grid", contype=1, conaffinity=1, rgba=FLOOR_RGBA)
    if terrain.kind == "rough":
        n = int(round(ROUGH_SIZE_M / ROUGH_CELL_M)) + 1
        half = ROUGH_SIZE_M / 2
        h = np.round(rough_heights(terrain.bump_height_m, seed, n), 5)
        spec.add_hfield(
            name="terrain", nrow=n, ncol=n, size=[half, half, terrain.bump_height_m, 0.05], userdata=h.ravel()
        )
        floor.type, floor.hfieldname = mujoco.mjtGeom.mjGEOM_HFIELD, "terrain"
        floor.pos = [0.0, 0.0, -terrain.bump_height_m / 2]  # the field spans [0, bump]: its mean height ~0
        return
    floor.type, floor.size = mujoco.mjtGeom.mjGEOM_PLANE, [0.0, 0.0, 0.05]
    if terrain.kind == "slope":  # turned about the horizontal axis across the uphill direction
        axis = np.array([-math.sin(terrain.direction_rad), math.cos(terrain.direction_rad), 0.0])
        quat = np.empty(4)
        mujoco.mju_axisAngle2Quat(quat, axis, -terrain.slope_rad)
        floor.quat = quat


def build_model(robot: Robot, terrain: Terrain, seed: int = 0) -> mujoco.MjModel:
    """The compiled scene with the robot in it."""
    spec = robot_spec(robot)
    add_terrain(spec, terrain, seed)
    try:
        return spec.compile()
    except ValueError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else "MuJoCo refused it"
        raise ConfigError(robot.source, "(model)", f"cannot become a valid MJCF: {first}") from None
