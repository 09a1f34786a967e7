"""The one loop: the only place where ticks happen, for every backend.

:func:`run` (in the manner of dm_control's ``Environment.step`` over a ``Physics``)::

    backend.start(stand)
    for k in range(n):
        commands -> controller          (live sources, polled without blocking)
        obs = backend.read()
        action = controller.step(obs)   (driven by the tick index k, not a clock)
        backend.command(action.q)
        observers see (k, obs, action)  (telemetry, ground truth, ...)
        controller.work(...)            (a new walker built, in slices, in the tick's slack)
        backend.advance()               (physics steps, or the wall clock is waited for)
    backend.stop(hold)                  (always: the stand, or a hold after a fault)

Nothing slow happens in a tick: on a backend paced to the wall clock the controller builds
the walkers of new gaits and periods between ticks (``defer_builds``), for at most
:data:`BUILD_SHARE` of a period after the tick's start, and takes each command once its walker
is there. Each command is answered to the source that sent it, if that source wants to know
(``applied(cmd)``, ``refused(cmd, error)``); a refused one is also counted in
``RunResult.rejected`` (with those a source refused itself: its ``rejected`` count) and, for a
source without ``refused``, printed as one line on stderr. The walk goes on.

Every stop (the end of the run, a stop command, Ctrl-C, SIGTERM or SIGHUP as
``KeyboardInterrupt``, an observer's :class:`~.backend.StopRun`, a lost servo as a
:class:`~.backend.BackendFault`) ends at the stand or in a hold, and the
:class:`RunResult` says which, in which phase the stop came (``stopped_in``: "start",
bring-up and the move to the stand, or "walk"), and whether the stop itself failed
(``stop_failed``: a return to the stand or a torque off that did not go through).
"""

from __future__ import annotations

import functools
import gc
import math
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any, Protocol, TypeVar

import numpy as np

from ..errors import HexcpgError, ParameterError
from ..locomotion.config import Command
from ..locomotion.controller import Action, Controller, Observation
from .backend import Backend, BackendFault, StopRun
from .signals import NoSignals, StopSignals, signal_exit_code, signal_of, stop_within

STAND_SPEED_RAD_S = 0.5  # the slow moves to and from the stand


class StopFailed(HexcpgError):
    """A backend's stop did not do all it should (the return to the stand, the torque off).

    Attributes: ``ending`` (what it reached, "stand" or "hold") and ``reason`` (what failed).
    """

    def __init__(self, ending: str, reason: str):
        self.ending, self.reason = ending, reason
        super().__init__(reason)


class Observer(Protocol):
    """Sees every tick; may raise :class:`StopRun`. ``close`` runs at the end, always."""

    def on_tick(self, k: int, obs: Observation, action: Action) -> None: ...
    def close(self) -> None: ...


class Fanout:
    """Observer: several observers as one (e.g. a ``simulate_walk`` probe that makes several);
    each one's ``ended``, where it has one, too."""

    def __init__(self, observers: list[Observer]) -> None:
        self.observers = observers

    def on_tick(self, k: int, obs: Observation, action: Action) -> None:
        for o in self.observers:
            o.on_tick(k, obs, action)

    def ended(self, reason: str, ending: str, failed: str | None) -> None:
        for o in self.observers:
            end = getattr(o, "ended", None)
            if end is not None:
                end(reason, ending, failed)

    def close(self) -> None:
        for o in self.observers:
            o.close()


class CommandSource(Protocol):
    """Where live commands come from (``--commands -``, the dashboard). Optionally it has
    ``applied(cmd)`` and ``refused(cmd, error)`` (the loop then answers each of its commands
    there) and ``rejected`` (the lines it refused itself, added to the run's count)."""

    def poll(self) -> list[Command]: ...


# On a backend paced to the wall clock, walkers are built between ticks until this share of
# the period has passed since the tick began (a slice lasts ~1 ms: walker.BUILD_SLICE_STEPS),
# leaving the rest for the pacer's wake-up.
BUILD_SHARE = 0.6


@dataclass(frozen=True)
class RunResult:
    """How a run went.

    Attributes
    ----------
    backend : its name.  ticks : walking ticks run (on a realtime backend, those that fit in the
    walk's duration on its clock: wall time on hardware).  duration_s : ticks x dt.  wall_s : the loop's wall time.
    realtime_factor : duration_s / wall_s.  rate_hz : the control rate asked for.
    achieved_hz, jitter_ms : from the backend's clock at each tick's start.
    overruns : ticks whose work took longer than dt (backend clock).
    lost_ticks : of a completed walk on a realtime backend, the ticks its duration had no room
        for, because ticks overran or started late (0 where the clock kept up).
    tick_ms : each tick's work on the backend's clock; busy_ms : on the wall clock.
    interval_ms_max : the longest time from one tick's start to the next's (backend clock): what
        the servos went without a new goal.
    reason : why it ended.  ending : "stand" or "hold".  failed : what failed, if anything.
    rejected : live commands refused, by the controller or by their source (each answered to its
        source, or printed as one line on stderr).
    stopped_in : "start" (bring-up and the move to the stand) or "walk": where the run ended.
    stop_failed : what went wrong in the stop itself (the return to the stand, the torque off), or None.
    stop_monotonic_s : ``time.monotonic()`` when the loop stopped (shared by the machine's processes).
    signal : the stop signal that ended the run ("SIGINT", "SIGTERM", "SIGHUP"), or None.
    """

    backend: str
    ticks: int
    duration_s: float
    wall_s: float
    realtime_factor: float
    rate_hz: float
    achieved_hz: float
    jitter_ms: float
    overruns: int
    reason: str
    ending: str
    failed: str | None = None
    rejected: int = 0
    lost_ticks: int = 0
    stopped_in: str = "walk"
    stop_failed: str | None = None
    stop_monotonic_s: float = 0.0
    signal: str | None = None
    interval_ms_max: float = 0.0
    tick_ms: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    busy_ms: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)

    @property
    def controller_share(self) -> float:
        """The share of the loop's wall time spent outside :meth:`Backend.advance`:
        reading, the controller, commanding and the observers."""
        return float(np.sum(self.busy_ms) / 1e3 / self.wall_s) if self.wall_s > 0 else 0.0

    @property
    def held(self) -> bool:
        return self.ending == "hold"

    @property
    def exit_code(self) -> int:
        """The exit code of a run (docs/safety.md): 4 where the stop itself failed, 3 for a
        watchdog hold (or a robot run's other holds), 128 + the signal's number for a run a stop
        signal ended (SIGINT 130, SIGTERM 143, SIGHUP 129), at the stand or in a hold alike (the
        summary says which); otherwise 0 (the command goes on)."""
        if self.stop_failed:
            return 4
        if self.signal is not None:
            return signal_exit_code(self.signal)
        return 3 if self.held else 0

    def summary(self) -> str:
        """The run in one indented line: ticks, duration, backend, why it ended, and where."""
        return (
            f"  {self.ticks} ticks ({self.duration_s:g} s) on {self.backend}; {self.reason}; "
            f"ended {'in a HOLD' if self.held else 'at the stand'}"
            + (f"; {self.rejected} commands rejected" if self.rejected else "")
        )

    def to_dict(self) -> dict[str, object]:
        return {
            "backend": self.backend,
            "ticks": self.ticks,
            "duration_s": self.duration_s,
            "wall_s": self.wall_s,
            "realtime_factor": self.realtime_factor,
            "rate_hz": self.rate_hz,
            "achieved_hz": self.achieved_hz,
            "jitter_ms": self.jitter_ms,
            "overruns": self.overruns,
            "lost_ticks": self.lost_ticks,
            "tick_ms_mean": float(np.mean(self.tick_ms)) if len(self.tick_ms) else None,
            "tick_ms_max": float(np.max(self.tick_ms)) if len(self.tick_ms) else None,
            "interval_ms_max": self.interval_ms_max,
            "reason": self.reason,
            "ending": self.ending,
            "held": self.held,
            "failed": self.failed,
            "rejected_commands": self.rejected,
            "stopped_in": self.stopped_in,
            "stop_failed": self.stop_failed,
            "stop_monotonic_s": self.stop_monotonic_s,
            "signal": self.signal,
        }


def move_to(backend: Backend, q_from: np.ndarray, q_to: np.ndarray, speed_rad_s: float = STAND_SPEED_RAD_S) -> None:
    """Interpolate the commands from ``q_from`` to ``q_to`` at ``speed_rad_s`` at most."""
    span = float(np.max(np.abs(np.asarray(q_to) - np.asarray(q_from))))
    n = max(1, int(math.ceil(span / (speed_rad_s * backend.dt_s))))
    for k in range(1, n + 1):
        backend.command(q_from + (q_to - q_from) * k / n)
        backend.advance()


def _reject(exc: HexcpgError) -> None:
    sys.stderr.write(f"hexcpg: command rejected, still walking: {exc}\n")
    sys.stderr.flush()


def _before(backend: Backend, due: float) -> Callable[[], bool]:
    """Whether the backend's clock is still before ``due``."""
    return lambda: backend.now() < due


class _Answers:
    """Each live command answered to the source that sent it; the refusals counted."""

    def __init__(self) -> None:
        self.rejected = 0
        self._from: dict[int, tuple[Command, CommandSource]] = {}

    def sent(self, cmd: Command, src: CommandSource) -> None:
        self._from[id(cmd)] = (cmd, src)

    def answer(self, cmd: Command, exc: HexcpgError | None, src: CommandSource | None = None) -> None:
        if src is None:
            entry = self._from.pop(id(cmd), None)
            src = entry[1] if entry is not None else None
        if exc is not None:
            self.rejected += 1
        hook = getattr(src, "applied" if exc is None else "refused", None)
        if hook is not None:
            hook(cmd) if exc is None else hook(cmd, exc)
        elif exc is not None:
            _reject(exc)

    def close(self) -> None:
        """The walk ended: the commands still waiting for a walker were never taken."""
        for cmd, src in self._from.values():
            self.answer(cmd, HexcpgError("command: the walk ended before its walker was built"), src)
        self._from.clear()


F = TypeVar("F", bound=Callable[..., Any])


def _heap_frozen(fn: F) -> F:
    """``fn`` with the heap built before it (the imports, the controller, its walkers, a server)
    left out of the garbage collector while it runs (``gc.freeze``), and given back after. A full
    collection of that heap took 25-75 ms in ``hexcpg serve`` (a tick is 10 ms): a dead-man stop
    reached the stand 195 ms after its release, 179 ms after the server had it. Frozen, a
    collection sees only what the run itself made. Nothing is collected first (one collection
    of a test process's heap costs more than the walk it precedes); cyclic garbage made before
    the run waits for its end. Where a caller froze the heap already, it unfreezes it."""

    @functools.wraps(fn)
    def frozen(*args: Any, **kwargs: Any) -> Any:
        outer = gc.get_freeze_count() > 0  # a caller froze the heap already: it gives it back
        gc.freeze()
        try:
            return fn(*args, **kwargs)
        finally:
            if not outer:
                gc.unfreeze()

    return frozen  # type: ignore[return-value]


class Loop:
    """One walk of ``controller`` on ``backend``, a tick at a time: :meth:`tick` is the loop's one
    tick (commands in, read, step, command, observers, a walker's build, advance), :func:`run`
    its ``for`` over ``n_ticks`` with the stop, and :class:`hexcpg.envs.HexapodEnv` takes its
    ticks an action at a time, with the same observers and command sources."""

    def __init__(
        self,
        backend: Backend,
        controller: Controller,
        n_ticks: int,
        observers: Iterable[Observer] = (),
        sources: Iterable[CommandSource] = (),
    ):
        self.backend, self.controller, self.n = backend, controller, n_ticks
        self.observers, self.sources = list(observers), list(sources)
        self.answers = _Answers()
        self.starts, self.work, self.busy = np.zeros(n_ticks), np.zeros(n_ticks), np.zeros(n_ticks)
        self.done = 0  # ticks whose commands went out
        self.reason = "completed"  # or why the controller stopped
        self.t_end = math.inf
        self.wall0 = time.perf_counter()
        self._next: Observation | None = None
        self.obs: Observation | None = None  # what the last tick acted on

    def start(self, duration_s: float) -> None:
        """The robot to its stand; the walk's ``duration_s`` of the backend's clock starts then (a
        backend on a clock walks that long: ticks that overran leave fewer in it)."""
        self.backend.start(self.controller.q_stand)
        self.wall0 = time.perf_counter()
        dt = self.controller.dt
        self.t_end = self.backend.now() + duration_s - 0.5 * dt if self.backend.realtime else math.inf

    def observe(self) -> Observation:
        """What the next tick acts on, read now and kept for it (the tick reads nothing more): a
        caller that looks between ticks sees what the controller will."""
        if self._next is None:
            self._next = self.backend.read()
        return self._next

    def tick(self, k: int) -> Action | None:
        """Tick ``k``: its action, or None where the walk ends before its commands go out (the
        clock's time is up, or the controller stopped: :attr:`reason` says why)."""
        backend, controller, answers = self.backend, self.controller, self.answers
        t0, w0 = backend.now(), time.perf_counter()
        if t0 >= self.t_end:
            return None
        if k >= len(self.starts):  # a caller that ticks on past n_ticks (an env stepped after its time limit)
            self.starts, self.work, self.busy = (
                np.concatenate([a, np.zeros(max(len(a), 1))]) for a in (self.starts, self.work, self.busy)
            )
        self.starts[k] = t0
        for src in self.sources:
            for cmd in src.poll():
                try:
                    controller.submit(cmd)
                except HexcpgError as exc:
                    answers.answer(cmd, exc, src)
                else:
                    if controller.defer_builds:
                        answers.sent(cmd, src)
                    else:
                        answers.answer(cmd, None, src)
        obs, self._next = (self._next if self._next is not None else backend.read()), None
        self.obs = obs
        action = controller.step(obs)
        for cmd, err in controller.take_answers():
            answers.answer(cmd, err)
        if controller.stopped:
            self.reason = controller.stop_reason  # a stop command's, or an excitation that ended itself
            return None
        backend.command(action.q)
        try:
            for o in self.observers:
                o.on_tick(k, obs, action)
        finally:  # the commands went out: the tick counts, whatever an observer did
            self.done = k + 1
            self.work[k], self.busy[k] = backend.now() - t0, time.perf_counter() - w0
        if controller.building:  # in the period's slack, after the tick's work
            controller.work(_before(backend, t0 + BUILD_SHARE * controller.dt))
            for cmd, err in controller.take_answers():
                answers.answer(cmd, err)
        backend.advance()
        return action

    def close(self, reason: str, ending: str, failed: str | None) -> int:
        """The walk ended (``reason``, at ``ending``): the commands never taken answered, the
        observers told and closed. Returns the refusals counted, the sources' own among them."""
        try:
            self.answers.close()
        finally:  # refusals during the return to the stand count too
            rejected = self.answers.rejected + sum(int(getattr(src, "rejected", 0)) for src in self.sources)
            for o in self.observers:
                try:  # an observer with ``ended`` hears how the run ended (the bag's stop event)
                    if hasattr(o, "ended") and self.done:
                        o.ended(reason, ending, failed)
                finally:
                    o.close()
        return rejected


@_heap_frozen
def run(
    backend: Backend,
    controller: Controller,
    duration_s: float,
    observers: Iterable[Observer] = (),
    sources: Iterable[CommandSource] = (),
    signals: StopSignals | NoSignals | None = None,
) -> RunResult:
    """Walk ``controller`` on ``backend`` for ``duration_s`` and end at the stand (or a hold).

    ``signals``: the process's :class:`~.signals.StopSignals`, where the caller owns them;
    each tick then runs inside ``signals.critical``, so a stop signal ends the run between
    two ticks (the tick under way, its observers included, completes first)."""
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ParameterError("--duration", duration_s, "> 0 s")
    dt = controller.dt
    if abs(backend.dt_s - dt) > 1e-12:
        raise ParameterError("control period", backend.dt_s, f"the controller's {dt:g} s")
    signals = signals if signals is not None else NoSignals()
    loop = Loop(backend, controller, int(round(duration_s / dt)), observers, sources)
    deferred = controller.defer_builds
    controller.defer_builds = bool(backend.realtime)  # a paced loop builds no walker in a tick
    reason, failed, hold, rejected, stop_signal = "completed", None, False, 0, None
    phase, stop_failed, stopped_at, wall = "start", None, 0.0, 0.0
    ending = "hold"  # what the observers hear if the stop itself raises what _end does not catch
    try:
        loop.start(duration_s)
        phase = "walk"
        for k in range(loop.n):
            with signals.critical:  # a stop signal waits for the end of the tick
                if loop.tick(k) is None:
                    break
        reason = loop.reason
    except StopRun as exc:
        reason = exc.reason
    except BackendFault as exc:
        reason, failed, hold = f"watchdog hold: {exc.reason}", exc.failed, True
    except (KeyboardInterrupt, SystemError) as exc:
        stop_signal, reason, hold = _user_stop(exc, signals)
    finally:
        stopped_at = time.monotonic()
        wall = time.perf_counter() - loop.wall0
        controller.defer_builds = deferred
        try:
            ending, stop_failed, interrupted = _end(backend, hold)  # the stop first, whatever follows
            if interrupted:  # a signal cut the stop short: the user stopped the run, in a hold
                reason = f"stopped by the user on the way to the {'hold' if hold else 'stand'} (after: {reason})"
        finally:
            rejected = loop.close(reason, ending, failed)
    ticks = loop.done
    st = loop.starts[:ticks]
    intervals = np.diff(st) if ticks > 1 else np.array([dt])
    return RunResult(
        backend=backend.name,
        ticks=ticks,
        duration_s=ticks * dt,
        wall_s=wall,
        realtime_factor=ticks * dt / wall if wall > 0 else math.inf,
        rate_hz=1.0 / dt,
        achieved_hz=float(1.0 / np.mean(intervals)),
        jitter_ms=float(np.std(intervals) * 1e3),
        overruns=int(np.sum(loop.work[:ticks] > dt)),
        reason=reason,
        ending=ending,
        failed=failed,
        rejected=rejected,
        lost_ticks=loop.n - ticks if reason == "completed" else 0,
        stopped_in=phase,
        stop_failed=stop_failed,
        stop_monotonic_s=stopped_at,
        signal=stop_signal,
        interval_ms_max=float(np.max(intervals) * 1e3) if ticks > 1 else 0.0,
        tick_ms=loop.work[:ticks] * 1e3,
        busy_ms=loop.busy[:ticks] * 1e3,
    )


def _user_stop(exc: BaseException, signals: StopSignals | NoSignals) -> tuple[str, str, bool]:
    """The stop signal ``exc`` stands for, the run's reason and whether it holds (a second signal
    before the stop began: stop now); ``exc`` is raised again where it stands for no stop (a
    stop that landed inside a C extension's call comes as a SystemError: :func:`.signals.stop_within`)."""
    stop = stop_within(exc)
    if stop is None:
        raise exc
    name = signal_of(stop)
    reason = f"stopped by the user ({name})"
    if signals.repeated:
        return name, f"{reason}, then {signals.received[1]}: holding", True
    return name, reason, False


def _end(backend: Backend, hold: bool) -> tuple[str, str | None, bool]:
    """The stop: (the ending, what failed in it or None, whether a signal cut it short). A stop
    that fails in any way holds."""
    try:
        return (backend.stop(True) if hold else backend.stop(False)), None, False
    except StopFailed as exc:
        sys.stderr.write(f"hexcpg: {exc.reason}\n")
        return exc.ending, exc.reason, False
    except (Exception, KeyboardInterrupt) as exc:
        why = f"the {'hold' if hold else 'return to the stand'} failed ({exc!r})"
        sys.stderr.write(f"hexcpg: {why}; holding\n")
        try:
            backend.stop(True)
        except (Exception, KeyboardInterrupt):
            pass
        return "hold", why, isinstance(exc, KeyboardInterrupt)
