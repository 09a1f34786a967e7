"""IMU readers: a pluggable interface, a serial frame reader, and an emulated IMU.

The thesis does not give the mySen-M's serial protocol, so hexcpg defines a simple one
that any microcontroller can print (NMEA-like, ASCII, one frame per sample)::

    $IMU,<t_ms>,<roll_deg>,<pitch_deg>,<yaw_deg>*<CS>\r\n

``CS`` is two hex digits, the XOR of every byte between ``$`` and ``*``. Angles are the
ZYX roll, pitch, yaw of ``docs/conventions.md``, in degrees with 0.1 deg resolution.
:func:`format_frame` writes one, :class:`FrameParser` reads them from a byte stream
(resynchronising on garbage and rejecting bad checksums), :class:`SerialImuReader`
reads them from a serial port. :class:`EmulatedImu` serves the same readings from a
function of time (the simulation in digital-twin mode), through the mySen-M noise model.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from ..errors import HexcpgError
from ..io.imu import ImuReader, ImuSample

FRAME_TAG = b"$IMU,"
MAX_FRAME_BYTES = 96


def _checksum(body: bytes) -> int:
    cs = 0
    for b in body:
        cs ^= b
    return cs


def format_frame(t_s: float, rpy_rad: Iterable[float]) -> bytes:
    """One frame for a sample (the format of the module docstring)."""
    r, p, y = (math.degrees(float(v)) for v in rpy_rad)
    body = f"IMU,{int(round(t_s * 1000))},{r:.1f},{p:.1f},{y:.1f}".encode()
    return b"$" + body + f"*{_checksum(body):02X}\r\n".encode()


class FrameParser:
    """Incremental parser: ``feed(bytes)`` returns the complete, valid samples in it.

    ``bad_frames`` counts frames whose checksum or fields were wrong (they are dropped).
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.bad_frames = 0

    def feed(self, data: bytes) -> list[ImuSample]:
        self._buf += data
        out = []
        while True:
            start = self._buf.find(b"$")
            if start < 0:
                self._buf.clear()
                break
            del self._buf[:start]
            end = self._buf.find(b"\n")
            if end < 0:
                if len(self._buf) > MAX_FRAME_BYTES:  # garbage without an end: drop it
                    del self._buf[:1]
                    continue
                break
            frame = bytes(self._buf[: end + 1])
            del self._buf[: end + 1]
            sample = self._parse(frame)
            if sample is None:
                self.bad_frames += 1
            else:
                out.append(sample)
        return out

    @staticmethod
    def _parse(frame: bytes) -> ImuSample | None:
        frame = frame.strip()
        if not frame.startswith(FRAME_TAG) or b"*" not in frame:
            return None
        body, _, cs = frame[1:].partition(b"*")
        try:
            if int(cs, 16) != _checksum(body):
                return None
            fields = body.decode("ascii").split(",")
            t_ms, r, p, y = int(fields[1]), float(fields[2]), float(fields[3]), float(fields[4])
        except (ValueError, IndexError, UnicodeDecodeError):
            return None
        if len(fields) != 5 or not all(math.isfinite(v) for v in (r, p, y)):
            return None
        return ImuSample(t_s=t_ms / 1000.0, rpy=np.radians([r, p, y]))


class ImuError(HexcpgError):
    """The IMU port cannot be opened or read."""


class SerialImuReader:
    """Frames from a serial port (non-blocking: ``latest`` reads what has arrived)."""

    def __init__(self, port: str, baud: int = 115200):
        import serial

        try:
            self._ser = serial.Serial(port, baudrate=baud, timeout=0)
        except (serial.SerialException, OSError) as exc:
            raise ImuError(f"IMU port {port}: cannot open it ({exc})") from None
        self._parser = FrameParser()
        self._last: ImuSample | None = None

    def latest(self) -> ImuSample | None:
        data = self._ser.read(self._ser.in_waiting or 1)
        samples = self._parser.feed(data)
        if samples:
            self._last = samples[-1]
        return self._last

    @property
    def bad_frames(self) -> int:
        return self._parser.bad_frames

    def close(self) -> None:
        self._ser.close()


__all__ = ["FRAME_TAG", "FrameParser", "ImuError", "ImuReader", "ImuSample", "SerialImuReader", "format_frame"]
