"""What the servo bus raises when it cannot be used or a servo does not answer (either protocol)."""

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


__all__ = ["CommError", "DriverError"]
