"""The servo catalogue: Dynamixel models as data (``hexcpg/data/servos.toml``).

Each model is a frozen :class:`ServoModel`: model number, protocol, stall torque,
no-load speed, position resolution and range, mass, how its registers encode a sign and
a baud rate, its control table (a tuple of :class:`ServoRegister`, each with its unit)
and the sources those facts come from. Nothing in hexcpg branches on a model's name:
code asks the model for the number it needs.

Units: the file gives the e-manual's units (N m, rev/min, degrees, kilograms); the
properties here give SI (rad, rad/s) for the library. Converting register values to SI
and back is :mod:`hexcpg.servo_units`'s (the one units module), from these facts.

>>> from hexcpg.servos import servo_model
>>> servo_model("XL430-W250").model_number
1060
"""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from importlib import resources
from types import MappingProxyType
from typing import Any, Protocol

import numpy as np

from .errors import ConfigError, UnknownNameError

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
# Keys of a model whose present speed and load are a magnitude and a direction bit and whose
# baud rate is a clock divided (the Protocol 1.0 models): required there, refused elsewhere
# (the X-series' are signed counts and a table of rates).
_SIGN_MAGNITUDE_KEYS = ("direction_bit", "load_full_scale", "baud_clock_bps")
_BAUD_TABLE_KEY = "baud_table_bps"  # optional, Protocol 1.0: register values with rates of their own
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
    direction_bit: int | None = None  # the bit of present speed/load set for CW; None: signed counts
    load_full_scale: int | None = None  # present load's count at the stall torque (sign-magnitude models)
    baud_clock_bps: float | None = None  # baud = clock / (register + 1); None: a table of rates
    # (register value, bps): values that run a rate of their own, not the clock's division (MX-28: 250-252)
    baud_table_bps: tuple[tuple[int, float], ...] = ()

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


# The register a position goal's speed goes in: Protocol 1.0's moving speed, the X-series'
# profile velocity (first found wins); both in rev/min per count, 0 meaning "no limit".
GOAL_SPEED_REGISTERS = ("moving_speed", "profile_velocity")
# The register a servo reports its speed in: Protocol 1.0's present speed, the X-series' velocity.
PRESENT_SPEED_REGISTERS = ("present_speed", "present_velocity")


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
    _check_keys(path, prefix, table, (*_MODEL_KEYS, *_SIGN_MAGNITUDE_KEYS, _BAUD_TABLE_KEY))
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
        **_sign_magnitude(path, prefix, table, protocol),
        baud_table_bps=_baud_table(path, prefix, table, regs[names.index("baud_rate")]),
    )


def _baud_table(path: str, prefix: str, table: Mapping[str, Any], baud: ServoRegister) -> tuple[tuple[int, float], ...]:
    """The optional ``baud_table_bps`` (``{register value = bps}``), validated: a Protocol 1.0 model's,
    each value within its baud-rate register's range."""
    key = prefix + _BAUD_TABLE_KEY
    given = table.get(_BAUD_TABLE_KEY, {})
    if given and "baud_clock_bps" not in table:
        raise ConfigError(path, key, "only beside baud_clock_bps (a Protocol 1.0 model)")
    if not isinstance(given, Mapping):
        raise ConfigError(path, key, "a table {register value = bps}")
    out = []
    for raw, bps in given.items():
        if not (str(raw).isdigit() and baud.accepts(int(raw))):
            raise ConfigError(path, key, f"register values in {baud.lo}..{baud.hi}, got {raw!r}")
        out.append((int(raw), _positive(path, f"{key}.{raw}", bps)))
    return tuple(sorted(out))


def _sign_magnitude(path: str, prefix: str, table: Mapping[str, Any], protocol: float) -> dict[str, Any]:
    """The keys of :data:`_SIGN_MAGNITUDE_KEYS`, validated: each given on Protocol 1.0, none on 2.0."""
    given = [k for k in _SIGN_MAGNITUDE_KEYS if k in table]
    if protocol == 2.0:
        if given:
            raise ConfigError(path, prefix + given[0], "Protocol 2.0 models report signed counts and a baud table")
        return {}
    for key in _SIGN_MAGNITUDE_KEYS:
        if key not in table:
            raise ConfigError(path, prefix + key, "is required on a Protocol 1.0 model")
    return {
        "direction_bit": _int(path, prefix + "direction_bit", table["direction_bit"], 1, 15),
        "load_full_scale": _int(path, prefix + "load_full_scale", table["load_full_scale"], 1, 0x7FFF),
        "baud_clock_bps": _positive(path, prefix + "baud_clock_bps", table["baud_clock_bps"]),
    }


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


class ServoLayout(Protocol):
    """What a servo map is built from: the description's servo fields (:class:`hexcpg.robot.Robot`
    has them; a protocol, so that this module does not import the description's)."""

    @property
    def servo_id(self) -> np.ndarray: ...
    @property
    def servo_direction(self) -> np.ndarray: ...
    @property
    def servo_zero(self) -> np.ndarray: ...
    @property
    def lower(self) -> np.ndarray: ...
    @property
    def upper(self) -> np.ndarray: ...
    @property
    def servo_models(self) -> tuple[str, ...]: ...
    @property
    def source(self) -> str: ...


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
    "PRESENT_SPEED_REGISTERS",
    "ServoLayout",
    "ServoModel",
    "ServoRegister",
    "parse_catalogue",
    "parse_servo_model",
    "robot_protocol",
    "servo_catalogue",
    "servo_model",
]
