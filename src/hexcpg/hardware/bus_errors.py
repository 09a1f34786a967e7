"""What the servo bus raises when it cannot be used, a servo does not answer, or a servo answers
with its error bits set (either protocol: each codec names the bits, :mod:`.protocol1`, :mod:`.protocol2`)."""

from __future__ import annotations

from ..errors import HexcpgError


class DriverError(HexcpgError):
    """The bus cannot be used (port, baud, configuration)."""


class CommError(DriverError):
    """A servo did not answer, or its answer was corrupt, after the retries.

    Attributes: ``servo_id``, ``where`` (leg and joint), ``result`` (why, in words) and
    ``silent`` (the last try got no status back at all: the servo is off the bus, not garbled).
    """

    def __init__(self, servo_id: int, where: str, result: str, silent: bool = False):
        self.servo_id, self.where, self.result, self.silent = servo_id, where, result, silent
        super().__init__(f"servo {servo_id} ({where}): {result}")


class ServoError(HexcpgError):
    """A servo answered with error bits set in its status packet.

    Parameters
    ----------
    servo_id : the ID that answered.
    flags : the names of the bits set (Protocol 1.0: :data:`.protocol1.ERROR_FLAGS`).
    error_byte : the raw error byte.
    """

    def __init__(self, servo_id: int, flags: tuple[str, ...], error_byte: int):
        self.servo_id = int(servo_id)
        self.flags = tuple(flags)
        self.error_byte = int(error_byte)
        super().__init__(f"servo {self.servo_id}: {', '.join(self.flags)} (status error 0x{self.error_byte:02X})")


class InputVoltageError(ServoError):
    """Supply voltage outside [min_voltage, max_voltage]."""


class AngleLimitError(ServoError):
    """A goal position outside [cw_angle_limit, ccw_angle_limit] was written."""


class OverheatingError(ServoError):
    """Internal temperature above temperature_limit."""


class RangeError(ServoError):
    """A written value was out of range (or its register is read-only)."""


class ChecksumError(ServoError):
    """The servo received an instruction packet with a wrong checksum."""


class OverloadError(ServoError):
    """The load could not be held with the torque limit."""


class InstructionError(ServoError):
    """Undefined instruction, or ACTION without a registered REG_WRITE."""


__all__ = [
    "AngleLimitError",
    "ChecksumError",
    "CommError",
    "DriverError",
    "InputVoltageError",
    "InstructionError",
    "OverheatingError",
    "OverloadError",
    "RangeError",
    "ServoError",
]
