"""The robot description: legs, mounts, limits, masses and servos, loaded from TOML.

:func:`load_robot` reads a TOML file (the shipped default when no path is given),
validates every value, and returns a frozen :class:`Robot`. A bad file raises
:class:`~hexcpg.errors.ConfigError` naming the file, the key and what is allowed.

Angles are stored in radians, lengths in metres. The file may give angles in degrees
under keys ending in ``_deg``; they are converted on load.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal, overload

import numpy as np

from .errors import ConfigError
from .inputs import MAX_INT, load_toml
from .kinematics.dh import foot_position_leg
from .legs import LEG_NAMES, N_LEGS
from .servos import servo_catalogue, servo_model

N_JOINTS = 4  # the thesis's legs (Table 2.4); a description may give 3 or 4 (JOINTS_PER_LEG)
JOINTS_PER_LEG = (3, 4)  # coxa-femur-tibia legs, or the thesis's 4-joint legs
DEFAULT_ROBOT_FILE = "default_robot.toml"
DEFAULT_SERVO_MODEL = "AX-12A"  # thesis Table 2.1: every joint is an AX-12A
ORTHONORMAL_TOL = 1e-6
# Sanity bounds of a description (an AX-12A hexapod is ~0.3 m and ~2.5 kg): beyond them a
# value is a typo or a unit slip (mm for m, g for kg), refused naming file and key.
MAX_LINK_LENGTH_M = 0.5  # one DH length
MIN_LEG_REACH_M = 0.02  # sum of one leg's DH lengths: a leg of zero length cannot step
# The femur (joint 2's link) and the last link carry the foot: one shorter than this puts the
# foot (nearly) on a joint's axis, and the leg cannot lift or step. A floor against typos, not a
# design rule: the shipped robots' femurs and last links are 52 mm or longer.
MIN_CARRYING_LINK_M = 0.01
MAX_BODY_SIZE_M = 2.0  # E, L, W (Fig. 2.20)
MAX_BODY_MASS_KG = 20.0
MIN_LINK_MASS_KG = 1e-3  # MuJoCo needs a mass on every moving body; the AX-12A alone is 54.6 g
MAX_LINK_MASS_KG = 2.0
MIN_MOUNT_SPACING_M = 0.02  # two legs closer than this share a mount (their servos overlap)
MAX_TOML_INT = MAX_INT  # TOML 1.0's integers are 64-bit; Python's tomllib reads any size
MAX_ARRAY_INT = 2**31 - 1  # an integer array (IDs, directions) is cast to int only inside this
GRAVITY_MPS2 = 9.81
STAND_FEET_DOWN = 3  # a tripod stance: the fewest feet that carry the body while walking
# Keys each table may hold (unknown keys are refused with the nearest valid one).
TOP_KEYS = ("name", "description", "body", "leg", "servos", "mounts", "poses")
BODY_KEYS = ("E_m", "L_m", "W_m", "mass_kg")
LEG_KEYS = (
    "dh",
    "standing_q_deg",
    "standing_q_rad",
    "lower_deg",
    "lower_rad",
    "upper_deg",
    "upper_rad",
    "velocity_limit_rad_s",
    "link_mass_kg",
    "link_inertia_kg_m2",
)
DH_KEYS = ("d_m", "a_m", "alpha_deg", "alpha_rad")
SERVO_KEYS = ("id", "direction", "zero_deg", "zero_rad", "model", "protocol")
MOUNT_KEYS = ("xyz_m", "rotation", "yaw_deg")


def _unpickle_robot(state: dict[str, Any]) -> Robot:
    return Robot(**{**state, "poses": MappingProxyType(state["poses"])})


@dataclass(frozen=True)
class DHRow:
    """One standard DH row, Rz(theta) Tz(d) Tx(a) Rx(alpha); theta is the joint angle."""

    d_m: float
    a_m: float
    alpha_rad: float


@dataclass(frozen=True)
class Robot:
    """A six-legged robot with identical legs of 3 or 4 revolute joints (``n = len(dh)``).

    Attributes
    ----------
    name : a label.
    dh : the DH rows of one leg, joint 1 outwards (Table 2.4 for the thesis's 4 joints).
    mount_xyz : (6, 3) m, each leg's frame-0 origin in the body frame.
    mount_rot : (6, 3, 3), each leg's frame-0 axes in the body frame (columns).
    standing_q : (n,) rad, the stand pose of every leg.
    lower, upper : (n,) rad, joint position limits.
    velocity_limit : (n,) rad/s.
    body_mass_kg : the body without legs.
    link_mass_kg : (n,) kg per link, joint 1 outwards.
    servo_id, servo_direction : (6, n) int.
    servo_zero : (6, n) rad, the joint angle at the servo's centre tick.
    E_m, L_m, W_m : the body dimensions of Fig. 2.20 that gave the mounts.
    source : where the description came from.
    servo_models : per joint, the servo catalogue's model name (``hexcpg.servos``).
    poses : named poses of every leg, (n,) rad each; ``"stand"`` is ``standing_q``.
    link_inertia_kg_m2 : (n, 3) kg m^2, each link's principal moments about its centre (the
        middle of the link, axes of its DH frame), or None: a solid rod of the link's mass.
    """

    name: str
    dh: tuple[DHRow, ...]
    mount_xyz: np.ndarray
    mount_rot: np.ndarray
    standing_q: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    velocity_limit: np.ndarray
    body_mass_kg: float
    link_mass_kg: np.ndarray
    servo_id: np.ndarray
    servo_direction: np.ndarray
    servo_zero: np.ndarray
    E_m: float
    L_m: float
    W_m: float
    source: str
    servo_models: tuple[str, ...] = (DEFAULT_SERVO_MODEL,) * N_JOINTS
    poses: Mapping[str, np.ndarray] = field(default_factory=lambda: MappingProxyType({}))
    link_inertia_kg_m2: np.ndarray | None = None

    def __reduce__(self) -> tuple[Any, tuple[dict[str, Any]]]:
        """Pickled with its poses as a plain dict (a read-only mapping does not pickle): a robot
        crosses to another process (the bag recorder, hexcpg.io.bag_recorder)."""
        state = {f.name: getattr(self, f.name) for f in fields(self)}
        state["poses"] = dict(self.poses)
        return _unpickle_robot, (state,)

    @property
    def n_joints(self) -> int:
        """Joints per leg (3 or 4)."""
        return len(self.dh)

    @property
    def total_mass_kg(self) -> float:
        return float(self.body_mass_kg + N_LEGS * self.link_mass_kg.sum())

    def mount_transform(self, leg: int) -> np.ndarray:
        """(4, 4) homogeneous transform from leg ``leg``'s frame 0 to the body frame."""
        t = np.eye(4)
        t[:3, :3] = self.mount_rot[leg]
        t[:3, 3] = self.mount_xyz[leg]
        return t


def require_four_joint_legs(robot: Robot, what: str) -> None:
    """Refuse a robot whose legs are not 4-joint: ``what`` (the controller, the simulation) needs them.

    The description, kinematics, tracking laws and export take 3- or 4-joint legs; the
    control-tick kernel, the mapping and the MuJoCo backend are still written for the
    thesis's 4 joints (issue 12).
    """
    if robot.n_joints != N_JOINTS:
        raise ConfigError(
            robot.source,
            "leg.dh",
            f"{what} needs 4-joint legs so far, this robot's have {robot.n_joints} "
            "(hexcpg walk, sim, robot, emulate, log, compare, export and robots take any)",
        )


def thesis_mounts(E: float, L: float, W: float) -> tuple[np.ndarray, np.ndarray]:
    """Mount origins (6, 3) and rotations (6, 3, 3) of eqs. 2.10-2.15 in hexcpg's frame.

    The thesis puts L1 at (x_b, y_b) = (E/2, L/2) with x_b to the left and y_b forward,
    and turns the right legs by pi. In hexcpg's body frame (x forward, y left, z up)
    that is L1 at (L/2, E/2); every leg's x_0 points outwards, its z_0 up.
    """
    xy = {
        "L1": (L / 2, E / 2),
        "L2": (0.0, W / 2),
        "L3": (-L / 2, E / 2),
        "R3": (-L / 2, -E / 2),
        "R2": (0.0, -W / 2),
        "R1": (L / 2, -E / 2),
    }
    xyz = np.array([[*xy[name], 0.0] for name in LEG_NAMES])
    rot = np.empty((N_LEGS, 3, 3))
    for i, name in enumerate(LEG_NAMES):
        yaw = math.pi / 2 if name.startswith("L") else -math.pi / 2
        c, s = math.cos(yaw), math.sin(yaw)
        rot[i] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    return xyz, np.round(rot, 15)


class _Reader:
    """Typed access to a parsed TOML table; every failure names file and key."""

    def __init__(self, path: str, table: dict[str, Any], prefix: str = ""):
        self.path, self.table, self.prefix = path, table, prefix

    def fail(self, key: str, allowed: str) -> ConfigError:
        return ConfigError(self.path, self.prefix + key, allowed)

    def only(self, allowed: tuple[str, ...]) -> None:
        """Refuse a key not in ``allowed``: a typo must not silently drop an override."""
        for key in self.table:
            if key not in allowed:
                near = difflib.get_close_matches(str(key), allowed, n=1)
                hint = f" (did you mean {near[0]!r}?)" if near else ""
                raise self.fail(str(key), f"unknown key; allowed: {', '.join(allowed)}{hint}")

    @overload
    def sub(self, key: str, required: Literal[True] = ...) -> _Reader: ...
    @overload
    def sub(self, key: str, required: bool) -> _Reader | None: ...
    def sub(self, key: str, required: bool = True) -> _Reader | None:
        value = self.table.get(key)
        if value is None and not required:
            return None
        if not isinstance(value, dict):
            raise self.fail(key, "a table is required")
        return _Reader(self.path, value, f"{self.prefix}{key}.")

    def number(self, key: str, low: float = -math.inf, low_open: bool = False, high: float = math.inf) -> float:
        value = self.table.get(key)
        if isinstance(value, int) and not isinstance(value, bool) and abs(value) > MAX_TOML_INT:
            raise self.fail(key, f"a finite number is required, got an integer of {len(str(abs(value)))} digits")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise self.fail(key, f"a finite number is required, got {value!r}")
        if value < low or (low_open and value == low):
            raise self.fail(key, f"must be {'>' if low_open else '>='} {low:g}, got {value!r}")
        if value > high:
            raise self.fail(key, f"must be <= {high:g} (a unit slip?), got {value!r}")
        return float(value)

    def array(self, key: str, shape: tuple[int, ...], kind: type = float) -> np.ndarray:
        value = self.table.get(key)
        if _depth(value) > len(shape):
            raise self.fail(key, f"an array nested {len(shape)} deep (shape {shape}), got one nested deeper")
        try:
            a = np.array(value, dtype=float)
        except (TypeError, ValueError, OverflowError):  # OverflowError: an integer beyond a float
            raise self.fail(key, f"a numeric array of shape {shape} is required") from None
        if a.shape != shape or not np.all(np.isfinite(a)):
            raise self.fail(key, f"a finite array of shape {shape} is required, got shape {a.shape}")
        if kind is int:
            if not np.all((a == np.round(a)) & (np.abs(a) <= MAX_ARRAY_INT)):  # checked before the cast
                raise self.fail(key, f"integers in -{MAX_ARRAY_INT}..{MAX_ARRAY_INT} are required")
            return a.astype(int)
        return a

    def angles(self, key: str, shape: tuple[int, ...]) -> np.ndarray:
        """An angle array given as ``key_deg`` (degrees) or ``key_rad`` (radians)."""
        has_deg, has_rad = f"{key}_deg" in self.table, f"{key}_rad" in self.table
        if has_deg == has_rad:
            raise self.fail(f"{key}_deg", f"give exactly one of {key}_deg or {key}_rad")
        if has_deg:
            rad: np.ndarray = np.radians(self.array(f"{key}_deg", shape))
            return rad
        return self.array(f"{key}_rad", shape)


def _depth(value: object) -> int:
    """How deeply lists nest in ``value`` (0 for a scalar), without recursion; stops past 8."""
    depth, level = 0, [value]
    while depth <= 8 and any(isinstance(v, list) for v in level):
        level = [v for item in level if isinstance(item, list) for v in item]
        depth += 1
    return depth


def _rotation(reader: _Reader, key: str) -> np.ndarray:
    rot = reader.array(key, (3, 3))
    if not np.allclose(rot @ rot.T, np.eye(3), atol=ORTHONORMAL_TOL) or np.linalg.det(rot) < 0:
        raise reader.fail(key, "must be a proper rotation (orthonormal rows, determinant +1)")
    return rot


def _dh_rows(leg: _Reader) -> tuple[DHRow, ...]:
    rows = leg.table.get("dh")
    if not isinstance(rows, list) or len(rows) not in JOINTS_PER_LEG:
        raise leg.fail("dh", "a list of 3 or 4 tables {d_m, a_m, alpha_deg}, one per joint, is required")
    out = []
    for j, row in enumerate(rows):
        if not isinstance(row, dict):
            raise leg.fail(f"dh[{j}]", "a table {d_m, a_m, alpha_deg} is required")
        r = _Reader(leg.path, row, f"{leg.prefix}dh[{j}].")
        r.only(DH_KEYS)
        alpha = r.angles("alpha", ())
        d = r.number("d_m", 0.0, high=MAX_LINK_LENGTH_M)
        a = r.number("a_m", 0.0, high=MAX_LINK_LENGTH_M)
        out.append(DHRow(d, a, float(alpha)))
    if sum(row.d_m + row.a_m for row in out) < MIN_LEG_REACH_M:
        raise leg.fail("dh", f"the leg's lengths must add up to >= {MIN_LEG_REACH_M:g} m (a leg that can step)")
    for j in (1, len(out) - 1):  # the femur and the last link carry the foot
        if math.hypot(out[j].d_m, out[j].a_m) < MIN_CARRYING_LINK_M:
            raise leg.fail(
                f"dh[{j}].a_m",
                f"the {'femur' if j == 1 else 'last link'} carries the foot: its length sqrt(d_m^2 + a_m^2) "
                f"must be >= {MIN_CARRYING_LINK_M:g} m, got {math.hypot(out[j].d_m, out[j].a_m):g} m",
            )
    return tuple(out)


def _dh_transform(row: DHRow, theta: float) -> np.ndarray:
    """Rz(theta) Tz(d) Tx(a) Rx(alpha), standard DH (the same as hexcpg.kinematics)."""
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(row.alpha_rad), math.sin(row.alpha_rad)
    return np.array(
        [
            [ct, -st * ca, st * sa, row.a_m * ct],
            [st, ct * ca, -ct * sa, row.a_m * st],
            [0.0, sa, ca, row.d_m],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def stand_torque_nm(robot: Robot) -> float:
    """A lower bound of the joint-2 torque that holds the stand on three feet, N m.

    The weight shared by STAND_FEET_DOWN feet, times the horizontal distance from joint 2
    (the femur of a 3- or 4-joint leg) to the foot (leg frame 0, z up), at the stand pose;
    the links' own weight adds to it.
    """
    t = np.eye(4)
    origins = []
    for row, q in zip(robot.dh, robot.standing_q):
        origins.append(t[:3, 3].copy())
        t = t @ _dh_transform(row, float(q))
    joint2, foot = origins[1], t[:3, 3]
    lever = float(np.hypot(*(foot[:2] - joint2[:2])))
    return robot.total_mass_kg * GRAVITY_MPS2 / STAND_FEET_DOWN * lever


def _check_physics(robot: Robot, top: _Reader) -> None:
    """Refuse a robot its joint-2 servos cannot hold up, and legs that share a mount."""
    gap = np.linalg.norm(robot.mount_xyz[:, None, :] - robot.mount_xyz[None, :, :], axis=-1)
    gap[np.diag_indices(N_LEGS)] = np.inf
    i, j = np.unravel_index(int(np.argmin(gap)), gap.shape)
    if gap[i, j] < MIN_MOUNT_SPACING_M:
        raise top.fail(
            "mounts",
            f"{LEG_NAMES[i]} and {LEG_NAMES[j]} are {1e3 * gap[i, j]:.1f} mm apart: two legs on one mount "
            f"(at least {1e3 * MIN_MOUNT_SPACING_M:g} mm apart)",
        )
    torque = stand_torque_nm(robot)
    servo = servo_model(robot.servo_models[1])  # joint 2's servo, from the catalogue
    if torque > servo.stall_torque_nm:
        raise top.fail(
            "body.mass_kg",
            f"a robot of {robot.total_mass_kg:.2f} kg needs at least {torque:.2f} N m at joint 2 to stand on "
            f"{STAND_FEET_DOWN} feet, above the {servo.name}'s {servo.stall_torque_nm:g} N m stall torque: "
            "lighten it, shorten the legs or take a stronger servo",
        )


def _servo_models(servos: _Reader, n: int) -> tuple[str, ...]:
    """``servos.model``: one catalogue name for every joint, or a list of one per joint (default AX-12A)."""
    value = servos.table.get("model", DEFAULT_SERVO_MODEL)
    names = [value] * n if isinstance(value, str) else value
    catalogue = servo_catalogue()
    if not isinstance(names, list) or len(names) != n or not all(isinstance(m, str) for m in names):
        raise servos.fail("model", f"a servo model name or a list of {n} names (one per joint) is required")
    for name in names:
        if name not in catalogue:
            near = difflib.get_close_matches(name, tuple(catalogue), n=1)
            hint = f"did you mean {near[0]!r}? " if near else ""
            raise servos.fail("model", f"unknown servo model {name!r}; {hint}choose from {', '.join(catalogue)}")
    return tuple(names)


def parse_robot(data: dict[str, Any], source: str) -> Robot:
    """A validated :class:`Robot` from a parsed TOML document."""
    top = _Reader(source, data)
    top.only(TOP_KEYS)
    name = data.get("name", "robot")
    if not isinstance(name, str):
        raise top.fail("name", "a string is required")
    body, leg, servos = top.sub("body"), top.sub("leg"), top.sub("servos")
    body.only(BODY_KEYS)
    leg.only(LEG_KEYS)
    servos.only(SERVO_KEYS)
    dh = _dh_rows(leg)
    n = len(dh)
    E, L, W = (body.number(k, 0.0, True, MAX_BODY_SIZE_M) for k in ("E_m", "L_m", "W_m"))
    mount_xyz, mount_rot = thesis_mounts(E, L, W)
    mounts = top.sub("mounts", required=False)
    if mounts is not None:
        for key in mounts.table:
            if key.upper() not in LEG_NAMES:
                raise mounts.fail(key, f"unknown leg; choose one of {', '.join(LEG_NAMES)}")
            m = mounts.sub(key)
            m.only(MOUNT_KEYS)
            i = LEG_NAMES.index(key.upper())
            mount_xyz[i] = m.array("xyz_m", (3,))
            if "yaw_deg" in m.table:
                if "rotation" in m.table:
                    raise m.fail("yaw_deg", "give rotation or yaw_deg, not both")
                yaw = math.radians(m.number("yaw_deg"))
                c, s_ = math.cos(yaw), math.sin(yaw)
                mount_rot[i] = np.round([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]], 15)
            else:
                mount_rot[i] = _rotation(m, "rotation")
    lower, upper = leg.angles("lower", (n,)), leg.angles("upper", (n,))
    bad = np.flatnonzero(lower >= upper)
    if bad.size:
        raise leg.fail("lower_deg", f"joint {bad[0] + 1}: lower limit must be below the upper limit")
    standing = leg.angles("standing_q", (n,))
    bad = np.flatnonzero((standing < lower) | (standing > upper))
    if bad.size:
        raise leg.fail("standing_q_deg", f"joint {bad[0] + 1}: must lie inside [lower, upper]")
    vel = leg.array("velocity_limit_rad_s", (n,))
    if np.any(vel <= 0):
        raise leg.fail("velocity_limit_rad_s", "every limit must be > 0")
    link_mass = leg.array("link_mass_kg", (n,))
    if np.any(link_mass < MIN_LINK_MASS_KG) or np.any(link_mass > MAX_LINK_MASS_KG):
        raise leg.fail(
            "link_mass_kg",
            f"every mass must be in [{MIN_LINK_MASS_KG:g}, {MAX_LINK_MASS_KG:g}] kg, got {link_mass.tolist()}",
        )
    link_inertia = None
    if "link_inertia_kg_m2" in leg.table:
        link_inertia = leg.array("link_inertia_kg_m2", (n, 3))
        # principal moments of a real body: positive, and each at most the sum of the other two
        ok = np.all(link_inertia > 0, axis=1) & np.all(
            link_inertia <= link_inertia.sum(axis=1, keepdims=True) - link_inertia + 1e-15, axis=1
        )
        if not np.all(ok):
            j = int(np.flatnonzero(~ok)[0])
            raise leg.fail(
                "link_inertia_kg_m2", f"joint {j + 1}: principal moments must be > 0 and each <= the sum of the others"
            )
    shape = (N_LEGS, n)
    ids_read = servos.array("id", shape)  # as floats: an ID beyond any integer type is refused, not cast
    if (
        np.any((ids_read < 0) | (ids_read > 252) | (ids_read != np.round(ids_read)))
        or len(set(ids_read.ravel())) != ids_read.size
    ):
        raise servos.fail(
            "id", f"{ids_read.size} distinct whole-number Dynamixel IDs in 0..252 (one per servo on the bus)"
        )
    ids = ids_read.astype(int)
    direction = servos.array("direction", shape, int)
    if not np.all(np.abs(direction) == 1):
        raise servos.fail("direction", "every direction must be +1 or -1")
    zero = servos.angles("zero", shape)
    models = _servo_models(servos, n)
    if "protocol" in servos.table:
        protocol = servos.number("protocol")
        for model_name in sorted(set(models)):
            spoken = servo_model(model_name).protocol
            if spoken != protocol:
                raise servos.fail(
                    "protocol", f"{model_name} speaks Protocol {spoken:g}, not {protocol:g} (hexcpg.servos)"
                )
    # Every joint limit must be a position the servo can reach about its zero.
    for j, model_name in enumerate(models):
        model = servo_model(model_name)
        half = model.position_range_rad / 2
        reach = np.abs(np.stack([lower[j] - zero[:, j], upper[j] - zero[:, j]])) > half + 1e-9
        if np.any(reach):
            i = int(np.argwhere(reach)[0][1])
            raise servos.fail(
                "zero_deg",
                f"{LEG_NAMES[i]} joint {j + 1}: limits must lie within +-{math.degrees(half):g} deg of the "
                f"servo zero ({model.name} range 0-{model.position_range_deg:g} deg)",
            )
    poses = _poses(top, standing, lower, upper)
    robot = Robot(
        name=name,
        dh=dh,
        mount_xyz=mount_xyz,
        mount_rot=mount_rot,
        standing_q=standing,
        lower=lower,
        upper=upper,
        velocity_limit=vel,
        body_mass_kg=body.number("mass_kg", 0.0, True, MAX_BODY_MASS_KG),
        link_mass_kg=link_mass,
        servo_id=ids,
        servo_direction=direction,
        servo_zero=zero,
        E_m=E,
        L_m=L,
        W_m=W,
        source=source,
        servo_models=models,
        poses=poses,
        link_inertia_kg_m2=link_inertia,
    )
    # A leg that cannot reach the ground at its stand pose: every foot must be below its hip.
    rows = [(r.d_m, r.a_m, r.alpha_rad) for r in dh]
    foot_z = [float((mount_rot[i] @ foot_position_leg(standing, rows))[2]) for i in range(N_LEGS)]
    if max(foot_z) >= 0:
        raise leg.fail("standing_q_deg", "the feet must be below the hips at the stand pose (z < 0 in the body frame)")
    _check_physics(robot, top)
    return robot


def _poses(top: _Reader, standing: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> Mapping[str, np.ndarray]:
    """``[poses]``: named leg poses (``NAME_deg`` or ``NAME_rad``), each within the limits; plus ``stand``."""
    poses = {"stand": standing}
    table = top.sub("poses", required=False)
    if table is not None:
        for key in table.table:
            base, _, unit = key.rpartition("_")
            if unit not in ("deg", "rad") or not base:
                raise table.fail(key, "a pose is NAME_deg or NAME_rad = one angle per joint")
            if base == "stand":
                raise table.fail(key, "the stand pose is leg.standing_q_deg; name this pose otherwise")
            q = table.angles(base, standing.shape)
            bad = np.flatnonzero((q < lower) | (q > upper))
            if bad.size:
                raise table.fail(key, f"joint {bad[0] + 1}: must lie inside [lower, upper]")
            poses[base] = q
    return MappingProxyType(poses)


def load_robot(path: str | Path | None = None) -> Robot:
    """The robot described by the TOML file ``path``; the shipped default when None."""
    if path is None:
        ref = resources.files("hexcpg.data") / DEFAULT_ROBOT_FILE
        return parse_robot(tomllib.loads(ref.read_text()), f"<hexcpg>/{DEFAULT_ROBOT_FILE}")
    p = Path(path)
    data = load_toml(p, "a robot description")  # size, text, nesting, integer limits (hexcpg.inputs)
    return parse_robot(data, str(p))
