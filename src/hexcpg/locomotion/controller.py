"""The one walking controller: CPG, gait scheduler, mapping, tracking and feedback.

:class:`Controller` turns an :class:`Observation` (what a backend measured) into an
:class:`Action` (24 joint commands and what the tick computed). It never knows which
backend it drives: the kinematic ideal, MuJoCo, the dry run and the Dynamixel bus all
hand it the same observation, and the tick index, not a clock, drives it, so with the
feedback off its commands are the same on every backend.

Changes arrive while it runs (:meth:`Controller.submit`, a :class:`~.config.Command`),
and each is applied at a safe phase:

* **gait or period**: the new network takes over at the next swing onset of L1; the
  legs on the ground take the new mapping rows at once (re-anchored, so nothing jumps),
  a leg still in swing at its touchdown, and a feed input seeds the new phase pattern
  for one cycle (:func:`hexcpg.cpg.transition.seed_feed`);
* **step length, speed, heading or a leg's stroke scale**: each leg takes the new stroke when
  its next swing or stance begins;
* **yaw rate**: at once (the strokes turn by it, as the heading hold's turning does);
* **stop**: at once; the loop then brings the robot to its stand.

A new gait or period needs a new walker, whose CPG warm-up takes ~60 ms for a 2 s cycle (and
~0.6 s for a 20 s one, the longest allowed). :meth:`Controller.submit` builds it at once; with
:attr:`Controller.defer_builds` on (the loop sets it on a backend paced to the wall clock) a tick
never builds one: the command waits (in order, with those after it; a stop does not wait) while
:meth:`Controller.work`, called between ticks, builds it in slices of ~1 ms
(:data:`~.walker.BUILD_SLICE_STEPS`), and it is taken, or refused, once its walker is there.
:meth:`Controller.take_answers` says which. A gait or period that a later waiting command
changes again is taken without a walker of its own. The walkers built are kept in a bounded
:class:`WalkerCache`.
"""

from __future__ import annotations

from collections import OrderedDict, deque
from collections.abc import Callable, Collection, Generator, Iterator, MutableMapping
from dataclasses import replace
from typing import NamedTuple, cast

import numpy as np

from ..cpg.gaits import GAIT_NAMES, gait_spec
from ..cpg.transition import seed_feed
from ..errors import HexcpgError, ParameterError
from ..legs import N_LEGS
from ..robot import Robot, load_robot
from .config import MAX_STEP_LENGTH_M, Command, WalkConfig
from .feedback import HEADING_MAX_RATE_RAD_S, FeedbackGains, FeedbackState, feedback_init, feedback_step
from .mapping import Calibration, MapperState, strokes
from .sag import SagCompensation
from .stand import check_stand
from .tick_kernel import TickBuffers, TickConstants
from .tick_pack import PackedTick, TickView
from .touch import JOINT1_TOUCH_SIGN, touch_tick
from .walker import Tick, Walker, WalkerState, finish, make_walker_steps, walk_mapping

TOUCH_SIGN = np.array(JOINT1_TOUCH_SIGN)
_NO_FEED = np.zeros((N_LEGS, 2))
# Walkers a controller keeps beyond those its walk and its queued commands use (least recently
# used first out): each is ~40 kB (its compiled tick's constants and the first state).
WALKER_CACHE_SIZE = 16
# Live commands that may wait for a walker being built (deferred builds): a second's worth of
# --commands - lines (64 a tick) behind a 2 s cycle's build; more are refused.
MAX_WAITING_COMMANDS = 256
# Waiting commands taken at once (each ~20-50 us), so that taking them never holds a tick up.
MAX_TAKEN_AT_ONCE = 32
# Walkers remembered as built (so never built ahead of time twice): a bound on that memory; past
# it, no more are built ahead (a walk of 1000 distinct periods).
MAX_BUILT_AHEAD = 1000
# Timed commands (``t`` given) that may wait for their time; more are refused.
MAX_PENDING_COMMANDS = 1000
WalkerKey = tuple[str, float | None]
Built = tuple[Walker, WalkerState]


class WalkerCache(MutableMapping[WalkerKey, Built]):
    """The walkers built for each (gait, period): at most ``size`` of them, least recently used
    dropped first, except the keys ``keep()`` names (those a walk still needs)."""

    def __init__(self, size: int = WALKER_CACHE_SIZE, keep: Callable[[], Collection[WalkerKey]] = tuple) -> None:
        self.size, self.keep = size, keep
        self._d: OrderedDict[WalkerKey, Built] = OrderedDict()

    def __getitem__(self, key: WalkerKey) -> Built:
        v = self._d[key]
        self._d.move_to_end(key)
        return v

    def __setitem__(self, key: WalkerKey, value: Built) -> None:
        self._d[key] = value
        self._d.move_to_end(key)
        if len(self._d) > self.size:
            kept = set(self.keep())
            for old in [k for k in self._d if k not in kept][: len(self._d) - self.size]:
                del self._d[old]

    def __delitem__(self, key: WalkerKey) -> None:
        del self._d[key]

    def __contains__(self, key: object) -> bool:  # a look, not a use
        return key in self._d

    def __iter__(self) -> Iterator[WalkerKey]:
        return iter(self._d)

    def __len__(self) -> int:
        return len(self._d)


class Observation(NamedTuple):
    """What a backend measured at the start of a tick (SI units); a named tuple, made every tick.

    Attributes
    ----------
    t_s : s, the backend's own time (informational: the controller counts ticks).
    q : (6, 4) rad, measured joint angles (NaN where a joint was not read), or None.
    load : (6, 4) N m, joint loads (NaN where not read), or None.
    rpy : (3,) rad, the IMU's roll, pitch and yaw, or None without an IMU.
    """

    t_s: float
    q: np.ndarray | None = None
    load: np.ndarray | None = None
    rpy: np.ndarray | None = None


class Action(NamedTuple):
    """What one controller step decided; a named tuple, made every tick.

    Attributes
    ----------
    t_s : s, the tick's time (tick index x dt).  q : (6, 4) rad, the joint commands.
    gait : the gait in force.  tick : what the walker computed (:class:`Tick`, or the
    controller's :class:`~.tick_pack.TickView` of the same fields).
    touch : (6,) bool, the touch detector's state.  yaw_rate_rad_s : the turning applied.
    heading_rad : the walking direction in force.
    """

    t_s: float
    q: np.ndarray
    gait: str
    tick: Tick | TickView
    touch: np.ndarray
    yaw_rate_rad_s: float
    heading_rad: float


class LeanTick(NamedTuple):
    """What a batch of walks ticks in one compiled call (:func:`hexcpg.sim.batch.simulate_batch`):
    a controller's own state, updated in place, and what its lean ticks read.

    cpg (6, 4) oscillator states; consts and buffers: the walker's :class:`TickConstants` and
    the controller's :class:`TickBuffers`; t_s s, the walker's clock; feet0 (6, 3) m, P_0;
    stroke (6, 3) m, the stroke in force; stance_s (6,) s; centred: the stroke's ends about P_0;
    yaw_rate_rad_s, the commanded turning; heading: the heading hold is on, at heading_gain 1/s;
    constants: the walker's consts, feet0 and centred packed (:attr:`.walker.Walker.packed`);
    packed: the controller's tick state, whose views cpg and buffers are (:class:`.tick_pack.PackedTick`).
    """

    cpg: np.ndarray
    consts: TickConstants
    buffers: TickBuffers
    t_s: float
    feet0: np.ndarray
    stroke: np.ndarray
    stance_s: np.ndarray
    centred: bool
    yaw_rate_rad_s: float
    heading: bool
    heading_gain: float
    constants: np.ndarray
    packed: PackedTick


def _mixed(old: Walker, new: Walker, use_new: np.ndarray) -> Walker:
    """``new`` with ``old``'s mapping calibration and strokes kept for legs not yet switched."""
    a, b = old.calibration, new.calibration

    def pick(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.where(use_new, y, x)

    cal = Calibration(
        period_s=b.period_s,
        duty_factor=b.duty_factor,
        threshold=pick(a.threshold, b.threshold),
        peak=pick(a.peak, b.peak),
        swing_s=pick(a.swing_s, b.swing_s),
        stance_s=pick(a.stance_s, b.stance_s),
        max_lifted=max(a.max_lifted, b.max_lifted),  # while the legs hand over from one gait to the next
    )
    return replace(new, calibration=cal, stroke=np.where(use_new[:, None], new.stroke, old.stroke))


class Controller:
    """One configured walk: build it, then call :meth:`step` once per tick.

    Parameters
    ----------
    config : the validated :class:`~.config.WalkConfig`; its schedule is checked here,
        before anything moves.
    robot : the robot description (default: the shipped one).
    walkers : a cache of the walkers built for each (gait, period), shared by controllers of the
        same config and robot (e.g. an environment's episodes); default: this controller's own
        :class:`WalkerCache`.
    sag : the servos' :class:`~.sag.SagCompensation`, or None (default): the commands are the
        walk's own. Given, every command (the stand too) is taken ahead by each stance joint's
        deflection under the body's weight; ``config.sag_compensation`` asks for it, and a config
        that asks for it without one is refused here, before anything moves.

    Attributes
    ----------
    stopped : True once a command (``stop``) ended the walk: the loop ends it at the stand, giving
        :attr:`stop_reason` as the run's reason.
    defer_builds : False (default): :meth:`submit` builds a new walker at once. True: no tick and
        no submit builds one; :meth:`work` does, between ticks (the loop sets it on a backend paced
        to the wall clock).
    """

    def __init__(
        self,
        config: WalkConfig,
        robot: Robot | None = None,
        walkers: MutableMapping[WalkerKey, Built] | None = None,
        sag: SagCompensation | None = None,
    ):
        if config.sag_compensation and sag is None:
            raise ParameterError(
                "--sag-compensation",
                "on",
                "given to a walk on servos, whose profile holds their stiffness: sim, robot, twin-check, serve, "
                "optimize or the Gymnasium env",
            )
        if sag is not None and not config.sag_compensation:
            raise ValueError("a SagCompensation was given to a walk whose config does not ask for it")
        self.sag = sag
        self.config = config
        self.robot = robot or load_robot()
        self.dt = 1.0 / config.control_hz
        # the stand every walker starts from, checked against this robot before anything moves
        leg = check_stand(self.robot, config.stand_femur_rad or 0.0, config.stand_tibia_rad or 0.0)
        self._stand = np.tile(leg, (N_LEGS, 1))
        self._walkers = walkers if walkers is not None else WalkerCache(keep=self._keys_in_use)
        self.defer_builds = False
        self._waiting: deque[Command] = deque()  # commands waiting for a walker (deferred builds)
        self._n_switching = 0  # of them, the untimed ones that change the gait or the period
        self._job: tuple[WalkerKey, Generator[None, None, Built]] | None = None  # the build under way
        self._failed: dict[WalkerKey, HexcpgError] = {}  # builds that failed (deferred builds)
        # walkers once built ahead of time: not again if the cache dropped them since (a walk
        # whose kept walkers fill the cache would build and drop them forever)
        self._built_ahead: set[WalkerKey] = set()
        self._answers: list[tuple[Command, HexcpgError | None]] = []
        self._pending: list[Command] = []
        self._switch: WalkerKey | None = None
        self.gait, self.period_s = config.gait, config.period_s
        self.walker, first = self._build(self.gait, self.period_s)
        self._packed = PackedTick.of(np.shape(first.q)[1])  # the tick's state, which _load fills
        self._load(first)
        self.q_stand = first.q.copy() if sag is None else sag.stand(first.q)
        self._last_q = self.q_stand.copy()  # the previous command (the sag's velocity limit)
        self._offset = self.q_stand - first.q  # the sag's offset in force (the stand's)
        self.gains = FeedbackGains(
            attitude=config.attitude_control,
            heading=config.heading_hold,
            touch=config.touch_feedback,
            **config.feedback_gains,
        )
        self.step_length_m = self.walker.mapping.step_length_m
        self.leg_scale = np.ones(N_LEGS)  # each leg's stroke, times the step length
        self.heading_rad = float(config.heading_rad)
        self.yaw_rate_rad_s = float(config.yaw_rate_rad_s)
        self._stroke_goal = self._straight_stroke()
        self._stroke_now = self._stroke_goal.copy()
        self._fs: FeedbackState | None = None
        self._touch = np.zeros(N_LEGS, bool)
        self._pending = list(config.schedule)
        plan = (self.gait, self.period_s)
        for cmd in self._pending:  # every scheduled change is checked, its walker built, before anything moves
            plan = self._check(cmd, plan)
        self._old = self._target = self.walker
        self._use_new = np.ones(N_LEGS, bool)
        self._all_new = True  # self._use_new.all(), kept beside it (the tick asks every time)
        self._seeding: tuple[float, np.ndarray, float, float] | None = None
        self.k = 0
        self.stopped = False
        self.stop_reason = "stopped by a command"
        # load the compiled kernels now, not in the first tick (a paced loop would overrun)
        self.walker.tick(first)
        touch_tick(np.zeros((N_LEGS, 1)), self._touch, TOUCH_SIGN)
        self._lean_tick(self._packed.copy(), _NO_FEED, 0.0, 0.0)

    # -- building walkers ---------------------------------------------------------------
    def _build(self, gait: str, period_s: float | None) -> Built:
        """The walker of (gait, period), built now if it was not."""
        key = (gait, period_s)
        if key not in self._walkers:
            self._walkers[key] = finish(self._build_steps(key))
        return self._walkers[key]

    def _build_steps(self, key: WalkerKey) -> Generator[None, None, Built]:
        """The walker of ``key`` in slices (:func:`~.walker.make_walker_steps`); a new period
        starts from its gait's walker at the preset's period, built (and kept) first if need be."""
        gait, period_s = key
        cfg = self.config
        changes = {}
        if cfg.step_length_m is not None:
            changes["step_length_m"] = cfg.step_length_m
        if cfg.lift_m is not None:
            changes["lift_gain_m"] = cfg.lift_m
        mapping = walk_mapping(cfg.preset, self.robot, heading_rad=cfg.heading_rad, **changes)

        def make(period: float | None, base: Walker | None) -> Generator[None, None, Built]:
            return make_walker_steps(
                gait,
                cfg.preset,
                cfg.law,
                cfg.control_hz,
                mapping,
                self.robot,
                period_s=period,
                duty_factor=cfg.duty_factor,
                coupling=cfg.coupling,
                q_stand=self._stand,
                base=base,
            )

        if period_s is None:
            return (yield from make(None, None))
        if (gait, None) not in self._walkers:
            self._walkers[(gait, None)] = yield from make(None, None)
        return (yield from make(period_s, self._walkers[(gait, None)][0]))

    def _keys_in_use(self) -> set[WalkerKey]:
        """The walkers this walk holds or will need: the cache keeps them."""
        plan = (self.gait, self.period_s)
        keys = {plan}
        plan = self._switch or plan
        for cmd in [*self._pending, *self._waiting]:
            keys.add(plan)
            plan = self._after(cmd, plan)
        keys.add(plan)
        return keys | {(g, None) for g, _ in keys}

    @staticmethod
    def _needs_walker(cmd: Command) -> bool:
        return cmd.gait is not None or cmd.period_s is not None or cmd.speed_mps is not None

    @staticmethod
    def _switches(cmd: Command) -> bool:
        return cmd.t_s is None and (cmd.gait is not None or cmd.period_s is not None)

    def _head_superseded(self) -> bool:
        """Whether the first waiting command's gait or period is changed again by a later untimed one
        before anything could switch to it (it then needs no walker of its own)."""
        head = self._waiting[0]
        if head.t_s is not None or head.speed_mps is not None:
            return False
        return self._n_switching - int(self._switches(head)) > 0

    def _wait(self, cmd: Command) -> None:
        self._waiting.append(cmd)
        self._n_switching += self._switches(cmd)

    def _unwait(self) -> Command:
        cmd = self._waiting.popleft()
        self._n_switching -= self._switches(cmd)
        return cmd

    def _wanted(self) -> WalkerKey | None:
        """The walker to build next (deferred builds), or None."""
        if self._waiting:
            head = self._waiting[0]
            key = self._after(head, self._plan_at(head.t_s))
            if self._needs_walker(head) and self._head_superseded():
                key = (key[0], None)  # its gait's walker tells whether the gait can walk at all
            if key not in self._walkers and key not in self._failed:
                return key
        for cmd in self._pending[:1]:
            key = self._after(cmd, self._switch or (self.gait, self.period_s))
            if self._needs_walker(cmd) and key not in self._walkers and key not in self._failed:
                return key
        if self._switch is not None and self._switch not in self._walkers:
            if self._switch in self._failed:  # unreachable for the periods LIMITS allows: stay in this walk
                self._switch = None
                return None
            return self._switch
        return None

    def _ahead(self) -> WalkerKey | None:
        """A walker to build ahead of time while nothing waits (deferred builds): each other gait at
        this walk's period, so that a gait change finds its walker built."""
        if self._waiting or self._switch is not None or len(self._built_ahead) >= MAX_BUILT_AHEAD:
            return None
        for gait in GAIT_NAMES:
            key = (gait, self.period_s)
            if key in self._built_ahead or key in self._walkers or key in self._failed or (gait, None) in self._failed:
                continue
            return key
        return None

    @property
    def building(self) -> bool:
        """Whether a walker waits to be built, or may be built ahead (:meth:`work` has something to do)."""
        return self.defer_builds and (self._wanted() is not None or self._ahead() is not None)

    def work(self, more: Callable[[], bool] = lambda: True) -> None:
        """Build the walkers waiting commands need, one slice, then more while ``more()`` (deferred
        builds; call it between ticks: a loop whose ticks overrun still builds a slice a tick), and
        take or refuse the commands whose walker is then there."""
        first = True
        while True:
            key = self._wanted()
            if key is None or not first:  # a slice more, or one ahead of time, only in the slack
                if not more():
                    return
                key = key or self._ahead()
                if key is None:
                    self._job = None
                    return
            first = False
            if self._job is None or self._job[0] != key:  # a build no longer needed is dropped
                self._job = (key, self._build_steps(key))
            try:
                next(self._job[1])
                continue
            except StopIteration as done:
                self._walkers[key] = done.value
                if len(self._built_ahead) < MAX_BUILT_AHEAD:
                    self._built_ahead.add(key)  # needed or ahead: either way not built ahead again
            except HexcpgError as exc:  # the gait cannot walk (a CPG that does not oscillate)
                self._failed[key] = exc
                while len(self._failed) > WALKER_CACHE_SIZE:
                    self._failed.pop(next(iter(self._failed)))
            self._job = None
            self._resolve()

    def take_answers(self) -> list[tuple[Command, HexcpgError | None]]:
        """How the commands :meth:`submit` took with ``defer_builds`` went since the last call, in
        order: (command, None) when applied (or queued for its time), (command, error) when refused."""
        out, self._answers = self._answers, []
        return out

    def _straight_stroke(self) -> np.ndarray:
        mapping = self.walker.mapping.replace(
            step_length_m=self.step_length_m, heading_rad=self.heading_rad, yaw_rate_rad_s=0.0
        )
        stroke: np.ndarray = strokes(mapping, self.walker.feet0, self.walker.calibration.stance_s)
        return stroke * self.leg_scale[:, None]

    # -- commands -------------------------------------------------------------------------
    @staticmethod
    def _after(cmd: Command, plan: WalkerKey) -> WalkerKey:
        """The (gait, period) in force after ``cmd`` when ``plan`` was."""
        return (cmd.gait or plan[0], cmd.period_s if cmd.period_s is not None else plan[1])

    def _plan_at(self, t_s: float | None) -> WalkerKey:
        """The (gait, period) that will be in force at ``t_s`` (None: now), scheduled changes included."""
        plan = self._switch or (self.gait, self.period_s)
        for cmd in self._pending:
            if t_s is not None and cast(float, cmd.t_s) <= t_s:  # queued commands are timed
                plan = self._after(cmd, plan)
        return plan

    def _check(self, cmd: Command, plan: WalkerKey, walker: bool = True) -> WalkerKey:
        """The plan after ``cmd``, its walker built now (``walker``; else only what needs none is
        checked); :class:`ParameterError` for a change this walk cannot make (nothing is applied then)."""
        new = self._after(cmd, plan)
        duty = self.config.duty_factor
        if duty is not None and duty < gait_spec(new[0], self.config.preset).duty_factor - 1e-12:
            designed = gait_spec(new[0], self.config.preset).duty_factor
            raise ParameterError(
                "gait", new[0], f"a gait this walk's duty factor {duty:g} allows (the {new[0]}'s is {designed:.4g})"
            )
        if walker:
            self._build(*new)
        if cmd.leg_scale is not None or cmd.step_length_m is not None:
            step = self.step_length_m if cmd.step_length_m is None else cmd.step_length_m
            scale = max(self.leg_scale if cmd.leg_scale is None else cmd.leg_scale)
            if step * scale > MAX_STEP_LENGTH_M + 1e-12:
                raise ParameterError(
                    "leg_scale", f"{scale:g} x {step:g} m", f"a stroke of at most {MAX_STEP_LENGTH_M} m on every leg"
                )
        if cmd.speed_mps is not None and walker:
            cal = self._build(*new)[0].calibration
            widest = float(max(self.leg_scale if cmd.leg_scale is None else cmd.leg_scale, default=1.0))
            step = cmd.speed_mps * cal.duty_factor * cal.period_s * max(widest, 1.0)
            if step > MAX_STEP_LENGTH_M:
                top = MAX_STEP_LENGTH_M / (cal.duty_factor * cal.period_s * max(widest, 1.0))
                raise ParameterError(
                    "speed",
                    cmd.speed_mps,
                    f"<= {top:.3f} m/s for the {new[0]} gait at a "
                    f"{cal.period_s:g} s cycle (a {MAX_STEP_LENGTH_M} m stroke)",
                )
        return new

    def submit(self, cmd: Command) -> None:
        """Queue a change; one without a time applies from the next tick, at its safe phase.

        A change this walk cannot make raises :class:`~hexcpg.errors.HexcpgError` (nothing is
        applied). With :attr:`defer_builds`, a change that needs a walker not built yet waits for
        it (:meth:`work`), and :meth:`take_answers` says later how each command went."""
        if cmd.t_s is not None and len(self._pending) >= MAX_PENDING_COMMANDS:
            raise ParameterError(
                "t", cmd.t_s, f"given to at most {MAX_PENDING_COMMANDS} commands waiting for their time"
            )
        if not self.defer_builds:
            self._check(cmd, self._plan_at(cmd.t_s))
            self._take(cmd)
            return
        if cmd.stop and cmd.t_s is None:  # at once, ahead of anything waiting
            self.stopped = True
            self._answers.append((cmd, None))
            return
        if len(self._waiting) >= MAX_WAITING_COMMANDS:
            raise ParameterError(
                "command",
                f"{len(self._waiting)} waiting",
                f"at most {MAX_WAITING_COMMANDS} commands waiting for a walker to be built (send fewer)",
            )
        self._wait(cmd)
        self._resolve()

    def _take(self, cmd: Command) -> None:
        if cmd.t_s is None:
            self._apply(cmd)
        else:
            self._pending.append(cmd)
            self._pending.sort(key=lambda c: cast(float, c.t_s))  # queued commands are timed

    def _resolve(self) -> None:
        """Take or refuse the waiting commands, in order, up to the first whose walker is not built
        (at most :data:`MAX_TAKEN_AT_ONCE`: the rest at the next call or tick)."""
        for _ in range(MAX_TAKEN_AT_ONCE):
            if not self._waiting:
                return
            cmd = self._waiting[0]
            plan = self._plan_at(cmd.t_s)
            key = self._after(cmd, plan)
            superseded = self._needs_walker(cmd) and self._head_superseded()
            ready = not self._needs_walker(cmd) or key in self._walkers
            if superseded:  # taken once its gait is known to walk, with no walker of its own
                key = (key[0], None)
                ready = key in self._walkers
            failed = None if ready else self._failed.get(key) or self._failed.get((key[0], None))
            try:
                if not ready and failed is None:
                    self._check(cmd, plan, walker=False)  # refused at once if it would be refused anyway
                    return
                if failed is not None:
                    raise failed
                self._check(cmd, plan, walker=self._needs_walker(cmd) and not superseded)
            except HexcpgError as exc:
                self._unwait()
                self._answers.append((cmd, exc))
                continue
            self._unwait()
            self._take(cmd)
            self._answers.append((cmd, None))

    def _ready(self, cmd: Command) -> bool:
        """Whether a queued command's walker is there (always, without deferred builds)."""
        if not self.defer_builds or not self._needs_walker(cmd):
            return True
        return self._after(cmd, self._switch or (self.gait, self.period_s)) in self._walkers

    def _apply(self, cmd: Command) -> None:
        if cmd.stop:
            self.stopped = True
        target = self._after(cmd, self._switch or (self.gait, self.period_s))
        if cmd.gait is not None or cmd.period_s is not None:
            self._switch = target
        if cmd.yaw_rate_rad_s is not None:
            self.yaw_rate_rad_s = cmd.yaw_rate_rad_s
        if cmd.heading_rad is not None:
            self.heading_rad = cmd.heading_rad
        if cmd.step_length_m is not None:
            self.step_length_m = cmd.step_length_m
        if cmd.leg_scale is not None:
            self.leg_scale = np.array(cmd.leg_scale, dtype=float)
        if cmd.speed_mps is not None:  # the stroke for this speed in the gait and period it will walk
            cal = self._build(*target)[0].calibration
            self.step_length_m = cmd.speed_mps * cal.duty_factor * cal.period_s
        if any(v is not None for v in (cmd.heading_rad, cmd.step_length_m, cmd.speed_mps, cmd.leg_scale)):
            self._stroke_goal = self._straight_stroke()

    # -- the tick -------------------------------------------------------------------------
    @property
    def state(self) -> WalkerState:
        """The walker's state now (a copy)."""
        b = self._buf
        mapper = MapperState(
            t=self._t,
            swing=b.swing.copy(),
            phase_start_s=b.phase_start.copy(),
            start_offset=b.start_off.copy(),
            offset=b.offset.copy(),
            y_prev=b.y_prev.copy(),
        )
        return WalkerState(t=self._t, cpg=self._cpg.copy(), mapper=mapper, q=b.q.copy(), target=b.target.copy())

    def _load(self, ws: WalkerState) -> None:
        """Take ``ws`` into the controller's own buffers (the tick then updates them in place)."""
        m = ws.mapper
        p = self._packed
        if p.buffers.q.shape != np.shape(ws.q):
            p = PackedTick.of(np.shape(ws.q)[1])
        p.clear_outputs()  # in place: ws's arrays may be views of it (the CPG's state is)
        b = p.buffers
        b.swing[:], b.phase_start[:], b.start_off[:], b.offset[:] = m.swing, m.phase_start_s, m.start_offset, m.offset
        b.y_prev[:], b.q[:], b.target[:], p.cpg[:] = m.y_prev, ws.q, ws.target, ws.cpg
        self._t, self._packed, self._buf, self._cpg = float(ws.t), p, b, p.cpg

    def _start_switch(self) -> None:
        if self._switch is None:  # called only with a switch pending
            return
        gait, period = self._switch
        new_walker, _ = self._build(gait, period)
        b = self._buf
        self._old, self._target, self._use_new = self.walker, new_walker, ~b.swing
        self._all_new = bool(self._use_new.all())
        self.walker = _mixed(self._old, self._target, self._use_new)
        # re-anchor every leg on the ground so its new durations start now
        b.start_off[self._use_new] = b.offset[self._use_new]
        b.phase_start[self._use_new] = self._t
        spec = gait_spec(gait, self.config.preset)
        self._seeding = (self._t, spec.target_phase(), new_walker.calibration.period_s, new_walker.network.params.u0)
        self.gait, self.period_s, self._switch = gait, period, None

    def _lean_tick(self, p: PackedTick, feed: np.ndarray, yaw: float | None, yaw_ref: float) -> float:
        """A tick of the walker in force with no feedback but the heading hold, on the tick state
        ``p`` (updated in place), in one compiled call (:func:`~.tick_pack.packed_tick_kernel`): the
        hold's turning of the IMU's ``yaw`` (rad; None without an IMU) towards ``yaw_ref``, the
        ends of the stroke in force turning at it, the tick. Returns the turning applied (rad/s)."""
        w, g = self.walker, self.gains
        return w.packed_kernel(
            w.packed, p.floats, p.bools, self._stroke_now, feed, self._t, 0.0 if yaw is None else yaw, yaw_ref,
            self.yaw_rate_rad_s, bool(g.heading and yaw is not None), float(g.heading_gain), HEADING_MAX_RATE_RAD_S,
        )  # fmt: skip

    def _feedback(
        self, fs: FeedbackState, obs: Observation, touch: np.ndarray | None, walker: Walker
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """Attitude or touch feedback (:func:`~.feedback.feedback_step`): P_0 (6, 3) m, the stroke's
        ends (6, 3) m and the turning rad/s of this tick; a touchdown it finds goes into the buffers."""
        ws = self.state if self.gains.touch and touch is not None else None  # touch feedback may end swings
        feet_z = None
        if ws is not None and obs.q is not None and np.isfinite(obs.q).all():
            feet_z = walker.feet(obs.q)[:, 2] - walker.feet0[:, 2]
        self._fs, ws_new, ov = feedback_step(
            self.gains,
            fs,
            walker,
            ws,
            obs.rpy,
            touch,
            self.dt,
            feet_z,
            self.yaw_rate_rad_s,
            stroke=self._stroke_now,
            stroke_yaw_rate=0.0,
        )
        if ws_new is not ws and ws_new is not None:
            self._load(replace(ws_new, cpg=self._cpg))
        aep, pep = walker.stroke_ends(ov.stroke)
        return ov.feet0, aep, pep, ov.yaw_rate_rad_s

    def _command(self) -> np.ndarray:
        """This tick's joint commands: the walk's, taken ahead by its servos' sag and lag (:mod:`.sag`)."""
        q, b = self._buf.q.copy(), self._buf
        if self.sag is not None:
            q, self._offset = self.sag.command(q, b.qdot, ~b.swing, self._last_q, self._offset)
            self._last_q = q
        return q

    def lean(self) -> LeanTick | None:
        """This walk's state for ticks that only the compiled kernels make, or None where a tick may
        need Python (attitude or touch feedback, a command or a gait change waiting or under way, a
        stroke turning to a new one): a fresh controller of a plain walk, before its first step.
        Its ``packed`` state is the controller's own, which later ticks rewrite in place: copy it
        to keep it."""
        g = self.gains
        if self.sag is not None:  # the compensation is a tick of Python
            return None
        plain = not (g.attitude or g.touch or self._pending or self._waiting or self._job is not None)
        settled = self._switch is None and self._seeding is None and self._all_new and self.k == 0
        turning = not np.array_equal(self._stroke_goal, self._stroke_now)  # a copy of it at the start
        if not (plain and settled and not turning and self._fs is None):
            return None
        w = self.walker
        return LeanTick(
            cpg=self._cpg,
            consts=w.consts,
            buffers=self._buf,
            t_s=self._t,
            feet0=w.feet0,
            stroke=self._stroke_now,
            stance_s=np.asarray(w.calibration.stance_s, dtype=float),
            centred=bool(w.mapping.centred),
            yaw_rate_rad_s=float(self.yaw_rate_rad_s),
            heading=bool(g.heading),
            heading_gain=float(g.heading_gain),
            constants=w.packed,
            packed=self._packed,
        )

    def step(self, obs: Observation) -> Action:
        """One tick: from what was measured to the next 24 joint commands."""
        t, dt, b = self.k * self.dt, self.dt, self._buf
        if self._waiting:
            self._resolve()
        while self._pending and cast(float, self._pending[0].t_s) <= t + 1e-9 and self._ready(self._pending[0]):
            self._apply(self._pending.pop(0))  # queued commands are timed
        if self._fs is None:  # hold the heading the IMU reads at the start (its bias cancels)
            self._fs = feedback_init(float(obs.rpy[2]) if obs.rpy is not None else 0.0)
        touch = None
        if obs.load is not None:  # None where no leg was read: they keep their state
            touch = touch_tick(obs.load, self._touch, TOUCH_SIGN)
            if touch is not None:
                self._touch = touch
        if self._switch is not None and b.swing[0] and b.phase_start[0] >= self._t - 1.5 * dt:
            if not self.defer_builds or self._switch in self._walkers:  # else at an onset after it is built
                self._start_switch()
        if not self._all_new:  # legs still finishing an old swing take the new rows at touchdown
            landed = ~b.swing & ~self._use_new
            if landed.any():
                self._use_new = self._use_new | landed
                self._all_new = bool(self._use_new.all())
                self.walker = _mixed(self._old, self._target, self._use_new)
        walker = self.walker
        feed = None
        if self._seeding is not None:
            t0s, phase, period, u0 = self._seeding
            if self._t - t0s < period:
                feed = seed_feed(phase, self._t - t0s, period, u0)
            else:
                self._seeding = None
        turning = self._stroke_goal is not self._stroke_now
        ps0 = b.phase_start.copy() if turning else None
        g, fs = self.gains, self._fs
        fed = (g.attitude and obs.rpy is not None) or (g.touch and touch is not None)
        if fed:
            feet0, aep, pep, rate = self._feedback(fs, obs, touch, walker)
            b = self._buf
        p = self._packed  # its state before the tick: the Tick's swing, q and target
        before = (p.floats.copy(), p.bools.copy())
        feed = _NO_FEED if feed is None else feed
        if fed:
            self._cpg[:] = walker.cpg_kernel(self._cpg, walker.consts, b, self._t, feet0, aep, pep, feed)
        else:  # the heading hold alone, or no feedback: its turning, the stroke's ends and the tick, compiled
            yaw = float(obs.rpy[2]) if obs.rpy is not None else None
            rate = self._lean_tick(p, feed, yaw, fs.yaw_ref)
            if self.yaw_rate_rad_s != 0.0:  # the reference turns with the commanded turning
                self._fs = FeedbackState(fs.attitude_i, fs.yaw_ref + self.yaw_rate_rad_s * dt, fs.ground_z)
        self._t += dt
        tick = TickView(t, before, (p.floats.copy(), p.bools.copy()), p.buffers.q.shape[1])
        if turning:  # a new stroke starts with a leg's next phase (a swing onset, a touchdown)
            began = b.phase_start != ps0
            if began.any():
                self._stroke_now = np.where(began[:, None], self._stroke_goal, self._stroke_now)
                if np.array_equal(self._stroke_now, self._stroke_goal):
                    self._stroke_now = self._stroke_goal
        self.k += 1
        # positional, in Action's field order (t_s, q, gait, tick, touch, yaw_rate_rad_s,
        # heading_rad); touch is a new array every tick (touch_tick), never written in place
        return Action(t, self._command(), self.gait, tick, self._touch, rate, self.heading_rad)
