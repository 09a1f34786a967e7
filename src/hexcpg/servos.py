"""The servo catalogue: Dynamixel models as data (``hexcpg/data/servos.toml``).

Each model is a frozen :class:`ServoModel`: model number, protocol, stall torque,
no-load speed, position resolution and range, mass, its control table (a tuple of
:class:`ServoRegister`) and the sources those facts come from. Nothing in hexcpg
branches on a model's name: code asks the model for the number it needs.

Units: the file gives the e-manual's units (N m, rev/min, degrees, kilograms); the
properties here give SI (rad, rad/s) for the library.

>>> from hexcpg.servos import servo_model
>>> servo_model("XL430-W250").model_number
1060
"""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from types import MappingProxyType
from typing import Any

import numpy as np

from .ax12a import ServoLayout, ServoMap
from .errors import ConfigError, ParameterError, UnknownNameError

SERVO_CATALOGUE_FILE = "servos.toml"
PROTOCOLS = (1.0, 2.0)  # Dynamixel protocol versions (ROBOTIS e-manual, "Protocol 1.0/2.0")
# bytes of the goal position register, by protocol (e-manual control tables: AX/MX 30, 2 bytes; X-series 116, 4)
GOAL_POSITION_BYTES = {1.0: 2, 2.0: 4}
ACCESS = ("R", "RW")
AREAS = ("eeprom", "ram")
REGISTER_SIZES = (1, 2, 4)  # bytes; Protocol 1.0 uses 1 and 2, Protocol 2.0 also 4
# Registers every model must have: the driver's and the export's needs.
REQUIRED_REGISTERS = ("model_number", "id", "torque_enable", "goal_position", "present_position")

_MODEL_KEYS = (
    "model_number",
    "protocol",
    "rated_voltage_v",
    "stall_torque_nm",
    "no_load_speed_rpm",
    "position_ticks",
    "position_range_deg",
    "centre_tick",
    "mass_kg",
    "sources",
    "registers",
)
_REGISTER_KEYS = ("name", "address", "size", "access", "area", "initial", "scale", "unit", "range")
_REGISTER_REQUIRED = ("name", "address", "size", "access", "area")


@dataclass(frozen=True)
class ServoRegister:
    """One row of a control table.

    Attributes
    ----------
    name : snake_case, e.g. ``"goal_position"``.
    address : first byte's address.
    size : 1, 2 or 4 bytes, little endian.
    access : ``"R"`` or ``"RW"``.
    area : ``"eeprom"`` (kept over power cycles) or ``"ram"``.
    initial : the factory value, or None where the e-manual gives none.
    scale, unit : one count is ``scale`` ``unit`` (e.g. 0.229 rev/min); None if unitless.
    range : (lo, hi), the values a write may hold where the e-manual narrows the register's
        bytes (e.g. goal position 0..4095 on 2 bytes); None: any value its bytes hold.
    """

    name: str
    address: int
    size: int
    access: str
    area: str
    initial: int | None = None
    scale: float | None = None
    unit: str | None = None
    range: tuple[int, int] | None = None

    @property
    def writable(self) -> bool:
        return self.access == "RW"

    @property
    def eeprom(self) -> bool:
        return self.area == "eeprom"

    @property
    def lo(self) -> int:
        return 0 if self.range is None else self.range[0]

    @property
    def hi(self) -> int:
        return (1 << (8 * self.size)) - 1 if self.range is None else self.range[1]

    @property
    def default(self) -> int:
        """The factory value, 0 where the e-manual gives none (a servo's power-on RAM)."""
        return 0 if self.initial is None else self.initial

    def accepts(self, value: int) -> bool:
        """True if a write of ``value`` is within this register's range."""
        return self.lo <= value <= self.hi


@dataclass(frozen=True)
class ServoModel:
    """One Dynamixel model (see ``hexcpg/data/servos.toml`` for each field's meaning)."""

    name: str
    model_number: int
    protocol: float
    rated_voltage_v: float
    stall_torque_nm: float
    no_load_speed_rpm: float
    position_ticks: int
    position_range_deg: float
    centre_tick: int
    mass_kg: float
    registers: tuple[ServoRegister, ...]
    sources: tuple[str, ...]

    @property
    def no_load_speed_rad_s(self) -> float:
        return self.no_load_speed_rpm * 2.0 * math.pi / 60.0

    @property
    def rad_per_tick(self) -> float:
        return math.radians(self.position_range_deg) / self.position_ticks

    @property
    def position_range_rad(self) -> float:
        return math.radians(self.position_range_deg)

    @property
    def max_tick(self) -> int:
        return self.position_ticks - 1

    @property
    def lowest_angle_rad(self) -> float:
        """rad, tick 0 relative to the centre tick (the servo's zero)."""
        return -self.centre_tick * self.rad_per_tick

    @property
    def highest_angle_rad(self) -> float:
        """rad, the last tick relative to the centre tick."""
        return (self.max_tick - self.centre_tick) * self.rad_per_tick

    def register(self, name: str) -> ServoRegister:
        """The register called ``name``; UnknownNameError names the model's registers."""
        for r in self.registers:
            if r.name == name:
                return r
        raise UnknownNameError(f"{self.name} register", name, tuple(r.name for r in self.registers))


# e-manual, Protocol 1.0 models (AX-12A, AX-18A, MX-28), "Present Load": a 10-bit magnitude
# whose 1023 is 100 % of the maximum torque ("512 is 50 %"; the "about 0.1 %" per count of the
# table), bit 10 the direction. Protocol 2.0's present load is a signed count of its scale (0.1 %).
P1_LOAD_FULL_SCALE = 1023
PERCENT = 100.0
# The register a position goal's speed goes in: Protocol 1.0's moving speed, the X-series'
# profile velocity (first found wins); both in rev/min per count, 0 meaning "no limit".
GOAL_SPEED_REGISTERS = ("moving_speed", "profile_velocity")
# The register a servo reports its speed in: Protocol 1.0's present speed, the X-series' velocity.
PRESENT_SPEED_REGISTERS = ("present_speed", "present_velocity")
# e-manual, the Protocol 1.0 models' (AX, MX) present speed and load: a 10-bit magnitude, bit 10
# set for CW (negative); hexcpg.hardware.protocol1 decodes them with these.
P1_MAGNITUDE_MAX = 0x3FF
P1_DIRECTION_BIT = 0x400


@dataclass(frozen=True)
class ModelServoMap(ServoMap):
    """:class:`~hexcpg.ax12a.ServoMap` in each joint's servo units (its catalogue model): the one
    place where radians, rad/s and N m become ticks and counts, and back (as pypot's
    ``conversion.py``), for every model on either protocol.

    Every array below is (n,), one value per joint, from the joint's catalogue entry:

    * position: ``q = zero + direction * (ticks - centre) * rad_per_tick``, ticks in 0..max_tick;
    * load: ``tau = direction * count * load_nm_per_count`` N m, for the signed count of the
      present load (the protocol's bus decodes its sign; the full scale is the stall torque);
    * goal speed: ``s`` rad/s is ``round(s / speed_rad_s_per_count)`` counts, in 1..speed_max_count.
    """

    centre: np.ndarray = field(default_factory=lambda: np.zeros(0))
    rad_per_tick: np.ndarray = field(default_factory=lambda: np.zeros(0))
    max_tick: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    load_nm_per_count: np.ndarray = field(default_factory=lambda: np.zeros(0))
    speed_rad_s_per_count: np.ndarray = field(default_factory=lambda: np.zeros(0))
    speed_max_count: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    _scalars: tuple[Any, ...] = field(default=(), init=False, repr=False, compare=False)

    @classmethod
    def of(cls, robot: ServoLayout) -> ModelServoMap:
        models = [servo_model(m) for m in robot.servo_models]
        speed = [_goal_speed_register(m) for m in models]
        return cls(
            ids=robot.servo_id,
            direction=robot.servo_direction,
            zero=robot.servo_zero,
            lower=robot.lower,
            upper=robot.upper,
            centre=np.array([m.centre_tick for m in models], dtype=float),
            rad_per_tick=np.array([m.rad_per_tick for m in models]),
            max_tick=np.array([m.max_tick for m in models], dtype=np.int64),
            load_nm_per_count=np.array([load_nm_per_count(m) for m in models]),
            speed_rad_s_per_count=np.array([_rpm(r.scale) if r and r.scale else math.nan for r in speed]),
            speed_max_count=np.array([r.hi if r else 0 for r in speed], dtype=np.int64),
        )

    def __post_init__(self) -> None:
        # the per-read conversions' constants as Python floats: a numpy call costs ~20 us a read
        scalars = (self.zero, self.direction, self.centre, self.rad_per_tick, self.max_tick, self.load_nm_per_count)
        object.__setattr__(self, "_scalars", tuple(np.asarray(a, dtype=float).tolist() for a in scalars))

    def to_ticks(self, q: np.ndarray) -> np.ndarray:
        """(6, n) int ticks, the angles clamped to the joint limits; ParameterError on a
        non-finite angle (nothing is sent)."""
        q = np.asarray(q, dtype=float)
        if q.shape != self.ids.shape or not np.all(np.isfinite(q)):
            raise ParameterError("q", q.tolist(), f"finite angles of shape {self.ids.shape}, rad")
        q = np.clip(q, self.lower, self.upper)
        ticks = np.rint(self.centre + self.direction * (q - self.zero) / self.rad_per_tick)
        out: np.ndarray = np.clip(ticks, 0, self.max_tick).astype(np.int64)
        return out

    def to_rad(self, ticks: np.ndarray) -> np.ndarray:
        """(6, n) rad for position ticks, the inverse of :meth:`to_ticks`."""
        q: np.ndarray = self.zero + self.direction * (np.asarray(ticks, dtype=float) - self.centre) * self.rad_per_tick
        return q

    def tick_to_rad(self, leg: int, joint: int, tick: int, checked: bool = True) -> float:
        """rad, :meth:`to_rad` of one joint's position tick (a Python int); ``checked``:
        ParameterError unless the tick is in its model's 0..max_tick."""
        zero, d, centre, rpt, top, _ = self._scalars
        if checked and not 0 <= tick <= top[joint]:
            raise ParameterError("ticks", [tick], f"integers in 0..{int(top[joint])}")
        return float(zero[leg][joint] + d[leg][joint] * (tick - centre[joint]) * rpt[joint])

    def rad_to_tick(self, leg: int, joint: int, q: float, lower: float, upper: float) -> int:
        """One joint's position tick for ``q`` rad (a Python float) clamped to ``lower..upper``
        rad, then to its model's 0..max_tick: :meth:`to_ticks`'s arithmetic without numpy's
        per-call cost (a twin answers every READ with it). ParameterError on a non-finite ``q``."""
        if not math.isfinite(q):
            raise ParameterError("q", [q], "finite (no NaN or inf)")
        zero, d, centre, rpt, top, _ = self._scalars
        tick: int = round(centre[joint] + d[leg][joint] * (min(max(q, lower), upper) - zero[leg][joint]) / rpt[joint])
        return min(max(tick, 0), int(top[joint]))

    def count_to_nm(self, leg: int, joint: int, count: int) -> float:
        """N m in the joint frame for one servo's signed present-load count (servo frame)."""
        _, d, _, _, _, scale = self._scalars
        return float(d[leg][joint] * count * scale[joint])

    def speed_counts(self, rad_s: float) -> np.ndarray:
        """(n,) int goal-speed counts of each joint's model for ``rad_s`` (> 0) rad/s, in
        1..speed_max_count (never 0, which a servo reads as "no limit")."""
        if not (math.isfinite(rad_s) and rad_s > 0) or not np.all(np.isfinite(self.speed_rad_s_per_count)):
            raise ParameterError("speed", rad_s, "> 0 rad/s, for servo models with a goal-speed register")
        counts: np.ndarray = np.clip(np.rint(rad_s / self.speed_rad_s_per_count), 1, self.speed_max_count)
        return counts.astype(np.int64)


@dataclass(frozen=True)
class FeedbackUnits:
    """What one model's registers hold of a servo's motion, as a plant (the MuJoCo twin) fills
    them: the goal speed it is driven at, and the present speed and load it reports, each in
    the model's counts (its catalogue scales). On Protocol 1.0 a present value is a 10-bit
    magnitude with bit 10 set when negative (CW); on Protocol 2.0 a signed count. The full
    scale of the load is the stall torque (:func:`load_nm_per_count`).
    """

    model: str
    protocol: float
    goal_rad_s_per_count: float  # the goal-speed register; 0 counts: as fast as it can
    speed_rad_s_per_count: float
    speed_max_count: int
    load_nm_per_count: float
    load_max_count: int

    @classmethod
    def of(cls, model: ServoModel) -> FeedbackUnits:
        """``model``'s units; ParameterError for a model whose goal speed, present speed or
        present load (in %) the catalogue does not give (the XM430-W350 reports a current)."""
        regs = {r.name: r for r in model.registers}
        goal = _goal_speed_register(model)
        speed = next((regs[n] for n in PRESENT_SPEED_REGISTERS if n in regs and regs[n].unit == "rev/min"), None)
        per_nm = load_nm_per_count(model)
        if goal is None or speed is None or speed.scale is None or goal.scale is None or not math.isfinite(per_nm):
            raise ParameterError(
                "servo model", model.name, "a model with a goal speed, a present speed and a present load in %"
            )
        p1 = model.protocol == 1.0
        signed_max = (1 << (8 * speed.size - 1)) - 1
        return cls(
            model=model.name,
            protocol=model.protocol,
            goal_rad_s_per_count=_rpm(goal.scale),
            speed_rad_s_per_count=_rpm(speed.scale),
            speed_max_count=P1_MAGNITUDE_MAX if p1 else signed_max,
            load_nm_per_count=per_nm,
            load_max_count=int(round(model.stall_torque_nm / per_nm)),  # the stall torque: 100 %
        )

    def goal_rate_rad_s(self, count: int) -> float:
        """rad/s a goal-speed register of ``count`` drives at (inf for 0: no limit; Protocol
        1.0's bit 10, the wheel mode's direction, is dropped)."""
        c = int(count) & P1_MAGNITUDE_MAX if self.protocol == 1.0 else int(count)
        return math.inf if c == 0 else c * self.goal_rad_s_per_count

    def speed_count(self, rad_s: float) -> int:
        """The present speed register for ``rad_s`` in the servo's frame (a Python float)."""
        return self._encode(rad_s, self.speed_rad_s_per_count, self.speed_max_count, "speed_rad_s")

    def load_count(self, nm: float) -> int:
        """The present load register for ``nm`` N m in the servo's frame (a Python float)."""
        return self._encode(nm, self.load_nm_per_count, self.load_max_count, "load_nm")

    def _encode(self, value: float, unit: float, top: int, name: str) -> int:
        if not math.isfinite(value):
            raise ParameterError(name, [value], "finite (no NaN or inf)")
        if self.protocol == 1.0:
            return min(round(abs(value) / unit), top) | (P1_DIRECTION_BIT if value < 0 else 0)
        return max(-top, min(top, round(value / unit)))


def _rpm(rev_per_min: float) -> float:
    return rev_per_min * 2.0 * math.pi / 60.0


def _goal_speed_register(model: ServoModel) -> ServoRegister | None:
    regs = {r.name: r for r in model.registers}
    return next((regs[n] for n in GOAL_SPEED_REGISTERS if n in regs and regs[n].unit == "rev/min"), None)


def load_nm_per_count(model: ServoModel) -> float:
    """N m per count of ``model``'s present load (its full scale taken as the stall torque), NaN
    where the model reports no load in % (the XM430-W350 reports a current)."""
    reg = next((r for r in model.registers if r.name == "present_load"), None)
    if reg is None or reg.unit != "%" or reg.scale is None:
        return math.nan
    if model.protocol == 1.0:
        return model.stall_torque_nm / P1_LOAD_FULL_SCALE
    return model.stall_torque_nm * reg.scale / PERCENT


def _did_you_mean(key: str, allowed: tuple[str, ...]) -> str:
    near = difflib.get_close_matches(key, allowed, n=1)
    hint = f"; did you mean {near[0]!r}?" if near else ""
    return f"unknown key{hint} (allowed: {', '.join(allowed)})"


def _check_keys(path: str, prefix: str, table: Mapping[str, Any], allowed: tuple[str, ...]) -> None:
    for key in table:
        if key not in allowed:
            raise ConfigError(path, prefix + key, _did_you_mean(key, allowed))


def _int(path: str, key: str, value: object, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ConfigError(path, key, f"an integer in {lo}..{hi} is required, got {value!r}")
    return value


def _positive(path: str, key: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ConfigError(path, key, f"a finite number > 0 is required, got {value!r}")
    return float(value)


def _choice(path: str, key: str, value: object, choices: tuple[Any, ...]) -> Any:
    if value not in choices or isinstance(value, bool):
        raise ConfigError(path, key, f"one of {', '.join(map(str, choices))} is required, got {value!r}")
    return value


def _register(path: str, prefix: str, row: object) -> ServoRegister:
    if not isinstance(row, dict):
        raise ConfigError(path, prefix, "a table {name, address, size, access, area} is required")
    _check_keys(path, prefix + ".", row, _REGISTER_KEYS)
    for key in _REGISTER_REQUIRED:
        if key not in row:
            raise ConfigError(path, f"{prefix}.{key}", "is required")
    name = row["name"]
    if not isinstance(name, str) or not name.isidentifier():
        raise ConfigError(path, f"{prefix}.name", f"a snake_case name is required, got {name!r}")
    size = _choice(path, f"{prefix}.size", row["size"], REGISTER_SIZES)
    initial = row.get("initial")
    if initial is not None:
        initial = _int(path, f"{prefix}.initial", initial, 0, (1 << (8 * size)) - 1)
    scale, unit = row.get("scale"), row.get("unit")
    if (scale is None) != (unit is None):
        raise ConfigError(path, f"{prefix}.scale", "give both scale and unit, or neither")
    if unit is not None and not isinstance(unit, str):
        raise ConfigError(path, f"{prefix}.unit", f"a string is required, got {unit!r}")
    span = row.get("range")
    if span is not None:
        top = (1 << (8 * size)) - 1
        if not isinstance(span, list) or len(span) != 2:
            raise ConfigError(path, f"{prefix}.range", f"[lo, hi] with 0 <= lo <= hi <= {top} is required")
        lo = _int(path, f"{prefix}.range", span[0], 0, top)
        span = (lo, _int(path, f"{prefix}.range", span[1], lo, top))
        if initial is not None and not span[0] <= initial <= span[1]:
            raise ConfigError(path, f"{prefix}.initial", f"must lie in its range {span[0]}..{span[1]}")
    return ServoRegister(
        name=name,
        address=_int(path, f"{prefix}.address", row["address"], 0, 0xFFFF),
        size=size,
        access=_choice(path, f"{prefix}.access", row["access"], ACCESS),
        area=_choice(path, f"{prefix}.area", row["area"], AREAS),
        initial=initial,
        scale=None if scale is None else _positive(path, f"{prefix}.scale", scale),
        unit=unit,
        range=span,
    )


def _check_goal_position(path: str, prefix: str, model: str, protocol: float, ticks: int, goal: ServoRegister) -> None:
    """Refuse a goal position register that a bus's SYNC_WRITE would write wrongly: not the
    protocol's size (a 1-byte goal would write the low byte only), or a range short of a tick."""
    size = GOAL_POSITION_BYTES[protocol]
    if goal.size != size:
        raise ConfigError(
            path,
            prefix + "registers",
            f"{model}'s goal_position is {goal.size} byte(s): on Protocol {protocol:.1f} it is {size} bytes",
        )
    if not (goal.lo <= 0 and ticks - 1 <= goal.hi):
        raise ConfigError(
            path,
            prefix + "registers",
            f"{model}'s goal_position range {goal.lo}..{goal.hi} must hold every tick, 0..{ticks - 1}",
        )


def parse_servo_model(name: str, table: Mapping[str, Any], path: str) -> ServoModel:
    """A validated :class:`ServoModel` from its parsed TOML table ``models."NAME"``."""
    prefix = f'models."{name}".'
    _check_keys(path, prefix, table, _MODEL_KEYS)
    for key in _MODEL_KEYS:
        if key not in table:
            raise ConfigError(path, prefix + key, "is required")
    rows = table["registers"]
    if not isinstance(rows, list) or not rows:
        raise ConfigError(path, prefix + "registers", "a non-empty list of register tables is required")
    regs = tuple(_register(path, f"{prefix}registers[{k}]", row) for k, row in enumerate(rows))
    names = [r.name for r in regs]
    for missing in REQUIRED_REGISTERS:
        if missing not in names:
            raise ConfigError(path, prefix + "registers", f"register {missing!r} is required")
    taken: dict[int, str] = {}
    for r in regs:
        if names.count(r.name) > 1:
            raise ConfigError(path, prefix + "registers", f"register {r.name!r} is listed twice")
        for byte in range(r.address, r.address + r.size):
            if byte in taken:
                raise ConfigError(path, prefix + "registers", f"{r.name} overlaps {taken[byte]} at address {byte}")
            taken[byte] = r.name
    protocol = float(_choice(path, prefix + "protocol", table["protocol"], PROTOCOLS))
    if protocol == 1.0 and max(taken) > 0xFF:
        raise ConfigError(path, prefix + "registers", "Protocol 1.0 addresses are 0..255")
    ticks = _int(path, prefix + "position_ticks", table["position_ticks"], 2, 1 << 20)
    _check_goal_position(path, prefix, name, protocol, ticks, regs[names.index("goal_position")])
    model_number = _int(path, prefix + "model_number", table["model_number"], 0, 0xFFFF)
    if regs[names.index("model_number")].initial != model_number:
        raise ConfigError(path, prefix + "registers", "model_number's initial value must equal model_number")
    sources = table["sources"]
    if not isinstance(sources, list) or not sources or not all(isinstance(s, str) and s for s in sources):
        raise ConfigError(path, prefix + "sources", "a non-empty list of URLs or citations is required")
    range_deg = _positive(path, prefix + "position_range_deg", table["position_range_deg"])
    if range_deg > 360.0:
        raise ConfigError(path, prefix + "position_range_deg", f"at most 360 is allowed, got {range_deg!r}")
    return ServoModel(
        name=name,
        model_number=model_number,
        protocol=protocol,
        rated_voltage_v=_positive(path, prefix + "rated_voltage_v", table["rated_voltage_v"]),
        stall_torque_nm=_positive(path, prefix + "stall_torque_nm", table["stall_torque_nm"]),
        no_load_speed_rpm=_positive(path, prefix + "no_load_speed_rpm", table["no_load_speed_rpm"]),
        position_ticks=ticks,
        position_range_deg=range_deg,
        centre_tick=_int(path, prefix + "centre_tick", table["centre_tick"], 0, ticks - 1),
        mass_kg=_positive(path, prefix + "mass_kg", table["mass_kg"]),
        registers=regs,
        sources=tuple(sources),
    )


def parse_catalogue(data: Mapping[str, Any], path: str) -> Mapping[str, ServoModel]:
    """Every model of a parsed catalogue document, by name."""
    _check_keys(path, "", data, ("models",))
    models = data.get("models")
    if not isinstance(models, dict) or not models:
        raise ConfigError(path, "models", "a table of models is required")
    out = {}
    for name, table in models.items():
        if not isinstance(table, dict):
            raise ConfigError(path, f'models."{name}"', "a table is required")
        out[name] = parse_servo_model(name, table, path)
    return MappingProxyType(out)


@cache
def servo_catalogue() -> Mapping[str, ServoModel]:
    """The shipped catalogue, by model name (read once; the result is immutable)."""
    ref = resources.files("hexcpg.data") / SERVO_CATALOGUE_FILE
    return parse_catalogue(tomllib.loads(ref.read_text()), f"<hexcpg>/{SERVO_CATALOGUE_FILE}")


def robot_protocol(robot: ServoLayout) -> float:
    """The protocol a robot's bus speaks: the one every servo model of its description speaks
    (ConfigError naming ``servos.model`` when they differ: one bus speaks one protocol)."""
    protocols = sorted({servo_model(m).protocol for m in robot.servo_models})
    if len(protocols) != 1:
        raise ConfigError(robot.source, "servos.model", f"one bus speaks one protocol; these models speak {protocols}")
    return protocols[0]


def servo_model(name: str) -> ServoModel:
    """The catalogue's model ``name`` (exact, e.g. ``"AX-12A"``); UnknownNameError lists the models."""
    catalogue = servo_catalogue()
    if name not in catalogue:
        raise UnknownNameError("servo model", name, tuple(catalogue))
    return catalogue[name]


__all__ = [
    "GOAL_SPEED_REGISTERS",
    "P1_DIRECTION_BIT",
    "P1_LOAD_FULL_SCALE",
    "P1_MAGNITUDE_MAX",
    "PRESENT_SPEED_REGISTERS",
    "FeedbackUnits",
    "ModelServoMap",
    "ServoModel",
    "ServoRegister",
    "load_nm_per_count",
    "parse_catalogue",
    "parse_servo_model",
    "robot_protocol",
    "servo_catalogue",
    "servo_model",
]
