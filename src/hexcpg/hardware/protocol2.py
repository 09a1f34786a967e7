"""Dynamixel Protocol 2.0 packets: building them and finding them in a byte stream.

Frame (ROBOTIS e-manual, "Protocol 2.0")::

    instruction:  FF FF FD 00  ID  LEN_L LEN_H  INSTRUCTION       PARAM_1 .. PARAM_N  CRC_L CRC_H
    status:       FF FF FD 00  ID  LEN_L LEN_H  0x55  ERROR       PARAM_1 .. PARAM_N  CRC_L CRC_H

    LENGTH = the bytes after it: instruction (+ error) + stuffed parameters + 2 CRC bytes
    CRC    = CRC-16 (polynomial 0x8005, initial value 0, not reflected) of every byte
             before it, header included

Byte stuffing: wherever the instruction and parameters hold ``FF FF FD``, an extra ``FD``
follows it on the wire (so no header appears inside a packet); LENGTH and the CRC count
the stuffed bytes, and the receiver removes them. Multi-byte values are little endian.

One :class:`PacketParser` reads both directions: an instruction comes out as an
:class:`~.frames.Instruction`, a status (instruction 0x55) as a :class:`~.frames.Status` with
its error byte apart. :data:`PROTOCOL_2` is all of it as a :class:`~.codec.Codec`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from types import MappingProxyType

from ..errors import ParameterError
from .bus_errors import OverheatingError, OverloadError, ServoError
from .dialect import ServoDialect, no_exact_read
from .frames import BadFrame, Discarded, Event, Instruction, Status

HEADER = b"\xff\xff\xfd\x00"  # e-manual: FF FF FD, then a reserved 00
STUFF_PATTERN = b"\xff\xff\xfd"  # e-manual: followed by an extra FD inside a packet
STUFF_BYTE = 0xFD
BROADCAST_ID = 0xFE  # e-manual: every servo executes, none answers (but PING and SYNC_READ)
MAX_ID = 0xFC  # 252, the highest unicast ID (253 and 255 are not IDs)
HEADER_ID_LENGTH = 7  # FF FF FD 00 ID LEN_L LEN_H: bytes of a packet not counted in LENGTH
CRC_BYTES = 2
MIN_INSTRUCTION_LENGTH = 3  # instruction + CRC
MIN_STATUS_LENGTH = 4  # 0x55 + error + CRC
# The longest frame the parser waits for; a LENGTH above it is taken for a corrupted header.
# (dynamixel-sdk's RXPACKET_MAX_LEN is 1024 bytes.)
MAX_LENGTH = 1024
# The bit rates dynamixel-sdk's port (PortHandler.getCFlagBaud) and the X-series (e-manual, "Baud
# Rate (8)") have in common; the AX-12A's end at 1 Mbps (protocol1.SDK_BAUDS).
SDK_BAUDS = (9600, 57600, 115200, 1_000_000, 2_000_000, 3_000_000, 4_000_000)
# Hardware Error Status (X-series, address 70) bits -> the names hexcpg's ServoError uses.
HW_ERROR_FLAGS = {0: "input_voltage", 2: "overheating", 3: "motor_encoder", 4: "electrical_shock", 5: "overload"}

PING = 0x01
READ = 0x02
WRITE = 0x03
REG_WRITE = 0x04
ACTION = 0x05
FACTORY_RESET = 0x06
REBOOT = 0x08
STATUS = 0x55
SYNC_READ = 0x82
SYNC_WRITE = 0x83
INSTRUCTIONS: Mapping[int, str] = MappingProxyType(
    {
        PING: "PING",
        READ: "READ",
        WRITE: "WRITE",
        REG_WRITE: "REG_WRITE",
        ACTION: "ACTION",
        FACTORY_RESET: "FACTORY_RESET",
        REBOOT: "REBOOT",
        STATUS: "STATUS",
        SYNC_READ: "SYNC_READ",
        SYNC_WRITE: "SYNC_WRITE",
    }
)
# The status's error byte: bit 7 is the hardware alert (read Hardware Error Status), bits 0..6
# an error number (e-manual, Protocol 2.0, "Status Packet").
ALERT_BIT = 0x80
ERROR_NUMBERS: Mapping[int, str] = MappingProxyType(
    {
        1: "result fail",
        2: "instruction error",
        3: "CRC error",
        4: "data range error",
        5: "data length error",
        6: "data limit error",
        7: "access error",
    }
)
ERROR_CODE = MappingProxyType({name: code for code, name in ERROR_NUMBERS.items()})
# e-manual, Protocol 2.0 "Factory Reset": its option byte -> the registers it keeps. 0xFF resets
# all (ID 1, the factory baud rate), 0x01 all but the ID, 0x02 all but the ID and the baud rate.
# (From firmware v42 a broadcast 0xFF is ignored; the emulator serves no firmware version, so it
# resets, as the older firmware does.)
FACTORY_RESET_KEEPS: Mapping[int, tuple[str, ...]] = MappingProxyType(
    {0xFF: (), 0x01: ("id",), 0x02: ("id", "baud_rate")}
)
# PING's status parameters: model number (2 bytes) and firmware version (1 byte).
PING_STATUS_PARAMS = 3


def _crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else crc << 1
        table.append(crc & 0xFFFF)
    return tuple(table)


_CRC_TABLE = _crc_table()


def crc16(data: bytes | bytearray | memoryview) -> int:
    """The Protocol 2.0 CRC-16 of ``data`` (polynomial 0x8005, initial 0, MSB first)."""
    crc = 0
    table = _CRC_TABLE
    for b in data:
        crc = ((crc << 8) ^ table[((crc >> 8) ^ b) & 0xFF]) & 0xFFFF
    return crc


def stuff(data: bytes) -> bytes:
    """``data`` with an ``FD`` after every ``FF FF FD`` (the e-manual's byte stuffing)."""
    if STUFF_PATTERN not in data:
        return data
    return data.replace(STUFF_PATTERN, STUFF_PATTERN + bytes((STUFF_BYTE,)))


def unstuff(data: bytes) -> bytes:
    """The inverse of :func:`stuff`."""
    if STUFF_PATTERN not in data:
        return data
    return data.replace(STUFF_PATTERN + bytes((STUFF_BYTE,)), STUFF_PATTERN)


def _int(name: str, value: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= hi:
        raise ParameterError(name, value, f"an integer in 0..{hi}")
    return value


def _bytes(name: str, data: bytes | Iterable[int]) -> bytes:
    try:
        return bytes(data)
    except (TypeError, ValueError):
        raise ParameterError(name, data, "bytes (integers in 0..255)") from None


def _u16(value: int) -> bytes:
    return value.to_bytes(2, "little")


def _frame(servo_id: int, body: bytes) -> bytes:
    """Header, ID, LENGTH, the stuffed ``body`` (instruction [+ error] + params) and the CRC."""
    body = stuff(body)
    length = len(body) + CRC_BYTES
    if length > 0xFFFF:
        raise ParameterError("params", f"{len(body)} bytes", f"at most {0xFFFF - CRC_BYTES} bytes")
    frame = HEADER + bytes((servo_id,)) + _u16(length) + body
    return frame + _u16(crc16(frame))


def instruction_packet(servo_id: int, instruction: int, params: bytes | Iterable[int] = b"") -> bytes:
    """An instruction packet to ``servo_id`` (0..252, or 254 for broadcast)."""
    _int("servo_id", servo_id, BROADCAST_ID)
    if servo_id == 0xFD:
        raise ParameterError("servo_id", servo_id, f"0..{MAX_ID} or {BROADCAST_ID} (broadcast)")
    if instruction == STATUS:
        raise ParameterError("instruction", instruction, "an instruction other than 0x55 (a status: use status_packet)")
    return _frame(servo_id, bytes((_int("instruction", instruction, 0xFF),)) + _bytes("params", params))


def status_packet(servo_id: int, error: int, params: bytes | Iterable[int] = b"") -> bytes:
    """A status packet from ``servo_id`` (0..252) with error byte ``error`` (0..255)."""
    _int("servo_id", servo_id, MAX_ID)
    return _frame(servo_id, bytes((STATUS, _int("error", error, 0xFF))) + _bytes("params", params))


def ping_packet(servo_id: int) -> bytes:
    return instruction_packet(servo_id, PING)


def read_packet(servo_id: int, address: int, length: int) -> bytes:
    """READ ``length`` bytes from ``address`` (both 0..65535)."""
    return instruction_packet(
        servo_id, READ, _u16(_int("address", address, 0xFFFF)) + _u16(_int("length", length, 0xFFFF))
    )


def write_packet(servo_id: int, address: int, data: bytes | Iterable[int]) -> bytes:
    """WRITE ``data`` starting at ``address``."""
    return instruction_packet(servo_id, WRITE, _u16(_int("address", address, 0xFFFF)) + _bytes("data", data))


def sync_read_packet(address: int, length: int, ids: Sequence[int]) -> bytes:
    """SYNC_READ (broadcast): ``length`` bytes at ``address`` of every servo of ``ids``, which
    answer one after another in that order."""
    ids_b = bytes(_int("servo_id", int(i), MAX_ID) for i in ids)
    if not ids_b:
        raise ParameterError("ids", list(ids), "at least one servo ID")
    head = _u16(_int("address", address, 0xFFFF)) + _u16(_int("length", length, 0xFFFF))
    return instruction_packet(BROADCAST_ID, SYNC_READ, head + ids_b)


def sync_write_packet(address: int, data_length: int, data: Mapping[int, bytes]) -> bytes:
    """SYNC_WRITE (broadcast): ``data[id]`` of ``data_length`` bytes to each ``id`` at ``address``."""
    params = bytearray(_u16(_int("address", address, 0xFFFF)) + _u16(_int("data_length", data_length, 0xFFFF)))
    for servo_id, chunk in data.items():
        chunk = _bytes(f"data[{servo_id}]", chunk)
        if len(chunk) != data_length:
            raise ParameterError(f"data[{servo_id}]", chunk, f"{data_length} byte(s)")
        params.append(_int("servo_id", int(servo_id), MAX_ID))
        params += chunk
    return instruction_packet(BROADCAST_ID, SYNC_WRITE, params)


def status_length(n_params: int) -> int:
    """Bytes on the wire of a status with ``n_params`` parameters (no stuffing)."""
    return HEADER_ID_LENGTH + MIN_STATUS_LENGTH + n_params


def describe_error(error: int) -> str:
    """A status error byte in words, e.g. ``"data range error"`` or ``"hardware alert"``."""
    parts = []
    number = error & 0x7F
    if number:
        parts.append(ERROR_NUMBERS.get(number, f"error {number}"))
    if error & ALERT_BIT:
        parts.append("hardware alert")
    return ", ".join(parts) or "no error"


# --- parsing -------------------------------------------------------------------------
class PacketParser:
    """Finds Protocol 2.0 frames in a byte stream fed in arbitrary pieces.

    :meth:`feed` returns the events completed by the new bytes, in stream order (:mod:`.frames`):
    :class:`~.frames.Instruction`, :class:`~.frames.Status`, :class:`~.frames.BadFrame` (a wrong
    CRC: the frame is consumed) or :class:`~.frames.Discarded` (bytes before a header, or a
    header whose ID or LENGTH cannot be, or a status too short for its error byte). A frame
    whose LENGTH promises more bytes than will come waits for them; :meth:`flush` drops it
    when the line has gone quiet.
    """

    def __init__(self, *, statuses: bool) -> None:
        self._buf = bytearray()  # ``statuses`` changes nothing: a status says so (0x55)

    @property
    def pending(self) -> int:
        """Bytes held back, waiting for the rest of a frame."""
        return len(self._buf)

    def feed(self, data: bytes) -> list[Event]:
        self._buf += data
        events: list[Event] = []
        buf = self._buf
        while True:
            start = buf.find(HEADER)
            if start < 0:
                # Keep a tail that may be the start of a header (FF, FF FF, FF FF FD).
                keep = next((k for k in (3, 2, 1) if buf.endswith(HEADER[:k])), 0)
                if len(buf) > keep:
                    events.append(Discarded(bytes(buf[: len(buf) - keep])))
                    del buf[: len(buf) - keep]
                break
            if start:
                events.append(Discarded(bytes(buf[:start])))
                del buf[:start]
            if len(buf) < HEADER_ID_LENGTH + 1:  # the instruction byte tells the minimum LENGTH
                break
            servo_id = buf[4]
            length = buf[5] | buf[6] << 8
            instruction = buf[7]
            least = MIN_STATUS_LENGTH if instruction == STATUS else MIN_INSTRUCTION_LENGTH
            if servo_id in (0xFD, 0xFF) or not least <= length <= MAX_LENGTH:
                events.append(Discarded(bytes(buf[:1])))  # no frame: resync one byte on
                del buf[:1]
                continue
            total = HEADER_ID_LENGTH + length
            if len(buf) < total:
                break
            frame = bytes(buf[:total])
            del buf[:total]
            expected = crc16(frame[:-CRC_BYTES])
            received = frame[-2] | frame[-1] << 8
            if received != expected:
                events.append(BadFrame(servo_id, instruction, frame, expected, received))
                continue
            body = unstuff(frame[HEADER_ID_LENGTH:-CRC_BYTES])  # instruction [error] params
            if instruction == STATUS:
                events.append(Status(servo_id, body[1], body[2:], total))
            else:
                events.append(Instruction(servo_id, instruction, body[1:], total))
        return events

    def flush(self) -> list[Event]:
        """Drop a partial frame; returns it as a :class:`Discarded` event (or nothing)."""
        if not self._buf:
            return []
        dropped = Discarded(bytes(self._buf))
        self._buf.clear()
        return [dropped]


def sync_write_values(address: int, size: int, ids: Sequence[int], values: Sequence[int]) -> bytes:
    """SYNC_WRITE of one ``size``-byte value per servo, ``values[k]`` to ``ids[k]``."""
    return sync_write_packet(address, size, {int(i): int(v).to_bytes(size, "little") for i, v in zip(ids, values)})


def servo_error(servo_id: int, error: int, hardware_error: int = 0) -> ServoError:
    """A status's non-zero error byte as the servo's typed exception (not raised): its error number
    in words, and with the alert bit the flags of its Hardware Error Status ``hardware_error``."""
    flags = [describe_error(error & 0x7F)] if error & 0x7F else []
    cls = ServoError
    if error & ALERT_BIT:
        flags += [name for bit, name in HW_ERROR_FLAGS.items() if hardware_error & (1 << bit)] or ["hardware alert"]
        cls = OverheatingError if "overheating" in flags else OverloadError if "overload" in flags else ServoError
    return cls(servo_id, tuple(flags), error)


def exact_status(data: bytes, servo_id: int, n_params: int) -> None:
    """No fast path: a Protocol 2.0 status (CRC-16, byte stuffing) always goes through the parser."""
    return None


# e-manual, Protocol 2.0 status packet: an error number for each refusal, the alert bit for an alarm
SERVO_DIALECT = ServoDialect(
    address_bytes=2,
    instruction_error=ERROR_CODE["instruction error"],
    checksum_error=ERROR_CODE["CRC error"],
    params_error=ERROR_CODE["data length error"],
    range_error=ERROR_CODE["data range error"],
    partial_error=ERROR_CODE["data length error"],
    access_error=ERROR_CODE["access error"],
    value_error=ERROR_CODE["data limit error"],
    limit_error=ERROR_CODE["data limit error"],
    alert_bit=ALERT_BIT,
    magnitude_mask=None,
    read_pad_max=0,
    sync_read=SYNC_READ,
    broadcast_ping=True,
    exact_read=no_exact_read,
    reset_keeps=FACTORY_RESET_KEEPS,
)


class Protocol2Codec:
    """Protocol 2.0 as a :class:`~.codec.Codec` (:data:`PROTOCOL_2`): this module's packets and
    parser, and what the bus says of a frame with a wrong CRC."""

    version = 2.0
    max_id = MAX_ID
    ping_status_params = PING_STATUS_PARAMS
    bauds = SDK_BAUDS
    sync_read_packet = staticmethod(sync_read_packet)
    torque_locks_eeprom = True  # X-series e-manual: the EEPROM area is locked while the torque is on
    status_packet = staticmethod(status_packet)
    ping_packet = staticmethod(ping_packet)
    read_packet = staticmethod(read_packet)
    write_packet = staticmethod(write_packet)
    sync_write_packet = staticmethod(sync_write_packet)
    sync_write_values = staticmethod(sync_write_values)
    status_length = staticmethod(status_length)
    exact_status = staticmethod(exact_status)
    servo_error = staticmethod(servo_error)
    servo = SERVO_DIALECT

    def parser(self, *, statuses: bool) -> PacketParser:
        """A parser of either direction (a status says it is one)."""
        return PacketParser(statuses=statuses)

    def ping_model(self, status: Status) -> int | None:
        """The model number a PING's status carries (its first 2 parameters)."""
        return status.params[0] | status.params[1] << 8

    def alert(self, error: int) -> bool:
        """The alert bit: the servo's Hardware Error Status tells what went wrong."""
        return bool(error & ALERT_BIT)

    def bad_frame_text(self, bad: BadFrame) -> str:
        return f"CRC {bad.received:#06x}, expected {bad.expected:#06x}"

    def __repr__(self) -> str:
        return "PROTOCOL_2"


PROTOCOL_2 = Protocol2Codec()
