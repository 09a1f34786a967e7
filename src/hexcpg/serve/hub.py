"""The dashboard's meeting point with the one loop: an observer and a command source.

:class:`Hub` sits in :func:`hexcpg.io.loop.run` like any other observer (``on_tick``) and
command source (``poll``): the loop's thread hands it every tick, and it turns ticks into
:mod:`~.frames` frames for the browsers; the web server's thread
queues the browsers' :class:`~hexcpg.locomotion.config.Command` s, which the loop takes at
its next tick exactly as it takes ``--commands -`` lines. Frames go out by the wall clock,
at most one a tick and about :data:`SEND_HZ` a second. The hub never touches the
controller or the backend, so the robot and the simulation answer the page identically.

Each page's command is answered once the controller has taken it or refused it (with
deferred builds, that may be a few ticks later): the loop calls the hub's :meth:`Hub.applied`
or :meth:`Hub.refused`, as it does for any command source that wants to know, and the hub
sends the page that sent it an ``ack`` or an ``error``. The loop counts the controller's
refusals in the run's ``rejected_commands``, and adds the hub's :attr:`Hub.rejected`: the
messages refused before they became commands (:meth:`Hub.refused_by_server`).

Thread-safety: the loop thread calls ``on_tick``/``poll``/``applied``/``refused``/``close``
and reads ``rejected``;
the server thread calls ``submit``/``stop``/``refused_by_server``. They share the command
queue under one lock, and callbacks that the server makes thread-safe (``call_soon_threadsafe``).
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import HexcpgError
from ..io.telemetry import tick_margin
from ..legs import LEG_NAMES, N_LEGS
from ..locomotion.config import Command
from ..locomotion.controller import Action, Observation
from ..robot import Robot
from .frames import make_frame

SEND_HZ = 50.0  # frames per second to the browsers (issue 13: >= 30 Hz)
SEND_PERIOD_S = 0.9 / SEND_HZ  # a frame is due this long after the last (10 % early allowed: ticks jitter)
BEAT_INTERVAL_S = 0.1  # s, the page's heartbeat ({"beat": true}) interval
# s, the longest a browser may be silent before the walk stops: 5 beats missed. A link that
# died without closing (a cable pulled, Wi-Fi gone) is never reported by TCP, so silence is
# the only sign; a beat late by a stalled page or a busy machine (a few 100 ms) is not.
HEARTBEAT_TIMEOUT_S = 0.5
# commands waiting for the loop's next tick; more are refused (a page sends one a click).
# A stop is always queued.
MAX_PENDING_COMMANDS = 32


@dataclass(frozen=True)
class StopEvent:
    """Why the server asked the walk to stop, and when it saw that (``time.monotonic``, s)."""

    reason: str
    seen_monotonic_s: float


class Hub:
    """Observer + command source of one walk (see the module's docstring).

    Parameters
    ----------
    robot : the description (for the kinematics of the drawing).
    control_hz : the loop's rate (the duty factors' window is ``period_s`` of its ticks).
    publish : called with each frame's JSON text (from the loop's thread).
    contact : called each tick for the feet on the ground, (6,) bool (MuJoCo's true contacts);
        None = the controller's touch detector if ``use_touch`` (touch feedback on), else the
        mapping's stance.
    period_s : s, the CPG cycle, the window of the live duty factors.
    silence_s : called each tick: s since the page in control was last heard (0 = none open);
        over :data:`HEARTBEAT_TIMEOUT_S` the walk stops ("browser silent"). None = not watched.
    answer : called with (page, JSON text) to answer page ``page``'s command (from the loop's
        thread); None = commands are not answered.
    """

    def __init__(
        self,
        robot: Robot,
        control_hz: float,
        publish: Callable[[str], None],
        contact: Callable[[], np.ndarray] | None = None,
        period_s: float = 2.0,
        use_touch: bool = False,
        silence_s: Callable[[], float] | None = None,
        answer: Callable[[int, str], None] | None = None,
    ) -> None:
        self.robot, self.publish, self.contact = robot, publish, contact
        self.answer = answer
        self.silence_s = silence_s
        self.use_touch = use_touch
        self._next_send = -math.inf
        self._window = max(2, int(round(period_s * control_hz)))
        self._down: deque[np.ndarray] = deque(maxlen=self._window)
        self._down_sum = np.zeros(N_LEGS)  # the sum of the window's downs: duty factors without a pass over it
        self._commands: deque[Command] = deque()
        self._senders: dict[int, tuple[Command, int]] = {}  # id(command) -> (command, its page)
        self._lock = threading.Lock()
        self._closed = False
        self.refused_at_server = 0  # messages refused before they became commands (server thread)
        self.stop_event: StopEvent | None = None
        self.ticks = 0
        self.t_s = math.nan  # s, the controller's time at the last tick observed
        self.margin_min_m = math.inf
        self.load_max_nm = 0.0

    # -- the server's side ------------------------------------------------------------------
    def submit(self, cmd: Command, page: int | None = None) -> None:
        """Queue a command for the loop's next tick; page ``page`` (if given) gets its answer.
        A HexcpgError if the walk has ended or :data:`MAX_PENDING_COMMANDS` are waiting."""
        with self._lock:
            if self._closed:
                raise HexcpgError("command: the walk has ended")
            if len(self._commands) >= MAX_PENDING_COMMANDS and not cmd.stop:
                raise HexcpgError(
                    f"command: {MAX_PENDING_COMMANDS} commands are already waiting for the next tick (send fewer)"
                )
            self._commands.append(cmd)
            if page is not None:
                self._senders[id(cmd)] = (cmd, page)

    def stop(self, reason: str, page: int | None = None) -> StopEvent:
        """Ask the walk to stop (the loop then brings the robot to its stand); the first reason
        counts. Page ``page`` (if given) gets the stop's answer."""
        if self.stop_event is None:
            self.stop_event = StopEvent(reason, time.monotonic())
        with self._lock:
            cmd = Command(stop=True)
            self._commands.append(cmd)
            if page is not None and not self._closed:
                self._senders[id(cmd)] = (cmd, page)
        return self.stop_event

    def refused_by_server(self) -> None:
        """A page's message was refused before it became a command (counted at the walk's end)."""
        self.refused_at_server += 1

    @property
    def rejected(self) -> int:
        """The messages refused before they became commands, which the loop adds to the run's
        ``rejected_commands`` (the controller's refusals it counts itself)."""
        return self.refused_at_server

    # -- the answers (the loop's thread, as the controller takes or refuses each command) ------
    def _sender(self, cmd: Command) -> int | None:
        with self._lock:
            entry = self._senders.pop(id(cmd), None)
        return None if entry is None else entry[1]

    def applied(self, cmd: Command) -> None:
        """The controller took ``cmd`` (the loop says so): its page gets an ``ack``, with ``t``, the
        controller's time (s) at the last tick before it took it (null before the first tick)."""
        page = self._sender(cmd)
        if page is not None and self.answer is not None:
            t = round(self.t_s, 6) if math.isfinite(self.t_s) else None
            self.answer(page, json.dumps({"type": "ack", "command": cmd.to_json_obj(), "t": t}))

    def refused(self, cmd: Command, error: BaseException) -> None:
        """The controller refused ``cmd`` (the loop says so): its page gets an ``error`` saying why."""
        page = self._sender(cmd)
        if page is not None and self.answer is not None:
            text = str(error).splitlines()[0] if str(error) else type(error).__name__
            reply = {"type": "error", "message": f"refused: {text}", "command": cmd.to_json_obj()}
            self.answer(page, json.dumps(reply))

    # -- the loop's side ----------------------------------------------------------------------
    def poll(self) -> list[Command]:
        if self.silence_s is not None and self.stop_event is None:
            silent = self.silence_s()
            if silent > HEARTBEAT_TIMEOUT_S:
                self.stop(f"browser silent (nothing heard for {silent:.2f} s > {HEARTBEAT_TIMEOUT_S:g} s)")
        with self._lock:
            out = list(self._commands)
            self._commands.clear()
        return out

    def _down_now(self, obs: Observation, action: Action) -> np.ndarray:
        if self.contact is not None:
            return np.asarray(self.contact(), dtype=bool)
        if self.use_touch:
            return np.asarray(action.touch, dtype=bool)
        return ~np.asarray(action.tick.swing, dtype=bool)

    def on_tick(self, k: int, obs: Observation, action: Action) -> None:
        self.ticks += 1
        self.t_s = action.t_s
        stamp = time.perf_counter()
        down = self._down_now(obs, action)
        if len(self._down) == self._window:
            self._down_sum -= self._down[0]
        self._down.append(down)
        self._down_sum += down
        margin = tick_margin(action)
        if math.isfinite(margin):
            self.margin_min_m = min(self.margin_min_m, margin)
        if obs.load is not None and np.isfinite(obs.load).any():
            self.load_max_nm = max(self.load_max_nm, float(np.nanmax(np.abs(obs.load))))
        if stamp < self._next_send:  # frames by the wall clock: >= SEND_HZ even when ticks run late
            return
        self._next_send = stamp + SEND_PERIOD_S
        tk = action.tick
        frame = make_frame(
            self.robot,
            action.t_s,
            action.gait,
            tk.y,
            tk.swing,
            action.q,
            down,
            obs.rpy,
            margin,
            action.heading_rad,
            action.yaw_rate_rad_s,
            obs.load,
        )
        frame["ts"] = stamp  # the server's perf_counter at the tick, echoed back for latency
        frame["live"] = self.live_figures()
        self.publish(json.dumps(frame, separators=(",", ":")))

    def live_figures(self) -> dict[str, object]:
        """Summary figures so far: duty factors over the last CPG cycle, margin min, peak load."""
        duty = self._down_sum / len(self._down) if self._down else np.full(N_LEGS, math.nan)
        return {
            "ticks": self.ticks,
            "duty": {leg: round(float(d), 4) for leg, d in zip(LEG_NAMES, duty)},
            "duty_window_ticks": len(self._down),
            "margin_min_m": round(self.margin_min_m, 5) if math.isfinite(self.margin_min_m) else None,
            "load_max_nm": round(self.load_max_nm, 4),
        }

    def close(self) -> None:
        """The walk ended: the commands it never took are answered as refused."""
        with self._lock:
            self._closed = True
            left = list(self._senders.values())
            self._senders.clear()
            self._commands.clear()
        if self.answer is not None:
            for cmd, page in left:
                message = "the walk ended before the loop took this command"
                self.answer(page, json.dumps({"type": "error", "message": message, "command": cmd.to_json_obj()}))
