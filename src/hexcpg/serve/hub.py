"""The dashboard's meeting point with the one loop: an observer and a command source.

:class:`Hub` sits in :func:`hexcpg.io.loop.run` like any other observer (``on_tick``) and
command source (``poll``): the loop's thread hands it every tick, and it turns ticks into
:mod:`~.frames` frames for the browsers; the web server's thread
queues the browsers' :class:`~hexcpg.locomotion.config.Command` s, which the loop takes at
its next tick exactly as it takes ``--commands -`` lines. Frames go out by the wall clock,
at most one a tick and about :data:`SEND_HZ` a second. The hub never touches the
controller or the backend, so the robot and the simulation answer the page identically.

Thread-safety: the loop thread calls ``on_tick``/``poll``; the server thread calls
``submit``/``stop``. They share only a ``collections.deque`` (atomic append/popleft) and
a publish callback that the server makes thread-safe (``call_soon_threadsafe``).
"""

from __future__ import annotations

import json
import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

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
    silence_s : called each tick: s since the quietest browser was last heard (0 = none open);
        over :data:`HEARTBEAT_TIMEOUT_S` the walk stops ("browser silent"). None = not watched.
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
    ) -> None:
        self.robot, self.publish, self.contact = robot, publish, contact
        self.silence_s = silence_s
        self.use_touch = use_touch
        self._next_send = -math.inf
        self._window = max(2, int(round(period_s * control_hz)))
        self._down: deque[np.ndarray] = deque(maxlen=self._window)
        self._commands: deque[Command] = deque()
        self.stop_event: StopEvent | None = None
        self.ticks = 0
        self.margin_min_m = math.inf
        self.load_max_nm = 0.0

    # -- the server's side ------------------------------------------------------------------
    def submit(self, cmd: Command) -> None:
        """Queue a browser's command for the loop's next tick."""
        self._commands.append(cmd)

    def stop(self, reason: str) -> StopEvent:
        """Ask the walk to stop (the loop then brings the robot to its stand); the first reason counts."""
        if self.stop_event is None:
            self.stop_event = StopEvent(reason, time.monotonic())
        self._commands.append(Command(stop=True))
        return self.stop_event

    # -- the loop's side ----------------------------------------------------------------------
    def poll(self) -> list[Command]:
        if self.silence_s is not None and self.stop_event is None:
            silent = self.silence_s()
            if silent > HEARTBEAT_TIMEOUT_S:
                self.stop(f"browser silent (nothing heard for {silent:.2f} s > {HEARTBEAT_TIMEOUT_S:g} s)")
        out = []
        while self._commands:
            out.append(self._commands.popleft())
        return out

    def _down_now(self, obs: Observation, action: Action) -> np.ndarray:
        if self.contact is not None:
            return np.asarray(self.contact(), dtype=bool)
        if self.use_touch:
            return np.asarray(action.touch, dtype=bool)
        return ~np.asarray(action.tick.swing, dtype=bool)

    def on_tick(self, k: int, obs: Observation, action: Action) -> None:
        self.ticks += 1
        stamp = time.perf_counter()
        down = self._down_now(obs, action)
        self._down.append(down)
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
        duty = np.mean(np.array(self._down), axis=0) if self._down else np.full(N_LEGS, math.nan)
        return {
            "ticks": self.ticks,
            "duty": {leg: round(float(d), 4) for leg, d in zip(LEG_NAMES, duty)},
            "duty_window_ticks": len(self._down),
            "margin_min_m": round(self.margin_min_m, 5) if math.isfinite(self.margin_min_m) else None,
            "load_max_nm": round(self.load_max_nm, 4),
        }

    def close(self) -> None:
        pass
