"""The ROS 2 bag written by a recorder process beside the loop (``--log run.mcap``).

Encoding a tick's messages and ``mcap``'s records cost a tick more than the loop itself
(``benchmarks/bench_mcap.py``), so the loop does neither. :class:`BagRecorder`, the observer,
copies each tick's values into one row of floats (:func:`~hexcpg.io.bag_layout.tick_layout`; one
compiled call, :func:`~hexcpg.io.bag_rows.pack_row`) and writes up to :data:`BATCH_TICKS` rows
at a time, as raw bytes, down a pipe to ``python -m hexcpg.io.bag_recorder``, which encodes and writes the bag
(:class:`~hexcpg.io.ros2_bag.BagTicks`: the same messages as the in-process
:class:`~hexcpg.io.ros2_bag.TelemetryMCAP` writes). The recorder is started, and has built its
encoder and the URDF, before the walk; the loop never waits on the pipe (non-blocking, with a
queue of what it could not take yet). A walk paced to the clock (``robot``, ``serve``,
``twin-check``) is encoded as it goes. An unpaced one (``sim``, ``walk`` without ``--foxglove``:
``defer``) outruns any recorder, which then only holds its ticks and encodes them once the walk
has ended (up to :data:`DEFER_MAX_BYTES`, then as they come): a recorder at work on the other
core slows the loop (``benchmarks/bench_mcap.py`` measures both). :meth:`BagRecorder.close`
waits for the bag.

What a stop keeps: the recorder runs in its own session and ignores SIGINT, SIGTERM and SIGHUP
(a terminal's Ctrl-C is the loop's to handle), and ends when its pipe closes, so a run stopped by
a signal, or killed outright, leaves a finished bag of every tick that reached the pipe: all but
those of the last :data:`BATCH_S` of the wall clock (10 ticks of a 100 Hz loop; at most
:data:`BATCH_TICKS`), and what the pipe had not taken yet (an unpaced simulation's backlog; a
paced loop leaves none). A recorder killed too keeps every chunk it flushed, every
:data:`~hexcpg.io.ros2_bag.FLUSH_S` of the run's clock or of the wall clock; a deferred
(unpaced) walk's recorder has flushed nothing before the walk's end. A recorder that fails (a
full disk) ends the run at the next batch with its one-line reason (:class:`RecorderError`).
"""

from __future__ import annotations

import os
import pickle
import select
import signal
import struct
import subprocess
import sys
import tempfile
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np

from ..cpg.gaits import GAIT_NAMES
from ..errors import HexcpgError
from ..legs import N_LEGS
from ..robot import Robot
from .bag_layout import Layout, tick_layout, tick_width
from .ros2_bag import BagTicks, EventTracker, end_events
from .ros2_topics import BasePose
from .telemetry import TelemetryCSV, tick_margin

if TYPE_CHECKING:
    from ..locomotion.controller import Action, Observation

BATCH_TICKS = 100  # the most ticks a pipe message carries (an unpaced simulation's 30 ms)
BATCH_S = 0.1  # s of the wall clock: a batch goes at least this often (10 ticks of a 100 Hz loop)
PIPE_BYTES = 1 << 20  # the pipe's capacity asked for (Linux's default most): 8 s of a 100 Hz walk
DEFER_MAX_BYTES = 256 << 20  # the most a deferred (unpaced) walk's recorder holds: 260,000 ticks
READY_TIMEOUT_S = 60.0  # s: the most the recorder may take to start (its imports and the URDF: 1.5 s here)
PENDING_MAX_BYTES = 256 << 20  # the most the loop's side holds for a recorder behind it; then it waits
CLOSE_TIMEOUT_S = 120.0  # s: the most close() waits for the recorder to write what it was sent
READY = b"R"  # the recorder's word on its stdout once it is ready for the first tick
_HEAD = struct.Struct("<cQ")  # a message: its kind (H header, T ticks, E events) and its length


class RecorderError(HexcpgError):
    """The recorder process failed: ``reason`` is its one line."""


def _as(value: Any, i: int) -> np.ndarray:
    """The ``i``-th array of a tick (from y: swing and touch are 1 and 2) as
    :func:`~hexcpg.io.bag_rows.pack_row` takes it."""
    return np.asarray(value, dtype=bool if i in (1, 2) else np.float64)


class BagRecorder:
    """Observer: ``--log run.mcap`` through the recorder process (module docstring).

    Like the CSV, the file is created at the first tick (by the recorder). ``base_pose``: the
    ground truth of base_link in odom (the simulation's), else the IMU's attitude at the
    stand's height.
    """

    def __init__(
        self,
        path: str | Path,
        robot: Robot,
        base_pose: BasePose | None = None,
        defer: bool = False,
        wait: bool = True,
    ):
        self.path = Path(path)
        self.robot = robot
        self.base_pose = base_pose
        self.events = EventTracker()
        self._last: tuple[str, float, float] | None = None  # the gait, heading and yaw rate of the last tick
        self.rows = 0
        self._t = 0.0
        n = robot.n_joints
        self._width = tick_width(n)
        self._rows, self._n = np.empty((BATCH_TICKS, self._width)), 0
        shapes = {"q": (N_LEGS, n), "rpy": (3,), "xyz": (3,), "quat": (4,)}
        self._none = {k: np.full(shape, np.nan) for k, shape in shapes.items()}  # what a tick lacks
        self._gait = {g: i for i, g in enumerate(GAIT_NAMES)}  # a gait's index in the rows (new ones are sent)
        self._sent_wall = time.monotonic()
        self._failed: RecorderError | None = None  # the recorder's failure, once known
        self._closed, self._ready = False, False
        self._pending: deque[memoryview] = deque()
        self._pending_bytes = 0
        from .bag_rows import pack_row  # compiled (numba): the loop's side only, not the recorder's

        self._pack = pack_row
        self._stderr = tempfile.TemporaryFile()  # the recorder's one line, read whole at its end
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "hexcpg.io.bag_recorder"],
            stdin=subprocess.PIPE,
            stderr=self._stderr,
            stdout=subprocess.PIPE,
            bufsize=0,
            start_new_session=True,  # a terminal's Ctrl-C is the loop's to handle: the bag ends with its pipe
        )
        try:
            assert self._proc.stdin is not None and self._proc.stdout is not None
            self._fd = self._proc.stdin.fileno()
            _widen(self._fd)
            self._put(b"H", pickle.dumps({"path": str(self.path), "robot": robot, "defer": defer}))
            if wait:
                self.ready()
        except BaseException:
            self._kill()
            raise

    def ready(self) -> None:
        """Wait for the recorder: its imports done, its encoder and the URDF built (1.5 s here). A
        caller that starts it early (``wait=False``, to overlap its start with the caller's) calls
        this before the walk: a process starting beside the loop slows it."""
        if self._ready:
            return
        assert self._proc.stdout is not None
        got, _, _ = select.select([self._proc.stdout], [], [], READY_TIMEOUT_S)
        word = self._proc.stdout.read(1) if got else b""
        if word != READY:
            self._kill()
            self._fail("did not start" if not got else "ended before it was ready")
        self._ready = True
        os.set_blocking(self._fd, False)  # the loop never waits on the pipe: what it cannot take waits here
        self._sent_wall = time.monotonic()  # a batch's wall clock starts now, not before the recorder was ready

    # -- the loop's side -------------------------------------------------------------------
    def on_tick(self, k: int, obs: Observation, action: Action) -> None:
        if not self._ready:  # started early and not waited for: once, at the first tick
            self.ready()
        t, q_cmd, gait, tk, touch, yaw_rate, heading = action  # (unpacked at once: the loop's hot path)
        self._t = t
        if (gait, heading, yaw_rate) != self._last:  # (before this tick)
            self._changed(t, action)
        _, q, load, rpy = obs
        none, pose = self._none, self.base_pose
        xyz, quat = pose() if pose is not None else (none["xyz"], none["quat"])
        has_q, has_load, has_rpy = q is not None, load is not None, rpy is not None
        if not has_q:
            q = none["q"]
        if not has_load:
            load = none["q"]
        if not has_rpy:
            rpy = none["rpy"]
        rows, i, g = self._rows, self._n, self._gait[gait]
        try:  # compiled: the tick's values into its row, in tick_layout's order
            n = self._pack(
                rows, i, t, heading, yaw_rate, g, has_q, has_load, has_rpy, pose is not None,
                tk.y, tk.swing, touch, q_cmd, q, load, rpy, tk.foot, xyz, quat,
            )  # fmt: skip
        except TypeError:  # a value of another dtype (a backend's float32, ints): as float64 and bool
            arrays = (tk.y, tk.swing, touch, q_cmd, q, load, rpy, tk.foot, xyz, quat)
            has = (has_q, has_load, has_rpy, pose is not None)
            n = self._pack(rows, i, t, heading, yaw_rate, g, *has, *map(_as, arrays, range(10)))
        if n == -1:
            if self._failed is not None:  # the batch was not sent because the recorder failed: that, not this
                raise self._failed
            raise IndexError(f"{self.path}: row {i} of a batch of {len(rows)}: a batch that was not sent")
        if n != self._width:  # a value of another shape: nothing written, and refused
            values = (tk.y, tk.swing, touch, q_cmd, q, load, rpy, tk.foot, xyz, quat)
            shapes = [getattr(v, "shape", None) for v in values]
            raise ValueError(f"{self.path}: a tick of {n} values where the bag's rows hold {self._width}: {shapes}")
        self._n = i = i + 1
        self.rows += 1
        if i == BATCH_TICKS or time.monotonic() - self._sent_wall >= BATCH_S:
            self._send_ticks()

    def _changed(self, t: float, action: Action) -> None:
        """The gait, heading or yaw rate changed: its events go before this tick (and the batch so far)."""
        self._last = (action.gait, action.heading_rad, action.yaw_rate_rad_s)
        if action.gait not in self._gait:  # a gait of no catalogue (the excitation's): named to the recorder
            if self._n:
                self._send_ticks()
            self._gait[action.gait] = len(self._gait)
            self._put(b"G", pickle.dumps(action.gait))
        changes = self.events.changes(*self._last)
        if changes:
            self._events([(t, kind, detail) for kind, detail in changes])

    def ended(self, reason: str, ending: str, failed: str | None) -> None:
        """The loop's end of the run: a ``stop`` event (and a ``fault`` one for what failed)."""
        if self.rows == 0 or self._failed is not None:
            return
        self._events([(self._t, kind, detail) for kind, detail in end_events(reason, ending, failed)], check=False)

    def close(self) -> None:
        """Send what is left, then wait for the recorder to finish the bag; its failure raises."""
        if self._closed:
            return
        self._closed = True
        try:
            if self._failed is None:
                if self._n:
                    self._send_ticks(check=False)
                self._drain(deadline=time.monotonic() + CLOSE_TIMEOUT_S)
        finally:
            self._proc.stdin.close()  # type: ignore[union-attr]
        try:
            self._proc.wait(CLOSE_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            self._kill()
            self._fail(f"did not finish within {CLOSE_TIMEOUT_S:g} s")
        self._check()

    # -- the pipe ------------------------------------------------------------------------
    def _events(self, events: list[tuple[float, str, str]], check: bool = True) -> None:
        if self._n:
            self._send_ticks(check)
        self._put(b"E", pickle.dumps(events))

    def _send_ticks(self, check: bool = True) -> None:
        if check and self._proc.poll() is not None:
            self._check()
        self._put(b"T", self._rows[: self._n])
        if self._pending:  # the pipe has not taken these rows yet: the next go into new ones
            self._rows = np.empty((BATCH_TICKS, self._width))
        self._n = 0
        self._sent_wall = time.monotonic()

    def _put(self, kind: bytes, data: Any) -> None:
        if self._failed is not None:
            raise self._failed
        view = memoryview(data).cast("B")
        self._pending.append(memoryview(_HEAD.pack(kind, view.nbytes)))
        self._pending.append(view)
        self._pending_bytes += _HEAD.size + view.nbytes
        if self._pending_bytes > PENDING_MAX_BYTES:  # a recorder that fell this far behind: the loop waits
            self._drain(deadline=time.monotonic() + CLOSE_TIMEOUT_S)
        else:
            self._drain()

    def _drain(self, deadline: float | None = None) -> None:
        """Write what the pipe takes now (a ``deadline``: all of it by then, or the recorder is
        killed); a closed pipe is the recorder's end."""
        while self._pending:
            head = self._pending[0]
            try:
                n = os.write(self._fd, head)
            except BlockingIOError:
                if deadline is None:
                    return
                left = deadline - time.monotonic()
                if left <= 0:
                    self._kill()
                    self._fail(f"took nothing for {CLOSE_TIMEOUT_S:g} s")
                select.select([], [self._fd], [], left)
                continue
            except OSError:  # BrokenPipeError: the recorder is gone
                self._pending.clear()
                self._check(gone=True)
                return
            self._pending_bytes -= n
            if n < len(head):
                self._pending[0] = head[n:]
            else:
                self._pending.popleft()

    def _kill(self) -> None:
        if self._proc.poll() is None:
            self._proc.kill()
            self._proc.wait()

    def _fail(self, why: str) -> None:
        self._failed = RecorderError(f"{self.path}: the bag recorder {why}")
        raise self._failed

    def _check(self, gone: bool = False) -> None:
        """Raise the recorder's failure, if it ended (``gone``: its pipe closed: it did), with its
        one line; the same error again once it is known."""
        if self._failed is not None:
            raise self._failed
        if self._proc.poll() is None and not gone:
            return
        try:
            self._proc.wait(CLOSE_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            self._kill()
        self._stderr.seek(0)
        err = self._stderr.read().decode(errors="replace").strip()
        if self._proc.returncode != 0 or gone:
            self._fail(f"stopped: {err.splitlines()[-1] if err else f'exit status {self._proc.returncode}'}")


def log_observer(
    path: str | Path,
    robot: Robot,
    base_pose: BasePose | None = None,
    margin: Callable[[Action], float] = tick_margin,
    unpaced: bool = False,
    wait: bool = True,
) -> Any:
    """The telemetry observer of ``--log path``: a ROS 2 bag for ``.mcap``, written by a recorder
    process (:class:`~hexcpg.io.bag_recorder.BagRecorder`; ``unpaced``: a walk that outruns it,
    whose bag it encodes after the walk; ``wait``: False starts it without waiting for it to be
    ready, :meth:`~hexcpg.io.bag_recorder.BagRecorder.ready`), else the CSV (``margin``: a
    :class:`~hexcpg.io.telemetry.TickMargins` the walk's observers share)."""
    if Path(path).suffix == ".mcap":
        return BagRecorder(path, robot, base_pose, unpaced, wait)  # its margins a chunk at a time, in the recorder
    return TelemetryCSV(path, margin)


def _widen(fd: int) -> None:
    """Ask for a pipe of :data:`PIPE_BYTES` (Linux; elsewhere, or above the system's most, as it is)."""
    try:
        import fcntl

        fcntl.fcntl(fd, getattr(fcntl, "F_SETPIPE_SZ", 1031), PIPE_BYTES)
    except (ImportError, OSError):
        pass


def _read(stream: IO[bytes]) -> tuple[bytes, bytes] | None:
    head = stream.read(_HEAD.size)
    if len(head) < _HEAD.size:
        return None
    kind, n = _HEAD.unpack(head)
    data = stream.read(n)
    return (kind, data) if len(data) == n else None


def record(stream: IO[bytes], ready: IO[bytes]) -> None:
    """The recorder: the header, :data:`READY` on ``ready``, then ticks and events until the pipe
    closes; the bag finished."""
    first = _read(stream)
    if first is None:
        return
    head = pickle.loads(first[1])
    robot: Robot = head["robot"]
    layout, width = tick_layout(robot.n_joints), tick_width(robot.n_joints)
    ticks = BagTicks(Path(head["path"]), robot)
    gaits = list(GAIT_NAMES)  # a row's gait index: the catalogue's, then those the loop named (b"G")
    ready.write(READY)
    ready.flush()
    held: list[tuple[bytes, bytes]] = []  # a deferred walk's messages, encoded at its end
    size = 0

    def write(kind: bytes, data: bytes) -> None:
        if kind == b"E":
            for t, what, detail in pickle.loads(data):
                ticks.event(t, what, detail)
        elif kind == b"G":
            gaits.append(pickle.loads(data))
        else:
            _write_ticks(ticks, np.frombuffer(data, np.float64).reshape(-1, width), layout, gaits)

    try:
        while (msg := _read(stream)) is not None:
            if head.get("defer") and size < DEFER_MAX_BYTES:
                held.append(msg)
                size += len(msg[1])
                continue
            for kind, data in held:  # more than a deferred walk may hold: encoded from here on
                write(kind, data)
            held.clear()
            write(*msg)
    finally:
        try:
            for kind, data in held:
                write(kind, data)
        finally:
            ticks.close()


def _write_ticks(ticks: BagTicks, rows: np.ndarray, layout: Layout, gaits: list[str]) -> None:
    col = {name: rows[:, sl].reshape(-1, *shape) for name, (sl, shape) in layout.items()}
    swing, touch = col["swing"] != 0, col["touch"] != 0
    for i in range(len(rows)):
        t, heading, yaw_rate, gait, *has = col["head"][i]
        ticks.tick(
            float(t),
            gaits[int(gait)],
            col["y"][i],
            swing[i],
            touch[i],
            col["q_cmd"][i],
            col["q_meas"][i] if has[0] else None,
            col["load"][i] if has[1] else None,
            col["rpy"][i] if has[2] else None,
            float(heading),
            float(yaw_rate),
            col["foot"][i],
            (col["base_xyz"][i], col["base_quat"][i]) if has[3] else None,
        )


def main() -> None:
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_IGN)  # the run's stop reaches the group: the bag ends with the pipe
    try:
        record(sys.stdin.buffer, sys.stdout.buffer)
    except Exception as exc:  # one line for the loop's error
        sys.stderr.write(f"{type(exc).__name__}: {exc}\n")
        raise SystemExit(1) from None


if __name__ == "__main__":
    main()
