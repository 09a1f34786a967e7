"""What a servo answers on one protocol, as data: the error byte's values for each refusal, the
instructions beyond the shared set, how a present speed's sign is held. Each codec carries its
dialect (``PROTOCOL_1.servo``, ``PROTOCOL_2.servo``), so that the emulator (:mod:`.emulator`)
serves either protocol without an ``if`` on its version.

Both protocols share the instruction codes below (e-manual, Protocol 1.0 and 2.0, "Instruction"):
Protocol 2.0's FACTORY_RESET is Protocol 1.0's RESET, and both broadcast on 0xFE.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

PING = 0x01
READ = 0x02
WRITE = 0x03
REG_WRITE = 0x04
ACTION = 0x05
RESET = 0x06  # Protocol 2.0: FACTORY_RESET
SYNC_WRITE = 0x83
BROADCAST_ID = 0xFE


@dataclass(frozen=True)
class ServoDialect:
    """One protocol's servo side, for an emulator of its servos.

    Attributes
    ----------
    address_bytes : bytes of an address, and of a length, in READ, WRITE and SYNC parameters (1 or 2).
    instruction_error, checksum_error : the error byte of an unknown instruction (or an ACTION
        with nothing registered) and of a frame with a wrong checksum or CRC.
    params_error : malformed parameters (a READ of the wrong size, a PING with parameters).
    range_error : an address or length beyond the control table.
    partial_error : a write that covers a register in part.
    access_error : a write of a read-only or locked register.
    value_error : a value outside its register's range.
    limit_error : a goal position outside the position (angle) limits.
    alert_bit : the bit the error byte carries while an alarm is held; None: the alarm's own
        bits are or-ed in (Protocol 1.0's error byte names them).
    magnitude_mask : a present speed is a magnitude under this mask, its sign in another bit
        (Protocol 1.0); None: a signed count.
    read_pad_max : a READ beyond the table answers the range error with zeros for the bytes
        beyond, up to the length asked for but at most this many (Protocol 1.0: as many as a
        status holds); 0: with no data, and a READ of 0 bytes is refused too.
    sync_read : the SYNC_READ instruction, None where the protocol has none.
    broadcast_ping : every servo answers a broadcast PING, in ID order.
    exact_read : ``data`` as exactly one READ with a good checksum, (ID, address, length), or
        None: the emulator's fast path for every tick's READs (None where it has none).
    reset_keeps : a RESET's option byte -> the registers that reset keeps (Protocol 2.0's
        FACTORY_RESET, :data:`~.protocol2.FACTORY_RESET_KEEPS`); None: a RESET has no option and
        resets every register (Protocol 1.0).
    """

    address_bytes: int
    instruction_error: int
    checksum_error: int
    params_error: int
    range_error: int
    partial_error: int
    access_error: int
    value_error: int
    limit_error: int
    alert_bit: int | None
    magnitude_mask: int | None
    read_pad_max: int
    sync_read: int | None
    broadcast_ping: bool
    exact_read: Callable[[bytes], tuple[int, int, int] | None]
    reset_keeps: Mapping[int, tuple[str, ...]] | None = None

    def status_error(self, error: int, alarm: int) -> int:
        """The status's error byte for ``error`` while the servo holds the alarm bits ``alarm``."""
        if self.alert_bit is None:
            return error | alarm
        return error | (self.alert_bit if alarm else 0)

    def moving(self, speed_raw: int) -> bool:
        """Whether a present speed register value ``speed_raw`` is a motion."""
        return bool(speed_raw & self.magnitude_mask if self.magnitude_mask is not None else speed_raw)

    def address(self, params: bytes, at: int = 0) -> int:
        """The little-endian address (or length) of :attr:`address_bytes` at ``params[at]``."""
        return int.from_bytes(params[at : at + self.address_bytes], "little")


def no_exact_read(data: bytes) -> None:
    """No fast path: every packet goes through the parser."""
    return None


__all__ = ["BROADCAST_ID", "ServoDialect", "no_exact_read"]
