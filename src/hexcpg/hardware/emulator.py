"""A byte-level emulator of a bus of Protocol 1.0 servos (AX-12A, AX-18A, MX-28), served on a pseudo-terminal.

The emulator lets the real driver stack (pyserial, ``dynamixel_sdk``) run with no
hardware: :class:`AX12Emulator` opens a pty, and anything that opens ``emulator.device``
as a serial port talks Protocol 1.0 to N virtual servos::

    client (SDK)  --instruction bytes-->  pty slave | pty master  --> emulator thread
                  <--status bytes-------                          <-- servos + Plant

Each servo has its catalogue model's control table (:mod:`hexcpg.servos`, ``data/servos.toml``:
addresses, sizes, access, EEPROM/RAM, factory values and write ranges; the AX-12A's 50 bytes
by default) and its model's units (ticks over its travel, centre tick, speed counts), and
answers PING, READ, WRITE, REG_WRITE/ACTION, SYNC_WRITE and RESET as the e-manual says.
``record_goals`` keeps every goal position a servo is written, to check a driver's units.

Time. Nothing here depends on the CPU's speed: the emulator keeps a *virtual bus
clock*. Every byte that crosses the bus costs ``10 / baud`` seconds (8N1 framing), and a
status packet costs the servo's return delay on top (:mod:`.wire_time`). The clock, and the :class:`Plant`
that moves the servos, advance only by that bus time (and by :meth:`AX12Emulator.idle`),
so a test that polls positions sees motion at the commanded speed in bus time. With
``realtime=True`` the bus clock follows the wall clock instead: silence on the line
counts as idle bus time (the plant moves on), and no status reaches the client before its
bytes could have crossed the wire (the pty's own hop, measured at start, is counted as wire
time: the bytes were on their way; see :data:`PTY_HOP_CAP_S`).

Wall time still matters at one place: the SDK gives up on a status after
``2 * LATENCY_TIMER + 2`` ms of *wall* time (34 ms by default). A slow
``Plant.advance`` (it runs on the emulator thread, inside every packet) or a loaded
machine can push a good answer past that; tests that need every answer raise
``dynamixel_sdk.port_handler.LATENCY_TIMER``, the SDK's allowance for USB latency.

Motion. A :class:`Plant` owns the servos' physical state. It is keyed by each servo's
*original* ID (the one it had when the emulator was built), which stays its identity
when its bus ID changes. :class:`KinematicPlant` moves each servo to its goal at the
moving speed; a physics-backed plant can replace it.

Faults. :class:`FaultSpec` (or its string form, :func:`parse_faults`) corrupts, drops or
delays status packets at random (a seeded generator), removes servos from the bus,
raises overload/overheating alarms, and resets a servo to factory settings (ID 1) after
some bus time, as a brown-out does.

Not modelled: wheel mode (both angle limits 0), compliance, punch, temperature and
voltage dynamics, and the timing of byte collisions (two servos answering one packet
garble each other's bytes; the emulator ANDs them, as a wired-AND line would).
"""

from __future__ import annotations

import array
import contextlib
import fcntl
import math
import os
import select
import termios
import threading
import time
import tty
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from types import MappingProxyType
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..errors import HexcpgError, ParameterError, UnknownNameError
from ..servo_units import BAUD_TOLERANCE as AX12A_BAUD_TOLERANCE
from ..servo_units import P1_BAUD_CLOCK_BPS as AX12A_BAUD_CLOCK_BPS
from ..servos import ServoModel, ServoRegister, servo_model
from . import protocol1 as p1
from .codec import PROTOCOL_1, Codec, Parser
from .frames import BadFrame, Discarded, Event, Instruction
from .protocol1 import ERROR_BIT
from .wire_time import MAX_LATENCY_S, packet_time_s, status_time_s

# What an emulator of bare IDs serves: the thesis's servo. The baud-rate formula (2 Mbps / (n + 1)),
# the return delay's 2 us per count and the status error bits are those of every Protocol 1.0
# model here (e-manual, AX-12A, AX-18A and MX-28 pages: n < 250).
DEFAULT_MODEL = "AX-12A"
PRESENT_VOLTAGE_RAW = 120  # 0.1 V: a 12 V supply
PRESENT_TEMPERATURE_RAW = 25  # deg C: room temperature

DEFAULT_BAUD_BPS = 1_000_000  # e-manual: AX-12A factory baud (register value 1)
# dynamixel_sdk PortHandler.setPacketTimeout: 2 x 16 ms latency timer + 2 ms + bytes;
# a status sent 50 ms late therefore arrives after the SDK has given up on it.
LATE_DELAY_S = 0.050
# A partial frame is dropped after this much silence, so a corrupted LENGTH byte cannot
# swallow the next instruction (a real servo resets its receiver much sooner).
RX_IDLE_FLUSH_S = 0.010
SETTLE_WAIT_S = 1.0  # s of wall time idle() waits for the thread to take the bytes sent before it
SETTLE_POLL_S = 0.0002
SETTLE_QUIET_S = 0.0005  # nothing waiting or being taken for this long: the bytes sent are all taken
STOP_JOIN_TIMEOUT_S = 2.0
WRITE_WAIT_S = 0.1  # how long to wait for room in the pty before dropping a status
# A status is held until its due time on the wall clock: time.sleep for all but the last
# SPIN_S of the wait, then a spin to the due time. Linux lets a sleep overshoot by the thread's
# timer slack (50 us by default) plus its wake-up; the emulator's thread sets its slack to
# TIMER_SLACK_NS, so that its spin is short and leaves the other core to the client and to the
# kernel's worker that moves the pty's bytes (on a 2-core machine, two spinning processes hold
# that worker off).
SPIN_S = 80e-6
TIMER_SLACK_NS = 1000
PR_SET_TIMERSLACK = 29  # linux/prctl.h
# The pty's own hop (the kernel moving bytes from one side to the other) stands for the wire,
# not for the servos: it is measured at start (the least of PTY_HOP_SAMPLES one-way hops) and
# credited, at most PTY_HOP_CAP_S each way, an instruction's bytes being on the wire while they
# crossed it, a status leaving that much early. The cap keeps the credit below every hop: the
# least of a start's samples was 9-24 us on the 2-core development machine, as its load varied.
PTY_HOP_SAMPLES = 64
PTY_HOP_CAP_S = 8e-6
MAX_POLL_S = 1.0  # the longest ``poll_s`` taken (a second of a core after each status)
TIMING_SAMPLES = 4096  # replies kept for the emulator's own timing figures
FAULT_KEYS = ("corrupt", "drop", "late", "late_s", "missing", "overload", "overheat", "reset_id", "seed")


# --- plants ------------------------------------------------------------------------------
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
        self._units = {s: _speed_units(_model(named.get(s, DEFAULT_MODEL))) for s in servos}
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

    # The servo's units (its model's); a plant of X-series servos (hexcpg.hardware.emulator2) overrides these.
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


def _baud_value(bps: float) -> int | None:
    """The Protocol 1.0 baud-rate register value that runs ``bps`` within 3 % (2 Mbps / (n + 1)), or None."""
    n = max(round(AX12A_BAUD_CLOCK_BPS / bps - 1), 0)
    return n if abs(AX12A_BAUD_CLOCK_BPS / (n + 1) - bps) <= AX12A_BAUD_TOLERANCE * bps else None


def _model(model: str | ServoModel) -> ServoModel:
    return model if isinstance(model, ServoModel) else servo_model(model)


def _speed_units(model: ServoModel) -> tuple[int, int, float, int]:
    """(centre tick, max tick, ticks/s per moving_speed count, the largest count) of a model
    (no moving speed: its no-load speed, whatever the count)."""
    reg = next((r for r in model.registers if r.name == "moving_speed"), None)
    if reg is None or reg.scale is None:
        return model.centre_tick, model.max_tick, model.no_load_speed_rad_s / model.rad_per_tick, 1
    rad_s = reg.scale * 2.0 * math.pi / 60.0  # rev/min per count
    return model.centre_tick, model.max_tick, rad_s / model.rad_per_tick, reg.hi


# --- faults ------------------------------------------------------------------------------
@dataclass(frozen=True)
class FaultSpec:
    """Faults to inject, all off by default.

    Attributes
    ----------
    corrupt, drop, late : probability, per status packet, of flipping bits in one of
        its bytes, of not sending it, of sending it ``late_s`` late.
    late_s : how late, in wall-clock seconds; the default beats the SDK's default
        34 ms timeout (raise it where the SDK's latency timer is raised).
    missing : original IDs of servos that are not on the bus at all.
    overload, overheat : (original ID, onset in s of bus time) pairs: from the onset
        the servo's status carries that alarm bit and, as its shutdown register asks
        (factory: both), its torque drops.
    reset_id : (original ID, time in s of bus time) pairs: at that time the servo loses
        its settings as in a brown-out: factory control table, ID 1, torque off.
    seed : seed of the generator that draws the random faults.
    """

    corrupt: float = 0.0
    drop: float = 0.0
    late: float = 0.0
    late_s: float = LATE_DELAY_S
    missing: tuple[int, ...] = ()
    overload: tuple[tuple[int, float], ...] = ()
    overheat: tuple[tuple[int, float], ...] = ()
    reset_id: tuple[tuple[int, float], ...] = ()
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("corrupt", "drop", "late"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0.0 <= v <= 1.0):
                raise ParameterError(name, v, "a probability in [0, 1]")
        if not (isinstance(self.late_s, (int, float)) and 0.0 < self.late_s < math.inf):
            raise ParameterError("late_s", self.late_s, "a finite time > 0 s")
        for name in ("overload", "overheat", "reset_id"):
            for _servo, t in getattr(self, name):
                if not (math.isfinite(t) and t >= 0.0):
                    raise ParameterError(f"{name} time", t, "a finite time >= 0 s")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError("faults seed", self.seed, "a whole number >= 0")

    @property
    def servos(self) -> set[int]:
        """Every original ID named by a fault."""
        named = set(self.missing)
        for pairs in (self.overload, self.overheat, self.reset_id):
            named.update(s for s, _ in pairs)
        return named


def parse_faults(spec: str) -> FaultSpec:
    """A :class:`FaultSpec` from ``"key=value,..."``.

    Keys: ``corrupt``, ``drop``, ``late`` (probabilities), ``late_s`` (seconds),
    ``missing`` (IDs joined by
    ``+``), ``overload``, ``overheat``, ``reset_id`` (``ID`` or ``ID@seconds`` joined by
    ``+``) and ``seed`` (an integer). Example:
    ``"corrupt=0.01,drop=0.01,late=0.005,missing=5+7,overload=12,reset_id=1@2.0,seed=0"``.
    """
    allowed = f"comma-separated key=value pairs with keys from {', '.join(FAULT_KEYS)}"
    values: dict[str, Any] = {}  # FaultSpec's keyword arguments, each of its field's type
    for item in (s.strip() for s in spec.split(",")):
        if not item:
            continue
        key, sep, value = (x.strip() for x in item.partition("="))
        if not sep or key not in FAULT_KEYS or key in values:
            raise ParameterError("faults", item, allowed + ", each at most once")
        try:
            if key in ("corrupt", "drop", "late", "late_s"):
                values[key] = float(value)
            elif key == "seed":
                values[key] = int(value)
            elif key == "missing":
                values[key] = tuple(int(x) for x in value.split("+"))
            else:
                pairs = []
                for x in value.split("+"):
                    servo, _, at = x.partition("@")
                    pairs.append((int(servo), float(at) if at else 0.0))
                values[key] = tuple(pairs)
        except ValueError:
            raise ParameterError(key, value, "a number, or IDs like 5+7, or ID@seconds like 1@2.0") from None
    return FaultSpec(**values)


# --- statistics --------------------------------------------------------------------------
@dataclass(frozen=True)
class BusStats:
    """What crossed the virtual bus since the last :meth:`AX12Emulator.reset_stats`.

    ``bus_time_s`` is the sum of the byte times of every byte in and out plus the
    return delay of every status sent: the bus's busy time, while
    :attr:`AX12Emulator.time_s` also counts idle time. ``packets_in`` counts well-formed instruction
    packets; frames with a bad checksum are ``checksum_errors``, noise between frames
    ``garbage_bytes``. ``packets_out`` counts statuses written (late ones included,
    dropped ones not); ``error_statuses`` those with a non-zero error byte.
    """

    bus_time_s: float = 0.0
    packets_in: int = 0
    packets_out: int = 0
    bytes_in: int = 0
    bytes_out: int = 0
    checksum_errors: int = 0
    garbage_bytes: int = 0
    error_statuses: int = 0
    dropped: int = 0
    corrupted: int = 0
    late: int = 0
    collisions: int = 0


def _zero_counts() -> dict[str, Any]:
    return asdict(BusStats())


@dataclass(frozen=True)
class EmulatorTiming:
    """How fast the emulator itself is, on the wall clock (:meth:`AX12Emulator.timing`).

    ``processing_*_s``: from the instruction's bytes read off the pty to its status
    built (the emulator's own work, all Python); ``lateness_*_s``: how long after its
    due time (instruction + status on the wire + return delay + adapter latency) a status
    was written to the pty (its due time less the pty's hop out). Medians and 90th
    percentiles over the last ``replies`` statuses (at most :data:`TIMING_SAMPLES`).
    ``pty_hop_in_s``, ``pty_hop_out_s``: the pty's one-way hop measured at start
    (realtime mode; see :data:`PTY_HOP_SAMPLES`), credited to the wire.
    """

    replies: int
    processing_median_s: float
    processing_p90_s: float
    lateness_median_s: float
    lateness_p90_s: float
    latency_s: float
    pty_hop_in_s: float = 0.0
    pty_hop_out_s: float = 0.0


# --- the emulator ------------------------------------------------------------------------
# The registers the emulator addresses directly (its fast paths: byte stores, no lookups): at one
# address and size in every Protocol 1.0 model it serves, as in the AX and MX series' tables
# (each model's layout is checked against the default model's when an emulator is built).
LAYOUT_REGISTERS = (
    "id",
    "baud_rate",
    "return_delay_time",
    "cw_angle_limit",
    "ccw_angle_limit",
    "min_voltage",
    "max_voltage",
    "status_return_level",
    "alarm_led",
    "shutdown",
    "torque_enable",
    "led",
    "goal_position",
    "moving_speed",
    "present_position",
    "present_speed",
    "present_load",
    "present_voltage",
    "present_temperature",
    "registered",
    "moving",
    "lock",
)
_L = {r.name: r for r in servo_model(DEFAULT_MODEL).registers if r.name in LAYOUT_REGISTERS}
_GOAL, _SPEED = _L["goal_position"], _L["moving_speed"]
_CW_LIMIT, _CCW_LIMIT = _L["cw_angle_limit"], _L["ccw_angle_limit"]
_POSITION_AT, _PSPEED_AT, _LOAD_AT = (_L[n].address for n in ("present_position", "present_speed", "present_load"))
_MOVING_AT, _REGISTERED_AT = _L["moving"].address, _L["registered"].address
_DELAY_AT, _VOLTS_AT = _L["return_delay_time"].address, _L["present_voltage"].address
_LEVEL_AT = _L["status_return_level"].address
_MIN_VOLTS_AT, _MAX_VOLTS_AT = _L["min_voltage"].address, _L["max_voltage"].address
_VOLTAGE_BIT = ERROR_BIT["input_voltage"]


@dataclass(frozen=True)
class ControlTable:
    """One Protocol 1.0 model's control table as the emulator serves it (its catalogue entry).

    ``rows``: the registers (address, size, access, area, write range, factory value);
    ``factory``: the bytes of a servo fresh from the factory and just powered on (present
    voltage and temperature as read at 12 V and room temperature); ``goal_hi``: the largest
    goal position (the model's last tick).
    """

    model: ServoModel
    rows: tuple[ServoRegister, ...]
    reg: Mapping[str, ServoRegister]
    factory: bytes
    goal_hi: int

    @classmethod
    def of(cls, model: ServoModel) -> ControlTable:
        if model.protocol != 1.0:
            raise ParameterError("models", model.name, "Protocol 1.0 servo models (see hexcpg.servos)")
        reg = {r.name: r for r in model.registers}
        moved = [n for n, r in _L.items() if n not in reg or (reg[n].address, reg[n].size) != (r.address, r.size)]
        if moved:
            raise ParameterError(
                "models", model.name, f"models with {', '.join(moved)} at the Protocol 1.0 addresses of the emulator"
            )
        table = bytearray(max(r.address + r.size for r in model.registers))
        for r in model.registers:
            table[r.address : r.address + r.size] = r.default.to_bytes(r.size, "little")
        table[_VOLTS_AT] = PRESENT_VOLTAGE_RAW
        table[_L["present_temperature"].address] = PRESENT_TEMPERATURE_RAW
        return cls(model, tuple(model.registers), MappingProxyType(reg), bytes(table), reg["goal_position"].hi)

    def registers_in(self, address: int, length: int) -> tuple[ServoRegister, ...]:
        """The registers that overlap the byte range ``[address, address + length)``."""
        end = address + length
        return tuple(r for r in self.rows if r.address < end and address < r.address + r.size)


@dataclass
class EmulatedServo:
    """One virtual servo's mutable state (private to the emulator thread)."""

    key: int  # original ID, the plant's key
    table: bytearray
    registered: tuple[int, bytes] | None = None
    alarm: int = 0  # hardware alarm bits held until the fault goes away (never, here)
    reset_done: bool = False
    onsets_done: set[tuple[str, float]] = field(default_factory=set)
    tab: ControlTable | None = None  # its model's table (Protocol 1.0)

    @property
    def bus_id(self) -> int:
        return self.table[_L["id"].address]

    def get(self, reg: ServoRegister) -> int:
        return int.from_bytes(self.table[reg.address : reg.address + reg.size], "little")

    def put(self, reg: ServoRegister, value: int) -> None:
        self.table[reg.address : reg.address + reg.size] = int(value).to_bytes(reg.size, "little")

    @property
    def control(self) -> ControlTable:
        assert self.tab is not None  # every Protocol 1.0 servo has one
        return self.tab


class AX12Emulator:
    """Virtual Protocol 1.0 servos (AX-12As by default) behind a pseudo-terminal, served by a
    background thread.

    Parameters
    ----------
    ids : the servos' IDs; default the 24 IDs of :func:`hexcpg.robot.load_robot`.
    models : ``{servo ID: catalogue model name or ServoModel}`` instead of ``ids``: the servos
        and the model each is (AX-12A, AX-18A, MX-28); default AX-12As.
    plant : a :class:`Plant` keyed by these IDs; default a :class:`KinematicPlant` in the models' units.
    faults : a :class:`FaultSpec`, its string form, or None for none.
    baud : the bus bit rate; servos whose baud_rate register disagrees by more than
        3 % hear noise and never answer.
    realtime : let the bus clock follow the wall clock: idle wall time is added to it
        when the next bytes arrive, and a status waits until the wall clock reaches the
        bus time at which it is complete.
    answer_bad_checksum : answer an instruction with a wrong checksum with a status
        carrying the checksum bit (as a real servo does), or stay silent.
    latency_s : s, the USB adapter's latency: a status reaches the client this long
        after its last byte crossed the wire (:data:`~.wire_time.ADAPTER_LATENCY_S` has presets).
    poll_s : s, after each status, poll the pty this long for the next request instead of
        sleeping in ``select`` (0: never). The emulator's own wake-up then leaves its reply;
        it takes a core meanwhile, so only where one is free (``hexcpg emulate --poll-ms``,
        its own process; never beside a client in the same process, whose GIL it would hold).
    relayed : the line is a link to a relay (the thesis's DSP behind its Bluetooth
        SD202), not the servo bus itself: the servos hear it whatever their baud
        register says, and the timing model counts the link's bit rate.
    record_goals : keep every goal position written to a servo (:meth:`goals`).
    line_baud : the bus bit rate is the line's, as the client last set it on the pty (read with
        ``TCGETS2`` before each packet; ``baud`` until the client sets one): servos left at
        different baud rates each answer only at their own, as on a real bus (``hexcpg scan``).
    set_baud : the servos' baud-rate registers start at ``baud`` (a robot set up for its bus,
        as :func:`~.emulator2.robot_emulator` serves it: the MX-28 ships at 57600 bps), where
        their model can run it within 3 %; otherwise (and after a brown-out) the factory value.

    Use as a context manager, or call :meth:`start` and :meth:`stop`::

        with AX12Emulator() as emu:
            port = dynamixel_sdk.PortHandler(emu.device)
            ...
            print(emu.stats().bus_time_s)
    """

    _taking = False  # the thread has bytes it read and has not handled yet (idle() waits: _settle)
    codec: Codec = PROTOCOL_1  # the protocol the servos speak (emulator2.XEmulator: PROTOCOL_2)

    def __init__(
        self,
        ids: Sequence[int] | None = None,
        *,
        models: Mapping[int, str | ServoModel] | None = None,
        plant: Plant | None = None,
        faults: FaultSpec | str | None = None,
        baud: float = DEFAULT_BAUD_BPS,
        realtime: bool = False,
        answer_bad_checksum: bool = True,
        relayed: bool = False,
        latency_s: float = 0.0,
        poll_s: float = 0.0,
        record_goals: bool = False,
        set_baud: bool = False,
        line_baud: bool = False,
    ):
        if models is not None:
            if not isinstance(models, Mapping) or not models:
                raise ParameterError("models", models, "a mapping {servo ID: servo model}, at least one")
            if ids is not None and tuple(int(i) for i in ids) != tuple(int(i) for i in models):
                raise ParameterError("ids", ids, "left out, or the IDs of models in their order")
            ids = [int(i) for i in models]
        if ids is None:
            from ..robot import load_robot

            ids = load_robot().servo_id.ravel().tolist()
        ids = tuple(int(i) for i in ids)
        if not ids or len(set(ids)) != len(ids) or not all(0 <= i <= p1.MAX_ID for i in ids):
            raise ParameterError("ids", ids, f"distinct integers in 0..{p1.MAX_ID}, at least one")
        resolved = {i: _model(models[i] if models is not None else DEFAULT_MODEL) for i in ids}
        self.models: Mapping[int, ServoModel] = MappingProxyType(resolved)
        self._tables = self._control_tables(resolved)
        if not (isinstance(baud, (int, float)) and math.isfinite(baud) and baud > 0):
            raise ParameterError("baud", baud, "a finite bit rate > 0")
        if not (isinstance(latency_s, (int, float)) and 0.0 <= latency_s <= MAX_LATENCY_S):
            raise ParameterError("latency_s", latency_s, f"an adapter latency in 0..{MAX_LATENCY_S} s")
        if isinstance(faults, str):
            faults = parse_faults(faults)
        if not (faults is None or isinstance(faults, FaultSpec)):
            raise ParameterError("faults", faults, "a FaultSpec, its string form, or None")
        self.faults = faults if faults is not None else FaultSpec()
        unknown = sorted(self.faults.servos - set(ids))
        if unknown:
            raise ParameterError("faults", unknown, f"IDs among the emulated servos {ids}")
        self.plant: Plant = plant if plant is not None else KinematicPlant(ids, models=resolved)
        if not isinstance(self.plant, Plant):
            raise ParameterError(
                "plant", type(self.plant).__name__, "an object with set_torque, set_goal, advance and present"
            )
        self.ids = ids
        self.baud, self.line_baud = float(baud), bool(line_baud)
        self.realtime, self.answer_bad_checksum = bool(realtime), bool(answer_bad_checksum)
        self.relayed = bool(relayed)
        self._p1_baud = _baud_value(self.baud) if set_baud and not self.relayed else None
        self.latency_s = float(latency_s)
        if not (isinstance(poll_s, (int, float)) and 0.0 <= poll_s <= MAX_POLL_S):
            raise ParameterError("poll_s", poll_s, f"a polling time in 0..{MAX_POLL_S:g} s")
        self.poll_s = float(poll_s)
        self._hop_s = (0.0, 0.0)  # the pty's hop, s: (client to emulator, emulator to client)
        self._random_faults = bool(self.faults.corrupt or self.faults.drop or self.faults.late)
        self._timed_faults = bool(self.faults.overload or self.faults.overheat or self.faults.reset_id)
        self._plant_dt = 0.0  # bus time not yet handed to the plant (see _sync_plant)
        self._processing: list[float] = []
        self._lateness: list[float] = []
        self._rng = np.random.default_rng(self.faults.seed)
        self._servos = {i: self._fresh_servo(i) for i in ids}
        self._by_id: dict[int, list[EmulatedServo]] | None = None  # bus ID -> its servos, built when needed
        self._missing = frozenset(self.faults.missing)
        self._clock_s = 0.0
        self._counts = _zero_counts()
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._stopping = threading.Event()
        self._error: BaseException | None = None
        self._fds: tuple[int, int, int, int] | None = None  # master, slave, wake_r, wake_w
        self._device: str | None = None
        self._parser = self._new_parser()
        self._late: list[tuple[float, bytes]] = []
        self._goal_log: list[tuple[float, int, int]] | None = [] if record_goals else None

    def _control_tables(self, models: Mapping[int, ServoModel]) -> dict[str, ControlTable]:
        """Each model's control table, by name (ParameterError for a model it cannot serve)."""
        return {m.name: ControlTable.of(m) for m in models.values()}

    def _log_goal(self, s: EmulatedServo, ticks: int) -> None:
        if self._goal_log is not None:
            self._goal_log.append((self._clock_s, s.key, int(ticks)))

    def _new_parser(self) -> Parser:
        """The bus's packet parser, a servo's side of it (the instructions), in the codec's protocol."""
        return self.codec.parser(statuses=False)

    # -- lifecycle --
    @property
    def device(self) -> str:
        """Path of the pty slave to open as a serial port, e.g. ``/dev/pts/3``."""
        if self._device is None:
            raise HexcpgError("the emulator has no device until start() (or `with`)")
        return self._device

    def start(self) -> AX12Emulator:
        if self._thread is not None:
            raise HexcpgError("the emulator is already running")
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        wake_r, wake_w = os.pipe()
        self._fds = fds = (master, slave, wake_r, wake_w)
        self._device = os.ttyname(slave)
        self._stopping.clear()
        self._parser, self._late = self._new_parser(), []
        if self.realtime:
            hop_in, hop_out = _pty_hops(master, slave)
            self._hop_s = (min(hop_in, PTY_HOP_CAP_S), min(hop_out, PTY_HOP_CAP_S))
        self._wall_origin = (time.monotonic(), self._clock_s)
        self._thread = threading.Thread(target=self._run, args=(fds,), name="AX12Emulator", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the thread and close the pty; re-raises an error the thread died of."""
        fds = self._fds
        if self._thread is None or fds is None:
            return
        self._stopping.set()
        os.write(fds[3], b"x")
        self._thread.join(STOP_JOIN_TIMEOUT_S)
        alive = self._thread.is_alive()
        if not alive:
            for fd in fds:
                os.close(fd)
            self._thread, self._fds, self._device = None, None, None
        if alive:
            raise HexcpgError("the emulator thread did not stop")
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def __enter__(self) -> AX12Emulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # -- inspection (thread-safe) --
    @property
    def time_s(self) -> float:
        """The virtual bus clock, s (never reset); the plant has seen all of it."""
        with self._lock:
            self._sync_plant()
            return self._clock_s

    def stats(self) -> BusStats:
        with self._lock:
            return BusStats(**self._counts)

    def reset_stats(self) -> None:
        with self._lock:
            self._counts = _zero_counts()
            self._processing, self._lateness = [], []

    def timing(self) -> EmulatorTiming:
        """The emulator's own processing time and lateness per status (wall clock)."""
        with self._lock:
            proc, late = np.array(self._processing), np.array(self._lateness)

        def q(a: np.ndarray, f: float) -> float:
            return float(np.quantile(a, f)) if a.size else math.nan

        return EmulatorTiming(
            len(proc), q(proc, 0.5), q(proc, 0.9), q(late, 0.5), q(late, 0.9), self.latency_s, *self._hop_s
        )

    def goals(self) -> list[tuple[float, int, int]]:
        """Every goal position written to a servo, in order: (bus time s, original ID, ticks);
        ParameterError unless the emulator was built with ``record_goals``."""
        with self._lock:
            if self._goal_log is None:
                raise ParameterError("record_goals", False, "True to keep the goals written")
            return list(self._goal_log)

    def register(self, servo: int, name: str) -> int:
        """The value of register ``name`` of the servo with original ID ``servo``."""
        with self._lock:
            s = self._servo(servo)
            reg = s.control.reg.get(name)
            if reg is None:
                raise UnknownNameError(f"{s.control.model.name} register", name, tuple(s.control.reg))
            self._sync_plant()
            if name in ("present_position", "present_speed", "present_load", "moving", "registered"):
                self._refresh(s)
            return s.get(reg)

    def bus_id(self, servo: int) -> int:
        """The ID the servo with original ID ``servo`` answers to now."""
        with self._lock:
            return self._servo(servo).bus_id

    def disconnect(self, servo: int) -> None:
        """From now on the servo with original ID ``servo`` never answers (a cable lost)."""
        with self._lock:
            if servo not in self._servos:
                raise ParameterError("servo", servo, f"one of the emulated IDs {self.ids}")
            self._missing = self._missing | {int(servo)}

    def connect(self, servo: int) -> None:
        """The servo with original ID ``servo`` is on the bus again (its cable plugged back in)."""
        with self._lock:
            self._servo(servo)
            self._missing = self._missing - {int(servo)}

    def preset(self, servo: int, **registers: int) -> None:
        """Set EEPROM or RAM registers of the servo with original ID ``servo`` directly, as a
        previous owner (or the factory) left them: e.g. ``preset(5, id=23, baud_rate=3)``."""
        with self._lock:
            s = self._servo(servo)
            for name, value in registers.items():
                self._preset(s, name, int(value))
            self._by_id = None

    def _preset(self, s: EmulatedServo, name: str, value: int) -> None:
        reg = s.control.reg.get(name)
        if reg is None:
            raise UnknownNameError(f"{s.control.model.name} register", name, tuple(s.control.reg))
        s.put(reg, value)

    @contextlib.contextmanager
    def held(self) -> Iterator[None]:
        """While held, the bus answers nothing; afterwards it answers every request heard, in
        order and late: a stalled host, or an adapter that held the bytes (scan's resync is
        tested so)."""
        with self._lock:
            yield

    def hand_move(self, servo: int, ticks: int) -> bool:
        """The owner's hand turns the servo with original ID ``servo`` to ``ticks`` (the test
        channel, docs/bring-up.md): a torque-off servo follows, and its goal is left
        as it was; a servo holding with its torque on resists (False, nothing moves)."""
        with self._lock:
            s = self._servo(servo)
            move = getattr(self.plant, "move_by_hand", None)
            if move is None:
                raise ParameterError("plant", type(self.plant).__name__, "a plant that hands can move (KinematicPlant)")
            self._sync_plant()
            if self._torque_on(s):
                return False
            move(s.key, int(ticks))
            self._refresh(s)
            return True

    def _torque_on(self, s: EmulatedServo) -> bool:
        return bool(s.get(s.control.reg["torque_enable"]))

    def idle(self, dt_s: float) -> None:
        """Let ``dt_s`` seconds of silence pass on the bus (the plant moves on), after the bytes
        already sent to it: a client's packets are the bus's before the silence that follows them,
        as on a wire (:meth:`_settle`)."""
        if not (math.isfinite(dt_s) and dt_s >= 0.0):
            raise ParameterError("dt_s", dt_s, "a finite time >= 0 s")
        self._settle()
        with self._lock:
            self._advance(dt_s, busy=False)
            self._sync_plant()  # idle time moves the plant now (the twin's physics follows it)

    def _settle(self) -> None:
        """Wait, for at most :data:`SETTLE_WAIT_S` of wall time, until the emulator thread has
        taken every byte already written to the bus. Unanswered packets (a SYNC_WRITE of goals)
        do not wait for the thread; taken after a silence instead of before it, the 54 goal writes
        of a bring-up's move to the stand (56 ms of the wire) had landed in a walk's first tick in
        some runs and not in others, as the thread happened to lag."""
        fds, thread = self._fds, self._thread
        if fds is None or thread is None or threading.current_thread() is thread:
            return
        waiting = array.array("i", [0])
        now = time.monotonic()
        end, quiet_since = now + SETTLE_WAIT_S, now
        while now < end and thread.is_alive() and not self._stopping.is_set():
            try:
                fcntl.ioctl(fds[0], termios.FIONREAD, waiting)
            except OSError:  # the pty closed meanwhile (a stop): nothing more will be taken
                return
            if waiting[0] or self._taking:
                quiet_since = now
            elif now - quiet_since >= SETTLE_QUIET_S:  # the kernel hands a pty's bytes over a little later
                return
            time.sleep(SETTLE_POLL_S)
            now = time.monotonic()

    # -- the servo model --
    def _servo(self, servo: int) -> EmulatedServo:
        if servo not in self._servos:
            raise ParameterError("servo", servo, f"one of the emulated IDs {self.ids}")
        return self._servos[servo]

    def _fresh_servo(self, key: int, bus_id: int | None = None) -> EmulatedServo:
        tab = self._tables[self.models[key].name]
        s = EmulatedServo(key, bytearray(tab.factory), tab=tab)
        s.put(_L["id"], key if bus_id is None else bus_id)
        if self._p1_baud is not None and bus_id is None and tab.reg["baud_rate"].accepts(self._p1_baud):
            s.put(_L["baud_rate"], self._p1_baud)
        # After power-on a servo holds where it is: goal = present position.
        pos, _, _ = self.plant.present(key)
        s.put(_GOAL, pos)
        s.put(_L["present_position"], pos)
        return s

    def _factory_reset(self, s: EmulatedServo) -> None:
        self._sync_plant()
        fresh = self._fresh_servo(s.key, bus_id=s.control.reg["id"].default)
        s.table[:] = fresh.table
        s.registered = None
        self._by_id = None  # its ID is 1 now
        self.plant.set_torque(s.key, False)
        self.plant.set_goal(s.key, s.get(_GOAL), s.get(_SPEED))
        self._enforce_alarms(s)

    def _advance(self, dt_s: float, busy: bool = True) -> None:
        """Advance the bus clock and the plant, and fire the faults that are due.

        ``busy`` time (bytes on the wire, return delays) also counts in the statistics.
        """
        self._clock_s += dt_s
        if busy:
            self._counts["bus_time_s"] += dt_s
        self._plant_dt += dt_s
        if not self._timed_faults:
            return
        for name, bit in (("overload", ERROR_BIT["overload"]), ("overheat", ERROR_BIT["overheating"])):
            for key, onset in getattr(self.faults, name):
                s = self._servos[key]
                if self._clock_s >= onset and (name, onset) not in s.onsets_done:
                    s.onsets_done.add((name, onset))
                    s.alarm |= bit
                    self._enforce_alarms(s)
        for key, at in self.faults.reset_id:
            s = self._servos[key]
            if self._clock_s >= at and not s.reset_done:
                s.reset_done = True
                self._factory_reset(s)

    def _sync_plant(self) -> None:
        """Hand the plant the bus time it has not seen yet.

        Bus time is handed over lazily, just before the plant is read or commanded: a
        packet then costs one ``advance`` instead of three (catch-up, instruction,
        status), and the motion is the same (the plant is advanced by the same total).
        """
        if self._plant_dt:
            dt, self._plant_dt = self._plant_dt, 0.0
            self.plant.advance(dt)

    def _enforce_alarms(self, s: EmulatedServo) -> None:
        alarm = self._alarm_bits(s)
        if alarm & s.get(_L["shutdown"]) and s.get(_L["torque_enable"]):
            self._sync_plant()
            s.put(_L["torque_enable"], 0)
            self.plant.set_torque(s.key, False)
        if alarm & s.get(_L["alarm_led"]):
            s.put(_L["led"], 1)

    def _alarm_bits(self, s: EmulatedServo) -> int:
        t = s.table  # the three voltages are one byte each
        return s.alarm | (_VOLTAGE_BIT if not t[_MIN_VOLTS_AT] <= t[_VOLTS_AT] <= t[_MAX_VOLTS_AT] else 0)

    def _refresh(self, s: EmulatedServo) -> None:
        """The present registers from the plant (before every READ: byte stores, no Register lookups)."""
        self._sync_plant()
        pos, speed, load = self.plant.present(s.key)
        t = s.table
        for address, value in ((_POSITION_AT, pos), (_PSPEED_AT, speed), (_LOAD_AT, load)):  # 2 bytes each
            t[address], t[address + 1] = value & 0xFF, value >> 8
        t[_MOVING_AT] = 1 if speed & p1.MAGNITUDE_MASK else 0
        t[_REGISTERED_AT] = 1 if s.registered else 0

    def _hears(self, s: EmulatedServo) -> bool:
        if s.key in self._missing:
            return False
        if self.relayed:
            return True
        servo_baud = AX12A_BAUD_CLOCK_BPS / (s.table[_L["baud_rate"].address] + 1)
        return abs(servo_baud - self.baud) <= AX12A_BAUD_TOLERANCE * self.baud

    def _check_write(self, s: EmulatedServo, address: int, data: bytes) -> tuple[int, list[tuple[ServoRegister, int]]]:
        """Error bits of writing ``data`` at ``address``, and the (register, value) writes."""
        end = address + len(data)
        if not data or end > len(s.table):
            return ERROR_BIT["range"], []
        locked = s.get(_L["lock"]) == 1
        writes: list[tuple[ServoRegister, int]] = []
        for reg in s.control.registers_in(address, len(data)):
            if reg.address < address or reg.address + reg.size > end:
                return ERROR_BIT["range"], []  # a register written only in part
            value = int.from_bytes(data[reg.address - address : reg.address - address + reg.size], "little")
            if not reg.writable or not reg.accepts(value) or (locked and (reg.eeprom or reg.name == "lock")):
                return ERROR_BIT["range"], []
            writes.append((reg, value))
        new = dict((r.name, v) for r, v in writes)
        if "goal_position" in new:
            cw = new.get("cw_angle_limit", s.get(_CW_LIMIT))
            ccw = new.get("ccw_angle_limit", s.get(_CCW_LIMIT))
            if not cw <= new["goal_position"] <= ccw:
                return ERROR_BIT["angle_limit"], []
        return 0, writes

    def _apply(self, s: EmulatedServo, writes: list[tuple[ServoRegister, int]]) -> None:
        for reg, value in writes:
            s.put(reg, value)
        names = {r.name for r, _ in writes}
        if "id" in names:
            self._by_id = None
        if names & {"torque_enable", "goal_position", "moving_speed"}:
            self._sync_plant()
        if "torque_enable" in names:
            self.plant.set_torque(s.key, bool(s.get(_L["torque_enable"])))
        if "goal_position" in names:
            self._log_goal(s, s.get(_GOAL))
        if names & {"goal_position", "moving_speed"}:
            self.plant.set_goal(s.key, s.get(_GOAL), s.get(_SPEED))
        self._enforce_alarms(s)

    def _write(self, s: EmulatedServo, address: int, data: bytes) -> int:
        if address == _GOAL.address and len(data) == _GOAL.size:  # every tick's SYNC_WRITE: a fast path
            value = data[0] | data[1] << 8
            if value <= s.control.goal_hi:
                if not s.get(_CW_LIMIT) <= value <= s.get(_CCW_LIMIT):
                    return ERROR_BIT["angle_limit"]
                # the same as _check_write + _apply for this one register (a goal changes no alarm)
                s.table[address : address + 2] = data
                if self._goal_log is not None:
                    self._log_goal(s, value)
                self._sync_plant()
                self.plant.set_goal(s.key, value, s.get(_SPEED))
                return 0
        error, writes = self._check_write(s, address, data)
        if not error:
            self._apply(s, writes)
        return error

    def _execute(self, s: EmulatedServo, pkt: Instruction) -> tuple[int, bytes] | None:
        """Run one unicast or broadcast instruction on ``s``; (error bits, params) to answer."""
        code, params = pkt.instruction, pkt.params
        if code == p1.PING:
            return (0, b"") if not params else (ERROR_BIT["instruction"], b"")
        if code == p1.READ:
            if len(params) != 2:
                return ERROR_BIT["instruction"], b""
            address, length = params
            self._refresh(s)
            data = bytes(s.table[address : address + length])
            error = ERROR_BIT["range"] if address + length > len(s.table) else 0
            # Beyond the table: zeros, so a client always gets the length it asked for
            # (as far as one status packet can hold).
            return error, data.ljust(min(length, p1.MAX_PARAMS), b"\x00")
        if code == p1.WRITE:
            if len(params) < 2:
                return ERROR_BIT["instruction"], b""
            return self._write(s, params[0], params[1:]), b""
        if code == p1.REG_WRITE:
            if len(params) < 2:
                return ERROR_BIT["instruction"], b""
            error, _ = self._check_write(s, params[0], params[1:])
            if not error:
                s.registered = (params[0], bytes(params[1:]))
            return error, b""
        if code == p1.ACTION:
            if s.registered is None:
                return ERROR_BIT["instruction"], b""
            address, data = s.registered
            s.registered = None
            return self._write(s, address, data), b""
        if code == p1.RESET:
            return 0, b""  # the reset itself happens after the answer (see _handle_packet)
        return ERROR_BIT["instruction"], b""

    def _answers(self, s: EmulatedServo, instruction: int) -> bool:
        level = s.table[_LEVEL_AT]  # e-manual: 0 PING only, 1 + READ, 2 all
        return instruction == p1.PING or level == 2 or (level == 1 and instruction == p1.READ)

    def _handle_packet(self, pkt: Instruction) -> list[tuple[EmulatedServo, int, bytes]]:
        if pkt.servo_id != p1.BROADCAST_ID:  # the common case: find the addressee first
            if self._by_id is None:  # rebuilt after an ID changed (a WRITE of the ID, a reset)
                self._by_id = {}
                for s in self._servos.values():
                    self._by_id.setdefault(s.bus_id, []).append(s)
            targets = [s for s in self._by_id.get(pkt.servo_id, ()) if self._hears(s)]
            return self._run_on(targets, pkt)
        listeners = [s for s in self._servos.values() if self._hears(s)]
        if pkt.instruction == p1.SYNC_WRITE:
            if pkt.servo_id == p1.BROADCAST_ID and len(pkt.params) >= 2:
                address, n = pkt.params[0], pkt.params[1]
                body = pkt.params[2:]
                if n and len(body) % (n + 1) == 0:
                    chunks = {body[i]: body[i + 1 : i + 1 + n] for i in range(0, len(body), n + 1)}
                    for s in listeners:
                        if s.bus_id in chunks:
                            self._write(s, address, chunks[s.bus_id])
            return []
        return self._run_on(listeners, pkt)

    def _run_on(self, targets: list[EmulatedServo], pkt: Instruction) -> list[tuple[EmulatedServo, int, bytes]]:
        replies = []
        for s in targets:
            result = self._execute(s, pkt)
            if result is not None and pkt.servo_id != p1.BROADCAST_ID and self._answers(s, pkt.instruction):
                replies.append((s, *result))
            if pkt.instruction == p1.RESET:
                self._factory_reset(s)
        return replies

    def _handle_bad_checksum(self, bad: BadFrame) -> list[tuple[EmulatedServo, int, bytes]]:
        if not self.answer_bad_checksum or bad.servo_id == p1.BROADCAST_ID:
            return []
        return [
            (s, ERROR_BIT["checksum"], b"")
            for s in self._servos.values()
            if self._hears(s) and s.bus_id == bad.servo_id and self._answers(s, bad.code)
        ]

    def _status(
        self, replies: list[tuple[EmulatedServo, int, bytes]], addressed_id: int
    ) -> list[tuple[float, bytes, float]]:
        """Build, time and fault one instruction's status: [(wall due or 0, bytes, bus time)]."""
        if not replies:
            return []
        packets = [p1.status_packet(addressed_id, err | self._alarm_bits(s), params) for s, err, params in replies]
        delay_raw = min(s.table[_DELAY_AT] for s, _, _ in replies)  # one byte
        data = packets[0]
        count = self._counts
        if len(packets) > 1:  # several servos answer at once: the bytes collide
            width = max(len(p) for p in packets)
            out = bytearray(b"\xff" * width)
            for p in packets:
                for i, b in enumerate(p):
                    out[i] &= b
            data = bytes(out)
            count["collisions"] += 1
        # One draw of each kind per status, always in this order, so runs repeat.
        u_drop, u_late, u_corrupt = self._rng.random(3) if self._random_faults else (1.0, 1.0, 1.0)
        if u_drop < self.faults.drop:
            count["dropped"] += 1
            return []
        self._advance(status_time_s(len(data), self.baud, delay_raw))
        count["packets_out"] += 1
        count["bytes_out"] += len(data)
        count["error_statuses"] += 1 if data[4] else 0
        if u_corrupt < self.faults.corrupt:
            i = int(self._rng.integers(len(data)))
            mask = int(self._rng.integers(1, 256))
            data = data[:i] + bytes((data[i] ^ mask,)) + data[i + 1 :]
            count["corrupted"] += 1
        due = 0.0
        if u_late < self.faults.late:
            due = time.monotonic() + self.faults.late_s
            count["late"] += 1
        return [(due, data, self._clock_s)]

    def _fast_read(self, data: bytes) -> list[tuple[float, bytes, float]] | None:
        """``data`` when it is one READ of one servo that hears and answers it, on a bus without
        random faults (every control tick's READs): its status as :meth:`_handle` gives it, the
        same counts, bus time and alarms, without the parser and the general dispatch; None for
        anything else (then :meth:`_handle` takes it). ``tests/test_bus_fast_paths.py`` compares
        the two on every READ the control table allows."""
        if (
            len(data) != 8
            or data[0] != 0xFF
            or data[1] != 0xFF
            or data[3] != 4
            or data[4] != p1.READ
            or self._random_faults
            or data[7] != p1.checksum(data[2:7])
        ):
            return None
        servo_id, address, length = data[2], data[5], data[6]
        if self._by_id is None:
            return None
        targets = self._by_id.get(servo_id, ())
        if len(targets) != 1:
            return None
        s = targets[0]
        if not 0 < length <= len(s.table) - address:
            return None
        if not self._hears(s) or not s.table[_LEVEL_AT]:
            return None  # status return level 0: no status (the general path counts it)
        count = self._counts
        count["bytes_in"] += 8
        count["packets_in"] += 1
        self._advance(packet_time_s(8, self.baud))
        self._refresh(s)
        error = self._alarm_bits(s)
        frame = p1.status_packet(servo_id, error, s.table[address : address + length])
        self._advance(status_time_s(len(frame), self.baud, s.table[_DELAY_AT]))
        count["packets_out"] += 1
        count["bytes_out"] += len(frame)
        count["error_statuses"] += 1 if error else 0
        return [(0.0, frame, self._clock_s)]

    def _handle(self, events: Iterable[Event]) -> list[tuple[float, bytes, float]]:
        """The parser's events in stream order, on either protocol: each one's bus time, counted,
        and the statuses they call for, [(wall due or 0, bytes, bus time)]."""
        out: list[tuple[float, bytes, float]] = []
        count = self._counts
        for ev in events:
            if isinstance(ev, Discarded):
                count["bytes_in"] += len(ev.data)
                count["garbage_bytes"] += len(ev.data)
                self._advance(packet_time_s(len(ev.data), self.baud))
                continue
            n = len(ev.raw) if isinstance(ev, BadFrame) else ev.size
            count["bytes_in"] += n
            self._advance(packet_time_s(n, self.baud))
            if isinstance(ev, BadFrame):
                count["checksum_errors"] += 1
                out += self._answer_bad_frame(ev)
            elif isinstance(ev, Instruction):
                count["packets_in"] += 1
                out += self._answer(ev)
            # a Status is another device's (an echo, on Protocol 2.0): bus time only
        return out

    def _answer(self, pkt: Instruction) -> list[tuple[float, bytes, float]]:
        """The status an instruction packet calls for (timed and faulted), if any."""
        return self._status(self._handle_packet(pkt), pkt.servo_id)

    def _answer_bad_frame(self, bad: BadFrame) -> list[tuple[float, bytes, float]]:
        """The status a frame with a bad checksum calls for, if any (:attr:`answer_bad_checksum`)."""
        return self._status(self._handle_bad_checksum(bad), bad.servo_id)

    # -- the thread --
    def _run(self, fds: tuple[int, int, int, int]) -> None:
        master, _, wake_r, _ = fds
        if self.realtime:
            _precise_sleeps()
        last_rx = got = seen = time.monotonic()  # bytes last seen, and read
        poll_until = 0.0  # after a status, with poll_s: the pty is polled until then
        try:
            while not self._stopping.is_set():
                now = time.monotonic()
                deadlines = [due for due, _ in self._late]
                if self._parser.pending:
                    deadlines.append(last_rx + RX_IDLE_FLUSH_S)
                timeout = max(0.0, min(deadlines) - now) if deadlines else None
                self._taking = now < poll_until  # bytes being taken: idle() waits for them (_settle)
                data = _poll_read(master, min([poll_until, *deadlines])) if now < poll_until else b""
                if not data:
                    readable, _, _ = select.select([master, wake_r], [], [], 0.0 if now < poll_until else timeout)
                    if wake_r in readable:
                        os.read(wake_r, 64)
                    if master in readable:
                        self._taking = True
                        seen = time.monotonic()  # the bytes were there when select said so
                        try:
                            data = os.read(master, 4096)
                        except BlockingIOError:
                            pass
                else:
                    seen = time.monotonic()
                out: list[tuple[float, bytes, float]] = []
                if data:
                    last_rx, got = seen, time.monotonic()
                    with self._lock:
                        if self.line_baud:
                            self.baud = line_rate_bps(fds[1], self.baud)
                        self._catch_up(last_rx - self._hop_s[0])
                        fast = None if self._parser.pending else self._fast_read(data)
                        out = fast if fast is not None else self._handle(self._parser.feed(data))
                elif self._parser.pending and time.monotonic() - last_rx >= RX_IDLE_FLUSH_S:
                    with self._lock:
                        out = self._handle(self._parser.flush())
                self._taking = False  # what was read is the bus's now
                built = time.monotonic()
                for due, data, bus_time in out:
                    if due:
                        self._late.append((due, data))
                    else:
                        due = self._due(bus_time, built) - self._hop_s[1]  # it reaches the client at its due time
                        _wait_until(due)
                        left = time.monotonic()
                        if self.line_baud and line_rate_bps(fds[1], self.baud) != self.baud:
                            # the client changed its rate meanwhile (it gave up on this reply): at its
                            # new rate the servo's bytes are noise it cannot decode, as on a real wire,
                            # never a late answer to its next packet
                            continue
                        self._send(master, data)
                        self._record(built - got, left - due)
                if out and self.poll_s:
                    poll_until = time.monotonic() + self.poll_s
                now = time.monotonic()
                for item in [x for x in self._late if x[0] <= now]:
                    self._late.remove(item)
                    self._send(master, item[1])
        except BaseException as exc:  # handed to stop(), which re-raises it
            self._error = exc
        finally:
            self._taking = False  # a thread that died takes nothing more: idle() need not wait for it

    def _catch_up(self, wall_s: float | None = None) -> None:
        """In realtime mode, count the wall time since the bus clock last moved as idle, up to
        ``wall_s`` (default now): the bytes read then were on the wire since then."""
        if self.realtime:
            wall0, clock0 = self._wall_origin
            lag = ((time.monotonic() if wall_s is None else wall_s) - wall0) - (self._clock_s - clock0)
            if lag > 0:
                self._advance(lag, busy=False)

    def _due(self, bus_time_s: float, built: float) -> float:
        """Wall time at which a status complete at ``bus_time_s`` reaches the client.

        In realtime mode: when the wall clock reaches the bus time at which its last
        byte has crossed the wire, plus the adapter's latency; otherwise as soon as it
        is built, plus the latency.
        """
        if not self.realtime:
            return built + self.latency_s
        wall0, clock0 = self._wall_origin
        return wall0 + (bus_time_s - clock0) + self.latency_s

    def _record(self, processing_s: float, lateness_s: float) -> None:
        with self._lock:
            for samples, x in ((self._processing, processing_s), (self._lateness, lateness_s)):
                samples.append(x)
                if len(samples) > TIMING_SAMPLES:
                    del samples[: len(samples) - TIMING_SAMPLES]

    def _send(self, master: int, data: bytes) -> None:
        while data:
            try:
                data = data[os.write(master, data) :]
            except BlockingIOError:
                _, writable, _ = select.select([], [master], [], WRITE_WAIT_S)
                if not writable:
                    return  # nobody reads the port: the status is lost, as on a real bus


TCGETS2 = 0x802C542A  # linux asm-generic/ioctls.h: _IOR('T', 0x2A, struct termios2)
TERMIOS2_SIZE = 44  # struct termios2: 4 flags, c_line, 19 c_cc, c_ispeed, c_ospeed


def line_rate_bps(fd: int, default: float) -> float:
    """The output bit rate the pty's client last set (any rate, BOTHER included), or ``default``
    where the line has none (0) or the ioctl is not there."""
    import fcntl
    import struct

    try:
        raw = fcntl.ioctl(fd, TCGETS2, bytes(TERMIOS2_SIZE))
    except OSError:
        return default
    ospeed = struct.unpack("4IB19sII", raw)[-1]
    return float(ospeed) if ospeed > 0 else default


def _precise_sleeps() -> None:
    """Set the calling thread's timer slack to :data:`TIMER_SLACK_NS` (Linux; elsewhere, or
    where the call fails, sleeps keep their slack and the spin still ends on time)."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_TIMERSLACK, TIMER_SLACK_NS, 0, 0, 0)
    except (OSError, AttributeError):
        pass


def _wait_until(t: float) -> None:
    """Sleep, then spin, until ``time.monotonic()`` reaches ``t`` (a precise short wait)."""
    ahead = t - time.monotonic()
    if ahead > SPIN_S:
        time.sleep(ahead - SPIN_S)
    while time.monotonic() < t:
        pass


def _poll_read(fd: int, until: float) -> bytes:
    """Poll the non-blocking ``fd`` until bytes come or ``time.monotonic()`` reaches ``until``."""
    while True:
        try:
            data = os.read(fd, 4096)
        except BlockingIOError:
            data = b""
        if data or time.monotonic() >= until:
            return data


def _pty_hops(master: int, slave: int) -> tuple[float, float]:
    """The pty's one-way hop, s, each way (slave to master, master to slave): the least of
    :data:`PTY_HOP_SAMPLES` bytes written on one side and polled for on the other, so that
    crediting it never makes a status come sooner than its wire time."""
    blocking = os.get_blocking(slave)
    os.set_blocking(slave, False)
    try:
        hops = []
        for src, dst in ((slave, master), (master, slave)):
            best = math.inf
            for _ in range(PTY_HOP_SAMPLES):
                t0 = time.monotonic()
                os.write(src, b"\xff")
                got = b""
                while not got and time.monotonic() - t0 < 0.1:
                    got = _poll_read(dst, t0 + 0.1)
                best = min(best, time.monotonic() - t0)
            hops.append(best if math.isfinite(best) else 0.0)
        time.sleep(0.01)
        for fd in (master, slave):  # a byte that came after its sample's time ran out
            while _poll_read(fd, 0.0):
                pass
        return hops[0], hops[1]
    finally:
        os.set_blocking(slave, blocking)


class EmulatorClock:
    """The emulator's bus clock as the runner's clock: waiting lets bus time (and the
    twin's physics) pass, so a run's timing is the timing model's, not the CPU's."""

    def __init__(self, emulator: AX12Emulator) -> None:
        self.emulator = emulator

    def now(self) -> float:
        return float(self.emulator.time_s)

    def sleep_until(self, t: float) -> None:
        dt = t - self.now()
        if dt > 0:
            self.emulator.idle(dt)
