"""The physical side of an emulator's servos (:mod:`.emulator`): the :class:`Plant` protocol and
two plants in each servo's own units (its catalogue model, :mod:`hexcpg.servos`).

:class:`KinematicPlant` moves a servo at its moving speed (0: the register's top count), and
reports a present speed as Protocol 1.0's magnitude with bit 10 for CW; :class:`ModelPlant` at
its profile velocity (0: its no-load speed, which caps every speed) with a signed velocity, as
the X-series do. :func:`default_plant` picks the one a model's goal-speed register asks for.
The MuJoCo twin (:class:`hexcpg.sim.twin.MujocoPlant`) is a third plant.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Protocol, runtime_checkable

from ..errors import ParameterError
from ..servo_units import rpm_to_rad_s
from ..servos import ServoModel, ServoRegister, servo_model
from . import protocol1 as p1

DEFAULT_MODEL = "AX-12A"  # the thesis's servo: what an emulator of bare IDs serves
# The speed registers a goal is moved at, first found wins (X-series, then Protocol 1.0 names).
SPEED_REGISTERS = ("profile_velocity", "moving_speed")


@runtime_checkable
class Plant(Protocol):
    """The physical side of the servos, driven by the emulator.

    ``servo`` is a servo's original ID (stable across ID changes). Ticks, speed and
    load are raw register values of the servo's model. The emulator calls
    :meth:`advance` with bus time only, never wall time; a plant is used from the
    emulator's thread alone, under its lock.
    """

    def set_torque(self, servo: int, enabled: bool) -> None:
        """Torque on (hold/track the goal) or off (limp)."""

    def set_goal(self, servo: int, ticks: int, speed_raw: int) -> None:
        """New goal position (0..max tick) and moving speed (0..1023, 0 = maximum)."""

    def advance(self, dt_s: float) -> None:
        """Let ``dt_s`` seconds of bus time pass."""

    def present(self, servo: int) -> tuple[int, int, int]:
        """(present_position 0..max tick, present_speed 0..2047, present_load 0..2047)."""


class KinematicPlant:
    """Servos that move straight to their goal at the moving speed, with no load.

    Each servo in its model's units (``models``: {ID: catalogue model}, default the AX-12A):
    with torque on, a servo moves towards its goal at ``moving_speed`` counts of its model's
    scale (0 means the maximum, 1023 counts: 114 rpm on an AX-12A) and stops there; with
    torque off it stays where it is. Present speed is the commanded speed while moving (bit
    10 set when moving CW, towards lower ticks) and 0 at rest; present load is always 0.
    Motion is piecewise linear, so the result does not depend on how time is split into
    ``advance`` calls. ``initial_ticks``: where the servos start, default each model's centre.
    """

    def __init__(
        self,
        servos: Iterable[int],
        initial_ticks: int | Mapping[int, int] | None = None,
        models: Mapping[int, str | ServoModel] | None = None,
    ):
        servos = tuple(int(s) for s in servos)
        named = models or {}
        self._units = {s: _speed_units(resolve_model(named.get(s, DEFAULT_MODEL))) for s in servos}
        if initial_ticks is None:
            start: Mapping[int, int] = {s: self._centre_tick(s) for s in servos}
        else:
            start = initial_ticks if isinstance(initial_ticks, Mapping) else {s: initial_ticks for s in servos}
        self._pos: dict[int, float] = {}
        for s in servos:
            t = start.get(s, self._centre_tick(s))
            if not 0 <= t <= self._max_tick(s):
                raise ParameterError(f"initial_ticks[{s}]", t, f"in 0..{self._max_tick(s)}")
            self._pos[s] = float(t)
        self._goal = {s: self._pos[s] for s in servos}
        self._speed_raw = {s: 0 for s in servos}
        self._rate = {s: self._ticks_per_s(s, 0) for s in servos}
        self._torque = {s: False for s in servos}
        self._moving = {s: False for s in servos}
        self._t = 0.0  # s of bus time handed to the plant
        self._t_of = {s: 0.0 for s in servos}  # the time each servo was last moved to

    def _update(self, s: int) -> None:
        """Move servo ``s`` through the time that has passed since it was last looked at.

        Motion is piecewise linear, so moving one servo when it is read or commanded is the
        same as moving all of them at every ``advance`` -- and a packet costs O(1), not O(24).
        """
        dt_s = self._t - self._t_of[s]
        if dt_s <= 0.0:
            return
        self._t_of[s] = self._t
        pos = self._pos[s]
        remaining = self._goal[s] - pos
        if not self._torque[s] or remaining == 0.0:
            self._moving[s] = False
            return
        step = self._rate[s] * dt_s
        self._pos[s] = self._goal[s] if abs(remaining) <= step else pos + math.copysign(step, remaining)
        self._moving[s] = self._pos[s] != self._goal[s]

    # The servo's units (its model's); ModelPlant overrides these.
    def _centre_tick(self, servo: int) -> int:
        return self._units[servo][0]

    def _max_tick(self, servo: int) -> int:
        return self._units[servo][1]

    def _ticks_per_s(self, servo: int, speed_raw: int) -> float:
        """Position ticks per second at moving_speed ``speed_raw`` (0 means the maximum count)."""
        _, _, ticks_per_s_per_count, top = self._units[servo]
        return (speed_raw or top) * ticks_per_s_per_count

    def set_torque(self, servo: int, enabled: bool) -> None:
        self._update(servo)
        self._torque[servo] = bool(enabled)
        if not enabled:
            self._moving[servo] = False

    def set_goal(self, servo: int, ticks: int, speed_raw: int) -> None:
        self._update(servo)
        self._goal[servo] = float(ticks)
        self._speed_raw[servo] = int(speed_raw)
        self._rate[servo] = self._ticks_per_s(servo, int(speed_raw))
        self._moving[servo] = self._torque[servo] and self._pos[servo] != self._goal[servo]

    def advance(self, dt_s: float) -> None:
        self._t += dt_s

    def move_by_hand(self, servo: int, ticks: int) -> None:
        """A hand turns a torque-off servo to ``ticks`` (ParameterError outside its travel)."""
        self._update(servo)
        if not 0 <= ticks <= self._max_tick(servo):
            raise ParameterError(f"ticks[{servo}]", ticks, f"in 0..{self._max_tick(servo)}")
        self._pos[servo] = float(ticks)
        self._moving[servo] = False

    def present(self, servo: int) -> tuple[int, int, int]:
        self._update(servo)
        pos = self._pos[servo]
        speed = 0
        if self._moving[servo]:
            speed = self._speed_raw[servo] or self._units[servo][3]
            if self._goal[servo] < pos:
                speed |= p1.DIRECTION_BIT
        return min(max(int(round(pos)), 0), self._max_tick(servo)), speed, 0


def resolve_model(model: str | ServoModel) -> ServoModel:
    return model if isinstance(model, ServoModel) else servo_model(model)


def _speed_units(model: ServoModel) -> tuple[int, int, float, int]:
    """(centre tick, max tick, ticks/s per moving_speed count, the largest count) of a model
    (no moving speed: its no-load speed, whatever the count)."""
    reg = first_register(model, ("moving_speed",))
    if reg is None or reg.scale is None:
        return model.centre_tick, model.max_tick, model.no_load_speed_rad_s / model.rad_per_tick, 1
    return model.centre_tick, model.max_tick, rpm_to_rad_s(reg.scale) / model.rad_per_tick, reg.hi


class ModelPlant(KinematicPlant):
    """:class:`~.emulator.KinematicPlant` in each servo's own units (its catalogue entry).

    ``set_goal`` takes the goal in the model's ticks and the speed in its profile velocity
    (or moving speed) register's counts, 0 meaning its no-load speed; ``present`` returns
    (position ticks, signed velocity in the same counts, load 0).
    """

    def __init__(self, models: Mapping[int, ServoModel], initial_ticks: int | Mapping[int, int] | None = None):
        self._models = dict(models)
        self._speed_reg = {s: first_register(m, SPEED_REGISTERS) for s, m in self._models.items()}
        start = initial_ticks if initial_ticks is not None else {s: m.centre_tick for s, m in self._models.items()}
        super().__init__(self._models, start)

    def _centre_tick(self, servo: int) -> int:
        return self._models[servo].centre_tick

    def _max_tick(self, servo: int) -> int:
        return self._models[servo].max_tick

    def _ticks_per_s(self, servo: int, speed_raw: int) -> float:
        m = self._models[servo]
        reg = self._speed_reg[servo]
        rad_s = m.no_load_speed_rad_s
        if speed_raw and reg is not None and reg.scale is not None:
            rad_s = min(rpm_to_rad_s(speed_raw * reg.scale), rad_s)
        return rad_s / m.rad_per_tick

    def present(self, servo: int) -> tuple[int, int, int]:
        self._update(servo)
        pos = self._pos[servo]
        velocity = 0
        if self._moving[servo]:
            velocity = self._speed_raw[servo] or _no_load_counts(self._models[servo], self._speed_reg[servo])
            if self._goal[servo] < pos:
                velocity = -velocity
        return min(max(int(round(pos)), 0), self._max_tick(servo)), velocity, 0


def first_register(model: ServoModel | Mapping[str, ServoRegister], names: Sequence[str]) -> ServoRegister | None:
    """The first of the registers ``names`` that ``model`` (or its registers by name) has, None if none."""
    have = model if isinstance(model, Mapping) else {r.name: r for r in model.registers}
    return next((have[n] for n in names if n in have), None)


def _no_load_counts(model: ServoModel, reg: ServoRegister | None) -> int:
    if reg is None or reg.scale is None:
        return 0
    return int(round(model.no_load_speed_rpm / reg.scale))


def default_plant(models: Mapping[int, ServoModel]) -> Plant:
    """The plant a bus of ``models`` is served with by default: a :class:`ModelPlant` where a
    model moves at a profile velocity (the X-series), else a :class:`KinematicPlant` (a moving
    speed: the AX and MX series)."""
    if any(first_register(m, SPEED_REGISTERS[:1]) is not None for m in models.values()):
        return ModelPlant(models)
    return KinematicPlant(models, models=models)


__all__ = [
    "DEFAULT_MODEL",
    "SPEED_REGISTERS",
    "KinematicPlant",
    "ModelPlant",
    "Plant",
    "default_plant",
    "first_register",
    "resolve_model",
]
