"""Which servos answer on a port, at which protocol, baud rate and ID (``hexcpg scan``).

The scan is a plan (:func:`plan_scan`: protocols, baud rates, IDs) whose length is bounded
before it starts (:attr:`ScanPlan.bound_s`, the time if nothing answered), and one pass of
it (:func:`scan`) through dynamixel-sdk's packet handlers over pyserial:

* Protocol 2.0 asks every ID at once with the SDK's broadcast PING; its wait is capped at the
  IDs asked (``(max ID + 1)`` status slots of :data:`BROADCAST_SLOT_MS` each, the SDK's own
  allowance a servo, plus their bytes) instead of the SDK's 253 slots;
* Protocol 1.0 has no broadcast PING: each ID is pinged, with a timeout of the request's and
  the reply's bytes, the slowest return delay and the adapter's latency both ways.

Each servo found is read for its model, firmware, return delay, status return level, voltage,
temperature and hardware error bits (registers from the catalogue, :mod:`hexcpg.servos`) and
its present position: two servos at one ID answer with bytes that collide (the line is a
wired AND), so a reply that stays corrupt over :data:`COLLISION_TRIES` tries is a collision
(:class:`ScanError`), never a servo. A reply later than its timeout (a stalled host, an
adapter's latency) would answer the next request, since a status does not say what it answers:
after a try that got none, a fence read of a length no other request has (:meth:`ScanPort.resync`)
drops everything the servo still owed. The scan only reads: nothing is written to a servo.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace
from typing import Any

from ..errors import HexcpgError, ParameterError
from ..legs import LEG_NAMES
from ..robot import Robot
from ..servos import ServoModel, servo_catalogue
from .bauds import protocol_bauds
from .driver import reply_timeout_ms_for
from .protocol1 import ERROR_BIT
from .protocol2 import HW_ERROR_FLAGS

PROTOCOLS = (1.0, 2.0)
MAX_SCAN_ID = 252  # the highest unicast ID both protocols have (2.0: 0..252; 1.0: 0..253)
DEFAULT_IDS = tuple(range(0, 31))  # issue 25: IDs 0-30 by default
BROADCAST_SLOT_MS = 3.0  # dynamixel-sdk broadcastPing: 3 ms a servo for its reply to start
P2_PING_STATUS_BYTES = 14  # a Protocol 2.0 PING status (model number, firmware)
REQUEST_BYTES = 14  # the longest request a scan sends (a Protocol 2.0 READ)
MAX_RETURN_DELAY_MS = 0.508  # return delay time 254 x 2 us, the slowest a servo can be set to
COLLISION_TRIES = 3  # a corrupt reply this many times in a row: two servos at one ID
# A resync's fence reads 5..20 bytes at address 0, the next length each time: no register is longer
# than 4 bytes, and an earlier fence's late reply has another length than the one awaited.
FENCE_BYTES = range(5, 21)
# A Protocol 1.0 ping is a READ of these 3 bytes at address 0: the model number and the firmware (no
# register, and no fence, is 3 bytes long, so no late status of another request can answer it); a
# Protocol 2.0 PING's status carries the same 3.
MODEL_ADDRESS, MODEL_STATUS_PARAMS = 0, 3
P1_MODEL_STATUS_BYTES = 6 + MODEL_STATUS_PARAMS  # FF FF ID LEN ERR, the 3 bytes, CHECKSUM
P2_PING_STATUS_PACKET = 14  # its status: header 4, ID, length 2, instruction, error, the 3 bytes, CRC 2
VOLTAGE_REGISTERS = ("present_voltage", "present_input_voltage")


class ScanError(HexcpgError):
    """The scan found what it cannot report as servos: nothing at all, or a collision."""

    def __init__(self, port: str, message: str, servo_id: int | None = None, baud_bps: int | None = None):
        self.port, self.servo_id, self.baud_bps = port, servo_id, baud_bps
        super().__init__(f"port {port}: {message}")


@dataclass(frozen=True)
class ScanPlan:
    """What a scan asks: each protocol at each of its baud rates, for these IDs."""

    protocols: tuple[float, ...]
    bauds: dict[float, tuple[int, ...]]  # protocol -> bps, fastest first
    ids: tuple[int, ...]
    latency_ms: float

    @property
    def steps(self) -> int:
        """(protocol, baud) pairs, the progress bar's units."""
        return sum(len(self.bauds[p]) for p in self.protocols)

    def reply_timeout_ms(self, baud: int, reply_bytes: int) -> float:
        wire_ms = 10_000.0 * (REQUEST_BYTES + reply_bytes) / baud  # 8N1: 10 bits a byte
        return wire_ms + MAX_RETURN_DELAY_MS + reply_timeout_ms_for(self.latency_ms)

    def broadcast_timeout_ms(self, baud: int) -> float:
        slots = max(self.ids) + 1
        wire_ms = 10_000.0 * (REQUEST_BYTES + slots * P2_PING_STATUS_BYTES) / baud
        return wire_ms + slots * BROADCAST_SLOT_MS + reply_timeout_ms_for(self.latency_ms)

    @property
    def bound_s(self) -> float:
        """s, the scan's length where nothing answers (each servo found adds its reads)."""
        ms = 0.0
        for p in self.protocols:
            for b in self.bauds[p]:
                silent_id_ms = self.reply_timeout_ms(b, P1_MODEL_STATUS_BYTES)
                ms += self.broadcast_timeout_ms(b) if p == 2.0 else len(self.ids) * silent_id_ms
        return ms / 1e3


@dataclass(frozen=True)
class FoundServo:
    """One servo that answered."""

    id: int
    protocol: float
    baud_bps: int
    model_number: int
    model: str  # catalogue name, or "unknown"
    firmware: int | None
    return_delay_us: float | None
    status_return_level: int | None
    voltage_v: float | None
    temperature_c: float | None
    hardware_errors: tuple[str, ...]
    present_position: int | None


@dataclass(frozen=True)
class ScanResult:
    """A scan: the servos found, in (protocol, baud, ID) order, and against a description."""

    port: str
    plan: ScanPlan
    servos: tuple[FoundServo, ...]
    elapsed_s: float
    missing: tuple[str, ...] = ()  # the description's servos that did not answer: "L1 joint 1 (ID 1)"
    unexpected: tuple[str, ...] = ()  # servos that answered but are not in it: "ID 23 (Protocol 1.0, 400000 bps)"

    def to_dict(self) -> dict[str, Any]:
        plan = {
            "protocols": list(self.plan.protocols),
            "bauds": {f"{p:.1f}": list(self.plan.bauds[p]) for p in self.plan.protocols},
            "ids": [min(self.plan.ids), max(self.plan.ids), len(self.plan.ids)],
            "bound_s": self.plan.bound_s,
        }
        return {
            "port": self.port,
            "plan": plan,
            "elapsed_s": self.elapsed_s,
            "servos": [asdict(s) for s in self.servos],
            "missing": list(self.missing),
            "unexpected": list(self.unexpected),
        }


def plan_scan(
    protocols: Sequence[float] = PROTOCOLS,
    bauds: Sequence[int] | None = None,
    ids: Sequence[int] | None = None,
    latency_ms: float = 8.0,
) -> ScanPlan:
    """The scan of ``protocols`` at ``bauds`` (default: each protocol's standard rates; a rate
    given is tried on the protocols that have it) and ``ids`` (default 0-30); checked first."""
    protocols = tuple(float(p) for p in protocols)
    if not protocols or any(p not in PROTOCOLS for p in protocols):
        raise ParameterError("--protocol", list(protocols), "1 or 2 (default both)")
    ids = tuple(sorted(set(int(i) for i in (DEFAULT_IDS if ids is None else ids))))
    if not ids or not all(0 <= i <= MAX_SCAN_ID for i in ids):
        shown = f"{min(ids)}-{max(ids)}" if ids else "none"
        raise ParameterError("--ids", shown, f"IDs in 0..{MAX_SCAN_ID}, e.g. 0-30 or 1,3,5")
    if not (math.isfinite(latency_ms) and 0.0 <= latency_ms <= 255.0):
        raise ParameterError("--latency-ms", latency_ms, "a latency in 0..255 ms")
    chosen: dict[float, tuple[int, ...]] = {}
    for p in protocols:
        standard = protocol_bauds(p)
        chosen[p] = standard if bauds is None else tuple(b for b in standard if b in set(bauds))
    every = sorted({b for p in PROTOCOLS for b in protocol_bauds(p)})
    if bauds is not None and (not any(chosen.values()) or any(b not in every for b in bauds)):
        raise ParameterError("--bauds", list(bauds), f"standard rates of the protocols scanned: {every}")
    protocols = tuple(p for p in protocols if chosen[p])
    return ScanPlan(protocols, chosen, ids, float(latency_ms))


def parse_ids(text: str) -> tuple[int, ...]:
    """``"0-30"``, ``"1,3,5"`` or ``"1-6,10"`` -> IDs (ParameterError naming the form)."""
    out: list[int] = []
    try:
        for part in text.split(","):
            lo, _, hi = part.strip().partition("-")
            out += range(int(lo), int(hi or lo) + 1)
    except ValueError:
        raise ParameterError("--ids", text, "IDs and ranges, e.g. 0-30 or 1,3,5-8") from None
    return tuple(out)


def parse_bauds(text: str) -> tuple[int, ...]:
    """``"1000000,57600"`` (also ``1M``, ``57.6k``) -> bps."""
    out = []
    for part in text.split(","):
        p = part.strip().lower()
        scale = 1_000_000 if p.endswith("m") else 1_000 if p.endswith("k") else 1
        try:
            out.append(round(float(p.rstrip("mk")) * scale))
        except ValueError:
            raise ParameterError(
                "--bauds", text, "rates in bps separated by commas, e.g. 1000000,57600 or 1M,57.6k"
            ) from None
    return tuple(out)


def scan(port: str, plan: ScanPlan, progress: Callable[[float, float], None] | None = None) -> ScanResult:
    """Run ``plan`` on ``port`` (see the module's docstring); ScanError where nothing answers."""
    t0 = time.monotonic()
    found: list[FoundServo] = []
    with ScanPort(port, plan) as line:
        done = 0
        for p in plan.protocols:
            for baud in plan.bauds[p]:
                line.set_baud(baud)
                for sid, model_number in line.ping(p, baud):
                    found.append(line.details(p, baud, sid, model_number))
                done += 1
                if progress is not None:
                    progress(done, plan.steps)
    if not found:
        rates = "; ".join(f"Protocol {p:.1f} at {', '.join(map(str, plan.bauds[p]))} bps" for p in plan.protocols)
        where = f"IDs {min(plan.ids)}-{max(plan.ids)} ({rates})"
        raise ScanError(port, f"no servo answered at {where}: check the power, the cable and the port")
    return ScanResult(port, plan, tuple(found), time.monotonic() - t0)


def against(result: ScanResult, robot: Robot) -> ScanResult:
    """``result`` with the description's servos that did not answer (at its protocol, any baud)
    and the servos that answered but are not in the description."""
    from ..servos import robot_protocol

    protocol = robot_protocol(robot)
    answered = {s.id for s in result.servos if s.protocol == protocol}
    expected = {int(robot.servo_id[i, j]): (i, j) for i in range(len(LEG_NAMES)) for j in range(robot.n_joints)}
    missing = tuple(
        f"{LEG_NAMES[i]} joint {j + 1} (ID {sid}, {robot.servo_models[j]})"
        for sid, (i, j) in sorted(expected.items())
        if sid not in answered
    )
    unexpected = tuple(
        f"ID {s.id} ({s.model}, Protocol {s.protocol:.1f}, {s.baud_bps} bps)"
        for s in result.servos
        if s.protocol != protocol or s.id not in expected
    )
    return ScanResult(result.port, result.plan, result.servos, result.elapsed_s, missing, unexpected)


def model_named(protocol: float, model_number: int) -> ServoModel | None:
    """The catalogue's model of ``model_number`` on ``protocol``, or None."""
    return next(
        (m for m in servo_catalogue().values() if m.model_number == model_number and m.protocol == protocol), None
    )


class ScanPort:
    """The port a scan reads through: the SDK's PortHandler over pyserial at any rate (the SDK's
    own refuses 400k, 250k, 200k and 4.5M), with the scan's timeouts; a context manager."""

    def __init__(self, port: str, plan: ScanPlan):
        import dynamixel_sdk as sdk

        self.sdk, self.name, self.plan = sdk, port, plan
        self.handlers = {p: sdk.PacketHandler(p) for p in PROTOCOLS}
        self.port = _scan_port_handler(sdk, port, plan)
        self.baud = 0
        self.unsynced: set[int] = set()  # IDs whose last fence got no answer (see resync)
        self.fences = 0

    def __enter__(self) -> ScanPort:
        try:  # pyserial opens it at any rate (the SDK's openPort would refuse 4.5M and say nothing)
            self.port.setupPort(self.port.baudrate)
        except Exception as exc:
            raise ScanError(self.name, f"cannot open it ({str(exc).splitlines()[0] if str(exc) else exc!r})") from None
        return self

    def __exit__(self, *exc: object) -> None:
        if getattr(self.port, "ser", None) is not None:
            self.port.closePort()

    def set_baud(self, baud: int) -> None:
        self.port.baudrate = baud
        self.port.setupPort(baud)
        self.port.clearPort()  # bytes heard at the old rate answer nothing asked at this one
        self.baud = baud
        self.unsynced.clear()  # and nothing owed at the old rate arrives at this one

    def ping(self, protocol: float, baud: int) -> list[tuple[int, int]]:
        """(ID, model number) of the servos that answer a PING at ``baud``, in ID order."""
        ph = self.handlers[protocol]
        wanted = set(self.plan.ids)
        if protocol == 2.0:
            self.port.broadcast_cap_ms = self.plan.broadcast_timeout_ms(baud)
            data, _ = ph.broadcastPing(self.port)
            return sorted((int(i), int(v[0])) for i, v in data.items() if int(i) in wanted)
        return self.ping_ids(protocol, self.plan.ids)

    def answering(self, protocol: float, ids: Sequence[int], tries: int = 1) -> list[tuple[int, int]]:
        """:meth:`ping_ids`, by one broadcast PING a try on Protocol 2.0 (its wait capped at ``ids``)."""
        if protocol != 2.0:
            return self.ping_ids(protocol, ids, tries)
        wanted, got = {int(i) for i in ids}, {}
        self.port.broadcast_cap_ms = replace(self.plan, ids=tuple(sorted(wanted))).broadcast_timeout_ms(self.baud)
        for _ in range(tries):
            data, _ = self.handlers[protocol].broadcastPing(self.port)
            got.update({int(i): int(v[0]) for i, v in data.items() if int(i) in wanted})
            if set(got) == wanted:
                break
        return sorted(got.items())

    def ping_ids(self, protocol: float, ids: Sequence[int], tries: int = 1) -> list[tuple[int, int]]:
        """(ID, model number) of those of ``ids`` that answer a unicast PING at the line's rate
        (a silent one asked ``tries`` times; a corrupt one COLLISION_TRIES times, then a collision)."""
        out = []
        for sid in ids:
            found = self._ping_one(protocol, int(sid), tries)
            if found is not None:
                out.append((int(sid), found))
        return out

    def _ping_one(self, protocol: float, sid: int, tries: int) -> int | None:
        """The model number of ``sid``, or None. The SDK's ping takes whatever status comes next
        as its answer: a status later than its timeout (a stalled host) answered the next request,
        and CI read a late PING status as a model number (Protocol 1.0's ping, a PING and then a
        READ, then raised IndexError), a late position read as model 512 and a late temperature
        read as 2585. So a ping awaits a status of the model's 3 bytes (:data:`MODEL_STATUS_PARAMS`)
        from ``sid`` and drops any other, as :meth:`read` does; a servo still owing replies is
        fenced first. (A Protocol 1.0 servo at status return level 0 answers no READ: not found,
        as with the SDK's ping, which reads too.)"""
        if sid in self.unsynced and all(
            self.resync(protocol, sid) != self.sdk.COMM_SUCCESS for _ in range(COLLISION_TRIES)
        ):
            return None
        silent, model = 0, None
        for _ in range(COLLISION_TRIES + tries):
            self.port.clearPort()
            data, result = self._ping_once(protocol, sid)
            if data is not None:
                model = data[0] | data[1] << 8
                break
            silent += result == self.sdk.COMM_RX_TIMEOUT
            if silent >= tries:
                break
        if model is None and result == self.sdk.COMM_RX_CORRUPT:
            raise self.collision(protocol, sid)
        return model

    def _ping_once(self, protocol: float, sid: int) -> tuple[list[int] | None, int]:
        """One ping: (the model's 3 bytes or None, the SDK's result)."""
        ph = self.handlers[protocol]
        if protocol != 2.0:
            data, result, _ = self._read_once(protocol, sid, MODEL_ADDRESS, MODEL_STATUS_PARAMS)
            return data, result
        from dynamixel_sdk import protocol2_packet_handler as p2

        tx = [0] * 10  # a PING (the SDK's packet): its status carries the 3 bytes, at any return level
        tx[p2.PKT_ID], tx[p2.PKT_LENGTH_L], tx[p2.PKT_LENGTH_H], tx[p2.PKT_INSTRUCTION] = sid, 3, 0, self.sdk.INST_PING
        result = ph.txPacket(self.port, tx)
        if result == self.sdk.COMM_SUCCESS:
            self.port.setPacketTimeout(P2_PING_STATUS_PACKET)
        data, result, _ = self._await(protocol, sid, MODEL_STATUS_PARAMS, result)
        return data, result

    def free(self) -> None:
        """A transaction cut short (an interrupt inside the SDK's read) leaves the port marked in
        use, so that every later packet is refused (SDK result -1000): free it and drop what it
        half read."""
        self.port.is_using = False
        self.port.clearPort()

    def write(self, protocol: float, sid: int, model: ServoModel, name: str, value: int) -> None:
        """Write register ``name``, no status awaited (after a new ID or rate the servo answers
        from its new settings): the caller verifies it."""
        reg = model.register(name)
        if not reg.accepts(value) or "W" not in reg.access:
            raise ParameterError(name, value, f"a value {model.name}'s {name} takes: {reg.lo}..{reg.hi}")
        data = list(int(value).to_bytes(reg.size, "little"))
        result = self.handlers[protocol].writeTxOnly(self.port, sid, reg.address, reg.size, data)
        if result != self.sdk.COMM_SUCCESS:
            raise ScanError(self.name, f"cannot send a write to ID {sid} (SDK result {result})", sid, self.baud)
        time.sleep(self.plan.reply_timeout_ms(self.baud, P2_PING_STATUS_BYTES) / 1e3)  # its status, if any, came
        self.port.clearPort()  # and is dropped: it must not be read as the answer to the next request

    def collision(self, protocol: float, sid: int) -> ScanError:
        return ScanError(
            self.name,
            f"ID {sid} at {self.baud} bps (Protocol {protocol:.1f}) answers with corrupt replies "
            f"{COLLISION_TRIES} times: two servos share that ID; connect one at a time and give each "
            "its own ID (hexcpg setup-ids)",
            sid,
            self.baud,
        )

    def read(self, protocol: float, sid: int, model: ServoModel, name: str) -> tuple[int | None, int]:
        """(value or None, the status's error byte) of register ``name``; a collision raises.

        A reply can come later than its timeout (a slow host, an adapter's latency) and would then
        answer the next request: Protocol 1.0 and 2.0 statuses do not say what they answer (a
        calibration once read a late min_position_limit as the max, limits 0..0). So a try that got
        no answer is followed by a fence (:meth:`resync`), and a reply of another length than the
        request's is dropped (:meth:`_read_once`)."""
        reg = next((r for r in model.registers if r.name == name), None)
        if reg is None:
            return None, 0
        # a servo still owing replies from an earlier read is fenced first, as patiently as a read
        if sid in self.unsynced and all(
            self.resync(protocol, sid) != self.sdk.COMM_SUCCESS for _ in range(COLLISION_TRIES)
        ):
            return None, 0
        corrupt = False
        for _ in range(COLLISION_TRIES):  # within one read, only this register's late replies can be owed
            self.port.clearPort()  # a late status of an earlier request must not answer this one
            data, result, error = self._read_once(protocol, sid, reg.address, reg.size)
            if data is not None:
                return int.from_bytes(bytes(data), "little"), error
            corrupt = corrupt or result == self.sdk.COMM_RX_CORRUPT
            corrupt = corrupt or self.resync(protocol, sid) == self.sdk.COMM_RX_CORRUPT
        if corrupt:  # garbled and never once clean: two servos answering together
            raise self.collision(protocol, sid)
        return None, 0

    def resync(self, protocol: float, sid: int) -> int:
        """Read a fence from ``sid`` (the next of :data:`FENCE_BYTES`) and drop every reply before
        the fence's own: a servo answers in order, so whatever it still owed came first. The SDK's
        result; until one succeeds, ``sid`` stays in :attr:`unsynced` and its next read fences first."""
        self.port.clearPort()
        self.fences += 1
        _, result, _ = self._read_once(protocol, sid, 0, FENCE_BYTES[self.fences % len(FENCE_BYTES)])
        if result == self.sdk.COMM_SUCCESS:
            self.unsynced.discard(sid)
        else:
            self.unsynced.add(sid)
        return int(result)

    def _read_once(self, protocol: float, sid: int, address: int, size: int) -> tuple[list[int] | None, int, int]:
        """One READ of ``size`` bytes at ``address``: (data or None, the SDK's result, the error
        byte). Until the reply's deadline, a status from another ID or of another length (a late
        answer to an earlier request) is dropped and the next one awaited."""
        result = self.handlers[protocol].readTx(self.port, sid, address, size)
        return self._await(protocol, sid, size, result)

    def _await(self, protocol: float, sid: int, size: int, result: int) -> tuple[list[int] | None, int, int]:
        """After a request was sent (``result``: the SDK's), the status of ``size`` parameters from
        ``sid``, any other dropped until the reply's deadline: (data or None, result, error byte)."""
        ph = self.handlers[protocol]
        while result == self.sdk.COMM_SUCCESS:
            rx, result = ph.rxPacket(self.port, False) if protocol == 2.0 else ph.rxPacket(self.port)
            if result != self.sdk.COMM_SUCCESS:
                break
            first, n, id_at, error_at = _status_layout(protocol, rx)
            if rx[id_at] == sid and n == size:
                return rx[first : first + size], result, int(rx[error_at])
        return None, int(result), 0

    def details(self, protocol: float, baud: int, sid: int, model_number: int) -> FoundServo:
        model = model_named(protocol, model_number)
        if model is None:
            return FoundServo(sid, protocol, baud, model_number, "unknown", None, None, None, None, None, (), None)
        values: dict[str, int | None] = {}
        error = 0
        for name in ("firmware", "return_delay_time", "status_return_level", "present_temperature", "present_position"):
            values[name], err = self.read(protocol, sid, model, name)
            error |= err
        volts = next((n for n in VOLTAGE_REGISTERS if any(r.name == n for r in model.registers)), None)
        voltage, _ = self.read(protocol, sid, model, volts) if volts else (None, 0)
        hw, _ = self.read(protocol, sid, model, "hardware_error_status")
        return FoundServo(
            id=sid,
            protocol=protocol,
            baud_bps=baud,
            model_number=model_number,
            model=model.name,
            firmware=values["firmware"],
            return_delay_us=None if values["return_delay_time"] is None else 2.0 * values["return_delay_time"],
            status_return_level=values["status_return_level"],
            voltage_v=None if voltage is None else voltage / 10.0,
            temperature_c=None if values["present_temperature"] is None else float(values["present_temperature"]),
            hardware_errors=_error_names(protocol, hw if protocol == 2.0 else error),
            present_position=values["present_position"],
        )


def _status_layout(protocol: float, rx: list[int]) -> tuple[int, int, int, int]:
    """(index of the first parameter, number of parameters, index of the ID, index of the error
    byte) of a status packet as the SDK's ``rxPacket`` returns it (byte stuffing removed)."""
    if protocol == 2.0:  # FF FF FD 00 ID LEN_L LEN_H 0x55 ERR params CRC_L CRC_H
        return 9, rx[5] + 256 * rx[6] - 4, 4, 8
    return 5, rx[3] - 2, 2, 4  # FF FF ID LEN ERR params CHECKSUM


def _error_names(protocol: float, bits: int | None) -> tuple[str, ...]:
    if not bits:
        return ()
    if protocol == 2.0:
        return tuple(name for bit, name in HW_ERROR_FLAGS.items() if bits & (1 << bit))
    return tuple(name for name, bit in ERROR_BIT.items() if bits & bit)


def _scan_port_handler(sdk: Any, port: str, plan: ScanPlan) -> Any:
    """The SDK's PortHandler with the scan's reply timeouts, opened by pyserial at any rate."""
    import serial

    class Port(sdk.PortHandler):
        tx_time_per_byte: float
        is_open: bool
        ser: Any
        broadcast_cap_ms = math.inf

        def setPacketTimeout(self, packet_length: int) -> None:
            self.packet_start_time = self.getCurrentTime()
            self.packet_timeout = plan.reply_timeout_ms(self.baudrate, packet_length)

        def setPacketTimeoutMillis(self, msec: float) -> None:  # the broadcast PING's wait, capped
            self.packet_start_time = self.getCurrentTime()
            self.packet_timeout = min(msec, self.broadcast_cap_ms)

        def setupPort(self, cflag_baud: int) -> bool:
            if self.is_open:
                self.ser.baudrate = self.baudrate
                self.ser.reset_input_buffer()
            else:
                self.ser = serial.Serial(port=self.port_name, baudrate=self.baudrate, timeout=0, exclusive=True)
                self.is_open = True
            self.tx_time_per_byte = 10_000.0 / self.baudrate  # ms a byte, 8N1
            return True

    p = Port(port)
    p.baudrate = protocol_bauds(plan.protocols[0])[0]
    return p


def format_table(result: ScanResult) -> str:
    """The scan as a table, then what it found against the description."""
    head = ("ID", "model", "fw", "protocol", "baud", "delay us", "level", "V", "degC", "errors")
    rows = [
        (
            str(s.id),
            f"{s.model} ({s.model_number})",
            _opt(s.firmware),
            f"{s.protocol:.1f}",
            str(s.baud_bps),
            _opt(s.return_delay_us),
            _opt(s.status_return_level),
            _opt(s.voltage_v),
            _opt(s.temperature_c),
            ",".join(s.hardware_errors) or "-",
        )
        for s in result.servos
    ]
    widths = [max(len(r[k]) for r in [head, *rows]) for k in range(len(head))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in [head, *rows]]
    lines.append(
        f"{len(result.servos)} servo(s) in {result.elapsed_s:.1f} s (bound {result.plan.bound_s:.1f} s "
        f"with nothing answering, IDs {min(result.plan.ids)}-{max(result.plan.ids)})"
    )
    if result.missing:
        lines.append("expected but silent: " + "; ".join(result.missing))
    if result.unexpected:
        lines.append("answered, not in the description: " + "; ".join(result.unexpected))
    return "\n".join(lines)


def _opt(v: object) -> str:
    if v is None:
        return "?"
    return f"{v:g}" if isinstance(v, float) else str(v)


__all__ = [
    "DEFAULT_IDS",
    "FoundServo",
    "ScanError",
    "ScanPlan",
    "ScanPort",
    "ScanResult",
    "against",
    "format_table",
    "parse_bauds",
    "parse_ids",
    "plan_scan",
    "scan",
]
