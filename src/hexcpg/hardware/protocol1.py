"""Dynamixel Protocol 1.0 packets: building them and finding them in a byte stream.

Frame (ROBOTIS e-manual, Protocol 1.0)::

    instruction:  FF FF  ID  LENGTH  INSTRUCTION  PARAM_1 .. PARAM_N  CHECKSUM
    status:       FF FF  ID  LENGTH  ERROR        PARAM_1 .. PARAM_N  CHECKSUM

    LENGTH   = N + 2
    CHECKSUM = ~(ID + LENGTH + INSTRUCTION/ERROR + PARAM_1 + .. + PARAM_N) & 0xFF

Both directions share the frame, so one :class:`PacketParser` reads either, told which:
a frame's code byte is the instruction or the error byte depending on who sent it.
:data:`PROTOCOL_1` is all of it as a :class:`~.codec.Codec`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from types import MappingProxyType

import numpy as np

from ..errors import ParameterError
from ..servo_units import P1_DIRECTION_BIT, P1_MAGNITUDE_MAX
from .bus_errors import (
    AngleLimitError,
    ChecksumError,
    InputVoltageError,
    InstructionError,
    OverheatingError,
    OverloadError,
    RangeError,
    ServoError,
)
from .dialect import ServoDialect
from .frames import BadFrame, Discarded, Event, Instruction, Status

HEADER = b"\xff\xff"
# The bit rates dynamixel-sdk's port (PortHandler.getCFlagBaud) offers that the AX and MX series run.
SDK_BAUDS = (9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 576000, 921600, 1000000)
BROADCAST_ID = 0xFE  # e-manual: every servo executes, none answers
MAX_ID = 0xFD  # 253, the highest unicast ID
HEADER_AND_ID_LENGTH = 4  # FF FF ID LENGTH: bytes of a packet not counted in LENGTH
MIN_LENGTH = 2  # instruction/error + checksum
MAX_PARAMS = 0xFF - MIN_LENGTH  # LENGTH is one byte
# the Protocol 1.0 models' present speed and load: a magnitude and a direction bit, set for CW
# (negative): bit 10 and 0..1023 on every catalogue model (hexcpg.servo_units)
DIRECTION_BIT, MAGNITUDE_MASK = P1_DIRECTION_BIT, P1_MAGNITUDE_MAX

PING = 0x01
READ = 0x02
WRITE = 0x03
REG_WRITE = 0x04
ACTION = 0x05
RESET = 0x06
SYNC_WRITE = 0x83
INSTRUCTIONS: Mapping[int, str] = MappingProxyType(
    {
        PING: "PING",
        READ: "READ",
        WRITE: "WRITE",
        REG_WRITE: "REG_WRITE",
        ACTION: "ACTION",
        RESET: "RESET",
        SYNC_WRITE: "SYNC_WRITE",
    }
)


# The status packet's error byte (e-manual, Protocol 1.0): a bit for each alarm.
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


def signed_magnitude(raw: int) -> int:
    """The signed count of a present speed or load register value (bit 10 set: CW, negative)."""
    if not 0 <= raw <= DIRECTION_BIT | MAGNITUDE_MASK:
        raise ParameterError("raw", [raw], f"integers in 0..{DIRECTION_BIT | MAGNITUDE_MASK}")
    return -(raw & MAGNITUDE_MASK) if raw & DIRECTION_BIT else raw


def to_signed_magnitude(count: int) -> int:
    """The register value of a signed count (its magnitude clipped to 1023): inverse of :func:`signed_magnitude`."""
    return min(abs(int(count)), MAGNITUDE_MASK) | (DIRECTION_BIT if count < 0 else 0)


def checksum(body: bytes) -> int:
    """The Protocol 1.0 checksum of ``body`` = ID, LENGTH, instruction/error, params."""
    return ~sum(body) & 0xFF


def _byte(name: str, value: int, hi: int = 0xFF) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= hi:
        raise ParameterError(name, value, f"an integer in 0..{hi}")
    return value


def _bytes(name: str, data: bytes | Iterable[int]) -> bytes:
    try:
        return bytes(data)
    except (TypeError, ValueError):
        raise ParameterError(name, data, "bytes (integers in 0..255)") from None


def _frame(servo_id: int, code: int, params: bytes | Iterable[int]) -> bytes:
    _byte("servo_id", servo_id, BROADCAST_ID)
    p = _bytes("params", params)
    if len(p) > MAX_PARAMS:
        raise ParameterError("params", f"{len(p)} bytes", f"at most {MAX_PARAMS} bytes")
    body = bytes((servo_id, len(p) + MIN_LENGTH, code)) + p
    return HEADER + body + bytes((checksum(body),))


def instruction_packet(servo_id: int, instruction: int, params: bytes | Iterable[int] = b"") -> bytes:
    """An instruction packet to ``servo_id`` (0..253, or 254 for broadcast)."""
    return _frame(servo_id, _byte("instruction", instruction), params)


def status_packet(servo_id: int, error: int, params: bytes | Iterable[int] = b"") -> bytes:
    """A status packet from ``servo_id`` (0..253) with error byte ``error`` (0..127)."""
    _byte("servo_id", servo_id, MAX_ID)
    return _frame(servo_id, _byte("error", error, 0x7F), params)


def ping_packet(servo_id: int) -> bytes:
    return instruction_packet(servo_id, PING)


def read_packet(servo_id: int, address: int, length: int) -> bytes:
    """READ ``length`` bytes from ``address``."""
    return instruction_packet(servo_id, READ, (_byte("address", address), _byte("length", length)))


def write_packet(servo_id: int, address: int, data: bytes | Iterable[int]) -> bytes:
    """WRITE ``data`` starting at ``address``."""
    return instruction_packet(servo_id, WRITE, bytes((_byte("address", address),)) + _bytes("data", data))


def reg_write_packet(servo_id: int, address: int, data: bytes | Iterable[int]) -> bytes:
    """REG_WRITE: like WRITE, but held until an ACTION."""
    return instruction_packet(servo_id, REG_WRITE, bytes((_byte("address", address),)) + _bytes("data", data))


def action_packet(servo_id: int = BROADCAST_ID) -> bytes:
    """ACTION: apply the registered REG_WRITE (broadcast by default)."""
    return instruction_packet(servo_id, ACTION)


def reset_packet(servo_id: int) -> bytes:
    """RESET: factory defaults, ID 1."""
    return instruction_packet(servo_id, RESET)


def sync_write_packet(address: int, data_length: int, data: Mapping[int, bytes]) -> bytes:
    """SYNC_WRITE (broadcast): ``data[id]`` of ``data_length`` bytes to each ``id`` at ``address``."""
    _byte("data_length", data_length)
    params = bytearray((_byte("address", address), data_length))
    for servo_id, chunk in data.items():
        chunk = _bytes(f"data[{servo_id}]", chunk)
        if len(chunk) != data_length:
            raise ParameterError(f"data[{servo_id}]", chunk, f"{data_length} byte(s)")
        params.append(_byte("servo_id", servo_id, MAX_ID))
        params += chunk
    return instruction_packet(BROADCAST_ID, SYNC_WRITE, params)


def sync_write_words(address: int, ids: Sequence[int], words: Sequence[int]) -> bytes:
    """SYNC_WRITE of one 2-byte value per servo, ``words[k]`` to ``ids[k]`` (every tick's 24
    goals): the bytes of ``sync_write_packet(address, 2, {id: word as 2 bytes})``, built in
    one pass."""
    _byte("address", address)
    if len(ids) != len(words) or not ids:
        raise ParameterError("words", len(words), f"one value for each of the {len(ids)} IDs")
    params = bytearray((address, 2))
    for servo_id, word in zip(ids, words):
        if not (0 <= servo_id <= MAX_ID and 0 <= word <= 0xFFFF):
            _byte("servo_id", servo_id, MAX_ID)
            raise ParameterError("word", word, "an integer in 0..65535")
        params += bytes((servo_id, word & 0xFF, word >> 8))
    return instruction_packet(BROADCAST_ID, SYNC_WRITE, params)


# --- parsing -------------------------------------------------------------------------
def exact_status(data: bytes, servo_id: int, n_params: int) -> Status | None:
    """``data`` as the one status of ``servo_id`` with ``n_params`` parameters and a good
    checksum, or None (anything else: a :class:`PacketParser` then reads it).

    The common case of a transaction, a whole status in one read, without the parser's
    search for headers (a READ's few microseconds on the wire at 1 Mbps)."""
    if (
        len(data) == n_params + HEADER_AND_ID_LENGTH + MIN_LENGTH
        and data[0] == 0xFF
        and data[1] == 0xFF
        and data[2] == servo_id
        and data[3] == n_params + MIN_LENGTH
        and data[-1] == checksum(data[2:-1])
    ):
        return Status(servo_id, data[4], data[5:-1], len(data))
    return None


def exact_read(data: bytes) -> tuple[int, int, int] | None:
    """``data`` as exactly one READ instruction with a good checksum, (ID, address, length), or
    None (anything else: a :class:`PacketParser` then reads it): a servo's side of every tick."""
    if (
        len(data) != 8
        or data[0] != 0xFF
        or data[1] != 0xFF
        or data[3] != 4
        or data[4] != READ
        or data[7] != checksum(data[2:7])
    ):
        return None
    return data[2], data[5], data[6]


class PacketParser:
    """Finds Protocol 1.0 frames in a byte stream fed in arbitrary pieces.

    Both directions share the frame, so the parser is told which it reads: ``statuses``
    (the host's side) or instructions (a servo's). :meth:`feed` returns the events completed
    by the new bytes, in stream order (:mod:`.frames`): :class:`~.frames.Status` or
    :class:`~.frames.Instruction`, :class:`~.frames.BadFrame` (a wrong checksum: the frame is
    consumed, as a servo does) or :class:`~.frames.Discarded` (bytes before a header, an extra
    0xFF before the ID, or a header with a LENGTH below 2). A frame whose LENGTH promises more bytes than will
    come waits for them; :meth:`flush` drops such a partial frame when the line has
    gone quiet, so a corrupted LENGTH cannot swallow what follows for ever.
    """

    def __init__(self, *, statuses: bool) -> None:
        self._buf = bytearray()
        self.statuses = statuses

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
                # Keep a trailing 0xFF: it may be the first half of a header.
                keep = 1 if buf.endswith(b"\xff") else 0
                if len(buf) > keep:
                    events.append(Discarded(bytes(buf[: len(buf) - keep])))
                    del buf[: len(buf) - keep]
                break
            if start:
                events.append(Discarded(bytes(buf[:start])))
                del buf[:start]
            if len(buf) < HEADER_AND_ID_LENGTH:
                break
            servo_id, length = buf[2], buf[3]
            if servo_id == 0xFF or length < MIN_LENGTH:
                # 0xFF is no ID (a longer preamble); LENGTH < 2 is no frame: resync.
                events.append(Discarded(bytes(buf[:1])))
                del buf[:1]
                continue
            total = length + HEADER_AND_ID_LENGTH
            if len(buf) < total:
                break
            frame = bytes(buf[:total])
            del buf[:total]
            expected = checksum(frame[2:-1])
            if frame[-1] != expected:
                events.append(BadFrame(servo_id, frame[4], frame, expected, frame[-1]))
            elif self.statuses:
                events.append(Status(servo_id, frame[4], frame[5:-1], total))
            else:
                events.append(Instruction(servo_id, frame[4], frame[5:-1], total))
        return events

    def flush(self) -> list[Event]:
        """Drop a partial frame; returns it as a :class:`Discarded` event (or nothing)."""
        if not self._buf:
            return []
        dropped = Discarded(bytes(self._buf))
        self._buf.clear()
        return [dropped]


def status_length(n_params: int) -> int:
    """Bytes on the wire of a status with ``n_params`` parameters."""
    return n_params + HEADER_AND_ID_LENGTH + MIN_LENGTH


def sync_write_values(address: int, size: int, ids: Sequence[int], values: Sequence[int]) -> bytes:
    """SYNC_WRITE of one ``size``-byte value per servo, ``values[k]`` to ``ids[k]``: for 2-byte
    values (every tick's goals) :func:`sync_write_words`, built in one pass."""
    if size == 2:
        return sync_write_words(address, ids, values)
    return sync_write_packet(address, size, {int(i): int(v).to_bytes(size, "little") for i, v in zip(ids, values)})


# e-manual, Protocol 1.0 status packet: the error byte's bits (:data:`ERROR_BIT`) for each refusal
SERVO_DIALECT = ServoDialect(
    address_bytes=1,
    instruction_error=ERROR_BIT["instruction"],
    checksum_error=ERROR_BIT["checksum"],
    params_error=ERROR_BIT["instruction"],
    range_error=ERROR_BIT["range"],
    partial_error=ERROR_BIT["range"],
    access_error=ERROR_BIT["range"],
    value_error=ERROR_BIT["range"],
    limit_error=ERROR_BIT["angle_limit"],
    alert_bit=None,
    magnitude_mask=MAGNITUDE_MASK,
    read_pad_max=MAX_PARAMS,
    sync_read=None,
    broadcast_ping=False,
    exact_read=exact_read,
)


class Protocol1Codec:
    """Protocol 1.0 as a :class:`~.codec.Codec` (:data:`PROTOCOL_1`): this module's packets and
    parser, and what the bus says of a frame with a wrong checksum."""

    version = 1.0
    max_id = MAX_ID
    ping_status_params = 0  # a PING's status carries no parameters: the model number is READ
    bauds = SDK_BAUDS
    sync_read_packet = None  # Protocol 1.0 has no SYNC_READ: a READ a servo
    torque_locks_eeprom = False  # the AX and MX series lock their EEPROM by register 47 instead
    servo = SERVO_DIALECT
    status_packet = staticmethod(status_packet)
    ping_packet = staticmethod(ping_packet)
    read_packet = staticmethod(read_packet)
    write_packet = staticmethod(write_packet)
    sync_write_packet = staticmethod(sync_write_packet)
    sync_write_values = staticmethod(sync_write_values)
    status_length = staticmethod(status_length)
    exact_status = staticmethod(exact_status)

    def parser(self, *, statuses: bool) -> PacketParser:
        """A parser of ``statuses`` (the host's side of the bus) or of instructions (a servo's)."""
        return PacketParser(statuses=statuses)

    def ping_model(self, status: Status) -> int | None:
        """None: a Protocol 1.0 PING's status carries no model number."""
        return None

    def alert(self, error: int) -> bool:
        """False: a Protocol 1.0 error byte is the whole story (its bits name the alarms)."""
        return False

    def servo_error(self, servo_id: int, error: int, hardware_error: int = 0) -> ServoError:
        """The status error byte ``error`` (non-zero) as the servo's typed exception, not raised."""
        return servo_error(servo_id, error)

    def bad_frame_text(self, bad: BadFrame) -> str:
        return f"checksum {bad.received:#04x}, expected {bad.expected:#04x}"

    def __repr__(self) -> str:
        return "PROTOCOL_1"


PROTOCOL_1 = Protocol1Codec()
