"""The emulator's pseudo-terminal and wall clock (:mod:`.emulator`): the line rate a client set,
the pty's own hop measured at start, and precise short waits.
"""

from __future__ import annotations

import array
import fcntl
import math
import os
import termios
import time

# A status is held until its due time on the wall clock: time.sleep for all but the last
# SPIN_S of the wait, then a spin to the due time. Linux lets a sleep overshoot by the thread's
# timer slack (50 us by default) plus its wake-up; the emulator's thread sets its slack to
# TIMER_SLACK_NS, so that its spin is short and leaves the other core to the client and to the
# kernel's worker that moves the pty's bytes (on a 2-core machine, two spinning processes hold
# that worker off).
SPIN_S = 80e-6
TIMER_SLACK_NS = 1000
PR_SET_TIMERSLACK = 29  # linux/prctl.h
# The pty's own hop (the kernel moving bytes from one side to the other) stands for the wire,
# not for the servos: it is measured at start (the least of PTY_HOP_SAMPLES one-way hops) and
# credited, at most PTY_HOP_CAP_S each way, an instruction's bytes being on the wire while they
# crossed it, a status leaving that much early. The cap keeps the credit below every hop: the
# least of a start's samples was 9-24 us on the 2-core development machine, as its load varied.
PTY_HOP_SAMPLES = 64
PTY_HOP_CAP_S = 8e-6

TCGETS2 = 0x802C542A  # linux asm-generic/ioctls.h: _IOR('T', 0x2A, struct termios2)
TERMIOS2_SIZE = 44  # struct termios2: 4 flags, c_line, 19 c_cc, c_ispeed, c_ospeed


def line_rate_bps(fd: int, default: float) -> float:
    """The output bit rate the pty's client last set (any rate, BOTHER included), or ``default``
    where the line has none (0) or the ioctl is not there."""
    import fcntl
    import struct

    try:
        raw = fcntl.ioctl(fd, TCGETS2, bytes(TERMIOS2_SIZE))
    except OSError:
        return default
    ospeed = struct.unpack("4IB19sII", raw)[-1]
    return float(ospeed) if ospeed > 0 else default


def precise_sleeps() -> None:
    """Set the calling thread's timer slack to :data:`TIMER_SLACK_NS` (Linux; elsewhere, or
    where the call fails, sleeps keep their slack and the spin still ends on time)."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_TIMERSLACK, TIMER_SLACK_NS, 0, 0, 0)
    except (OSError, AttributeError):
        pass


def wait_until(t: float) -> None:
    """Sleep, then spin, until ``time.monotonic()`` reaches ``t`` (a precise short wait)."""
    ahead = t - time.monotonic()
    if ahead > SPIN_S:
        time.sleep(ahead - SPIN_S)
    while time.monotonic() < t:
        pass


def poll_read(fd: int, until: float) -> bytes:
    """Poll the non-blocking ``fd`` until bytes come or ``time.monotonic()`` reaches ``until``."""
    while True:
        try:
            data = os.read(fd, 4096)
        except BlockingIOError:
            data = b""
        if data or time.monotonic() >= until:
            return data


def pty_hops(master: int, slave: int) -> tuple[float, float]:
    """The pty's one-way hop, s, each way (slave to master, master to slave): the least of
    :data:`PTY_HOP_SAMPLES` bytes written on one side and polled for on the other, so that
    crediting it never makes a status come sooner than its wire time."""
    blocking = os.get_blocking(slave)
    os.set_blocking(slave, False)
    try:
        hops = []
        for src, dst in ((slave, master), (master, slave)):
            best = math.inf
            for _ in range(PTY_HOP_SAMPLES):
                t0 = time.monotonic()
                os.write(src, b"\xff")
                got = b""
                while not got and time.monotonic() - t0 < 0.1:
                    got = poll_read(dst, t0 + 0.1)
                best = min(best, time.monotonic() - t0)
            hops.append(best if math.isfinite(best) else 0.0)
        time.sleep(0.01)
        for fd in (master, slave):  # a byte that came after its sample's time ran out
            while poll_read(fd, 0.0):
                pass
        return hops[0], hops[1]
    finally:
        os.set_blocking(slave, blocking)


def bytes_waiting(fd: int) -> int | None:
    """Bytes written to the pty that ``fd`` reads and not read yet (FIONREAD), or None where the
    pty is closed (a stop)."""
    waiting = array.array("i", [0])
    try:
        fcntl.ioctl(fd, termios.FIONREAD, waiting)
    except OSError:
        return None
    return waiting[0]


__all__ = [
    "bytes_waiting",
    "PTY_HOP_CAP_S",
    "PTY_HOP_SAMPLES",
    "SPIN_S",
    "line_rate_bps",
    "poll_read",
    "precise_sleeps",
    "pty_hops",
    "wait_until",
]
