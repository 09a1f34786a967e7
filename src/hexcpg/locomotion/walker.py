"""The walking loop: CPG step -> mapping -> tracking -> 24 joint angles (thesis Fig. 4.13).

:class:`Walker` holds what does not change while walking (robot, network, gains, the
calibrated CPG cycle). :meth:`Walker.tick` is one synchronous control tick, a pure
function of a :class:`WalkerState`; the MuJoCo and Dynamixel backends call the same
tick. :func:`walk` runs it for a while and records a :class:`WalkLog`.
"""

from __future__ import annotations

from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple, TypeVar

import numba
import numpy as np
import numpy.typing as npt

from ..cpg.analysis import RUNAWAY_LIMIT, Oscillation, measure_oscillation
from ..cpg.gaits import Coupling, gait_network, gait_spec
from ..cpg.network import CPGNetwork, simulate
from ..cpg.oscillator import DEFAULT_DT_S, initial_state, output
from ..cpg.theory import run_length_s
from ..errors import NotOscillatingError, ParameterError
from ..kinematics.body import foot_jacobians, foot_positions, max_reach_m, standing_q
from ..legs import N_LEGS
from ..robot import Robot, load_robot
from .mapping import (
    Calibration,
    MapperState,
    MappingParams,
    calibrate,
    designed_lifted,
    initial_mapper_state,
    map_step,
    mapping_preset,
    strokes,
)
from .scaling import stroke_scale
from .tick_kernel import (
    FLAG_INVALID,
    FLAG_SATURATED,
    FLAG_UNREACHABLE,
    LAW_CODES,
    N_FLAGS,
    TickBuffers,
    TickConstants,
    feet_kernel,
    tick_kernel,
)
from .tick_pack import TickView, pack_constants, packed_tick_kernel
from .tracking import TrackingParams, joint_velocity, limited_step

DEFAULT_CONTROL_HZ = 100.0
# Default lift of the shipped mapping: 30 mm at the CPG's peak. Table 5.2's k_z = 0.05
# lifts 42 mm and asks the feet to rise faster than AX-12As can (thesis-notes M3).
DEFAULT_LIFT_GAIN_M = 0.03
# The mapping starts from the settled CPG (thesis 4.2); cycles simulated before it starts.
WARMUP_CYCLES = 15
# A walker is built in slices of this many CPG steps, so that a live change can build its walker
# between ticks (:meth:`~hexcpg.locomotion.controller.Controller.work`) without holding a tick
# up. 2000 steps took 2.5 ms a slice (median; 8.3 ms the longest of 601) on the 2-core machine
# on 2026-12-24, where a loop leaves them 6 ms of a 10 ms tick; 1000 took 0.85 ms (3.0 ms the
# longest of 1179), the same builds in no more time in all (five walkers, 1.1 s).
BUILD_SLICE_STEPS = 1000
# The warm-up's period is measured on its last third (>= 14 cycles of the 43 that a 2 s cycle's run
# holds): the same figures as the whole run's (the last 6 crossings decide them), with a third of
# the memory and time; any doubt (a runaway before it, too few crossings in it) measures it all.
MEASURED_SHARE = 3
_NO_FEED = np.zeros((N_LEGS, 2))
_T = TypeVar("_T")

# A build's generator: it yields between slices and returns what it built.
Build = Generator[None, None, "tuple[Walker, WalkerState]"]


@dataclass(frozen=True)
class WalkerState:
    """Everything that changes from tick to tick.

    Attributes
    ----------
    t : s.  cpg : (6, 4) oscillator states.  mapper : the mapping's state.
    q : (6, 4) rad, commanded joint angles.  target : (6, 3) m, body-frame foot targets.
    """

    t: float
    cpg: np.ndarray
    mapper: MapperState
    q: np.ndarray
    target: np.ndarray


class Tick(NamedTuple):
    """What one tick computed (all body frame, SI); a named tuple, cheap to make every tick.

    Attributes
    ----------
    t : s, the tick's time.  y : (6,) CPG outputs.  swing : (6,) bool.
    q : (6, 4) rad, the joint angles at ``t``.  qdot : (6, 4) rad/s, the velocity applied.
    foot : (6, 3) m, where ``q`` puts the feet.  target : (6, 3) m.  error : (6, 3) m.
    saturated : (6,) bool, a velocity or position limit acted.
    unreachable : (6,) bool, the target is farther than the leg can reach.
    invalid : (6,) bool, the target was not finite (the leg was held).
    """

    t: float
    y: np.ndarray
    swing: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    foot: np.ndarray
    target: np.ndarray
    error: np.ndarray
    saturated: np.ndarray
    unreachable: np.ndarray
    invalid: np.ndarray


@dataclass(frozen=True)
class Walker:
    """A configured walking controller.

    Build one with :meth:`create`, which runs the CPG to its settled cycle and
    calibrates the mapping from it.
    """

    robot: Robot
    network: CPGNetwork
    mapping: MappingParams
    tracking: TrackingParams
    calibration: Calibration
    feet0: np.ndarray
    stroke: np.ndarray
    cpg_dt: float = DEFAULT_DT_S
    substeps: int = 10
    reach_m: float = field(default=0.0)
    # Derived in __post_init__: what the compiled tick reads, and the stroke's ends.
    consts: TickConstants = field(init=False, repr=False, compare=False)
    # consts, feet0 and the strokes' centring packed in one array (:func:`.tick_pack.pack_constants`)
    packed: np.ndarray = field(init=False, repr=False, compare=False)
    _aep_pep: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False, compare=False)

    @classmethod
    def create(
        cls,
        robot: Robot,
        network: CPGNetwork,
        duty_factor: float,
        mapping: MappingParams,
        tracking: TrackingParams,
        x0: np.ndarray | None = None,
        feet0: np.ndarray | None = None,
        q0: np.ndarray | None = None,
        cpg_dt: float = DEFAULT_DT_S,
        align_leg: int | None = None,
        lifted: int | None = None,
    ) -> tuple[Walker, WalkerState]:
        """A walker and its first state, standing, with the CPG settled (:meth:`create_steps`, at once)."""
        return finish(
            cls.create_steps(robot, network, duty_factor, mapping, tracking, x0, feet0, q0, cpg_dt, align_leg, lifted)
        )

    @classmethod
    def create_steps(
        cls,
        robot: Robot,
        network: CPGNetwork,
        duty_factor: float,
        mapping: MappingParams,
        tracking: TrackingParams,
        x0: np.ndarray | None = None,
        feet0: np.ndarray | None = None,
        q0: np.ndarray | None = None,
        cpg_dt: float = DEFAULT_DT_S,
        align_leg: int | None = None,
        lifted: int | None = None,
    ) -> Build:
        """A walker and its first state, standing, with the CPG settled, built in slices: a
        generator that yields after each :data:`BUILD_SLICE_STEPS` CPG steps and returns them.

        Parameters
        ----------
        duty_factor : the gait's designed duty factor.
        x0 : (6, 4) CPG initial state before the warm-up (default Table 5.1's).
        feet0 : (6, 3) m, P_0 of eq. 4.1 (default: the feet at the stand pose).
        q0 : (6, 4) rad, the joint angles to start from (default: the stand pose).
        align_leg : start at this leg's swing onset (the thesis's one-cycle plots).
        lifted : the most legs in the air at once (default: those ``duty_factor`` lifts).
        """
        # The CPG steps at most cpg_dt, a whole number of times per tick.
        substeps = int(np.ceil(tracking.dt / cpg_dt - 1e-9))
        cpg_dt = tracking.dt / substeps
        warm = yield from _warm_up(
            network, run_length_s(network.params, WARMUP_CYCLES), initial_state(N_LEGS) if x0 is None else x0, cpg_dt
        )
        osc = warm.osc
        if not osc.oscillates:
            raise NotOscillatingError(f"the CPG cannot drive a walk: {osc.reason}")
        n_cycle = int(round(osc.period_s / cpg_dt))
        cal = calibrate(warm.y_end[-n_cycle:], osc.period_s, duty_factor, mapping, lifted)
        q_start = standing_q(robot) if q0 is None else np.array(q0, dtype=float)
        f0 = foot_positions(robot, q_start) if feet0 is None else np.asarray(feet0, dtype=float)
        x = warm.final_state
        if align_leg is not None:
            x = _run_to_onset(network, x, cpg_dt, align_leg, cal.threshold[align_leg], n_cycle)
        walker = cls(
            robot=robot,
            network=network,
            mapping=mapping,
            tracking=tracking,
            calibration=cal,
            feet0=f0,
            stroke=strokes(mapping, f0, cal.stance_s),
            cpg_dt=cpg_dt,
            substeps=substeps,
            reach_m=max_reach_m(robot),
        )
        y0 = output(x)
        state = WalkerState(t=0.0, cpg=x, mapper=initial_mapper_state(0.0, y0), q=q_start, target=f0.copy())
        if align_leg is not None:  # the aligned leg's onset is this very instant
            state = _start_swing(walker, state, align_leg, y0)
        return walker, state

    def __post_init__(self) -> None:
        object.__setattr__(self, "feet0", _plain(self.feet0))  # the compiled kernel's array types
        object.__setattr__(self, "stroke", _plain(self.stroke))
        cal, m, tr, rb = self.calibration, self.mapping, self.tracking, self.robot
        aep, pep = self.stroke_ends(self.stroke)
        consts = TickConstants(
            W=np.array(self.network.weights, dtype=float),
            P=np.array(self.network.rows, dtype=float),
            cpg_dt=float(self.cpg_dt),
            substeps=int(self.substeps),
            thr=np.array(cal.threshold, dtype=float),
            lift=np.asarray(m.lift_gain_m * cal.lift_scale, dtype=float),
            swing_s=np.array(cal.swing_s, dtype=float),
            stance_s=np.array(cal.stance_s, dtype=float),
            max_lifted=int(cal.max_lifted),
            cosine=m.swing_profile == "cosine",
            law=LAW_CODES[tr.law],
            K=np.array(tr.k, dtype=float),
            k0=float(tr.k0),
            eps=float(tr.dls_epsilon_m),
            lam=float(tr.dls_lambda_m),
            dt=float(tr.dt),
            lower=np.asarray(rb.lower, dtype=float),
            upper=np.asarray(rb.upper, dtype=float),
            vmax=np.asarray(rb.velocity_limit, dtype=float),
            dh=np.array([[r.d_m, r.a_m, r.alpha_rad] for r in rb.dh], dtype=float),
            mount_rot=np.asarray(rb.mount_rot, dtype=float),
            mount_xyz=np.asarray(rb.mount_xyz, dtype=float),
            reach=float(self.reach_m),
        )
        object.__setattr__(self, "consts", consts)
        object.__setattr__(self, "packed", pack_constants(consts, self.feet0, bool(m.centred)))
        object.__setattr__(self, "_aep_pep", (aep, pep))

    def cpg_kernel(self, *args: object) -> np.ndarray:
        """:func:`tick_kernel` through its compiled entry point once its types are known: the
        dispatcher's type inference of the two named structures costs more than the tick."""
        x: np.ndarray = self._compiled("_entry", tick_kernel, args)
        return x

    def packed_kernel(self, *args: object) -> float:
        """:func:`~.tick_pack.packed_tick_kernel` (the lean tick on this walker's :attr:`packed`
        constants and a controller's packed state) through its compiled entry point, as :meth:`cpg_kernel`."""
        rate: float = self._compiled("_packed_entry", packed_tick_kernel, args)
        return rate

    def _compiled(self, key: str, kernel: Any, args: tuple[object, ...]) -> Any:
        """``kernel(*args)``; the first call finds its compiled overload for these argument
        types, kept under ``key`` for the later calls (whose types are the same: this walker's)."""
        entry = self.__dict__.get(key)
        if entry is None:
            out = kernel(*args)
            object.__setattr__(self, key, kernel.get_overload(tuple(numba.typeof(a) for a in args)))
            return out
        return entry(*args)

    def feet(self, q: np.ndarray) -> np.ndarray:
        """(6, 3) m, body-frame feet at joint angles ``q`` (6, 4) (compiled forward kinematics)."""
        c = self.consts
        return feet_kernel(
            c.dh, self.robot.mount_rot, self.robot.mount_xyz, np.asarray(q, dtype=float), np.empty((N_LEGS, 3))
        )

    def stroke_ends(self, stroke: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """AEP and PEP offsets (6, 3) of a stroke."""
        if self.mapping.centred:
            return 0.5 * stroke, -0.5 * stroke
        return stroke, np.zeros_like(stroke)

    def tick(
        self,
        state: WalkerState,
        feet0: np.ndarray | None = None,
        feed: np.ndarray | None = None,
        stroke: np.ndarray | None = None,
    ) -> tuple[WalkerState, Tick]:
        """One control tick: advance the CPG by ``tracking.dt``, map, track (compiled).

        Feedback may override, for this tick: ``feet0`` (6, 3), P_0 of eq. 4.1 (attitude
        and terrain feedback move it); ``feed`` (6, 2), the CPG's feed input (eq. 3.2);
        ``stroke`` (6, 3), AEP - PEP (heading feedback turns it).
        """
        m, tr = state.mapper, self.tracking
        aep, pep = self._aep_pep if stroke is None else self.stroke_ends(np.asarray(stroke, dtype=float))
        buf = TickBuffers(
            swing=m.swing.copy(),
            phase_start=m.phase_start_s.copy(),
            start_off=m.start_offset.copy(),
            offset=m.offset.copy(),
            y_prev=m.y_prev.copy(),
            q=state.q.copy(),
            target=state.target.copy(),
            foot=np.empty((N_LEGS, 3)),
            err=np.empty((N_LEGS, 3)),
            qdot=np.empty((N_LEGS, state.q.shape[1])),
            flags=np.zeros((N_LEGS, N_FLAGS), dtype=np.bool_),  # the FLAG_* columns
            y_now=np.empty(N_LEGS),
        )
        x = self.cpg_kernel(
            _plain(state.cpg),
            self.consts,
            buf,
            float(state.t),
            self.feet0 if feet0 is None else _plain(feet0),
            _plain(aep),
            _plain(pep),
            _NO_FEED if feed is None else _plain(feed),
        )
        t_next = state.t + tr.dt
        mapper = MapperState(
            t=t_next,
            swing=buf.swing,
            phase_start_s=buf.phase_start,
            start_offset=buf.start_off,
            offset=buf.offset,
            y_prev=buf.y_prev,
        )
        flags = buf.flags
        tick = Tick(
            t=state.t,
            y=buf.y_now,
            swing=m.swing,
            q=state.q,
            qdot=buf.qdot,
            foot=buf.foot,
            target=state.target,
            error=buf.err,
            saturated=flags[:, FLAG_SATURATED],
            unreachable=flags[:, FLAG_UNREACHABLE],
            invalid=flags[:, FLAG_INVALID],
        )
        return WalkerState(t=t_next, cpg=x, mapper=mapper, q=buf.q, target=buf.target), tick

    def tick_reference(
        self,
        state: WalkerState,
        feet0: np.ndarray | None = None,
        feed: np.ndarray | None = None,
        stroke: np.ndarray | None = None,
    ) -> tuple[WalkerState, Tick]:
        """:meth:`tick` written plainly with numpy, leg by leg (the kernel's reference)."""
        dt = self.tracking.dt
        foot = foot_positions(self.robot, state.q)
        jac = foot_jacobians(self.robot, state.q)
        x = state.cpg
        for _ in range(self.substeps):
            x = self.network.step(x, self.cpg_dt, feed=feed)
        t_next = state.t + dt
        y_next = output(x)
        mapper = map_step(
            self.mapping, self.calibration, self.stroke if stroke is None else stroke, state.mapper, y_next, t_next
        )
        target_next = (self.feet0 if feet0 is None else feet0) + mapper.offset
        error = state.target - foot
        valid = np.all(np.isfinite(state.target), axis=1) & np.all(np.isfinite(target_next), axis=1)
        pd_dot = np.where(valid[:, None], (target_next - state.target) / dt, 0.0)
        primary, secondary = joint_velocity(self.tracking, jac, np.where(valid[:, None], error, 0.0), pd_dot, state.q)
        q_next, lim = limited_step(
            state.q, primary, secondary, dt, self.robot.lower, self.robot.upper, self.robot.velocity_limit, valid
        )
        applied = (q_next - state.q) / dt
        reach = np.linalg.norm(state.target - self.robot.mount_xyz, axis=1)
        tick = Tick(
            t=state.t,
            y=output(state.cpg),
            swing=state.mapper.swing,
            q=state.q,
            qdot=applied,
            foot=foot,
            target=state.target,
            error=error,
            saturated=lim.saturated,
            unreachable=~(reach <= self.reach_m),
            invalid=lim.invalid_target,
        )
        return WalkerState(t=t_next, cpg=x, mapper=mapper, q=q_next, target=target_next), tick


def finish(build: Generator[None, None, _T]) -> _T:
    """Run a build generator (:meth:`Walker.create_steps`, :func:`make_walker_steps`) to its end."""
    while True:
        try:
            next(build)
        except StopIteration as done:
            return done.value


@dataclass(frozen=True)
class _WarmUp:
    """What a walker needs of its CPG's warm-up: the oscillation measured on leg 0, the last rows
    of the outputs (at least one measured cycle), and the final state."""

    osc: Oscillation
    y_end: np.ndarray
    final_state: np.ndarray


def _warm_up(network: CPGNetwork, duration_s: float, x0: np.ndarray, dt: float) -> Generator[None, None, _WarmUp]:
    """``simulate(network, duration_s, x0, dt)`` and ``measure_oscillation(t, y[:, 0])`` of it, in
    slices of :data:`BUILD_SLICE_STEPS` steps (a yield after each, and between the steps after
    them): the same numbers, the same oscillation. Only the measured part of leg 0's outputs and
    the last rows of all six are kept (a 100 s cycle's run is 4.3 million steps: ~23 MB, not 206 MB)."""
    n_steps = int(round(duration_s / dt))
    n_rows = n_steps + 1  # the initial state's output, then one a step
    start = n_rows - n_rows // MEASURED_SHARE  # the measured last part
    # a cycle measured on that part is under a sixth of it (6 cycles between its last 7 crossings)
    y0, tail, early_ok, x = yield from _slices(network, n_steps, x0, dt, start, n_rows // MEASURED_SHARE // 6 + 2)
    osc = measure_oscillation(np.arange(start, n_rows) * dt, y0) if early_ok else None
    yield
    if osc is None or not osc.oscillates:  # measure the whole run, as simulate's would be (it says why)
        y0, tail, _, x = yield from _slices(network, n_steps, x0, dt, 0, n_rows // 6 + 2)
        osc = measure_oscillation(np.arange(n_rows) * dt, y0)
        yield
    return _WarmUp(osc=osc, y_end=tail, final_state=x)


def _slices(
    network: CPGNetwork, n_steps: int, x0: np.ndarray, dt: float, start: int, n_tail: int
) -> Generator[None, None, tuple[np.ndarray, np.ndarray, bool, np.ndarray]]:
    """Run ``n_steps`` from ``x0`` a slice at a time: (leg 0's outputs from row ``start`` on, the
    last ``n_tail`` rows of all legs, whether the rows before ``start`` are finite and within
    RUNAWAY_LIMIT, the final state)."""
    n_rows = n_steps + 1
    tail_from = n_rows - n_tail
    leg0: list[np.ndarray] = []
    tail: list[np.ndarray] = []
    early_ok, done, x = True, 0, x0
    while done < n_steps:
        k = min(BUILD_SLICE_STEPS, n_steps - done)
        run = simulate(network, k * dt, x, dt=dt)
        y, row0 = (run.y, 0) if done == 0 else (run.y[1:], done + 1)
        if row0 < start:  # the runaway check of the rows before the measured part
            early = y[: start - row0, 0]
            early_ok = early_ok and bool(np.all(np.isfinite(early)) and np.max(np.abs(early)) <= RUNAWAY_LIMIT)
        if row0 + len(y) > start:
            leg0.append(y[max(0, start - row0) :, 0].copy())
        if row0 + len(y) > tail_from:
            tail.append(y[max(0, tail_from - row0) :].copy())
        x = run.final_state
        done += k
        yield
    y0 = np.concatenate(leg0)
    yield
    return y0, np.concatenate(tail), early_ok, x


def _plain(a: npt.ArrayLike) -> np.ndarray:
    """``a`` as a writable, C-ordered float64 array (the kernel's compiled types), copied only if need be."""
    if isinstance(a, np.ndarray) and a.dtype == np.float64 and a.flags.c_contiguous and a.flags.writeable:
        return a
    return np.array(a, dtype=np.float64, order="C")


def _run_to_onset(
    network: CPGNetwork, x: np.ndarray, dt: float, leg: int, threshold: float, max_steps: int
) -> np.ndarray:
    """Step the CPG until ``leg``'s output crosses ``threshold`` upwards."""
    y_prev = output(x)[leg]
    for _ in range(2 * max_steps):
        x_new = network.step(x, dt)
        y = output(x_new)[leg]
        if y_prev <= threshold < y:
            return x_new
        x, y_prev = x_new, y
    raise NotOscillatingError(f"leg {leg} never crossed its swing threshold {threshold:.3g}")


def _start_swing(walker: Walker, state: WalkerState, leg: int, y0: np.ndarray) -> WalkerState:
    m = state.mapper
    swing = m.swing.copy()
    swing[leg] = True
    y_prev = m.y_prev.copy()
    y_prev[leg] = walker.calibration.threshold[leg]
    mapper = MapperState(
        t=m.t, swing=swing, phase_start_s=m.phase_start_s, start_offset=m.start_offset, offset=m.offset, y_prev=y_prev
    )
    return WalkerState(t=state.t, cpg=state.cpg, mapper=mapper, q=state.q, target=state.target)


@dataclass(frozen=True)
class WalkLog:
    """A recorded walk: every :class:`Tick` field stacked over time (leading axis T)."""

    t: np.ndarray
    y: np.ndarray
    swing: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    foot: np.ndarray
    target: np.ndarray
    error: np.ndarray
    saturated: np.ndarray
    unreachable: np.ndarray
    invalid: np.ndarray

    @classmethod
    def stack(cls, ticks: Sequence[Tick | TickView]) -> WalkLog:
        names = cls.__dataclass_fields__.keys()
        return cls(**{k: np.array([getattr(tk, k) for tk in ticks]) for k in names})


def run_ticks(
    walker: Walker, state: WalkerState, n_ticks: int, on_tick: Callable[[Tick], None] | None = None
) -> tuple[WalkerState, WalkLog]:
    """``n_ticks`` ticks of ``walker`` alone, no backend (:func:`hexcpg.io.loop.run` is the loop of a
    walk); ``on_tick`` sees each one as it happens (telemetry)."""
    ticks = []
    for _ in range(n_ticks):
        state, tk = walker.tick(state)
        ticks.append(tk)
        if on_tick is not None:
            on_tick(tk)
    return state, WalkLog.stack(ticks)


def walk_mapping(preset: str, robot: Robot | None = None, **changes) -> MappingParams:
    """The mapping of a walk preset; "default" lifts :data:`DEFAULT_LIFT_GAIN_M`.

    For a ``robot`` the preset's stroke and lift are scaled by
    :func:`hexcpg.locomotion.scaling.stroke_scale` (1 for the thesis robot); ``changes``
    given here are taken as they are.
    """
    scale = 1.0 if robot is None else stroke_scale(robot)
    preset_lift = DEFAULT_LIFT_GAIN_M if preset == "default" else mapping_preset(preset).lift_gain_m
    changes.setdefault("lift_gain_m", preset_lift * scale)
    changes.setdefault("step_length_m", mapping_preset(preset).step_length_m * scale)
    return mapping_preset(preset, **changes)


def make_walker(
    gait: str,
    preset: str = "default",
    law: str = "pinv",
    control_hz: float = DEFAULT_CONTROL_HZ,
    mapping: MappingParams | None = None,
    robot: Robot | None = None,
    x0: np.ndarray | None = None,
    period_s: float | None = None,
    duty_factor: float | None = None,
    coupling: Coupling | None = None,
    q_stand: np.ndarray | None = None,
) -> tuple[Walker, WalkerState]:
    """A walker (and its first state) for a named gait and preset.

    ``period_s`` s: the CPG cycle, the preset's network slowed or sped up to it (default: the
    preset's own cycle). ``duty_factor``: the share of the cycle on the ground, at least the
    gait's design (default: the design); a whole group still swings together. ``coupling``: the
    network's kernel (default: the design's). ``q_stand`` (6, n) rad: the pose the walk starts
    from, whose feet are P_0 (default: the robot's stand).
    """
    return finish(
        make_walker_steps(gait, preset, law, control_hz, mapping, robot, x0, period_s, duty_factor, coupling, q_stand)
    )


def make_walker_steps(
    gait: str,
    preset: str = "default",
    law: str = "pinv",
    control_hz: float = DEFAULT_CONTROL_HZ,
    mapping: MappingParams | None = None,
    robot: Robot | None = None,
    x0: np.ndarray | None = None,
    period_s: float | None = None,
    duty_factor: float | None = None,
    coupling: Coupling | None = None,
    q_stand: np.ndarray | None = None,
    base: Walker | None = None,
) -> Build:
    """:func:`make_walker` in slices (a generator: a yield after each, the walker and its state
    returned). ``base``: the walker these arguments give with ``period_s=None``, when it was built
    already (a new period then needs one warm-up, not two: the same walker)."""
    if not np.isfinite(control_hz) or control_hz <= 0:
        raise ParameterError("control_hz", control_hz, "> 0 Hz")
    robot = robot or load_robot()
    spec = gait_spec(gait, preset)
    duty = spec.duty_factor if duty_factor is None else float(duty_factor)
    lifted = designed_lifted(spec.duty_factor)
    tracking = TrackingParams(law=law, dt=1.0 / control_hz)
    mapping = mapping or walk_mapping(preset, robot)
    if base is None or period_s is None:
        net = gait_network(gait, preset, coupling=coupling)
        walker, state = yield from Walker.create_steps(
            robot, net, duty, mapping, tracking, x0=x0, q0=q_stand, lifted=lifted
        )
        if period_s is None:
            return walker, state
        base = walker
    net = base.network.with_period_scale(period_s / base.calibration.period_s)
    return (yield from Walker.create_steps(robot, net, duty, mapping, tracking, x0=x0, q0=q_stand, lifted=lifted))
