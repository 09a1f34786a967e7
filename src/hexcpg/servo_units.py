"""Servo units: the one module that converts between SI and Dynamixel register values.

As pypot's ``dynamixel/conversion.py``, but with every number from the servo catalogue
(:mod:`hexcpg.servos`, ``data/servos.toml``): nothing here knows a model by its name. The rest
of hexcpg works in radians, rad/s, N m and seconds; the bus converts at its edge with these.

* position: ``q = zero + direction * (ticks - centre_tick) * rad_per_tick``, ticks in
  0..position_ticks - 1, ``rad_per_tick = position_range_deg / position_ticks`` in radians;
  ``zero`` and ``direction`` come from the robot description (``Robot.servo_zero``,
  ``Robot.servo_direction``);
* speed: one count of a speed register is its catalogue ``scale`` in rev/min;
* load: present load's full scale is the stall torque (``load_full_scale`` counts on a
  Protocol 1.0 model, 100 % in the register's scale on Protocol 2.0);
* sign: on a model with a ``direction_bit`` (Protocol 1.0), present speed and load are a
  magnitude and that bit, set for CW (negative here); otherwise signed counts;
* time: a return delay count is its register's scale in microseconds; a Protocol 1.0 baud
  is ``baud_clock_bps / (value + 1)`` (but for the values of a model's ``baud_table_bps``).

The pure functions take the :class:`~hexcpg.servos.ServoModel` first; :class:`ServoMap`
(each joint of a robot) and :class:`FeedbackUnits` (what a plant writes into a model's
registers) hold the same arithmetic for the bus's and the twin's hot paths.

>>> from hexcpg.servos import servo_model
>>> round(speed_rad_s_per_count(servo_model("AX-12A")), 6)
0.011624
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .errors import ConfigError, ParameterError
from .legs import LEG_NAMES
from .servos import (
    GOAL_SPEED_REGISTERS,
    PRESENT_SPEED_REGISTERS,
    SERVO_CATALOGUE_FILE,
    ServoLayout,
    ServoModel,
    ServoRegister,
    servo_catalogue,
    servo_model,
)

BAUD_TOLERANCE = 0.03  # e-manual (AX-12A, MX-28): up to 3 % baud-rate error is tolerated
PERCENT = 100.0
SECONDS_PER_MINUTE = 60.0
SECONDS_PER_US = 1e-6
RETURN_DELAY_REGISTER = "return_delay_time"  # e-manual: its scale is the unit, 2 us on every model here


# --- the model's units ------------------------------------------------------------------
def rpm_to_rad_s(rev_per_min: float) -> float:
    """rad/s for ``rev_per_min`` rev/min."""
    return rev_per_min * 2.0 * math.pi / SECONDS_PER_MINUTE


def goal_speed_register(model: ServoModel) -> ServoRegister | None:
    """The register a position goal's speed goes in (:data:`~hexcpg.servos.GOAL_SPEED_REGISTERS`,
    in rev/min per count), None where the model has none."""
    regs = {r.name: r for r in model.registers}
    return next((regs[n] for n in GOAL_SPEED_REGISTERS if n in regs and regs[n].unit == "rev/min"), None)


def present_speed_register(model: ServoModel) -> ServoRegister | None:
    """The register the model reports its speed in (rev/min per count), None where it has none."""
    regs = {r.name: r for r in model.registers}
    return next((regs[n] for n in PRESENT_SPEED_REGISTERS if n in regs and regs[n].unit == "rev/min"), None)


def speed_rad_s_per_count(model: ServoModel) -> float:
    """rad/s, one count of the model's present speed (ParameterError where it reports none)."""
    reg = present_speed_register(model)
    if reg is None or reg.scale is None:
        raise ParameterError("servo model", model.name, "a model with a present speed in rev/min")
    return rpm_to_rad_s(reg.scale)


def direction_mask(model: ServoModel) -> int:
    """The direction bit of the model's present speed and load as a mask (0x400 for bit 10),
    0 for a model that reports signed counts."""
    return 0 if model.direction_bit is None else 1 << model.direction_bit


def load_full_scale(model: ServoModel) -> float:
    """Counts of the model's present load at its stall torque (NaN where it reports no load in %)."""
    if model.load_full_scale is not None:
        return float(model.load_full_scale)
    reg = next((r for r in model.registers if r.name == "present_load"), None)
    if reg is None or reg.unit != "%" or reg.scale is None:
        return math.nan
    return PERCENT / reg.scale


def load_nm_per_count(model: ServoModel) -> float:
    """N m per count of ``model``'s present load (its full scale taken as the stall torque), NaN
    where the model reports no load in % (the XM430-W350 reports a current)."""
    reg = next((r for r in model.registers if r.name == "present_load"), None)
    if reg is None or reg.unit != "%" or reg.scale is None:
        return math.nan
    if model.load_full_scale is not None:
        return model.stall_torque_nm / model.load_full_scale
    return model.stall_torque_nm * reg.scale / PERCENT


def return_delay_s(model: ServoModel, value: int) -> float:
    """Seconds the servo waits before its status packet, for return delay register ``value``."""
    reg = model.register(RETURN_DELAY_REGISTER)
    if reg.unit != "us" or reg.scale is None:
        raise ParameterError("servo model", model.name, f"a {RETURN_DELAY_REGISTER} register in us")
    return reg.scale * SECONDS_PER_US * int(value)


def baud_rate_bps(model: ServoModel, value: int) -> float:
    """bps that baud-rate register ``value`` selects on a model with a baud clock (Protocol 1.0):
    ``baud_clock_bps / (value + 1)``, or the rate the model's ``baud_table_bps`` gives ``value``
    (the MX-28's 250-252); ParameterError for a value outside the register's range."""
    if model.baud_clock_bps is None:
        raise ParameterError("servo model", model.name, "a model whose baud rate divides a clock (Protocol 1.0)")
    reg = model.register("baud_rate")
    if not reg.accepts(int(value)):
        raise ParameterError("baud_rate", value, f"in {reg.lo}..{reg.hi} (the {model.name}'s baud-rate register)")
    return dict(model.baud_table_bps).get(int(value), model.baud_clock_bps / (int(value) + 1))


def _shared(what: str, values: Iterable[Any]) -> Any:
    """The one value every catalogue model concerned has; ConfigError naming them otherwise."""
    found = set(values)
    if len(found) != 1:
        raise ConfigError(
            f"<hexcpg>/{SERVO_CATALOGUE_FILE}", what, f"one value on every model, got {sorted(map(str, found))}"
        )
    return found.pop()


def protocol_models(protocol: float) -> tuple[ServoModel, ...]:
    """The catalogue's models of ``protocol`` (1.0 or 2.0)."""
    return tuple(m for m in servo_catalogue().values() if m.protocol == protocol)


# Protocol 1.0's sign and baud, from its catalogue models (ConfigError at import if they differ): a
# present speed or load is a magnitude and this bit, and a baud the register divides this clock.
P1_DIRECTION_BIT = _shared("direction_bit", (direction_mask(m) for m in protocol_models(1.0)))
P1_MAGNITUDE_MAX = P1_DIRECTION_BIT - 1
P1_BAUD_CLOCK_BPS = _shared("baud_clock_bps", (m.baud_clock_bps for m in protocol_models(1.0)))
# s, one unit of every catalogue model's return delay (e-manual: 2 us), what the wire-time model counts
RETURN_DELAY_UNIT_S = _shared(RETURN_DELAY_REGISTER, (return_delay_s(m, 1) for m in servo_catalogue().values()))


# --- checks -----------------------------------------------------------------------------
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


# --- position -----------------------------------------------------------------------------
def rad_to_ticks(
    model: ServoModel, q: ArrayLike, zero: ArrayLike, direction: ArrayLike, lower: ArrayLike, upper: ArrayLike
) -> np.ndarray:
    """Goal-position ticks of ``model`` for joint angles, clamped to the joint and servo limits.

    Parameters
    ----------
    model : the joint's servo model.
    q : (...,) rad, joint angles.
    zero : rad, the joint angle at the centre tick (broadcasts against ``q``).
    direction : +1 or -1, the sign from joint angle to servo ticks.
    lower, upper : rad, joint limits; ``q`` is clamped to them before conversion.

    Returns
    -------
    (...,) int64 ticks in 0..position_ticks - 1. A NaN or inf in ``q`` raises ParameterError.
    """
    q = np.clip(_finite("q", q), _finite("lower", lower), _finite("upper", upper))
    d = _direction(direction)
    ticks = np.rint(model.centre_tick + d * (q - _finite("zero", zero)) / model.rad_per_tick)
    return np.clip(ticks, 0, model.position_ticks - 1).astype(np.int64)


def ticks_to_rad(model: ServoModel, ticks: ArrayLike, zero: ArrayLike, direction: ArrayLike) -> np.ndarray:
    """(...,) rad joint angles for position ticks of ``model``, the inverse of :func:`rad_to_ticks`."""
    t = _raw("ticks", ticks, model.position_ticks - 1)
    out: np.ndarray = _finite("zero", zero) + _direction(direction) * (t - model.centre_tick) * model.rad_per_tick
    return out


# --- speed and load -----------------------------------------------------------------------
def goal_speed_to_rad_s(model: ServoModel, raw: ArrayLike) -> np.ndarray:
    """Speed magnitude in rad/s that a goal-speed register value commands (0 means as fast as
    it can: the register's top count)."""
    reg = goal_speed_register(model)
    if reg is None or reg.scale is None:
        raise ParameterError("servo model", model.name, "a model with a goal-speed register in rev/min")
    r = _raw(reg.name, raw, reg.hi)
    out: np.ndarray = np.where(r == 0, reg.hi, r) * rpm_to_rad_s(reg.scale)
    return out


def rad_s_to_goal_speed(model: ServoModel, speed_rad_s: ArrayLike) -> np.ndarray:
    """Goal-speed register values for speed magnitudes in rad/s, in 1..the register's top.

    Never 0, which the servo reads as "as fast as you can" rather than "stop".
    """
    reg = goal_speed_register(model)
    if reg is None or reg.scale is None:
        raise ParameterError("servo model", model.name, "a model with a goal-speed register in rev/min")
    s = np.abs(_finite("speed_rad_s", speed_rad_s))
    return np.clip(np.rint(s / rpm_to_rad_s(reg.scale)), 1, reg.hi).astype(np.int64)


def _signed_count(model: ServoModel, raw: ArrayLike, size: int) -> np.ndarray:
    """Signed counts of a present speed or load register of ``size`` bytes."""
    mask = direction_mask(model)
    if mask:
        r = _raw("raw", raw, mask | (mask - 1))
        out: np.ndarray = np.where(r & mask, -1.0, 1.0) * (r & (mask - 1)).astype(float)
        return out
    r = _raw("raw", raw, (1 << (8 * size)) - 1)
    return np.where(r >= 1 << (8 * size - 1), r - (1 << (8 * size)), r).astype(float)


def _register_of(model: ServoModel, signed: ArrayLike, unit: float, size: int, name: str) -> np.ndarray:
    """The register values of signed values in ``unit`` steps (the magnitude clipped to its top)."""
    v = _finite(name, signed)
    mask = direction_mask(model)
    if mask:
        mag = np.clip(np.rint(np.abs(v) / unit), 0, mask - 1).astype(np.int64)
        return mag | np.where(v < 0, mask, 0)
    top = (1 << (8 * size - 1)) - 1
    counts = np.clip(np.rint(v / unit), -top, top).astype(np.int64)
    return np.where(counts < 0, counts + (1 << (8 * size)), counts)


def present_speed_to_rad_s(model: ServoModel, raw: ArrayLike) -> np.ndarray:
    """Signed rad/s in the servo frame (CCW positive) from present speed register values."""
    reg = present_speed_register(model)
    size = 2 if reg is None else reg.size
    return _signed_count(model, raw, size) * speed_rad_s_per_count(model)


def rad_s_to_present_speed(model: ServoModel, speed_rad_s: ArrayLike) -> np.ndarray:
    """Present speed register values for signed speeds in rad/s; inverse of present_speed_to_rad_s."""
    unit = speed_rad_s_per_count(model)
    reg = present_speed_register(model)
    return _register_of(model, speed_rad_s, unit, 2 if reg is None else reg.size, "speed_rad_s")


def load_to_nm(model: ServoModel, raw: ArrayLike, stall_nm: float | None = None) -> np.ndarray:
    """Signed N m in the servo frame (CCW positive) from present load register values.

    The magnitude is in 1/load_full_scale of the maximum torque, taken as ``stall_nm`` (default:
    the model's stall torque).
    """
    stall = model.stall_torque_nm if stall_nm is None else float(stall_nm)
    size = model.register("present_load").size
    # count x N m per count, as ServoMap.count_to_nm (load_nm_per_count): the same float, bit for bit
    return _signed_count(model, raw, size) * (stall / load_full_scale(model))


def nm_to_load(model: ServoModel, load_nm: ArrayLike, stall_nm: float | None = None) -> np.ndarray:
    """Present load register values for signed loads in N m; inverse of load_to_nm."""
    stall = model.stall_torque_nm if stall_nm is None else float(stall_nm)
    size = model.register("present_load").size
    return _register_of(model, load_nm, stall / load_full_scale(model), size, "load_nm")


# --- a robot's joints and a plant's registers ------------------------------------------------
@dataclass(frozen=True)
class ServoMap:
    """Which servo is which joint (the robot description's IDs, directions, zeros and limits),
    in each joint's servo units (its catalogue model): where the bus turns radians, rad/s and
    N m into ticks and counts, and back, for every model on either protocol.

    ``ids``, ``direction`` (+1/-1) and ``zero`` (rad) are (6, n), ``lower`` and ``upper`` (rad)
    (n,); every array below is (n,) too, one value per joint, from the joint's catalogue entry:

    * position: ``q = zero + direction * (ticks - centre) * rad_per_tick``, ticks in 0..max_tick;
    * load: ``tau = direction * count * load_nm_per_count`` N m, for the signed count of the
      present load (the protocol's bus decodes its sign; the full scale is the stall torque);
    * goal speed: ``s`` rad/s is ``round(s / speed_rad_s_per_count)`` counts, in 1..speed_max_count.
    """

    ids: np.ndarray
    direction: np.ndarray
    zero: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    centre: np.ndarray
    rad_per_tick: np.ndarray
    max_tick: np.ndarray
    load_nm_per_count: np.ndarray
    speed_rad_s_per_count: np.ndarray
    speed_max_count: np.ndarray
    _scalars: tuple[Any, ...] = field(default=(), init=False, repr=False, compare=False)

    @classmethod
    def of(cls, robot: ServoLayout) -> ServoMap:
        """From a :class:`hexcpg.robot.Robot` and the catalogue entries of its servo models."""
        models = [servo_model(m) for m in robot.servo_models]
        speed = [goal_speed_register(m) for m in models]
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
            speed_rad_s_per_count=np.array([rpm_to_rad_s(r.scale) if r and r.scale else math.nan for r in speed]),
            speed_max_count=np.array([r.hi if r else 0 for r in speed], dtype=np.int64),
        )

    def __post_init__(self) -> None:
        # the per-read conversions' constants as Python floats: a numpy call costs ~20 us a read
        scalars = (self.zero, self.direction, self.centre, self.rad_per_tick, self.max_tick, self.load_nm_per_count)
        object.__setattr__(self, "_scalars", tuple(np.asarray(a, dtype=float).tolist() for a in scalars))

    def where(self, servo_id: int) -> str:
        """Which leg and joint ``servo_id`` drives, in words."""
        hit = np.argwhere(self.ids == servo_id)
        if not hit.size:
            return "not in the robot description"
        i, j = hit[0]
        return f"{LEG_NAMES[i]} joint {j + 1}"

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
    the model's counts (its catalogue scales). On a model with a direction bit (Protocol 1.0)
    a present value is a magnitude with that bit set when negative (CW); else (Protocol 2.0)
    a signed count. The full scale of the load is the stall torque (:func:`load_nm_per_count`).
    """

    model: str
    protocol: float
    direction_mask: int  # the present values' direction bit (a sign-magnitude model), else 0
    goal_rad_s_per_count: float  # the goal-speed register; 0 counts: as fast as it can
    speed_rad_s_per_count: float
    speed_max_count: int
    load_nm_per_count: float
    load_max_count: int

    @classmethod
    def of(cls, model: ServoModel) -> FeedbackUnits:
        """``model``'s units; ParameterError for a model whose goal speed, present speed or
        present load (in %) the catalogue does not give (the XM430-W350 reports a current)."""
        goal = goal_speed_register(model)
        speed = present_speed_register(model)
        per_nm = load_nm_per_count(model)
        if goal is None or speed is None or speed.scale is None or goal.scale is None or not math.isfinite(per_nm):
            raise ParameterError(
                "servo model", model.name, "a model with a goal speed, a present speed and a present load in %"
            )
        mask = direction_mask(model)
        signed_max = (1 << (8 * speed.size - 1)) - 1
        return cls(
            model=model.name,
            protocol=model.protocol,
            direction_mask=mask,
            goal_rad_s_per_count=rpm_to_rad_s(goal.scale),
            speed_rad_s_per_count=rpm_to_rad_s(speed.scale),
            speed_max_count=mask - 1 if mask else signed_max,
            load_nm_per_count=per_nm,
            load_max_count=int(round(model.stall_torque_nm / per_nm)),  # the stall torque: 100 %
        )

    def goal_rate_rad_s(self, count: int) -> float:
        """rad/s a goal-speed register of ``count`` drives at (inf for 0: no limit; Protocol
        1.0's bit 10, the wheel mode's direction, is dropped)."""
        c = int(count) & (self.direction_mask - 1) if self.direction_mask else int(count)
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
        if self.direction_mask:
            return min(round(abs(value) / unit), top) | (self.direction_mask if value < 0 else 0)
        return max(-top, min(top, round(value / unit)))


__all__ = [
    "BAUD_TOLERANCE",
    "P1_BAUD_CLOCK_BPS",
    "P1_DIRECTION_BIT",
    "P1_MAGNITUDE_MAX",
    "RETURN_DELAY_UNIT_S",
    "FeedbackUnits",
    "ServoMap",
    "baud_rate_bps",
    "direction_mask",
    "goal_speed_register",
    "goal_speed_to_rad_s",
    "load_full_scale",
    "load_nm_per_count",
    "load_to_nm",
    "nm_to_load",
    "present_speed_register",
    "present_speed_to_rad_s",
    "protocol_models",
    "rad_s_to_goal_speed",
    "rad_s_to_present_speed",
    "rad_to_ticks",
    "return_delay_s",
    "rpm_to_rad_s",
    "speed_rad_s_per_count",
    "ticks_to_rad",
]
