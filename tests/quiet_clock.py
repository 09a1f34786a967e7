"""The SDK's reply timeout, in the parallel part, on a clock that stops while the host stalls.

dynamixel-sdk gives up on a status after its timeout of wall time (``PortHandler.getCurrentTime``,
polled in a loop that never sleeps). An emulator that answers from a thread of the test's own
process (a real servo never shares the client's process) can be starved past that timeout by a
loaded host: the parallel part runs at idle priority beside the wall-clock part, and under
coverage's tracer. Such a timeout is the host's, not the bus's, and the tests judge the bus.

:class:`QuietClock` is the SDK's clock for a test that is not ``wallclock``. It counts wall time
only while every in-process emulator is quiet (it has taken and answered every byte written to
it: ``Emulator.answering``), and at most :data:`MAX_STEP_S` between two of the client's
polls, so a stall of the client's own thread between two polls counts as one step. Silence on a
quiet bus (a dropped status, a missing servo) still times out after the SDK's own timeout: the
client's loop polls every few microseconds. A wall-clock test keeps the SDK's wall clock.
"""

import threading
import time
import weakref

# s, the most wall time one poll of the client counts. The SDK's loop polls every 5-30 us; a
# thread that waits for the GIL polls every switch interval (0.2 ms in the tests: conftest).
MAX_STEP_S = 0.002


class QuietClock:
    """A monotonic clock in ms (the SDK's unit) that stands still while an emulator answers."""

    def __init__(self) -> None:
        self.emulators: weakref.WeakSet = weakref.WeakSet()
        self._lock = threading.Lock()
        self._wall = time.monotonic()
        self._ms = self._wall * 1e3

    def now_ms(self) -> float:
        with self._lock:
            wall = time.monotonic()
            step, self._wall = min(wall - self._wall, MAX_STEP_S), wall
            if not any(emulator.answering() for emulator in list(self.emulators)):
                self._ms += step * 1e3
            return self._ms
