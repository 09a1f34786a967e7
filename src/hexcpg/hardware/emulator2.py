"""A byte-level emulator of a bus of X-series servos (Protocol 2.0), served on a pseudo-terminal.

:class:`XEmulator` is :class:`~.emulator.AX12Emulator`'s pty, thread, virtual bus clock,
timing model (``realtime``, ``latency_s``), faults (:class:`~.emulator.FaultSpec`) and
statistics, with a Protocol 2.0 servo behind it: each servo's control table is its
catalogue entry's (:mod:`hexcpg.servos`, ``data/servos.toml``): addresses, sizes, access,
EEPROM/RAM and factory values, so an XL430-W250 and an XM430-W350 differ by data alone.

Instructions: PING (unicast, and broadcast: every servo answers in ID order), READ, WRITE,
REG_WRITE/ACTION, SYNC_READ and SYNC_WRITE, FACTORY_RESET. A status's error byte is an
error number (e-manual, Protocol 2.0: 2 instruction, 3 CRC, 4 data range, 5 data length,
6 data limit, 7 access) plus the alert bit 0x80 while Hardware Error Status is non-zero.
Writes are checked as the X-series does: whole registers only, read-only registers and
the EEPROM area while the torque is on refused (access error), a goal position outside
the min/max position limits refused (data limit error).

Timing: as for Protocol 1.0, every byte costs ``10 / baud`` s of bus time and every status
its servo's return delay (2 us per unit) first; the statuses of a SYNC_READ follow each
other, each after its own return delay. Faults draw once per status, as in Protocol 1.0.

Baud: the servos start at the bus's bit rate (as a robot set up for it would); a servo
whose Baud Rate register is written to another value stops hearing the bus.

Not modelled (beyond :mod:`.emulator`'s list): velocity, PWM and current control modes,
profiles (a servo moves at its profile velocity, 0 meaning its no-load speed), secondary
IDs, BULK_READ/WRITE and REBOOT, and a SYNC_READ's wait for a missing servo's status (the
next servo answers after the gap).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from ..errors import ParameterError, UnknownNameError
from ..servos import PRESENT_SPEED_REGISTERS, ServoModel, ServoRegister, robot_protocol, servo_model
from . import protocol2 as p2
from .codec import PROTOCOL_2, Codec
from .emulator import (
    PRESENT_TEMPERATURE_RAW,
    PRESENT_VOLTAGE_RAW,
    AX12Emulator,
    ControlTable,
    EmulatedServo,
    FaultSpec,
    KinematicPlant,
    Plant,
)
from .frames import BadFrame, Instruction
from .wire_time import status_time_s

# e-manual, X-series "Baud Rate (8)": register value -> bps.
X_BAUD_BPS: Mapping[int, int] = MappingProxyType(
    {0: 9600, 1: 57600, 2: 115200, 3: 1_000_000, 4: 2_000_000, 5: 3_000_000, 6: 4_000_000, 7: 4_500_000}
)
X_BAUD_TOLERANCE = 0.03  # as the AX-12A's: a 3 % bit-rate error is heard
BUS_WATCHDOG_UNIT_S = 0.020  # e-manual, X-series Bus Watchdog (98): 20 ms a unit (issue 23)
# The speed registers a goal is moved at, first found wins (X-series, then Protocol 1.0 names).
SPEED_REGISTERS = ("profile_velocity", "moving_speed")
FEEDBACK_LOAD = ("present_load", "present_current")
E = p2.ERROR_CODE


def _rpm_to_rad_s(rpm: float) -> float:
    return rpm * 2.0 * math.pi / 60.0


class ModelPlant(KinematicPlant):
    """:class:`~.emulator.KinematicPlant` in each servo's own units (its catalogue entry).

    ``set_goal`` takes the goal in the model's ticks and the speed in its profile velocity
    (or moving speed) register's counts, 0 meaning its no-load speed; ``present`` returns
    (position ticks, signed velocity in the same counts, load 0).
    """

    def __init__(self, models: Mapping[int, ServoModel], initial_ticks: int | Mapping[int, int] | None = None):
        self._models = dict(models)
        self._speed_reg = {s: _first(m, SPEED_REGISTERS) for s, m in self._models.items()}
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
            rad_s = min(_rpm_to_rad_s(speed_raw * reg.scale), rad_s)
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


def _first(model: ServoModel, names: Sequence[str]) -> ServoRegister | None:
    have = {r.name: r for r in model.registers}
    return next((have[n] for n in names if n in have), None)


def _no_load_counts(model: ServoModel, reg: ServoRegister | None) -> int:
    if reg is None or reg.scale is None:
        return 0
    return int(round(model.no_load_speed_rpm / reg.scale))


@dataclass
class _XServo(EmulatedServo):
    """One virtual X-series servo: its control table laid out by its catalogue model."""

    model: ServoModel | None = None
    regs: Mapping[str, ServoRegister] = field(default_factory=dict)

    @property
    def bus_id(self) -> int:
        return self.table[self.regs["id"].address]

    def reg(self, name: str) -> ServoRegister:
        return self.regs[name]

    def value(self, name: str) -> int:
        r = self.regs[name]
        return int.from_bytes(self.table[r.address : r.address + r.size], "little")

    def set(self, name: str, value: int, signed: bool = False) -> None:
        r = self.regs.get(name)
        if r is not None:
            self.table[r.address : r.address + r.size] = int(value).to_bytes(r.size, "little", signed=signed)


def _factory_table(model: ServoModel) -> bytearray:
    size = max(r.address + r.size for r in model.registers)
    table = bytearray(size)
    for r in model.registers:
        if r.initial is not None:
            table[r.address : r.address + r.size] = r.initial.to_bytes(r.size, "little")
    return table


def _baud_register(bps: float) -> int | None:
    for value, rate in X_BAUD_BPS.items():
        if abs(rate - bps) <= X_BAUD_TOLERANCE * bps:
            return value
    return None


class XEmulator(AX12Emulator):
    """Virtual Protocol 2.0 servos behind a pseudo-terminal.

    Parameters
    ----------
    models : ``{servo ID: catalogue model name or ServoModel}``, the servos on the bus.
    plant : a :class:`~.emulator.Plant` in the models' units; default a :class:`ModelPlant`.
    Other parameters as :class:`~.emulator.AX12Emulator`'s (``relayed`` as well: the
    servos then hear the line at any bit rate).

    >>> emu = XEmulator({1: "XL430-W250"})
    """

    codec: Codec = PROTOCOL_2

    def __init__(
        self,
        models: Mapping[int, str | ServoModel],
        *,
        plant: Plant | None = None,
        faults: FaultSpec | str | None = None,
        baud: float = 1_000_000,
        realtime: bool = False,
        answer_bad_checksum: bool = True,
        relayed: bool = False,
        latency_s: float = 0.0,
        poll_s: float = 0.0,
        record_goals: bool = False,
        line_baud: bool = False,
    ):
        if not isinstance(models, Mapping) or not models:
            raise ParameterError("models", models, "a mapping {servo ID: servo model}, at least one")
        resolved = {int(i): (m if isinstance(m, ServoModel) else servo_model(m)) for i, m in models.items()}
        bad = sorted(i for i in resolved if not 0 <= i <= p2.MAX_ID)
        if bad:
            raise ParameterError("models", bad, f"servo IDs in 0..{p2.MAX_ID}")
        wrong = sorted({m.name for m in resolved.values() if m.protocol != 2.0})
        if wrong:
            raise ParameterError("models", wrong, "Protocol 2.0 servo models (see hexcpg.servos)")
        self.models: Mapping[int, ServoModel] = MappingProxyType(resolved)
        self._baud_value = _baud_register(float(baud)) if not relayed else None
        if self._baud_value is None and not relayed:
            raise ParameterError("baud", baud, f"an X-series bit rate: {', '.join(map(str, X_BAUD_BPS.values()))} bps")
        self._regs = {name: MappingProxyType({r.name: r for r in m.registers}) for name, m in _by_name(resolved)}
        super().__init__(
            models=resolved,
            plant=plant if plant is not None else ModelPlant(resolved),
            faults=faults,
            baud=baud,
            realtime=realtime,
            answer_bad_checksum=answer_bad_checksum,
            relayed=relayed,
            latency_s=latency_s,
            poll_s=poll_s,
            record_goals=record_goals,
            line_baud=line_baud,
        )

    def _control_tables(self, models: Mapping[int, ServoModel]) -> dict[str, ControlTable]:
        """None: a Protocol 2.0 servo's table is its catalogue model's registers (``_regs``)."""
        return {}

    def _fast_read(self, data: bytes) -> None:
        """No fast path on Protocol 2.0: every packet goes through the parser."""
        return None

    # -- inspection --
    def register(self, servo: int, name: str) -> int:
        """The value of register ``name`` of the servo with original ID ``servo``."""
        with self._lock:
            s = self._x(self._servo(servo))
            if name not in s.regs:
                raise UnknownNameError(f"{s.model.name if s.model else ''} register", name, tuple(s.regs))
            self._sync_plant()
            self._refresh(s)
            r = s.regs[name]
            signed = name in PRESENT_SPEED_REGISTERS + FEEDBACK_LOAD
            return int.from_bytes(s.table[r.address : r.address + r.size], "little", signed=signed)

    # -- the servo model --
    @staticmethod
    def _x(s: EmulatedServo) -> _XServo:
        assert isinstance(s, _XServo)
        return s

    def _fresh_servo(self, key: int, bus_id: int | None = None) -> EmulatedServo:
        model = self.models[key]
        s = _XServo(key, _factory_table(model), model=model, regs=self._regs[model.name])
        s.set("id", key if bus_id is None else bus_id)
        if self._baud_value is not None:
            s.set("baud_rate", self._baud_value)
        s.set("present_input_voltage", PRESENT_VOLTAGE_RAW)
        s.set("present_temperature", PRESENT_TEMPERATURE_RAW)
        pos, _, _ = self.plant.present(key)  # after power-on a servo holds where it is
        s.set("goal_position", pos)
        s.set("present_position", pos)
        return s

    def _factory_reset(self, s: EmulatedServo) -> None:
        x = self._x(s)
        self._sync_plant()
        fresh = self._x(self._fresh_servo(x.key, bus_id=x.reg("id").initial))
        x.table[:] = fresh.table
        x.registered = None
        self.plant.set_torque(x.key, False)
        self.plant.set_goal(x.key, x.value("goal_position"), self._speed(x))
        self._enforce_alarms(x)

    def _preset(self, s: EmulatedServo, name: str, value: int) -> None:
        x = self._x(s)
        if name not in x.regs:
            raise UnknownNameError(f"{x.model.name if x.model else ''} register", name, tuple(x.regs))
        x.set(name, value)

    def _torque_on(self, s: EmulatedServo) -> bool:
        return bool(self._x(s).value("torque_enable"))

    def _speed(self, s: _XServo) -> int:
        name = next((n for n in SPEED_REGISTERS if n in s.regs), None)
        return s.value(name) if name else 0

    def _enforce_alarms(self, s: EmulatedServo) -> None:
        # The fault bits (overload 0x20, overheating 0x04) are the X-series Hardware Error
        # Status bits too (e-manual); its Shutdown register selects which drop the torque.
        x = self._x(s)
        x.set("hardware_error_status", x.alarm)
        if x.alarm & x.value("shutdown") and x.value("torque_enable"):
            self._sync_plant()
            x.set("torque_enable", 0)
            self.plant.set_torque(x.key, False)

    def _refresh(self, s: EmulatedServo) -> None:
        x = self._x(s)
        self._sync_plant()
        pos, velocity, load = self.plant.present(x.key)
        x.set("present_position", pos)
        for name in PRESENT_SPEED_REGISTERS:
            x.set(name, velocity, signed=True)
        for name in FEEDBACK_LOAD:
            x.set(name, load, signed=True)
        x.set("moving", 1 if velocity else 0)
        x.set("registered_instruction", 1 if x.registered else 0)

    def _hears(self, s: EmulatedServo) -> bool:
        if s.key in self._missing:
            return False
        if self.relayed:
            return True
        rate = X_BAUD_BPS.get(self._x(s).value("baud_rate"))
        return rate is not None and abs(rate - self.baud) <= X_BAUD_TOLERANCE * self.baud

    def _check_write2(self, s: EmulatedServo, address: int, data: bytes) -> tuple[int, list[tuple[ServoRegister, int]]]:
        """Error number of writing ``data`` at ``address`` (0: none), and the (register, value) writes."""
        x = self._x(s)
        end = address + len(data)
        if not data or end > len(x.table):
            return E["data range error"], []
        writes: list[tuple[ServoRegister, int]] = []
        torque_on = x.value("torque_enable")
        for reg in x.regs.values():
            if reg.address + reg.size <= address or reg.address >= end:
                continue
            if reg.address < address or reg.address + reg.size > end:
                return E["data length error"], []  # a register written only in part
            if not reg.writable or (reg.eeprom and torque_on):
                return E["access error"], []
            value = int.from_bytes(data[reg.address - address : reg.address - address + reg.size], "little")
            writes.append((reg, value))
        new = {r.name: v for r, v in writes}
        if "goal_position" in new and self._bus_watchdog_triggered(x):  # issue 23: until it is cleared
            return E["data range error"], []
        if "goal_position" in new:
            lo = new.get("min_position_limit", x.value("min_position_limit"))
            hi = new.get("max_position_limit", x.value("max_position_limit"))
            if not lo <= new["goal_position"] <= hi:
                return E["data limit error"], []
        return 0, writes

    def _write(self, s: EmulatedServo, address: int, data: bytes) -> int:
        error, writes = self._check_write2(s, address, data)
        if error:
            return error
        x = self._x(s)
        for reg, value in writes:
            x.table[reg.address : reg.address + reg.size] = value.to_bytes(reg.size, "little")
        names = {r.name for r, _ in writes}
        if names & {"torque_enable", "goal_position", *SPEED_REGISTERS}:
            self._sync_plant()
        if "torque_enable" in names:
            self.plant.set_torque(x.key, bool(x.value("torque_enable")))
        if "goal_position" in names:
            self._log_goal(x, x.value("goal_position"))
        if names & {"goal_position", *SPEED_REGISTERS}:
            self.plant.set_goal(x.key, x.value("goal_position"), self._speed(x))
        if names & {"torque_enable", "shutdown"}:
            self._enforce_alarms(x)
        return 0

    def _read(self, s: EmulatedServo, address: int, length: int) -> tuple[int, bytes]:
        x = self._x(s)
        self._refresh(x)
        if not length or address + length > len(x.table):
            return E["data range error"], b""
        return 0, bytes(x.table[address : address + length])

    def _execute(self, s: EmulatedServo, pkt: Instruction) -> tuple[int, bytes] | None:
        """Run one instruction on ``s``; (error byte, params) to answer."""
        code, params = pkt.instruction, pkt.params
        x = self._x(s)
        if code == p2.PING:
            if params:
                return E["data length error"], b""
            return 0, x.value("model_number").to_bytes(2, "little") + bytes((x.value("firmware"),))
        if code == p2.READ:
            if len(params) != 4:
                return E["data length error"], b""
            return self._read(x, params[0] | params[1] << 8, params[2] | params[3] << 8)
        if code in (p2.WRITE, p2.REG_WRITE):
            if len(params) < 3:
                return E["data length error"], b""
            address, data = params[0] | params[1] << 8, bytes(params[2:])
            if code == p2.WRITE:
                return self._write(x, address, data), b""
            error, _ = self._check_write2(x, address, data)
            if not error:
                x.registered = (address, data)
            return error, b""
        if code == p2.ACTION:
            if x.registered is None:
                return E["instruction error"], b""
            address, data = x.registered
            x.registered = None
            return self._write(x, address, data), b""
        if code == p2.FACTORY_RESET:
            return 0, b""  # the reset itself happens after the answer (see _run_on)
        return E["instruction error"], b""

    def _answers(self, s: EmulatedServo, instruction: int) -> bool:
        level = self._x(s).value("status_return_level")  # e-manual: 0 PING only, 1 + READ, 2 all
        reads = (p2.READ, p2.SYNC_READ)
        return instruction == p2.PING or level == 2 or (level == 1 and instruction in reads)

    def _listeners(self) -> list[_XServo]:
        return [self._x(s) for s in self._servos.values() if self._hears(s)]

    def _handle_packet(self, pkt: Instruction) -> list[list[tuple[EmulatedServo, int, bytes]]]:  # type: ignore[override]
        """The statuses one instruction draws, in order; each a list of the servos answering at once."""
        if pkt.servo_id != p2.BROADCAST_ID:
            targets: list[EmulatedServo] = [s for s in self._listeners() if s.bus_id == pkt.servo_id]
            replies = self._run_on(targets, pkt)
            return [replies] if replies else []
        params = pkt.params
        if pkt.instruction == p2.SYNC_WRITE:
            if len(params) >= 4:
                address, n = params[0] | params[1] << 8, params[2] | params[3] << 8
                body = params[4:]
                if n and len(body) % (n + 1) == 0:
                    chunks = {body[i]: bytes(body[i + 1 : i + 1 + n]) for i in range(0, len(body), n + 1)}
                    for s in self._listeners():
                        if s.bus_id in chunks:
                            self._write(s, address, chunks[s.bus_id])
            return []
        if pkt.instruction == p2.SYNC_READ:
            if len(params) < 5:
                return []
            address, n = params[0] | params[1] << 8, params[2] | params[3] << 8
            by_id = {s.bus_id: s for s in self._listeners()}
            out: list[list[tuple[EmulatedServo, int, bytes]]] = []
            for sid in params[4:]:
                servo = by_id.get(sid)
                if servo is not None and self._answers(servo, p2.SYNC_READ):
                    out.append([(servo, *self._read(servo, address, n))])
            return out
        if pkt.instruction == p2.PING:  # broadcast PING: every servo answers, in ID order
            listeners = sorted(self._listeners(), key=lambda s: s.bus_id)
            return [[(s, *r)] for s in listeners if (r := self._execute(s, pkt)) is not None]
        self._run_on(list(self._listeners()), pkt)  # broadcast WRITE, ACTION, ...: no answer
        return []

    def _run_on(self, targets: list[EmulatedServo], pkt: Instruction) -> list[tuple[EmulatedServo, int, bytes]]:
        replies = []
        for s in targets:
            result = self._execute(s, pkt)
            if result is not None and pkt.servo_id != p2.BROADCAST_ID and self._answers(s, pkt.instruction):
                replies.append((s, *result))
            if pkt.instruction == p2.FACTORY_RESET:
                self._factory_reset(s)
        return replies

    def _status2(
        self, replies: list[tuple[EmulatedServo, int, bytes]], addressed_id: int
    ) -> list[tuple[float, bytes, float]]:
        """Build, time and fault one status (several servos at once collide): [(wall due or 0, bytes, bus time)]."""
        packets = []
        for s, err, params in replies:
            alert = p2.ALERT_BIT if self._x(s).alarm else 0
            packets.append(p2.status_packet(addressed_id, err | alert, params))
        delay_raw = min(self._x(s).value("return_delay_time") for s, _, _ in replies)
        data = packets[0]
        if len(packets) > 1:  # the bytes collide on the wired-AND line
            out = bytearray(b"\xff" * max(len(p) for p in packets))
            for p in packets:
                for i, b in enumerate(p):
                    out[i] &= b
            data = bytes(out)
            self._counts["collisions"] += 1
        return self._fault_and_time(data, delay_raw, error=data[8] if len(data) > 8 else 0)

    def _fault_and_time(self, data: bytes, delay_raw: int, error: int) -> list[tuple[float, bytes, float]]:
        import time

        count = self._counts
        u_drop, u_late, u_corrupt = self._rng.random(3) if self._random_faults else (1.0, 1.0, 1.0)
        if u_drop < self.faults.drop:
            count["dropped"] += 1
            return []
        self._advance(status_time_s(len(data), self.baud, delay_raw))
        count["packets_out"] += 1
        count["bytes_out"] += len(data)
        count["error_statuses"] += 1 if error else 0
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

    def _answer_bad_frame(self, bad: BadFrame) -> list[tuple[float, bytes, float]]:
        """A bad CRC: the CRC error status, where :attr:`answer_bad_checksum` and a servo was addressed."""
        if not self.answer_bad_checksum or bad.servo_id == p2.BROADCAST_ID:
            return []
        hit: list[tuple[EmulatedServo, int, bytes]] = [
            (s, E["CRC error"], b"")
            for s in self._listeners()
            if s.bus_id == bad.servo_id and self._answers(s, bad.code)
        ]
        return self._status2(hit, bad.servo_id) if hit else []

    def _answer(self, pkt: Instruction) -> list[tuple[float, bytes, float]]:
        """The statuses an instruction calls for: one group a servo (a SYNC_READ's or broadcast
        PING's answer in turn), each timed and faulted; every servo that heard it restarts its
        Bus Watchdog (issue 23)."""
        groups = self._handle_packet(pkt)
        self._bus_watchdog_heard()
        out: list[tuple[float, bytes, float]] = []
        for group in groups:
            addressed = pkt.servo_id if pkt.servo_id != p2.BROADCAST_ID else group[0][0].bus_id
            out += self._status2(group, addressed)
        return out

    # --- Bus Watchdog (issue 23; added by the engineer of hardware/backend.py) ---------------
    # X-series Bus Watchdog (98, 1 byte, 20 ms a unit; e-manual): with the torque on, a servo
    # that hears no instruction packet for its value x 20 ms stops where it is (its goal becomes
    # its present position), the register reads -1, and a goal written is refused (data range
    # error) until 0 is written. Timed on the bus clock: idle time counts (``idle``; in realtime
    # mode the silence on the line, once the next bytes come).
    def _bus_watchdog_heard(self) -> None:
        """An instruction packet was heard: the armed watchdogs' next deadline from now."""
        windows = [
            x.table[x.reg("bus_watchdog").address] * BUS_WATCHDOG_UNIT_S
            for x in self._listeners()
            if "bus_watchdog" in x.regs and x.value("torque_enable")
        ]
        armed = [w for w in windows if 0 < w <= 127 * BUS_WATCHDOG_UNIT_S]
        self._watchdog_due_s = self._clock_s + min(armed) if armed else math.inf
        self._watchdog_heard_s = self._clock_s

    def _bus_watchdog_triggered(self, x: _XServo) -> bool:
        return "bus_watchdog" in x.regs and x.table[x.reg("bus_watchdog").address] == 0xFF

    def _advance(self, dt_s: float, busy: bool = True) -> None:
        super()._advance(dt_s, busy)
        if self._clock_s > getattr(self, "_watchdog_due_s", math.inf):
            self._bus_watchdog_fire()

    def _bus_watchdog_fire(self) -> None:
        """Stop every armed servo whose window has passed since the last instruction heard."""
        silent_s = self._clock_s - self._watchdog_heard_s
        later = math.inf
        for s in self._servos.values():
            x = self._x(s)
            if "bus_watchdog" not in x.regs or not x.value("torque_enable"):
                continue
            raw = x.table[x.reg("bus_watchdog").address]
            if not 0 < raw <= 127:
                continue
            if silent_s <= raw * BUS_WATCHDOG_UNIT_S:
                later = min(later, self._watchdog_heard_s + raw * BUS_WATCHDOG_UNIT_S)
                continue
            self._refresh(x)
            x.table[x.reg("bus_watchdog").address] = 0xFF  # -1: Bus Watchdog Error
            x.set("goal_position", x.value("present_position"))
            self.plant.set_goal(x.key, x.value("present_position"), self._speed(x))
        self._watchdog_due_s = later


def _by_name(models: Mapping[int, ServoModel]) -> list[tuple[str, ServoModel]]:
    return list({m.name: m for m in models.values()}.items())


def robot_emulator(robot: Any, *, plant: Plant | None = None, **kw: Any) -> AX12Emulator:
    """The emulator of a robot's servos (their IDs, models and protocol; every catalogue model
    on its protocol, each in its own units); ``kw`` as the emulators'."""
    models = {int(sid): robot.servo_models[j] for (_i, j), sid in np.ndenumerate(robot.servo_id)}
    if robot_protocol(robot) == 2.0:
        return XEmulator(models, plant=plant, **kw)
    return AX12Emulator(models=models, plant=plant, set_baud=True, **kw)


__all__ = ["X_BAUD_BPS", "ModelPlant", "XEmulator", "robot_emulator"]
