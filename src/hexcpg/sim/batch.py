"""Many walks in one process: N robots, each with its own ``MjData``, ticked together.

:func:`simulate_batch` walks N configurations at once. Each tick, one compiled call
(:func:`_batch_tick`) does for every robot what the one loop's tick does on the MuJoCo
backend with a plain walk: the servo and IMU readings (:func:`~.backend.sense_kernel`,
:func:`~.sensors.imu_sample_kernel`), the controller's tick (the heading hold, the stroke's
ends and :func:`~hexcpg.locomotion.tick_kernel.tick_kernel`), the command's checks
(:func:`~.backend.command_kernel`), the ground-truth record (:func:`~.backend.truth_kernel`),
the actuators' power (:class:`~.run.ActuatorWork`) and the fall test (:class:`~.run.GroundTruth`);
then every robot's physics steps (``mj_step`` releases the GIL: ``threads`` > 1 steps them in a
thread pool). The kernels are those of the one loop, called in the same order on the same
numbers, so each walk is the walk :func:`~.run.simulate_walk` makes of its configuration and seed
(``tests/test_sim_batch.py`` holds them equal to 1e-9), with no Python per joint or per robot in
the tick but the physics call.

Walks of one scene, control period and stand (the seeds of one configuration, on flat ground or a
slope) settle onto the ground once: the others start from that state (:meth:`~.backend.MujocoBackend.start_as`),
as they share one compiled model and, where their configuration is the same, one walker.

Only a plain walk ticks without Python (:meth:`~hexcpg.locomotion.controller.Controller.lean`:
no attitude or touch feedback, no schedule, no video); any other configuration is walked by
:func:`~.run.simulate_walk` beside the batch, so every configuration gets its result.

The MjData arrays are reached through their addresses (a table of ints, read once), which stay
valid while the backends live: :func:`simulate_batch` keeps them to the end.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any, NamedTuple

import mujoco
import numba
import numpy as np
from numba import types
from numba.extending import intrinsic

from ..errors import HexcpgError, ParameterError
from ..io.loop import RunResult
from ..legs import N_LEGS
from ..locomotion.config import WalkConfig
from ..locomotion.controller import Controller, LeanTick
from ..locomotion.feedback import HEADING_MAX_RATE_RAD_S
from ..locomotion.tick_pack import C_N_JOINTS, PackedTick, packed_tick_kernel, unpack_buffers
from ..robot import Robot, load_robot
from .backend import MujocoBackend, command_kernel, sense_kernel, truth_kernel
from .model import Terrain, build_model, parse_terrain, standing_height_m
from .run import (
    FALL_HEIGHT_FRACTION,
    FALL_TILT_DEG,
    ActuatorWork,
    SimConfig,
    SimLog,
    SimResult,
    WalkRef,
    measure,
    simulate_walk,
)
from .sensors import IMU_TIME_TOL_S, imu_sample_kernel

# Columns of the address table: each robot's MjData arrays (float64, C order).
QPOS, FORCE, VEL, CTRL, XPOS, XMAT, COM, SITE_XPOS, SITE_XMAT, SENSORDATA = range(10)
N_VIEWS = 10
RUNNING, FELL, BAD_COMMAND = 0, 1, 2  # a robot's status after a tick
BatchItem = SimResult | HexcpgError  # a walk's result, or why it has none


@intrinsic
def _f64_ptr(typingctx, address):
    """An int64 address as a float64 pointer (for numba.carray)."""
    sig = types.CPointer(types.float64)(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.float64)))

    return sig, codegen


@numba.njit(cache=True, inline="always")
def _view(addr, dims, i, which):
    """Robot ``i``'s MjData array ``which`` as a (rows, cols) view."""
    ptr = _f64_ptr(addr[i, which])  # type: ignore[call-arg, var-annotated]
    return numba.carray(ptr, (dims[i, 2 * which], dims[i, 2 * which + 1]))


# Element by element: an array assigned to a slice compiles numba's shape-mismatch message (its
# string formatting), which cost ~25 s of _batch_tick's ~60 s cold compile (as sim.run._record_row).
@numba.njit(cache=True, inline="always")
def _put1(dst, src):
    for a in range(src.shape[0]):
        dst[a] = src[a]


@numba.njit(cache=True, inline="always")
def _put2(dst, src):
    for a in range(src.shape[0]):
        for b in range(src.shape[1]):
            dst[a, b] = src[a, b]


@numba.njit(cache=True)
def _batch_tick(k, live, times, addr, dims, lay, st, imu, rec, status):
    """Tick ``k`` of every live robot (see the module's docstring); ``status`` says how it went."""
    F0 = np.zeros((lay.zero.shape[0], 2))
    rpy_true = np.empty(3)
    for i in range(live.shape[0]):
        if not live[i]:
            continue
        yaw = _read(k, i, times, addr, dims, lay, imu, rec, rpy_true)
        # -- the controller's lean tick (Controller.step without feedback but the heading hold) --
        if k == 0:
            st.yaw_ref[i] = yaw  # feedback_init: the heading the IMU reads at the start
        cf, bf, bb = st.consts[i], st.floats[i], st.bools[i]
        # (packed_tick_kernel refuses constants of another layout than the one compiled here, as a
        # cache of this kernel from before tick_pack.py changed would meet: nothing is commanded)
        b, _, _, _ = unpack_buffers(int(cf[C_N_JOINTS]), bf, bb)
        _put1(rec.swing[i, k], b.swing)
        packed_tick_kernel(
            cf, bf, bb, st.stroke[i], F0, st.t[i], yaw, st.yaw_ref[i], st.yaw_rate[i], st.heading[i],
            st.heading_gain[i], HEADING_MAX_RATE_RAD_S,
        )  # fmt: skip
        st.yaw_ref[i] = st.yaw_ref[i] + st.yaw_rate[i] * st.dt[i]
        st.t[i] += st.dt[i]
        _put2(rec.q_cmd[i, k], b.q)
        # -- the command: checked, quantised, into ctrl (nothing is sent if a joint is bad) --
        ctrl = _view(addr, dims, i, CTRL)[0]
        if command_kernel(b.q, lay.lo, lay.hi, lay.zero, lay.res, ctrl, lay.act, st.last_command[i]) >= 0:
            status[i] = BAD_COMMAND
            continue
        if _observe(k, i, addr, dims, lay, st, rec):
            status[i] = FELL


@numba.njit(cache=True, inline="always")
def _read(k, i, times, addr, dims, lay, imu, rec, rpy_true):
    """Robot ``i``'s servos into its record, then its IMU (sample and hold on its grid, as
    ImuSampler.read); returns the IMU's yaw."""
    force = _view(addr, dims, i, FORCE)[0]
    sense_kernel(
        _view(addr, dims, i, QPOS)[0],
        lay.qadr,
        lay.zero,
        lay.res,
        force,
        lay.act,
        rec.q_meas[i, k],
        rec.load[i, k],
        _view(addr, dims, i, SITE_XMAT),
        lay.imu_site,
        rpy_true,
    )
    t_rel = times[i] - imu.t_start[i]
    due = imu.k[i] < 0
    if due:
        imu.t0[i], kk = t_rel, 0
    else:
        kk = math.floor((t_rel - imu.t0[i] + IMU_TIME_TOL_S) * imu.rate[i])
        due = kk > imu.k[i]
    if due:
        imu.k[i] = kk
        noise = imu.noise[i, imu.drawn[i]]
        imu_sample_kernel(rpy_true, imu.bias[i], noise, imu.std[i], imu.res[i], imu.steps[i], imu.reading[i])
        imu.drawn[i] += 1
    _put1(rec.imu_rpy[i, k], imu.reading[i])
    return imu.reading[i, 2]


@numba.njit(cache=True, inline="always")
def _observe(k, i, addr, dims, lay, st, rec):
    """The observers of robot ``i``'s tick: the actuators' power (ActuatorWork), the ground truth
    and the fall test (GroundTruth); True where it fell."""
    force, vel = _view(addr, dims, i, FORCE)[0], _view(addr, dims, i, VEL)[0]
    p = 0.0
    for a in range(force.shape[0]):
        p += max(force[a] * vel[a], 0.0)
    rec.power[i, k] = p
    truth_kernel(
        _view(addr, dims, i, XPOS),
        _view(addr, dims, i, XMAT),
        _view(addr, dims, i, COM),
        _view(addr, dims, i, SITE_XPOS),
        _view(addr, dims, i, SENSORDATA)[0],
        lay.base,
        lay.foot_site,
        lay.touch,
        k,
        rec.base_pos[i],
        rec.rpy[i],
        rec.com[i],
        rec.foot_pos[i],
        rec.contact[i],
    )
    rec.t[i, k] = k * st.dt[i]
    x, y, z = rec.base_pos[i, k, 0], rec.base_pos[i, k, 1], rec.base_pos[i, k, 2]
    ground = (math.cos(st.slope_dir[i]) * x + math.sin(st.slope_dir[i]) * y) * math.tan(st.slope[i])
    height = z - (ground if st.sloped[i] else 0.0)
    tilt = math.cos(rec.rpy[i, k, 0]) * math.cos(rec.rpy[i, k, 1])
    return height < st.fall_height[i] or tilt < st.fall_cos


class _Layout(NamedTuple):
    qadr: np.ndarray
    act: np.ndarray
    zero: np.ndarray
    res: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    base: int
    imu_site: int
    foot_site: np.ndarray
    touch: np.ndarray


class _State(NamedTuple):
    """The batch's controllers (their packed constants and tick states, stacked: LeanTick's
    constants and packed) and what else a lean tick reads or keeps: the tick dt s, the walk's clock,
    the stroke, the heading hold, the terrain's slope."""

    consts: np.ndarray
    floats: np.ndarray
    bools: np.ndarray
    dt: np.ndarray
    t: np.ndarray
    stroke: np.ndarray
    yaw_rate: np.ndarray
    heading: np.ndarray
    heading_gain: np.ndarray
    yaw_ref: np.ndarray
    last_command: np.ndarray
    sloped: np.ndarray
    slope: np.ndarray
    slope_dir: np.ndarray
    fall_height: np.ndarray
    fall_cos: float


class _Imu(NamedTuple):
    """Each robot's IMU: its constants, its sample-and-hold state and its noise, drawn ahead."""

    bias: np.ndarray
    std: np.ndarray
    res: np.ndarray
    steps: np.ndarray
    rate: np.ndarray
    t_start: np.ndarray
    t0: np.ndarray
    k: np.ndarray
    reading: np.ndarray
    noise: np.ndarray
    drawn: np.ndarray


class _Records(NamedTuple):
    """What GroundTruth and ActuatorWork record, for every robot and tick: (N, T, ...)."""

    t: np.ndarray
    base_pos: np.ndarray
    rpy: np.ndarray
    imu_rpy: np.ndarray
    com: np.ndarray
    foot_pos: np.ndarray
    contact: np.ndarray
    swing: np.ndarray
    load: np.ndarray
    q_cmd: np.ndarray
    q_meas: np.ndarray
    power: np.ndarray


class _Walk(NamedTuple):
    position: int
    cfg: SimConfig
    controller: Controller
    lean: LeanTick


def _batchable(cfg: SimConfig) -> bool:
    """Whether the walk's backend is the plain one (no video frames, no servo profile) and its
    commands the walk's own (no sag compensation: a tick of Python)."""
    return cfg.video_fps is None and getattr(cfg, "servo_profile", None) is None and not cfg.walk.sag_compensation


def _single(cfg: SimConfig, robot: Robot, actuator_work: bool) -> BatchItem:
    try:
        return simulate_walk(cfg, robot, probes=[ActuatorWork] if actuator_work else [])
    except HexcpgError as exc:
        return exc


def simulate_batch(
    cfgs: Sequence[SimConfig], robot: Robot | None = None, actuator_work: bool = False, threads: int = 1
) -> list[BatchItem]:
    """Walk every configuration of ``cfgs`` in MuJoCo, the plain ones ticked together.

    Returns, in the order given, each walk's :class:`~.run.SimResult` (``actuator_work``: its
    :class:`~.run.ActuatorWork` in ``probes``, as ``simulate_walk(..., probes=[ActuatorWork])``
    gives it) or the :class:`~hexcpg.errors.HexcpgError` that :func:`~.run.simulate_walk` would
    raise (unstable physics, a command out of the joints' limits, a walk too short to measure).
    ``threads`` > 1 steps the robots' physics in that many threads.
    """
    if int(threads) != threads or threads < 1:
        raise ParameterError("threads", threads, "a whole number >= 1")
    robot = robot or load_robot()
    out: list[BatchItem | None] = [None] * len(cfgs)
    walks = []
    # walks of one configuration (an optimiser's seeds) share one controller: the batch only reads it
    # (its lean tick's state is stacked, a copy for each walk), and its walker is built once
    made: dict[WalkConfig, tuple[Controller, LeanTick | None]] = {}
    for j, cfg in enumerate(cfgs):
        if not _batchable(cfg):
            out[j] = _single(cfg, robot, actuator_work)
            continue
        if cfg.walk not in made:
            controller = Controller(cfg.walk, robot)
            made[cfg.walk] = (controller, controller.lean())
        controller, lean = made[cfg.walk]
        if lean is None:
            out[j] = _single(cfg, robot, actuator_work)
        else:
            walks.append(_Walk(j, cfg, controller, lean))
    if walks:
        for w, item in zip(walks, _Batch(walks, robot).run(actuator_work, int(threads))):
            out[w.position] = item
    return [item for item in out if item is not None]


def _stack(rows: Sequence[object], dtype: type | None = None) -> np.ndarray:
    return np.ascontiguousarray(np.stack([np.asarray(r, dtype=dtype) for r in rows]))


class _Batch:
    """The batch's backends, stacked state and records, and its tick-by-tick run."""

    def __init__(self, walks: Sequence[_Walk], robot: Robot):
        self.walks, self.robot = walks, robot
        models: dict[tuple[str, int | None], mujoco.MjModel] = {}
        made = [_scene(robot, w.cfg, models) for w in walks]
        self.backends: list[MujocoBackend] = [b for b, _ in made]
        self.terrains: list[Terrain] = [t for _, t in made]
        self.n_ticks = np.array([int(round(w.cfg.walk.duration_s / w.controller.dt)) for w in walks])
        lay = self.backends[0].layout
        for be in self.backends[1:]:
            other = be.layout
            if not all(np.array_equal(getattr(lay, f), getattr(other, f)) for f in _Layout._fields):
                raise ParameterError("batch", "robot models that differ", "one robot model for the whole batch")
        self.layout = _Layout(*(getattr(lay, f) for f in _Layout._fields))

    def _state(self) -> _State:
        leans = [w.lean for w in self.walks]
        stand = standing_height_m(self.robot)
        return _State(
            consts=_stack([le.constants for le in leans], float),
            floats=_stack([le.packed.floats for le in leans], float),
            bools=_stack([le.packed.bools for le in leans], bool),
            dt=np.array([le.consts.dt for le in leans], dtype=float),
            t=np.array([le.t_s for le in leans], dtype=float),
            stroke=_stack([le.stroke for le in leans], float),
            yaw_rate=np.array([le.yaw_rate_rad_s for le in leans]),
            heading=np.array([le.heading for le in leans]),
            heading_gain=np.array([le.heading_gain for le in leans]),
            yaw_ref=np.zeros(len(leans)),
            last_command=_stack([be.last_command for be in self.backends], float),
            sloped=np.array([t.kind == "slope" for t in self.terrains]),
            slope=np.array([t.slope_rad if t.kind == "slope" else 0.0 for t in self.terrains]),
            slope_dir=np.array([t.direction_rad if t.kind == "slope" else 0.0 for t in self.terrains]),
            fall_height=np.full(len(leans), FALL_HEIGHT_FRACTION * stand),
            fall_cos=math.cos(math.radians(FALL_TILT_DEG)),
        )

    def _imu(self) -> _Imu:
        """The IMUs the started backends drew (bias, then one normal draw of 3 per sample, from the
        backend's own generator, which nothing else draws from: so drawn ahead, the same numbers)."""
        rows = []
        T = int(self.n_ticks.max())
        for be in self.backends:
            got = be.imu
            if got is None:  # its start failed: it does not walk
                rows.append((np.zeros(3), np.zeros(3), 0.0, 0, 1.0, 0.0, np.zeros((T, 3))))
                continue
            sampler, t_start = got
            rows.append((*sampler.constants, t_start, sampler.rng.standard_normal((T, 3))))
        return _Imu(
            bias=_stack([r[0] for r in rows], float),
            std=_stack([r[1] for r in rows], float),
            res=np.array([r[2] for r in rows], dtype=float),
            steps=np.array([r[3] for r in rows], dtype=np.int64),
            rate=np.array([r[4] for r in rows], dtype=float),
            t_start=np.array([r[5] for r in rows], dtype=float),
            t0=np.zeros(len(rows)),
            k=np.full(len(rows), -1, dtype=np.int64),
            reading=np.full((len(rows), 3), np.nan),
            noise=_stack([r[6] for r in rows], float),
            drawn=np.zeros(len(rows), dtype=np.int64),
        )

    def _records(self) -> _Records:
        N, T, n = len(self.walks), int(self.n_ticks.max()), self.robot.n_joints
        return _Records(
            t=np.zeros((N, T)),
            base_pos=np.zeros((N, T, 3)),
            rpy=np.zeros((N, T, 3)),
            imu_rpy=np.zeros((N, T, 3)),
            com=np.zeros((N, T, 3)),
            foot_pos=np.zeros((N, T, N_LEGS, 3)),
            contact=np.zeros((N, T, N_LEGS), dtype=bool),
            swing=np.zeros((N, T, N_LEGS), dtype=bool),
            load=np.zeros((N, T, N_LEGS, n)),
            q_cmd=np.zeros((N, T, N_LEGS, n)),
            q_meas=np.zeros((N, T, N_LEGS, n)),
            power=np.zeros((N, T)),
        )

    def _addresses(self) -> tuple[np.ndarray, np.ndarray]:
        """Each robot's MjData arrays: their addresses, and (rows, cols) of each."""
        addr = np.zeros((len(self.backends), N_VIEWS), dtype=np.int64)
        dims = np.zeros((len(self.backends), 2 * N_VIEWS), dtype=np.int64)
        for i, be in enumerate(self.backends):
            d = be.data
            views = (
                d.qpos, d.actuator_force, d.actuator_velocity, d.ctrl, d.xpos, d.xmat, d.subtree_com,
                d.site_xpos, d.site_xmat, d.sensordata,
            )  # fmt: skip
            for j, v in enumerate(views):
                if v.dtype != np.float64 or not v.flags.c_contiguous:
                    raise ParameterError("MjData array", v.dtype, "float64 in C order")
                a = v.reshape(1, -1) if v.ndim == 1 else v
                addr[i, j] = a.ctypes.data
                dims[i, 2 * j : 2 * j + 2] = a.shape
        return addr, dims

    def run(self, actuator_work: bool, threads: int) -> list[BatchItem]:
        """Walk the batch: start every robot, tick them together, stop each at the stand."""
        N = len(self.walks)
        live = np.ones(N, dtype=bool)
        errors: dict[int, HexcpgError] = {}
        # a scene (its model), control period and stand settle once
        settled: dict[tuple[int, float, bytes], MujocoBackend] = {}
        for i, (be, w) in enumerate(zip(self.backends, self.walks)):
            stand = np.asarray(w.controller.q_stand, dtype=float)
            key = (id(be.model), be.dt_s, stand.tobytes())
            try:
                if key in settled:
                    be.start_as(stand, settled[key])
                else:
                    be.start(stand)
                    settled[key] = be
            except HexcpgError as exc:  # the drop onto the ground went unstable: as the loop, held
                errors[i], live[i] = exc, False
                be.stop(True)
        st, imu, rec = self._state(), self._imu(), self._records()
        addr, dims = self._addresses()
        status = np.zeros(N, dtype=np.int64)
        done = np.where(live, self.n_ticks, 0)  # ticks each walk ran
        # tick by robot, so that a tick's times are one contiguous row whatever the batch's size
        # (a column of (N, T) is contiguous only for N = 1: two compiled kernels, ~30 s each cold)
        starts = np.zeros(rec.t.shape[::-1])
        fell_at: dict[int, float] = {}
        tick = _entry(_batch_tick, (0, live, starts[0], addr, dims, self.layout, st, imu, rec, status))
        pool = ThreadPoolExecutor(threads) if threads > 1 else None
        wall0 = time.perf_counter()
        busy = 0.0
        try:
            for k in range(int(self.n_ticks.max())):
                live &= k < self.n_ticks
                if not live.any():
                    break
                times = starts[k]
                for j in np.flatnonzero(live):
                    times[j] = self.backends[j].data.time
                w0 = time.perf_counter()
                tick(k, live, times, addr, dims, self.layout, st, imu, rec, status)
                busy += time.perf_counter() - w0
                if status.any():
                    self._ended(k, live, status, st, done, errors, fell_at)
                self._physics(live, pool, done, errors, k)
        finally:
            if pool is not None:
                pool.shutdown()
        wall = time.perf_counter() - wall0
        return [
            self._result(
                i, st, rec, starts.T, int(done[i]), errors.get(i), fell_at.get(i), wall / N, busy / N, actuator_work
            )
            for i in range(N)
        ]

    def _ended(
        self,
        k: int,
        live: np.ndarray,
        status: np.ndarray,
        st: _State,
        done: np.ndarray,
        errors: dict[int, HexcpgError],
        fell_at: dict[int, float],
    ) -> None:
        """Robots whose tick ``k`` ended their walk: a fall (the tick counts, as StopRun's does in
        the loop) or a command out of limits (refused as the backend refuses it; the tick does not)."""
        for i in map(int, np.flatnonzero(status)):
            be = self.backends[i]
            if status[i] == FELL:
                done[i], fell_at[i] = k + 1, k * float(st.dt[i])
            else:
                done[i] = k
                try:
                    be.command(self._tick_state(st, i).buffers.q)  # raises what the one loop's backend raises
                except HexcpgError as exc:
                    errors[i] = exc
            status[i], live[i] = RUNNING, False
            self._stop(i, st, hold=False, errors=errors)

    def _tick_state(self, st: _State, i: int) -> PackedTick:
        """Robot ``i``'s controller state in the batch's (views of its rows)."""
        return PackedTick.of(self.robot.n_joints, st.floats[i], st.bools[i])

    def _stop(self, i: int, st: _State, hold: bool, errors: dict[int, HexcpgError]) -> str:
        """Robot ``i`` back at its stand from its last command (or held where its physics failed)."""
        be = self.backends[i]
        be.last_command = st.last_command[i].copy()
        try:
            return be.stop(hold)
        except HexcpgError as exc:  # the way back went unstable: the walk's own error comes first
            errors.setdefault(i, exc)
            return be.stop(True)

    def _physics(
        self,
        live: np.ndarray,
        pool: ThreadPoolExecutor | None,
        done: np.ndarray,
        errors: dict[int, HexcpgError],
        k: int,
    ) -> None:
        """One control period of every live robot's physics (in ``pool``'s threads where given)."""
        idx = np.flatnonzero(live)
        if pool is None:
            failed = [_advance(self.backends[i]) for i in idx]
        else:
            failed = list(pool.map(_advance, [self.backends[i] for i in idx]))
        for i, exc in zip(map(int, idx), failed):
            if exc is not None:
                errors[i], live[i], done[i] = exc, False, k + 1
                self.backends[i].stop(True)

    def _result(
        self,
        i: int,
        st: _State,
        rec: _Records,
        starts: np.ndarray,
        ticks: int,
        error: HexcpgError | None,
        fell_at: float | None,
        wall_s: float,
        busy_s: float,
        actuator_work: bool,
    ) -> BatchItem:
        if error is not None:
            return error
        w, be, dt = self.walks[i], self.backends[i], float(st.dt[i])
        ending = "stand" if fell_at is not None else self._stop(i, st, hold=False, errors={})
        reason = "completed" if fell_at is None else f"fell at {fell_at:.2f} s"
        intervals = np.diff(starts[i, :ticks]) if ticks > 1 else np.array([dt])
        run = RunResult(
            backend=be.name,
            ticks=ticks,
            duration_s=ticks * dt,
            wall_s=wall_s,
            realtime_factor=ticks * dt / wall_s if wall_s > 0 else math.inf,
            rate_hz=1.0 / dt,
            achieved_hz=float(1.0 / np.mean(intervals)),
            jitter_ms=float(np.std(intervals) * 1e3),
            overruns=0,
            reason=reason,
            ending=ending,
            stop_monotonic_s=time.monotonic(),
            interval_ms_max=float(np.max(intervals) * 1e3) if ticks > 1 else 0.0,
            tick_ms=np.zeros(ticks),
            busy_ms=np.full(ticks, busy_s * 1e3 / max(ticks, 1)),
        )
        if ticks < 1 or (ticks < 2 and fell_at is None):  # as simulate_walk
            return ParameterError(
                "walk", f"{ticks} ticks ({reason}, ended at the {ending})", "at least 2 ticks for a measurement"
            )
        log = _log(rec, i, ticks, dt, be.model.nq)
        ref = WalkRef.of(w.controller)
        m = measure(log, dt, self.terrains[i], ref, fell_at)
        m["duration_s"] = len(log.t) * dt
        probes: tuple[ActuatorWork, ...] = ()
        if actuator_work:
            work = ActuatorWork(be, int(self.n_ticks[i]))
            work.power_w[:ticks], work.n = rec.power[i, :ticks], ticks
            probes = (work,)
        return SimResult(
            config=w.cfg,
            realtime_factor=run.realtime_factor,
            controller_share=run.controller_share,
            run=run,
            log=log,
            probes=probes,
            stall_torque_nm=ref.stall_torque_nm,
            **m,
        )


def _scene(
    robot: Robot, cfg: SimConfig, models: dict[tuple[str, int | None], mujoco.MjModel]
) -> tuple[MujocoBackend, Terrain]:
    """:func:`~.run.scene`, with one compiled model for the walks whose scenes are the same (the seed
    shapes only rough ground): MuJoCo only reads a model, and 16 copies of its ~0.9 MB would crowd
    the caches that 16 ``MjData`` of ~50 kB each share."""
    terrain = parse_terrain(cfg.terrain)
    key = (terrain.spec, cfg.seed if terrain.kind == "rough" else None)
    if key not in models:
        models[key] = build_model(robot, terrain, cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    return MujocoBackend(models[key], robot, 1.0 / cfg.walk.control_hz, terrain=terrain, rng=rng), terrain


def _advance(be: MujocoBackend) -> HexcpgError | None:
    try:
        be.advance()
    except HexcpgError as exc:  # SimulationError: the physics went unstable
        return exc
    return None


def _log(rec: _Records, i: int, ticks: int, dt: float, nq: int) -> SimLog:
    """Robot ``i``'s record as GroundTruth.log gives it (the feet's velocities by np.gradient)."""
    arrays = {f: getattr(rec, f)[i, :ticks].copy() for f in _Records._fields if f != "power"}
    fp = arrays["foot_pos"]
    arrays["foot_vel"] = np.gradient(fp, dt, axis=0) if len(fp) > 1 else np.zeros_like(fp)
    return SimLog(frames=np.zeros((0, nq)), **arrays)


def _entry(kernel: Any, args: tuple[object, ...]) -> Any:
    """``kernel``'s compiled entry point for ``args``' types (compiled now if need be): its
    dispatcher's type inference of the named structures costs more than the batch's tick."""
    sig = tuple(numba.typeof(a) for a in args)
    kernel.compile(sig)
    return kernel.get_overload(sig)


__all__ = ["BatchItem", "simulate_batch"]
