"""What a Dynamixel packet parser finds in a byte stream, on either protocol (:mod:`.protocol1`,
:mod:`.protocol2`): events of one shape, so that the bus and the emulator read them without
knowing which protocol made them.

* :class:`Instruction`: a complete instruction packet with a good checksum or CRC;
* :class:`Status`: a complete status packet with a good checksum or CRC, its error byte apart;
* :class:`BadFrame`: a complete frame whose checksum or CRC is wrong (the frame is consumed);
* :class:`Discarded`: bytes skipped while looking for the next header.

``size`` is the bytes the packet took on the wire (Protocol 2.0's byte stuffing included); it
is left out of comparisons, so that an event built by hand equals the one parsed.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Instruction:
    """A complete instruction packet (parameters unstuffed)."""

    servo_id: int
    instruction: int
    params: bytes
    size: int = field(default=0, compare=False)  # bytes it took on the wire


@dataclass(frozen=True)
class Status:
    """A complete status packet (parameters unstuffed); ``error`` is its error byte."""

    servo_id: int
    error: int
    params: bytes
    size: int = field(default=0, compare=False)  # bytes it took on the wire


@dataclass(frozen=True)
class BadFrame:
    """A complete frame whose checksum (Protocol 1.0) or CRC (2.0) is wrong; ``raw`` is the whole
    frame, ``code`` its instruction byte (Protocol 1.0: instruction or error; 2.0: 0x55 for a status)."""

    servo_id: int
    code: int
    raw: bytes
    expected: int
    received: int


@dataclass(frozen=True)
class Discarded:
    """Bytes skipped while looking for the next header (noise, or a cut-off frame)."""

    data: bytes


Event = Instruction | Status | BadFrame | Discarded

__all__ = ["BadFrame", "Discarded", "Event", "Instruction", "Status"]
