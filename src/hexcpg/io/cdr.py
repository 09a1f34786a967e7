"""CDR, the wire encoding of ROS 2 messages (OMG XCDR1, little endian), for the few message
shapes hexcpg writes every tick.

A message is its 4-byte encapsulation header (``00 01 00 00``: CDR, little endian) and then
its fields in order; a primitive is aligned to its own size, counted from the end of the
header; a string is a ``uint32`` length (with its NUL), its bytes and a NUL; a sequence
(``T[]``) is a ``uint32`` count and its elements; a fixed array (``T[n]``) only its
elements (OMG DDS-XTypes 1.3, 7.4.3; ROS 2's rmw uses it as Fast CDR does).

Every tick's message has the same layout as the tick before (the names, frames and sizes
do not change), so :class:`CdrWriter` writes one message with its numbers marked as slots,
and :class:`Template` fills those slots in a copy of it: two numpy assignments a message,
not a Python call per field. The test decodes what it writes with ``mcap-ros2-support``'s
decoder, an independent one.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

ENCAPSULATION_CDR_LE = b"\x00\x01\x00\x00"  # representation identifier CDR_LE, options 0
_HEADER = len(ENCAPSULATION_CDR_LE)


class CdrWriter:
    """Writes one message's fields in order; the ``slot_*`` methods mark the numbers a
    :class:`Template` fills in later (by their byte offsets)."""

    def __init__(self) -> None:
        self.buf = bytearray(ENCAPSULATION_CDR_LE)
        self.stamps_at: list[int] = []  # byte offset of each marked stamp (8 bytes: sec, nanosec)
        self.f64_at: list[int] = []  # byte offset of each marked float64
        self.f32_at: list[int] = []  # byte offset of each marked float32
        self.u8_at: list[int] = []  # byte offset of each marked bool

    def _align(self, n: int) -> None:
        pad = -(len(self.buf) - _HEADER) % n
        if pad:
            self.buf += bytes(pad)

    def u32(self, v: int) -> None:
        self._align(4)
        self.buf += struct.pack("<I", v)

    def i32(self, v: int) -> None:
        self._align(4)
        self.buf += struct.pack("<i", v)

    def f64(self, v: float) -> None:
        self._align(8)
        self.buf += struct.pack("<d", v)

    def f32(self, v: float) -> None:
        self._align(4)
        self.buf += struct.pack("<f", v)

    def string(self, s: str) -> None:
        data = s.encode()
        self.u32(len(data) + 1)
        self.buf += data + b"\x00"

    def strings(self, items: Sequence[str]) -> None:
        """``string[]``."""
        self.u32(len(items))
        for s in items:
            self.string(s)

    def f64s(self, values: ArrayLike, fixed: bool = False) -> None:
        """``float64[]`` (or ``float64[n]`` with ``fixed``)."""
        v = np.asarray(values, dtype="<f8").ravel()
        if not fixed:
            self.u32(len(v))
        self._align(8)
        self.buf += v.tobytes()

    def stamp(self, t_ns: int) -> None:
        """``builtin_interfaces/Time``: int32 sec, uint32 nanosec."""
        self.i32(t_ns // 1_000_000_000)
        self.u32(t_ns % 1_000_000_000)

    def slot_stamp(self) -> None:
        self._align(4)
        self.stamps_at.append(len(self.buf))
        self.stamp(0)

    def slot_f64(self, n: int, sequence: bool = False) -> None:
        """``n`` float64s to fill in (``sequence``: preceded by their count, ``float64[]``)."""
        if sequence:
            self.u32(n)
        self._align(8)
        self.f64_at += range(len(self.buf), len(self.buf) + 8 * n, 8)
        self.buf += bytes(8 * n)

    def slot_f32(self, n: int) -> None:
        """``n`` float32s to fill in (a fixed array, or a sequence of structs of float32s)."""
        self._align(4)
        self.f32_at += range(len(self.buf), len(self.buf) + 4 * n, 4)
        self.buf += bytes(4 * n)

    def slot_u8(self, n: int) -> None:
        """``n`` bools (or uint8s) to fill in, a fixed array."""
        self.u8_at += range(len(self.buf), len(self.buf) + n)
        self.buf += bytes(n)

    def template(self) -> Template:
        def byte_index(offsets: list[int], size: int) -> np.ndarray:
            return (np.asarray(offsets, dtype=np.intp)[:, None] + np.arange(size)).ravel()

        return Template(
            np.frombuffer(bytes(self.buf), dtype=np.uint8),
            byte_index(self.stamps_at, 8),
            byte_index(self.f64_at, 8),
            np.asarray(self.u8_at, dtype=np.intp),
            byte_index(self.f32_at, 4),
        )


_STAMP = struct.Struct("<iI")


@dataclass(frozen=True)
class Template:
    """One message layout with its slots: :meth:`fill` gives the message with new numbers
    (one scatter of their bytes into a copy of the layout)."""

    data: np.ndarray  # (n,) uint8, the message with every slot 0
    stamp_bytes: np.ndarray  # byte offsets of each marked stamp's 8 bytes (sec, nanosec)
    f64_bytes: np.ndarray  # byte offsets of each marked float64's 8 bytes
    u8_bytes: np.ndarray  # byte offset of each marked bool
    f32_bytes: np.ndarray  # byte offsets of each marked float32's 4 bytes

    def fill(self, t_ns: int, f64: ArrayLike = (), u8: ArrayLike = (), f32: ArrayLike = ()) -> bytes:
        """The message at stamp ``t_ns`` (every marked stamp), its float64 slots ``f64``, bool
        slots ``u8`` and float32 slots ``f32``, each in the order they were marked."""
        buf = self.data.copy()
        if len(self.stamp_bytes):
            one = _STAMP.pack(t_ns // 1_000_000_000, t_ns % 1_000_000_000)
            buf[self.stamp_bytes] = np.frombuffer(one * (len(self.stamp_bytes) // 8), dtype=np.uint8)
        if len(self.f64_bytes):
            buf[self.f64_bytes] = np.ascontiguousarray(np.ravel(f64), dtype="<f8").view(np.uint8)
        if len(self.u8_bytes):
            buf[self.u8_bytes] = np.ravel(u8)
        if len(self.f32_bytes):
            buf[self.f32_bytes] = np.ascontiguousarray(np.ravel(f32), dtype="<f4").view(np.uint8)
        return buf.tobytes()
