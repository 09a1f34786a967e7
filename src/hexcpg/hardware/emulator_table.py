"""A servo's control table as the emulator (:mod:`.emulator`) serves it, on either protocol: its
catalogue model's registers (:mod:`hexcpg.servos`, ``data/servos.toml``), each role the
emulator needs found by name, so that an AX-12A and an XL430-W250 differ by data alone.

The roles, first name found wins (the AX and MX series' names, then the X-series'): the goal's
speed (moving speed, profile velocity), the position limits (CW/CCW angle limits, min/max
position limits), the present speed (present speed, present velocity) and load (present load,
present current), the registered flag, and the present voltage. Only what a model has is
served: a lock register (AX, MX), an alarm LED, a voltage alarm (the one-byte min/max voltage
of the AX and MX series), a Hardware Error Status and a Bus Watchdog (X-series).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from ..servos import PRESENT_SPEED_REGISTERS, ServoModel, ServoRegister
from .bauds import register_rate_bps
from .emulator_plants import SPEED_REGISTERS, first_register

PRESENT_VOLTAGE_RAW = 120  # 0.1 V: a 12 V supply
PRESENT_TEMPERATURE_RAW = 25  # deg C: room temperature
POSITION_LIMITS = (("cw_angle_limit", "ccw_angle_limit"), ("min_position_limit", "max_position_limit"))
LOAD_REGISTERS = ("present_load", "present_current")
REGISTERED_REGISTERS = ("registered", "registered_instruction")
VOLTAGE_REGISTERS = ("present_voltage", "present_input_voltage")
# the voltage alarm's (min, max, present): one byte each, where a model has all three (AX, MX)
VOLTAGE_ALARM = ("min_voltage", "max_voltage", "present_voltage")
# what a READ (or register()) must see fresh from the plant
REFRESHED = ("present_position", *PRESENT_SPEED_REGISTERS, *LOAD_REGISTERS, "moving", *REGISTERED_REGISTERS)
BAUD_VALUES = 256  # a baud-rate register is one byte


def _address(reg: ServoRegister | None) -> int | None:
    return None if reg is None else reg.address


@dataclass(frozen=True)
class ControlTable:
    """One model's control table as the emulator serves it (its catalogue entry).

    ``rows``: the registers (address, size, access, area, write range, factory value);
    ``factory``: the bytes of a servo fresh from the factory and just powered on (present
    voltage and temperature as read at 12 V and room temperature); ``reg``: the rows by name;
    the other fields are the registers of the roles the emulator serves (None: the model has
    none), and ``rates_bps``: the bit rate of each baud-rate register value (None: no rate).
    """

    model: ServoModel
    rows: tuple[ServoRegister, ...]
    reg: Mapping[str, ServoRegister]
    factory: bytes
    goal: ServoRegister
    speed: ServoRegister | None
    limits: tuple[ServoRegister, ServoRegister] | None
    present_position: ServoRegister
    present_speeds: tuple[ServoRegister, ...]
    present_loads: tuple[ServoRegister, ...]
    moving: ServoRegister | None
    registered: ServoRegister | None
    voltage_alarm: tuple[int, int, int] | None  # addresses of (min, max, present), one byte each
    lock: ServoRegister | None
    alarm_led: ServoRegister | None
    led: ServoRegister | None
    hardware_error: ServoRegister | None
    watchdog_at: int | None
    id_at: int
    baud_at: int
    delay_at: int
    level_at: int
    torque_at: int
    shutdown: ServoRegister
    rates_bps: tuple[float | None, ...]

    @classmethod
    def of(cls, model: ServoModel) -> ControlTable:
        reg = MappingProxyType({r.name: r for r in model.registers})
        table = bytearray(max(r.address + r.size for r in model.registers))
        for r in model.registers:
            table[r.address : r.address + r.size] = r.default.to_bytes(r.size, "little")
        volts = first_register(reg, VOLTAGE_REGISTERS)
        for present, raw in ((volts, PRESENT_VOLTAGE_RAW), (reg.get("present_temperature"), PRESENT_TEMPERATURE_RAW)):
            if present is not None:
                table[present.address : present.address + present.size] = raw.to_bytes(present.size, "little")
        limits = next(((reg[lo], reg[hi]) for lo, hi in POSITION_LIMITS if lo in reg and hi in reg), None)
        alarm = None
        if all(n in reg and reg[n].size == 1 for n in VOLTAGE_ALARM):
            low, high, now = (reg[n].address for n in VOLTAGE_ALARM)
            alarm = (low, high, now)
        return cls(
            model=model,
            rows=tuple(model.registers),
            reg=reg,
            factory=bytes(table),
            goal=reg["goal_position"],
            speed=first_register(reg, SPEED_REGISTERS),
            limits=limits,
            present_position=reg["present_position"],
            present_speeds=tuple(reg[n] for n in PRESENT_SPEED_REGISTERS if n in reg),
            present_loads=tuple(reg[n] for n in LOAD_REGISTERS if n in reg),
            moving=reg.get("moving"),
            registered=first_register(reg, REGISTERED_REGISTERS),
            voltage_alarm=alarm,
            lock=reg.get("lock"),
            alarm_led=reg.get("alarm_led"),
            led=reg.get("led"),
            hardware_error=reg.get("hardware_error_status"),
            watchdog_at=_address(reg.get("bus_watchdog")),
            id_at=reg["id"].address,
            baud_at=reg["baud_rate"].address,
            delay_at=reg["return_delay_time"].address,
            level_at=reg["status_return_level"].address,
            torque_at=reg["torque_enable"].address,
            shutdown=reg["shutdown"],
            rates_bps=tuple(register_rate_bps(model, raw) for raw in range(BAUD_VALUES)),
        )

    def registers_in(self, address: int, length: int) -> tuple[ServoRegister, ...]:
        """The registers that overlap the byte range ``[address, address + length)``."""
        end = address + length
        return tuple(r for r in self.rows if r.address < end and address < r.address + r.size)


@dataclass
class EmulatedServo:
    """One virtual servo's mutable state (private to the emulator thread)."""

    key: int  # original ID, the plant's key
    table: bytearray
    control: ControlTable  # its model's table
    registered: tuple[int, bytes] | None = None
    alarm: int = 0  # hardware alarm bits held until the fault goes away (never, here)
    reset_done: bool = False
    onsets_done: set[tuple[str, float]] = field(default_factory=set)

    @property
    def bus_id(self) -> int:
        return self.table[self.control.id_at]

    def get(self, reg: ServoRegister, signed: bool = False) -> int:
        return int.from_bytes(self.table[reg.address : reg.address + reg.size], "little", signed=signed)

    def put(self, reg: ServoRegister, value: int, signed: bool = False) -> None:
        self.table[reg.address : reg.address + reg.size] = int(value).to_bytes(reg.size, "little", signed=signed)

    @property
    def speed(self) -> int:
        """The goal's speed register (0 where the model has none)."""
        reg = self.control.speed
        return 0 if reg is None else self.get(reg)

    @property
    def torque_on(self) -> bool:
        return bool(self.table[self.control.torque_at])


__all__ = ["PRESENT_TEMPERATURE_RAW", "PRESENT_VOLTAGE_RAW", "REFRESHED", "ControlTable", "EmulatedServo"]
