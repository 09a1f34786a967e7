"""Time on the wire of a Dynamixel bus, from packet sizes: what the bus's traffic plans
(:mod:`.plan`, :mod:`.plan2`) and the emulators' bus clock (:mod:`.emulator`) both count.

A byte costs 10 bits (8N1), a status the servo's return delay on top, and a reply reaches the
host its USB adapter's latency after its last byte (:data:`ADAPTER_LATENCY_S`).
"""

from __future__ import annotations

from ..servo_units import RETURN_DELAY_UNIT_S

BITS_PER_BYTE = 10  # 8N1 framing: start bit, 8 data bits, stop bit
# USB adapter latency presets, s: the time from a status's last byte on the wire to the
# client's read. FTDI FT232R: the latency timer flushes a partial USB packet after 1..255
# ms, 16 ms by default (FTDI AN232B-04, "Data Throughput, Latency and Handshaking"); set
# to 1 ms on a robot (see hexcpg.hardware.driver). "none": a pty, or an ideal adapter.
ADAPTER_LATENCY_S = {"none": 0.0, "ftdi": 1e-3, "ftdi-default": 16e-3}
MAX_LATENCY_S = 0.255  # the FTDI latency timer's largest setting


def packet_time_s(n_bytes: int, baud: float) -> float:
    """Seconds that ``n_bytes`` take on the wire at ``baud`` (8N1: 10 bits a byte)."""
    return n_bytes * BITS_PER_BYTE / baud


def status_time_s(n_bytes: int, baud: float, return_delay_raw: int) -> float:
    """Seconds from the end of an instruction to the end of its ``n_bytes`` status packet
    (the return delay's unit is the catalogue's: 2 us on every model, e-manual)."""
    return return_delay_raw * RETURN_DELAY_UNIT_S + packet_time_s(n_bytes, baud)


__all__ = ["ADAPTER_LATENCY_S", "BITS_PER_BYTE", "MAX_LATENCY_S", "packet_time_s", "status_time_s"]
