"""Reply timeouts, in the parallel part, on a clock that stops while the host stalls an emulator.

dynamixel-sdk gives up on a status after its timeout of wall time (``PortHandler.getCurrentTime``,
polled in a loop that never sleeps), and so does hexcpg's driver (``DynamixelBus.reply_clock``,
checked between its waits in ``select``). An emulator that answers from a thread of the test's own
process (a real servo never shares the client's process) can be starved past that timeout by a
loaded host: the parallel part runs at idle priority beside the wall-clock part, and under
coverage's tracer. Such a timeout is the host's, not the bus's, and the tests judge the bus.

:class:`QuietClock` is those clocks' for a test that is not ``wallclock``. It counts the wall time
between two of its readings only where every in-process emulator was quiet at both (it had taken
and answered every byte written to it: ``Emulator.answering``): the time a request waited for a
starved emulator, or its answer was being made, never counts, and neither does a stall of the
client's own that began while the emulator still had the request. Silence on a quiet bus (a
dropped status, a missing servo) times out as on the wall clock. A wall-clock test keeps the
wall's clock.
"""

import threading
import time
import weakref


class QuietClock:
    """A monotonic clock that stands still while an emulator answers: :meth:`now_s` (the
    driver's unit) and :meth:`now_ms` (the SDK's); ``wall`` the wall clock it follows otherwise."""

    def __init__(self, wall=time.monotonic) -> None:
        self.emulators: weakref.WeakSet = weakref.WeakSet()
        self._wall_clock = wall
        self._lock = threading.Lock()
        self._wall = self._s = wall()
        self._quiet = True

    def now_s(self) -> float:
        with self._lock:
            wall = self._wall_clock()
            quiet = not any(emulator.answering() for emulator in list(self.emulators))
            if quiet and self._quiet:
                self._s += wall - self._wall
            self._wall, self._quiet = wall, quiet
            return self._s

    def now_ms(self) -> float:
        return self.now_s() * 1e3
