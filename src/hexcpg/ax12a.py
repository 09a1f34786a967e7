"""The Dynamixel AX-12A as data: its facts (Table 2.1), control table, status error bits and units.

The one module that holds AX-12A facts: the MuJoCo servo model, the touch detector,
the driver and the emulator all take their numbers from here.

Everything here follows the ROBOTIS e-manual for the AX-12A (Protocol 1.0). This is the
only module that knows what a tick, a speed unit or a load unit is: the rest of hexcpg
works in radians, rad/s and N m, and the driver converts at the bus edge with the
functions below.

Servo frame conventions (e-manual): position ticks run 0..1023 over 300 deg, tick 0 at
the clockwise (CW) end, so counter-clockwise (CCW) motion increases the tick count.
Speed and load registers hold a 10-bit magnitude and a direction bit (bit 10, set for
CW); the functions here return CW as negative.

Joint frame: ``q = zero + direction * (ticks - 512) * AX12A_RAD_PER_TICK``, where
``zero`` and ``direction`` come from the robot description (``Robot.servo_zero``,
``Robot.servo_direction``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from .errors import HexcpgError, ParameterError
from .legs import LEG_NAMES

# --- units ------------------------------------------------------------------------
AX12A_TICKS = 1024  # e-manual: position 0..1023
AX12A_MAX_TICK = AX12A_TICKS - 1
AX12A_CENTRE_TICK = 512  # e-manual: 512 is the centre (150 deg)
AX12A_RANGE_DEG = 300.0  # e-manual: 0..300 deg of travel
AX12A_DEG_PER_TICK = AX12A_RANGE_DEG / AX12A_TICKS  # ~0.29 deg (e-manual: "0.29 deg")
AX12A_RAD_PER_TICK = math.radians(AX12A_DEG_PER_TICK)
AX12A_SPEED_UNIT_RPM = 0.111  # e-manual: moving/present speed unit, about 0.111 rpm
AX12A_SPEED_UNIT_RAD_S = AX12A_SPEED_UNIT_RPM * 2.0 * math.pi / 60.0
AX12A_SPEED_MAX_RAW = 1023  # e-manual: 1023 * 0.111 = 114 rpm; 0 means "maximum"
AX12A_LOAD_MAX_RAW = 1023  # e-manual: load magnitude in 1/1023 of the maximum torque
AX12A_DIRECTION_BIT = 0x400  # e-manual: bit 10 of present speed/load, set = CW
AX12A_MAGNITUDE_MASK = 0x3FF
AX12A_STALL_TORQUE_NM = 1.5  # thesis Table 2.1 (stall torque at 12 V)
AX12A_NO_LOAD_SPEED_RAD_S = 59.0 * 2.0 * math.pi / 60.0  # thesis Table 2.1: 59 rpm = 6.178 rad/s
AX12A_MASS_KG = 0.0546  # thesis Table 2.1
AX12A_RANGE_RAD = math.radians(AX12A_RANGE_DEG)
AX12A_RESOLUTION_RAD = AX12A_RAD_PER_TICK  # 0.293 deg (Table 2.1: 0.29 deg)
# Present Load (address 40): "about 0.1 %" of the maximum torque per unit; bit 10 the direction.
AX12A_LOAD_MAX_COUNT = AX12A_LOAD_MAX_RAW
AX12A_LOAD_RESOLUTION = 1.0 / AX12A_LOAD_MAX_COUNT  # fraction of the stall torque per unit
AX12A_LOAD_DIRECTION_BIT = AX12A_DIRECTION_BIT
AX12A_RETURN_DELAY_UNIT_S = 2e-6  # e-manual: return delay time is 2 us per unit
AX12A_BAUD_CLOCK_BPS = 2_000_000  # e-manual: baud = 2 000 000 / (value + 1)
AX12A_BAUD_TOLERANCE = 0.03  # e-manual: up to 3 % baud-rate error is tolerated
AX12A_MODEL_NUMBER = 12  # e-manual: model number of the AX-12A
CONTROL_TABLE_SIZE = 50  # e-manual: addresses 0..49


# --- control table ------------------------------------------------------------------
@dataclass(frozen=True)
class Register:
    """One row of the control table.

    Attributes
    ----------
    name : snake_case name, e.g. ``"goal_position"``.
    address : first byte's address.
    size : 1 or 2 bytes, little endian.
    eeprom : True for the EEPROM area (kept over power cycles, locked by ``lock``).
    writable : False for read-only registers.
    lo, hi : inclusive range of values a write may hold.
    default : the factory value (for a RAM register, its value after power-on).
    """

    name: str
    address: int
    size: int
    eeprom: bool
    writable: bool
    lo: int
    hi: int
    default: int

    def accepts(self, value: int) -> bool:
        """True if a write of ``value`` is within this register's range."""
        return self.lo <= value <= self.hi

    def encode(self, value: int) -> bytes:
        """``value`` as the register's little-endian bytes (range-checked)."""
        if not self.accepts(int(value)):
            raise ParameterError(self.name, value, f"an integer in {self.lo}..{self.hi}")
        return int(value).to_bytes(self.size, "little")

    def decode(self, data: bytes) -> int:
        """The register's value from its ``size`` little-endian bytes."""
        if len(data) != self.size:
            raise ParameterError(f"{self.name} data", bytes(data), f"{self.size} byte(s)")
        return int.from_bytes(bytes(data), "little")


def _ro(name: str, address: int, size: int, default: int = 0, eeprom: bool = False) -> Register:
    return Register(name, address, size, eeprom, False, 0, (1 << (8 * size)) - 1, default)


# e-manual, AX-12A control table (Protocol 1.0). Addresses 10, 15, 19..23, 45, 49 are
# reserved. Read-only registers have no write range; their default is what the
# emulator reports before anything has moved.
CONTROL_TABLE: tuple[Register, ...] = (
    _ro("model_number", 0, 2, AX12A_MODEL_NUMBER, eeprom=True),
    _ro("firmware", 2, 1, 24, eeprom=True),  # version varies by batch; 24 is common
    Register("id", 3, 1, True, True, 0, 253, 1),
    Register("baud_rate", 4, 1, True, True, 0, 254, 1),  # 1 -> 1 Mbps
    Register("return_delay_time", 5, 1, True, True, 0, 254, 250),  # x 2 us
    Register("cw_angle_limit", 6, 2, True, True, 0, 1023, 0),
    Register("ccw_angle_limit", 8, 2, True, True, 0, 1023, 1023),
    Register("temperature_limit", 11, 1, True, True, 0, 99, 70),  # deg C
    Register("min_voltage", 12, 1, True, True, 50, 250, 60),  # x 0.1 V
    Register("max_voltage", 13, 1, True, True, 50, 250, 140),  # x 0.1 V
    Register("max_torque", 14, 2, True, True, 0, 1023, 1023),
    Register("status_return_level", 16, 1, True, True, 0, 2, 2),
    Register("alarm_led", 17, 1, True, True, 0, 127, 36),  # error bits that light the LED
    Register("shutdown", 18, 1, True, True, 0, 127, 36),  # error bits that drop torque
    Register("torque_enable", 24, 1, False, True, 0, 1, 0),
    Register("led", 25, 1, False, True, 0, 1, 0),
    Register("cw_compliance_margin", 26, 1, False, True, 0, 255, 1),
    Register("ccw_compliance_margin", 27, 1, False, True, 0, 255, 1),
    Register("cw_compliance_slope", 28, 1, False, True, 0, 254, 32),
    Register("ccw_compliance_slope", 29, 1, False, True, 0, 254, 32),
    Register("goal_position", 30, 2, False, True, 0, 1023, AX12A_CENTRE_TICK),
    Register("moving_speed", 32, 2, False, True, 0, 1023, 0),
    Register("torque_limit", 34, 2, False, True, 0, 1023, 1023),
    _ro("present_position", 36, 2, AX12A_CENTRE_TICK),
    _ro("present_speed", 38, 2),
    _ro("present_load", 40, 2),
    _ro("present_voltage", 42, 1, 120),  # x 0.1 V: a 12 V supply
    _ro("present_temperature", 43, 1, 25),  # deg C: room temperature
    _ro("registered", 44, 1),
    _ro("moving", 46, 1),
    Register("lock", 47, 1, False, True, 0, 1, 0),  # 1 locks the EEPROM until power-off
    Register("punch", 48, 2, False, True, 32, 1023, 32),
)

REG: Mapping[str, Register] = MappingProxyType({r.name: r for r in CONTROL_TABLE})
REG_AT: Mapping[int, Register] = MappingProxyType({r.address: r for r in CONTROL_TABLE})


def registers_in(address: int, length: int) -> tuple[Register, ...]:
    """The registers that overlap the byte range ``[address, address + length)``."""
    end = address + length
    return tuple(r for r in CONTROL_TABLE if r.address < end and address < r.address + r.size)


def factory_table() -> bytes:
    """The 50-byte control table of a servo fresh from the factory (reserved bytes 0)."""
    table = bytearray(CONTROL_TABLE_SIZE)
    for r in CONTROL_TABLE:
        table[r.address : r.address + r.size] = r.default.to_bytes(r.size, "little")
    return bytes(table)


def baud_rate_bps(value: int) -> float:
    """The bit rate that baud-rate register ``value`` selects, 2 Mbps / (value + 1)."""
    if not REG["baud_rate"].accepts(int(value)):
        raise ParameterError("baud_rate", value, "an integer in 0..254")
    return AX12A_BAUD_CLOCK_BPS / (int(value) + 1)


def baud_rate_register(bps: float) -> int:
    """The baud-rate register value for ``bps``, if the servo can run within 3 %."""
    if not (isinstance(bps, (int, float)) and math.isfinite(bps) and bps > 0):
        raise ParameterError("bps", bps, "a finite number > 0")
    value = min(max(round(AX12A_BAUD_CLOCK_BPS / bps - 1), 0), 254)
    if abs(baud_rate_bps(value) - bps) > AX12A_BAUD_TOLERANCE * bps:
        raise ParameterError("bps", bps, "2e6/(n+1) bps for an integer n in 0..254, within 3 %")
    return value


def return_delay_s(value: int) -> float:
    """Seconds the servo waits before its status packet, for register value ``value``."""
    return AX12A_RETURN_DELAY_UNIT_S * int(value)


# --- status error byte --------------------------------------------------------------
ERROR_FLAGS: tuple[str, ...] = (  # e-manual, Protocol 1.0 status packet: bits 0..6
    "input_voltage",
    "angle_limit",
    "overheating",
    "range",
    "checksum",
    "overload",
    "instruction",
)
ERROR_BIT: Mapping[str, int] = MappingProxyType({f: 1 << i for i, f in enumerate(ERROR_FLAGS)})


def decode_error(byte: int) -> tuple[str, ...]:
    """The names of the error bits set in a status packet's error byte, bit 0 first."""
    if isinstance(byte, bool) or not isinstance(byte, (int, np.integer)) or not 0 <= byte <= 0x7F:
        raise ParameterError("error byte", byte, "an integer in 0..127 (bit 7 is unused)")
    return tuple(f for f in ERROR_FLAGS if byte & ERROR_BIT[f])


class ServoError(HexcpgError):
    """A servo answered with error bits set in its status packet.

    Parameters
    ----------
    servo_id : the ID that answered.
    flags : the names of the bits set (see :data:`ERROR_FLAGS`).
    error_byte : the raw error byte.
    """

    def __init__(self, servo_id: int, flags: tuple[str, ...], error_byte: int):
        self.servo_id = int(servo_id)
        self.flags = tuple(flags)
        self.error_byte = int(error_byte)
        super().__init__(f"servo {self.servo_id}: {', '.join(self.flags)} (status error 0x{self.error_byte:02X})")


class InputVoltageError(ServoError):
    """Supply voltage outside [min_voltage, max_voltage]."""


class AngleLimitError(ServoError):
    """A goal position outside [cw_angle_limit, ccw_angle_limit] was written."""


class OverheatingError(ServoError):
    """Internal temperature above temperature_limit."""


class RangeError(ServoError):
    """A written value was out of range (or its register is read-only)."""


class ChecksumError(ServoError):
    """The servo received an instruction packet with a wrong checksum."""


class OverloadError(ServoError):
    """The load could not be held with the torque limit."""


class InstructionError(ServoError):
    """Undefined instruction, or ACTION without a registered REG_WRITE."""


# The class servo_error picks when several bits are set: hardware alarms (which shut
# the servo down) before protocol complaints.
_ERROR_PRIORITY: tuple[tuple[str, type[ServoError]], ...] = (
    ("overheating", OverheatingError),
    ("overload", OverloadError),
    ("input_voltage", InputVoltageError),
    ("checksum", ChecksumError),
    ("instruction", InstructionError),
    ("range", RangeError),
    ("angle_limit", AngleLimitError),
)


def servo_error(servo_id: int, byte: int) -> ServoError:
    """The typed exception (not raised) for a non-zero status error byte."""
    flags = decode_error(byte)
    if not flags:
        raise ParameterError("error byte", byte, "non-zero (a zero error byte is no error)")
    cls = next(c for f, c in _ERROR_PRIORITY if f in flags)
    return cls(servo_id, flags, byte)


# --- unit conversions ----------------------------------------------------------------
def _finite(name: str, x: ArrayLike) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if not np.all(np.isfinite(a)):
        raise ParameterError(name, a[~np.isfinite(a)].tolist(), "finite (no NaN or inf)")
    return a


def _direction(direction: ArrayLike) -> np.ndarray:
    d = np.asarray(direction)
    if not np.all((d == 1) | (d == -1)):
        raise ParameterError("direction", d.tolist(), "+1 or -1")
    return d.astype(float)


def _raw(name: str, raw: ArrayLike, hi: int) -> np.ndarray:
    r = np.asarray(raw)
    if r.dtype.kind not in "iu" or np.any(r < 0) or np.any(r > hi):
        raise ParameterError(name, r.tolist(), f"integers in 0..{hi}")
    return r.astype(np.int64)


def rad_to_ticks(q: ArrayLike, zero: ArrayLike, direction: ArrayLike, lower: ArrayLike, upper: ArrayLike) -> np.ndarray:
    """Goal-position ticks for joint angles, clamped to the joint and servo limits.

    Parameters
    ----------
    q : (...,) rad, joint angles.
    zero : rad, the joint angle at the centre tick (broadcasts against ``q``).
    direction : +1 or -1, the sign from joint angle to servo ticks.
    lower, upper : rad, joint limits; ``q`` is clamped to them before conversion.

    Returns
    -------
    (...,) int64 ticks in 0..1023. A NaN or inf in ``q`` raises ParameterError.
    """
    q = _finite("q", q)
    zero = _finite("zero", zero)
    lower, upper = _finite("lower", lower), _finite("upper", upper)
    return _ticks(q, zero, _direction(direction), lower, upper)


def _ticks(q: np.ndarray, zero: np.ndarray, d: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """rad_to_ticks's arithmetic, on arguments already checked."""
    q = np.clip(q, lower, upper)
    ticks = np.rint(AX12A_CENTRE_TICK + d * (q - zero) / AX12A_RAD_PER_TICK)
    return np.clip(ticks, 0, AX12A_MAX_TICK).astype(np.int64)


class GoalEncoder:
    """:func:`rad_to_ticks` for fixed joint constants, checked once: the bus converts every
    tick's 24 goals with it (the four constant checks cost more than the conversion)."""

    def __init__(self, zero: ArrayLike, direction: ArrayLike, lower: ArrayLike, upper: ArrayLike):
        self._args = (_finite("zero", zero), _direction(direction), _finite("lower", lower), _finite("upper", upper))

    def __call__(self, q: ArrayLike) -> np.ndarray:
        """Ticks for ``q`` rad, as rad_to_ticks gives them; a NaN or inf in ``q`` raises ParameterError."""
        zero, d, lower, upper = self._args
        return _ticks(_finite("q", q), zero, d, lower, upper)


def tick_to_rad(tick: int, zero: float, direction: float) -> float:
    """:func:`ticks_to_rad` of one position tick (a Python int), with the same arithmetic: a
    tick's few reads convert without numpy's per-call cost (~20 us a call)."""
    if not 0 <= tick <= AX12A_MAX_TICK:
        raise ParameterError("ticks", [tick], f"integers in 0..{AX12A_MAX_TICK}")
    return zero + direction * (tick - AX12A_CENTRE_TICK) * AX12A_RAD_PER_TICK


def load_raw_to_nm(raw: int, stall_nm: float = AX12A_STALL_TORQUE_NM) -> float:
    """:func:`load_to_nm` of one present_load value (a Python int), with the same arithmetic."""
    if not 0 <= raw <= AX12A_DIRECTION_BIT | AX12A_MAGNITUDE_MASK:
        raise ParameterError("raw", [raw], f"integers in 0..{AX12A_DIRECTION_BIT | AX12A_MAGNITUDE_MASK}")
    sign = -1.0 if raw & AX12A_DIRECTION_BIT else 1.0
    return sign * (raw & AX12A_MAGNITUDE_MASK) / AX12A_LOAD_MAX_RAW * float(stall_nm)


def rad_to_tick(q: float, zero: float, direction: float, lower: float, upper: float) -> int:
    """:func:`rad_to_ticks` of one joint (Python floats; the joint's constants already checked),
    with the same arithmetic: the twin answers every READ with it, where numpy's per-call cost
    was about 40 % of its emulator thread. A NaN or inf ``q`` raises ParameterError."""
    if not math.isfinite(q):
        raise ParameterError("q", [q], "finite (no NaN or inf)")
    tick = round(AX12A_CENTRE_TICK + direction * (min(max(q, lower), upper) - zero) / AX12A_RAD_PER_TICK)
    return min(max(tick, 0), AX12A_MAX_TICK)


def _encode_signed_one(value: float, unit: float, name: str) -> int:
    """:func:`_encode_signed` of one value (a Python float), with the same arithmetic."""
    if not math.isfinite(value):
        raise ParameterError(name, [value], "finite (no NaN or inf)")
    return min(round(abs(value) / unit), AX12A_MAGNITUDE_MASK) | (AX12A_DIRECTION_BIT if value < 0 else 0)


def rad_s_to_speed_raw(speed_rad_s: float) -> int:
    """:func:`rad_s_to_present_speed` of one speed (a Python float), with the same arithmetic."""
    return _encode_signed_one(speed_rad_s, AX12A_SPEED_UNIT_RAD_S, "speed_rad_s")


def nm_to_load_raw(load_nm: float, stall_nm: float = AX12A_STALL_TORQUE_NM) -> int:
    """:func:`nm_to_load` of one load (a Python float), with the same arithmetic."""
    return _encode_signed_one(load_nm, float(stall_nm) / AX12A_LOAD_MAX_RAW, "load_nm")


def ticks_to_rad(ticks: ArrayLike, zero: ArrayLike, direction: ArrayLike) -> np.ndarray:
    """(...,) rad joint angles for position ticks (0..1023), the inverse of rad_to_ticks."""
    t = _raw("ticks", ticks, AX12A_MAX_TICK)
    return _finite("zero", zero) + _direction(direction) * (t - AX12A_CENTRE_TICK) * AX12A_RAD_PER_TICK


def moving_speed_to_rad_s(raw: ArrayLike) -> np.ndarray:
    """Speed magnitude in rad/s that a moving_speed value commands (0 means maximum)."""
    r = _raw("moving_speed", raw, AX12A_SPEED_MAX_RAW)
    return np.where(r == 0, AX12A_SPEED_MAX_RAW, r) * AX12A_SPEED_UNIT_RAD_S


def rad_s_to_moving_speed(speed_rad_s: ArrayLike) -> np.ndarray:
    """moving_speed values for speed magnitudes in rad/s, in 1..1023.

    Never 0, which the servo reads as "as fast as you can" rather than "stop".
    """
    s = np.abs(_finite("speed_rad_s", speed_rad_s))
    return np.clip(np.rint(s / AX12A_SPEED_UNIT_RAD_S), 1, AX12A_SPEED_MAX_RAW).astype(np.int64)


def _signed(raw: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    r = _raw("raw", raw, AX12A_DIRECTION_BIT | AX12A_MAGNITUDE_MASK)
    sign = np.where(r & AX12A_DIRECTION_BIT, -1.0, 1.0)
    return sign, (r & AX12A_MAGNITUDE_MASK).astype(float)


def present_speed_to_rad_s(raw: ArrayLike) -> np.ndarray:
    """Signed rad/s in the servo frame (CCW positive) from present_speed (0..2047)."""
    sign, mag = _signed(raw)
    return sign * mag * AX12A_SPEED_UNIT_RAD_S


def _encode_signed(value: ArrayLike, unit: float, name: str) -> np.ndarray:
    """Magnitude in ``unit`` steps (clipped to 1023) plus bit 10 for a negative value."""
    v = _finite(name, value)
    mag = np.clip(np.rint(np.abs(v) / unit), 0, AX12A_MAGNITUDE_MASK).astype(np.int64)
    return mag | np.where(v < 0, AX12A_DIRECTION_BIT, 0)


def rad_s_to_present_speed(speed_rad_s: ArrayLike) -> np.ndarray:
    """present_speed values (0..2047) for signed speeds in rad/s; inverse of present_speed_to_rad_s."""
    return _encode_signed(speed_rad_s, AX12A_SPEED_UNIT_RAD_S, "speed_rad_s")


def nm_to_load(load_nm: ArrayLike, stall_nm: float = AX12A_STALL_TORQUE_NM) -> np.ndarray:
    """present_load values (0..2047) for signed loads in N m; inverse of load_to_nm."""
    return _encode_signed(load_nm, float(stall_nm) / AX12A_LOAD_MAX_RAW, "load_nm")


def load_to_nm(raw: ArrayLike, stall_nm: float = AX12A_STALL_TORQUE_NM) -> np.ndarray:
    """Signed N m in the servo frame (CCW positive) from present_load (0..2047).

    The magnitude is in 1/1023 of the maximum torque, taken as the stall torque.
    """
    sign, mag = _signed(raw)
    return sign * mag / AX12A_LOAD_MAX_RAW * float(stall_nm)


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


@dataclass(frozen=True)
class ServoMap:
    """Which servo is which joint, from the robot description."""

    ids: np.ndarray  # (6, 4) int
    direction: np.ndarray  # (6, 4) int
    zero: np.ndarray  # (6, 4) rad
    lower: np.ndarray  # (4,) rad
    upper: np.ndarray  # (4,) rad

    @classmethod
    def of(cls, robot: ServoLayout) -> ServoMap:
        """From a :class:`hexcpg.robot.Robot`."""
        return cls(
            ids=robot.servo_id,
            direction=robot.servo_direction,
            zero=robot.servo_zero,
            lower=robot.lower,
            upper=robot.upper,
        )

    def where(self, servo_id: int) -> str:
        hit = np.argwhere(self.ids == servo_id)
        if not hit.size:
            return "not in the robot description"
        i, j = hit[0]
        return f"{LEG_NAMES[i]} joint {j + 1}"

    def to_ticks(self, q: np.ndarray) -> np.ndarray:
        """(6, 4) int ticks; raises ParameterError on a non-finite angle (nothing is sent)."""
        return rad_to_ticks(q, self.zero, self.direction, self.lower, self.upper)

    def to_rad(self, ticks: np.ndarray) -> np.ndarray:
        return ticks_to_rad(ticks, self.zero, self.direction)
