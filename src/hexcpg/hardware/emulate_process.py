"""The emulator beside a client: as a process of its own, and the threads that keep it on the wall clock.

:class:`EmulatorProcess` is the one way the library starts an emulator in another process
(``bus-plan --check``'s :func:`~.plan_check.measure_rate` and :func:`~.plan_check.measure_sync_read_rate`, and
``twin-check``): it runs the library entry point ``python -m hexcpg.emulation OPTIONS`` (the
options as one JSON object; :mod:`hexcpg.emulation` serves them as ``hexcpg emulate`` does),
reads the device paths it prints, and stops it as Ctrl-C would, returning its last line (the
statistics, JSON). The entry point is named, not imported: the twin behind ``"sim": true``
is :mod:`hexcpg.sim`'s, which :mod:`hexcpg.hardware` does not import.

:class:`BusClockPacer` advances an emulator's bus clock (and its plant) to the wall clock, and
:class:`ImuPty` writes a plant's attitude as ``$IMU`` frames on a pseudo-terminal.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
import tty
from collections.abc import Mapping
from pathlib import Path
from typing import IO, Any, Protocol

import numpy as np

from ..errors import HexcpgError
from .imu import format_frame

ENTRY_MODULE = "hexcpg.emulation"  # python -m ENTRY_MODULE '{"baud": ..., ...}'
PACER_TICK_S = 0.005  # the pacer looks at the wall clock every 5 ms
PACER_MAX_STEP_S = 0.01  # and advances the bus clock at most 10 ms at once, packets served in between
IMU_FRAME_PERIOD_S = 0.01  # $IMU frames at 100 Hz (wall)


class EmulatorStartError(HexcpgError):
    """The emulator process printed no device path; ``stderr`` is what it said."""

    def __init__(self, message: str, stderr: str = "") -> None:
        super().__init__(message + (f": {stderr}" if stderr else ""))
        self.stderr = stderr


class EmulatorProcess:
    """``python -m hexcpg.emulation OPTIONS`` in a process of its own, as a context manager.

    Parameters
    ----------
    options : the emulation's options, as :class:`hexcpg.emulation.EmulateOptions` takes them
        (``robot``, ``baud``, ``latency_ms``, ``duration_s``, ``relayed``, ``sim``, ``terrain``, ...).
    stderr : where its stderr goes (default: a pipe, read when it does not start).
    new_session : its own session, so that a Ctrl-C meant for the client does not stop it.
    imu : read a second device path, the twin's IMU (``sim``).

    ``device`` (and ``imu_device``) are the paths it serves; :meth:`stop` ends it as Ctrl-C does
    and returns its exit code and the last line it printed.
    """

    def __init__(
        self,
        options: Mapping[str, Any],
        stderr: IO[str] | None = None,
        new_session: bool = False,
        imu: bool = False,
    ) -> None:
        self.argv = [sys.executable, "-m", ENTRY_MODULE, json.dumps(dict(options))]
        self._stderr = stderr
        self._proc = subprocess.Popen(
            self.argv,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE if stderr is None else stderr,
            text=True,
            start_new_session=new_session,
        )
        self.returncode: int | None = None
        try:
            self.device = self._line()
            self.imu_device = self._line() if imu else ""
            if not self.device.startswith("/dev/") or (imu and not self.imu_device.startswith("/dev/")):
                raise EmulatorStartError("the emulator did not start", self._err_tail())
        except BaseException:
            self.stop()
            raise

    def _line(self) -> str:
        return (self._proc.stdout.readline() if self._proc.stdout is not None else "").strip()

    def _err_tail(self) -> str:
        if self._stderr is not None or self._proc.stderr is None:
            return ""
        try:
            return self._proc.communicate(timeout=5)[1].strip()
        except subprocess.TimeoutExpired:
            return ""

    def stop(self, timeout_s: float = 10.0) -> tuple[int, str]:
        """SIGTERM (which ends an emulation as Ctrl-C does: it prints its statistics), then wait;
        killed after ``timeout_s``. Returns the exit code and the last line of its stdout."""
        if self.returncode is not None:
            return self.returncode, ""
        self._proc.terminate()
        try:
            out = self._proc.communicate(timeout=timeout_s)[0] or ""
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.communicate()
            out = ""
        self.returncode = int(self._proc.returncode)
        lines = out.strip().splitlines()
        return self.returncode, lines[-1] if lines else ""

    def __enter__(self) -> EmulatorProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def last_json(line: str) -> dict[str, Any]:
    """The statistics an emulation printed last (``{}`` where it printed none)."""
    try:
        out = json.loads(line)
    except ValueError:
        return {}
    return out if isinstance(out, dict) else {}


class _Clocked(Protocol):
    @property
    def time_s(self) -> float: ...

    def idle(self, dt_s: float) -> None: ...


class BusClockPacer:
    """Advances an emulator's bus clock (and its plant) to the wall clock every
    :data:`PACER_TICK_S`, in steps of at most :data:`PACER_MAX_STEP_S` so packets are served in
    between. (:class:`hexcpg.io.clock.Pacer` paces a loop's ticks; this paces an emulator.)"""

    def __init__(self, emu: _Clocked, clock: Any = time.monotonic) -> None:
        self._stop = threading.Event()
        t0 = clock() - emu.time_s

        def pace() -> None:
            while not self._stop.wait(PACER_TICK_S):
                for step in catch_up_steps((clock() - t0) - emu.time_s):
                    emu.idle(step)

        self._thread = threading.Thread(target=pace, daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(1.0)


def catch_up_steps(lag_s: float, max_step_s: float = PACER_MAX_STEP_S) -> list[float]:
    """The steps, s, that close a lag of ``lag_s``: each at most ``max_step_s`` (none for no lag)."""
    steps = []
    while lag_s > 0:
        step = min(lag_s, max_step_s)
        steps.append(step)
        lag_s -= step
    return steps


class _Attitude(Protocol):
    def rpy(self) -> tuple[float, np.ndarray]: ...


class ImuPty:
    """``$IMU`` frames of a plant's true attitude (``plant.rpy()``) on a pseudo-terminal, every
    :data:`IMU_FRAME_PERIOD_S` (wall); ``device`` is its path."""

    def __init__(self, plant: _Attitude) -> None:
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.device = os.ttyname(self._slave)
        self._stop = threading.Event()

        def pump() -> None:
            while not self._stop.wait(IMU_FRAME_PERIOD_S):
                t, rpy = plant.rpy()
                try:
                    os.write(self._master, format_frame(t, rpy))
                except OSError:
                    break

        self._thread = threading.Thread(target=pump, daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(1.0)
        os.close(self._master)
        os.close(self._slave)


def tail_line(path: Path) -> str:
    """The last line of a file ("" where there is none): what a process said last on stderr."""
    lines = path.read_text().strip().splitlines() if path.exists() else []
    return lines[-1] if lines else ""


__all__ = ["BusClockPacer", "EmulatorProcess", "EmulatorStartError", "ImuPty", "catch_up_steps", "last_json"]
