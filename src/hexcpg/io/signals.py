"""Stop signals that never land inside a bus transaction.

Python runs a signal handler between any two bytecodes of the main thread. A Ctrl-C
that lands inside a dynamixel-sdk read leaves the SDK's port "in use"
(``PortHandler.is_using``), and every later packet, the return to the stand included,
fails. :class:`StopSignals` turns SIGINT, SIGTERM and SIGHUP into one
:class:`StopRequested` (a ``KeyboardInterrupt``, which the loop turns into a stop at the
stand), but only *between* transactions: inside ``with signals.critical:`` the signal
waits, and is raised when the transaction ends (the third signal that comes meanwhile is
raised at once, wherever it lands: :data:`FORCE_AFTER_SIGNALS`). Only the first stop is
raised; later signals are recorded, and a second one means "stop now": the run ends in a hold,
and a backend on its way to the stand that sees one holds instead. A backend's stop disarms
the handler (:meth:`disarm`), so no signal interrupts the way back.

The one loop (:func:`hexcpg.io.loop.run`) runs each whole tick inside ``signals.critical``
as well, so a stop lands between ticks: never inside the controller's arithmetic, nor
between a tick's commands and its telemetry line. A stop that comes while another
exception is under way (a lost servo) is recorded, not raised: that exception's stop, a
hold, goes on.

Signal handlers are process-wide, so the command line (or a library walk on the main thread,
:func:`main_thread_signals`) owns the one instance (``with StopSignals() as signals:``) and
hands it to the loop and the backend; the previous handlers come back when the block ends.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import FrameType, TracebackType
from typing import Any

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
# The third stop signal that comes while the first still waits for a transaction or a tick to end
# is raised where it lands: a tick stuck in a write to a stalled pipe still stops. (The stop then
# clears the SDK's busy flag, ``DynamixelBus.reset_port``, before its own packets.)
FORCE_AFTER_SIGNALS = 3
SIGNAL_EXIT_BASE = 128  # POSIX shells: a command ended by signal N exits 128 + N (SIGINT 130, SIGTERM 143, SIGHUP 129)


def signal_exit_code(name: str) -> int:
    """The exit code of a run a stop signal ended: 128 + its number (``"SIGINT"`` -> 130)."""
    return SIGNAL_EXIT_BASE + int(signal.Signals[name])


def raise_stop(signum: int, frame: FrameType | None) -> None:
    """A plain signal handler: the signal as a :class:`StopRequested` at once (no bus to protect)."""
    raise StopRequested(signal.Signals(signum).name)


def raise_on_stop_signals() -> dict[int, Any]:
    """SIGTERM and SIGHUP (a closed terminal) raise as Ctrl-C does (:func:`raise_stop`), where
    no bus needs :class:`StopSignals`; the previous handlers, for :func:`restore_handlers`."""
    return {sig: signal.signal(sig, raise_stop) for sig in (signal.SIGTERM, signal.SIGHUP)}


def restore_handlers(old: dict[int, Any]) -> None:
    for sig, handler in old.items():
        signal.signal(sig, handler)


def signal_of(exc: KeyboardInterrupt) -> str:
    """The stop signal's name that ``exc`` stands for: Python's own SIGINT handler raises a
    bare ``KeyboardInterrupt``, hexcpg's handlers a :class:`StopRequested` naming theirs."""
    return getattr(exc, "signal", "SIGINT")


def stop_within(exc: BaseException) -> KeyboardInterrupt | None:
    """The stop signal ``exc`` stands for: ``exc`` itself where it is a ``KeyboardInterrupt``;
    where a stop was raised inside a C extension's call into Python and the extension returned a
    result regardless, the interpreter's ``SystemError`` ("... returned a result with an
    exception set", seen once from a numba dispatcher on a forked ``hexcpg robot``), the stop it
    carries as its cause; None for any other exception."""
    seen: BaseException | None = exc
    for _ in range(8):  # a chain of SystemErrors, each caused by the one inside it
        if isinstance(seen, KeyboardInterrupt):
            return seen
        if not isinstance(seen, SystemError):
            return None
        seen = seen.__cause__ or seen.__context__
    return None


class StopRequested(KeyboardInterrupt):
    """A stop signal arrived; ``signal`` is its name ("SIGINT", "SIGTERM", "SIGHUP")."""

    def __init__(self, name: str):
        self.signal = name
        super().__init__(name)


class _Critical:
    """``with signals.critical:``: a bus transaction no stop signal may interrupt."""

    def __init__(self, owner: StopSignals) -> None:
        self._owner = owner

    def __enter__(self) -> None:
        self._owner.depth += 1

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        owner = self._owner
        owner.depth -= 1
        if kind is not None:
            return  # the exception under way (a lost servo's hold, say) ends the run; the signal stays recorded
        if owner.depth == 0 and owner.received and not owner.raised:
            owner.raised = True
            raise StopRequested(owner.received[0])


class StopSignals:
    """SIGINT, SIGTERM and SIGHUP as one deferred :class:`StopRequested` (see the module).

    Attributes
    ----------
    received : the names of the signals received, in order.
    raised : True once the stop has been raised.
    critical : the context manager of a transaction (re-entrant).
    """

    def __init__(self) -> None:
        self.received: list[str] = []
        self.raised = False
        self.depth = 0
        self.critical = _Critical(self)
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> StopSignals:
        for sig in STOP_SIGNALS:
            self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        for sig, old in self._previous.items():
            signal.signal(sig, old)
        self._previous.clear()

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        self.received.append(signal.Signals(signum).name)
        if self.raised:
            return  # after the first stop, none is raised
        if self.depth and len(self.received) < FORCE_AFTER_SIGNALS:
            return  # inside a transaction (or a tick) the stop waits for its end
        if _in_finalizer(frame):
            return  # Python drops an exception raised in a __del__: the stop waits for the next transaction's end
        self.raised = True
        raise StopRequested(self.received[0])

    def disarm(self) -> None:
        """From now on a stop signal is only recorded (the run is over; its summary must come out)."""
        self.raised = True

    @property
    def repeated(self) -> bool:
        """A second stop signal came: stop now, in a hold."""
        return len(self.received) > 1


@contextlib.contextmanager
def main_thread_signals() -> Iterator[StopSignals | None]:
    """``with StopSignals() as signals:`` on the main thread, the only one Python lets set a handler;
    None elsewhere (the loop's :class:`NoSignals`: whoever owns the signals stops a walk run on
    another thread). A library walk leaves the process's handlers as it found them."""
    if threading.current_thread() is not threading.main_thread():
        yield None
        return
    with StopSignals() as signals:
        yield signals


class NoSignals:
    """The inert stand-in where no one owns the signals (a library call, a test)."""

    received: list[str] = []
    raised = False
    repeated = False

    def disarm(self) -> None:
        return None

    class _Null:
        def __enter__(self) -> None:
            return None

        def __exit__(self, *exc: object) -> None:
            return None

    critical = _Null()


def _in_finalizer(frame: FrameType | None) -> bool:
    """Whether the signal landed inside a ``__del__`` (a garbage collection run by the main
    thread, llvmlite's ``ObjectRef`` for one), where an exception is printed and ignored."""
    while frame is not None:
        if frame.f_code.co_name == "__del__":
            return True
        frame = frame.f_back
    return False
