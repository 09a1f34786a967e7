"""Clocks for backends that run in real time: the wall clock and a fixed-rate pacer."""

from __future__ import annotations

import time


class WallClock:
    """Real time since construction (``time.perf_counter``)."""

    def __init__(self) -> None:
        self._t0 = time.perf_counter()

    def now(self) -> float:
        return time.perf_counter() - self._t0

    def sleep_until(self, t: float) -> None:
        delay = t - self.now()
        if delay > 0:
            time.sleep(delay)


class Pacer:
    """Ticks at a fixed period on a clock; a late tick starts the schedule again from now.

    ``clock`` has ``now()`` and ``sleep_until(t)`` (a :class:`WallClock`, or the
    emulator's bus clock); ``overruns`` counts the ticks that had no time left to wait.
    """

    def __init__(self, dt_s: float, clock=None):
        self.dt_s, self.clock = float(dt_s), clock or WallClock()
        self.overruns = 0
        self._next: float | None = None

    def wait(self) -> None:
        now = self.clock.now()
        self._next = (now if self._next is None else self._next) + self.dt_s
        if now < self._next:
            self.clock.sleep_until(self._next)
        else:
            self.overruns += 1
            self._next = now

    def reset(self) -> None:
        self._next = None
