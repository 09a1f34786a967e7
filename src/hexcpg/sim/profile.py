"""Servo profiles: what each servo of the MuJoCo twin is, as data (``--servo-profile F``).

A profile is a TOML file with one table per servo model (``[models."AX-12A"]``) holding
the seven keys of :data:`PROFILE_KEYS`, optional rows per joint (``[joints.j2]`` for joint
2 of every leg, ``[joints.L1_j2]`` for one joint) with only the keys that differ, and
optional ``[uncertainty.NAME]`` tables (one standard deviation per key, NAME a model or a
joint row) that ``hexcpg identify`` writes and ``hexcpg optimize --randomize`` samples.
The default profile (``hexcpg/data/servo_profile.toml``) is the constants the twin has
always used, with their sources. :func:`apply_profile` writes a profile into a compiled
model (gain, force limit, damping, friction, armature); :class:`hexcpg.sim.servo.CommandShaper`
carries the two keys that act on the command path (delay and backlash).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from ..errors import ConfigError, ParameterError
from ..inputs import load_toml, parse_toml
from ..legs import LEG_NAMES, N_LEGS
from ..locomotion.config import WalkConfig
from ..locomotion.sag import SagCompensation
from ..robot import Robot
from ..servos import servo_catalogue, servo_model
from .servo import CommandShaper

DEFAULT_PROFILE_FILE = "servo_profile.toml"
# key -> (lowest, highest, unit): the range a profile may hold (wider than any servo we know
# of, narrow enough that MuJoCo stays stable at its 5 ms step)
PROFILE_KEYS: dict[str, tuple[float, float, str]] = {
    "ramp_rad": (0.01, 1.0, "rad"),
    "damping_nm_s_per_rad": (0.0, 5.0, "N m s/rad"),
    "friction_nm": (0.0, 0.5, "N m"),
    "armature_kg_m2": (0.0, 0.05, "kg m^2"),
    "backlash_rad": (0.0, 0.1, "rad"),
    "delay_s": (0.0, 0.2, "s"),
    "torque_scale": (0.2, 1.5, "x the catalogue's stall torque"),
}
SECTIONS = ("models", "joints", "uncertainty")


@dataclass(frozen=True)
class ServoParams:
    """One servo's model (units in :data:`PROFILE_KEYS`)."""

    ramp_rad: float
    damping_nm_s_per_rad: float
    friction_nm: float
    armature_kg_m2: float
    backlash_rad: float
    delay_s: float
    torque_scale: float

    def to_dict(self) -> dict[str, float]:
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}


@dataclass(frozen=True)
class ServoProfile:
    """Per servo model :class:`ServoParams`, joint rows that override some keys, and the
    standard deviations of ``uncertainty`` (per model or joint row)."""

    models: Mapping[str, ServoParams]
    joints: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    uncertainty: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    source: str = "<hexcpg>/servo_profile.toml"

    def params(self, model: str, leg: str, joint: int) -> ServoParams:
        """The servo of ``leg``'s joint ``joint`` (1-based), a ``model``: its model's row, then
        the ``j{joint}`` row, then the ``{leg}_j{joint}`` row."""
        if model not in self.models:
            raise ConfigError(self.source, "models", f"has no [models.{model!r}] for the robot's {model}")
        base = self.models[model]
        for row in (f"j{joint}", f"{leg}_j{joint}"):
            if row in self.joints:
                base = replace(base, **self.joints[row])
        return base

    def grid(self, robot: Robot) -> list[list[ServoParams]]:
        """(6, n) the servo of every joint of ``robot``, legs in :data:`LEG_NAMES` order."""
        return [[self.params(robot.servo_models[j], leg, j + 1) for j in range(robot.n_joints)] for leg in LEG_NAMES]

    def array(self, robot: Robot, key: str) -> np.ndarray:
        """(6, n) one key of every joint."""
        return np.array([[getattr(p, key) for p in row] for row in self.grid(robot)])

    def stiffness(self, robot: Robot) -> np.ndarray:
        """(6, n) N m/rad, every servo's spring: the catalogue's stall torque x ``torque_scale`` over
        ``ramp_rad`` (the gain :func:`apply_profile` gives the twin's actuators)."""
        stall = np.array([servo_model(m).stall_torque_nm for m in robot.servo_models])
        return stall[None, :] * self.array(robot, "torque_scale") / self.array(robot, "ramp_rad")


def _check_value(where: str, key: str, value: object, lo: float = -math.inf, hi: float = math.inf) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(where, key, f"a finite number, got {value!r}")
    if not lo <= value <= hi:
        raise ConfigError(where, key, f"{value!r} is out of range: allowed {lo:g} to {hi:g}")
    return float(value)


def _row(where: str, name: str, table: object, complete: bool, sd: bool = False) -> dict[str, float]:
    if not isinstance(table, dict):
        raise ConfigError(where, name, "a table of servo keys")
    out = {}
    for key, value in table.items():
        if key not in PROFILE_KEYS:
            raise ConfigError(where, f"{name}.{key}", f"unknown key; allowed: {', '.join(PROFILE_KEYS)}")
        lo, hi, unit = PROFILE_KEYS[key]
        out[key] = _check_value(where, f"{name}.{key}", value, 0.0 if sd else lo, hi - lo if sd else hi)
    if complete and len(out) < len(PROFILE_KEYS):
        missing = [k for k in PROFILE_KEYS if k not in out]
        raise ConfigError(where, name, f"missing {', '.join(missing)} (a model's table holds every key)")
    return out


def _joint_row_ok(name: str) -> bool:
    head, _, j = name.rpartition("j")
    return j.isdigit() and 1 <= int(j) <= 4 and head in ("",) + tuple(f"{leg}_" for leg in LEG_NAMES)


def parse_profile(data: dict[str, Any], where: str) -> ServoProfile:
    """A :class:`ServoProfile` from a parsed TOML table; every fault is one :class:`ConfigError`."""
    for key in data:
        if key not in SECTIONS:
            raise ConfigError(where, key, f"unknown table; allowed: {', '.join(SECTIONS)}")
    models_t = data.get("models", {})
    if not isinstance(models_t, dict) or not models_t:
        raise ConfigError(where, "models", 'at least one [models."NAME"] table of servo keys')
    models = {}
    for name, table in models_t.items():
        if name not in servo_catalogue():
            raise ConfigError(
                where, f"models.{name}", f"not a catalogue model; choose from {', '.join(servo_catalogue())}"
            )
        models[name] = ServoParams(**_row(where, f"models.{name}", table, complete=True))
    joints = {}
    for name, table in _table(data, "joints", where).items():
        if not _joint_row_ok(name):
            raise ConfigError(where, f"joints.{name}", "a joint row is j1..j4 or LEG_j1..LEG_j4 (LEG as L1 ... R1)")
        joints[name] = _row(where, f"joints.{name}", table, complete=False)
    unc = {}
    for name, table in _table(data, "uncertainty", where).items():
        if name not in models and name not in joints and not _joint_row_ok(name):
            raise ConfigError(where, f"uncertainty.{name}", "names a model or a joint row of the profile")
        unc[name] = _row(where, f"uncertainty.{name}", table, complete=False, sd=True)
    return ServoProfile(models, joints, unc, where)


def _table(data: dict[str, Any], key: str, where: str) -> dict[str, Any]:
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise ConfigError(where, key, "a table of rows")
    return value


def load_profile(path: str | Path) -> ServoProfile:
    """A profile file (``--servo-profile F``), read through :mod:`hexcpg.inputs` and validated."""
    return parse_profile(load_toml(path, "a servo profile"), str(path))


def default_profile() -> ServoProfile:
    """The shipped default: the twin's constants (``hexcpg/data/servo_profile.toml``)."""
    ref = resources.files("hexcpg.data") / DEFAULT_PROFILE_FILE
    return parse_profile(
        parse_toml(ref.read_text(), f"<hexcpg>/{DEFAULT_PROFILE_FILE}"), f"<hexcpg>/{DEFAULT_PROFILE_FILE}"
    )


def profile_toml(profile: ServoProfile, header: str = "") -> str:
    """The TOML text of ``profile`` (``header`` as leading comment lines)."""
    lines = [f"# {h}" if h else "#" for h in header.splitlines()]

    def table(title: str, row: Mapping[str, float]) -> None:
        lines.append(f"\n[{title}]")
        lines.extend(f"{k} = {float(v)!r}" for k, v in row.items())

    for name, p in profile.models.items():
        table(f'models."{name}"', p.to_dict())
    for name, row in profile.joints.items():
        table(f"joints.{name}", row)
    for name, row in profile.uncertainty.items():
        table(f'uncertainty."{name}"', row)
    return "\n".join(lines).lstrip("\n") + "\n"


def servo_sag(robot: Robot, profile: ServoProfile | None, dt: float) -> SagCompensation:
    """The :class:`~hexcpg.locomotion.sag.SagCompensation` of ``robot``'s servos as ``profile``
    (None: the shipped profile) models them, at a control period ``dt`` s."""
    p = profile or default_profile()
    return SagCompensation.of(robot, p.stiffness(robot), p.array(robot, "damping_nm_s_per_rad"), dt)


def sag_compensation(walk: WalkConfig, robot: Robot, profile: ServoProfile | None) -> SagCompensation | None:
    """The compensation ``walk`` asks for (:func:`servo_sag`), or None where it asks for none."""
    return servo_sag(robot, profile, 1.0 / walk.control_hz) if walk.sag_compensation else None


def robot_sag(robot: Robot, path: str | None, on: bool, dt: float) -> SagCompensation | None:
    """``hexcpg robot``'s compensation where it is ``on``: the servos of the
    profile at ``path`` (e.g. what ``hexcpg identify`` fitted to this robot; none: the shipped
    profile). A profile given without it is refused (on a robot it would set nothing)."""
    if not on:
        if path:
            raise ParameterError("--servo-profile", path, "given with --sag-compensation here")
        return None
    return servo_sag(robot, load_profile(path) if path else None, dt)


def apply_profile(model: mujoco.MjModel, robot: Robot, profile: ServoProfile) -> None:
    """Write ``profile`` into ``model`` (in place): each joint's damping, friction loss and
    armature, and its position actuator's gain ``kp = stall x torque_scale / ramp_rad`` and
    force limit ``+-stall x torque_scale`` (stall: the catalogue's)."""
    for leg in LEG_NAMES[:N_LEGS]:
        for j in range(robot.n_joints):
            p = profile.params(robot.servo_models[j], leg, j + 1)
            name = f"{leg}_j{j + 1}"
            dof = model.jnt_dofadr[model.joint(name).id]
            model.dof_damping[dof] = p.damping_nm_s_per_rad
            model.dof_frictionloss[dof] = p.friction_nm
            model.dof_armature[dof] = p.armature_kg_m2
            act = model.actuator(name).id
            stall = servo_model(robot.servo_models[j]).stall_torque_nm * p.torque_scale
            kp = stall / p.ramp_rad
            model.actuator_gainprm[act, 0] = kp
            model.actuator_biasprm[act, 1] = -kp
            model.actuator_forcerange[act] = (-stall, stall)


def servo_shaper(
    model: mujoco.MjModel, robot: Robot, control_dt: float, profile: ServoProfile | None
) -> CommandShaper | None:
    """Apply ``profile`` to ``model`` (none: the model as built) and return the command path's
    :class:`CommandShaper` where it delays or plays, else None (the path is unchanged)."""
    if profile is None:
        return None
    apply_profile(model, robot, profile)
    shaper = CommandShaper(profile.array(robot, "delay_s") / control_dt, profile.array(robot, "backlash_rad"))
    return shaper if shaper.active else None


def sample_profile(profile: ServoProfile, rng: np.random.Generator) -> ServoProfile:
    """One plausible robot: each key with an ``[uncertainty]`` sd drawn from a normal about its
    value, clipped to :data:`PROFILE_KEYS`' range (domain randomisation; ``optimize --randomize``
    and the Gymnasium env's ``randomize``). A profile without uncertainty is itself."""
    models = dict(profile.models)
    joints = {k: dict(v) for k, v in profile.joints.items()}
    for name, sds in profile.uncertainty.items():
        if name in models:
            row = models[name].to_dict()
            drawn = {k: _drawn(k, row[k], sd, rng) for k, sd in sds.items()}
            models[name] = replace(models[name], **drawn)
        else:  # a joint row: its keys, or its model's where the row has none
            base = joints.setdefault(name, {})
            j = int(name.rpartition("j")[2])
            model = next(iter(profile.models.values())) if len(profile.models) == 1 else None
            for k, sd in sds.items():
                value = base.get(k, getattr(model, k) if model is not None else None)
                if value is None:
                    raise ConfigError(
                        profile.source, f"uncertainty.{name}.{k}", f"needs a value in joints.{name} (j{j})"
                    )
                base[k] = _drawn(k, value, sd, rng)
    return replace(profile, models=models, joints=joints)


def _drawn(key: str, value: float, sd: float, rng: np.random.Generator) -> float:
    lo, hi, _ = PROFILE_KEYS[key]
    return float(min(hi, max(lo, value + sd * rng.standard_normal()))) if sd > 0 else float(value)
