"""The two Dynamixel encodings behind one small interface, as dynamixel-sdk's
``PacketHandler(version)``: :data:`PROTOCOL_1` (:mod:`.protocol1`: AX-12A, AX-18A, MX-28) and
:data:`PROTOCOL_2` (:mod:`.protocol2`: X-series) build the same packets and parse them into the
same events (:mod:`.frames`), so that what sits above a :class:`Codec` needs no protocol ``if``.

What only one protocol has (Protocol 2.0's SYNC_READ and REBOOT, Protocol 1.0's REG_WRITE and
signed-magnitude loads) stays in its own module.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Protocol

from ..errors import ParameterError
from ..servos import ServoLayout, robot_protocol
from .bus_errors import ServoError
from .dialect import ServoDialect
from .frames import BadFrame, Event, Status
from .protocol1 import PROTOCOL_1
from .protocol2 import PROTOCOL_2


class Parser(Protocol):
    """Finds frames in a byte stream fed in arbitrary pieces (either protocol's ``PacketParser``)."""

    @property
    def pending(self) -> int: ...

    def feed(self, data: bytes) -> list[Event]: ...

    def flush(self) -> list[Event]: ...


class Codec(Protocol):
    """One protocol's packets, parser and limits (``version``: 1.0 or 2.0)."""

    @property
    def version(self) -> float: ...

    @property
    def max_id(self) -> int: ...

    @property
    def ping_status_params(self) -> int:
        """Parameters of a PING's status (Protocol 2.0: the model number and firmware, 3)."""
        ...

    @property
    def bauds(self) -> tuple[int, ...]:
        """bps, the rates dynamixel-sdk's port and this protocol's servos have in common."""
        ...

    @property
    def sync_read_packet(self) -> Callable[[int, int, Sequence[int]], bytes] | None:
        """SYNC_READ's builder (``address, length, ids``), None where the protocol has none (1.0)."""
        ...

    @property
    def torque_locks_eeprom(self) -> bool:
        """Whether the servos refuse EEPROM writes while their torque is on (the X-series)."""
        ...

    @property
    def servo(self) -> ServoDialect:
        """What a servo of this protocol answers (:mod:`.dialect`), for the emulator."""
        ...

    def status_packet(self, servo_id: int, error: int, params: bytes | Iterable[int] = b"") -> bytes: ...

    def ping_packet(self, servo_id: int) -> bytes: ...

    def read_packet(self, servo_id: int, address: int, length: int) -> bytes: ...

    def write_packet(self, servo_id: int, address: int, data: bytes | Iterable[int]) -> bytes: ...

    def sync_write_packet(self, address: int, data_length: int, data: Mapping[int, bytes]) -> bytes: ...

    def sync_write_values(self, address: int, size: int, ids: Sequence[int], values: Sequence[int]) -> bytes:
        """SYNC_WRITE of one ``size``-byte value per servo, ``values[k]`` to ``ids[k]``."""
        ...

    def status_length(self, n_params: int) -> int:
        """Bytes on the wire of a status with ``n_params`` parameters (no stuffing)."""
        ...

    def exact_status(self, data: bytes, servo_id: int, n_params: int) -> Status | None:
        """``data`` as exactly the one good status of ``servo_id`` with ``n_params`` parameters, or
        None (then a parser reads it): a transaction's common case without the parser's search."""
        ...

    def parser(self, *, statuses: bool) -> Parser:
        """A parser of ``statuses`` (the host's side of the bus) or of instructions (a servo's)."""
        ...

    def bad_frame_text(self, bad: BadFrame) -> str:
        """A frame's wrong checksum or CRC in words, beside the expected one."""
        ...

    def ping_model(self, status: Status) -> int | None:
        """The model number a PING's status carries, None where it carries none (then it is READ)."""
        ...

    def alert(self, error: int) -> bool:
        """Whether status error byte ``error`` asks for the servo's Hardware Error Status."""
        ...

    def servo_error(self, servo_id: int, error: int, hardware_error: int = 0) -> ServoError:
        """A non-zero status error byte (and, after an alert, the Hardware Error Status) as the
        servo's typed exception, not raised."""
        ...


CODECS: Mapping[float, Codec] = {PROTOCOL_1.version: PROTOCOL_1, PROTOCOL_2.version: PROTOCOL_2}


def codec_of(version: float) -> Codec:
    """The codec of protocol ``version`` (1.0 or 2.0)."""
    codec = CODECS.get(float(version))
    if codec is None:
        raise ParameterError("protocol", version, f"one of {', '.join(f'{v:.1f}' for v in CODECS)}")
    return codec


def codec_for(robot: ServoLayout) -> Codec:
    """The codec the robot's servo models speak (all speak one: :func:`hexcpg.servos.robot_protocol`)."""
    return codec_of(robot_protocol(robot))


__all__ = ["CODECS", "PROTOCOL_1", "PROTOCOL_2", "Codec", "Parser", "codec_for", "codec_of"]
