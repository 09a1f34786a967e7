"""A walk in MuJoCo, and what it achieves (ground truth).

:func:`simulate_walk` builds the :class:`~hexcpg.locomotion.controller.Controller` and
the :class:`~hexcpg.sim.backend.MujocoBackend` and hands them to the one loop
(:func:`hexcpg.io.loop.run`). :class:`GroundTruth` is an observer of that loop: it
records what only a simulation knows (base pose, contacts, COM), ends the run when the
robot falls, and turns the record into a :class:`SimResult`. :func:`streamed_walk` is
``hexcpg sim``'s walk, with its ``--log`` files and ``--foxglove`` stream.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numba
import numpy as np

from ..errors import ParameterError
from ..io.backend import StopRun
from ..io.loop import CommandSource, Observer, RunResult, run
from ..io.signals import StopRequested, StopSignals
from ..legs import LEG_NAMES, N_LEGS
from ..locomotion.config import WalkConfig
from ..locomotion.controller import Action, Controller, Observation
from ..locomotion.excite import ExciteController
from ..locomotion.touch import (
    THESIS_STALL_TORQUE_NM,
    calibrate_direction_sign,
    touch_accuracy,
    touch_from_direction,
    touch_from_load,
)
from ..robot import Robot, load_robot
from ..servos import servo_model
from ..stability import stability_trace
from .backend import MujocoBackend
from .model import Terrain, build_model, parse_terrain, standing_height_m
from .profile import ServoProfile, sag_compensation
from .servo import SERVO_RAMP_RAD
from .video import every_n_ticks

FALL_HEIGHT_FRACTION = 0.5  # fell: base lower than this fraction of the standing height
FALL_TILT_DEG = 45.0  # ... or tilted more than this
# Touch detector on joint 2: its load's magnitude (it carries the weight), with hysteresis.
JOINT2_TOUCH_NM = 0.2  # best of 0.2-0.7 on flat ground (thesis-notes P4)
JOINT2_HYSTERESIS_NM = 0.1
# An actuator at its force clamp reports exactly the stall torque (MuJoCo forcerange).
TORQUE_CLAMP_TOL_NM = 1e-6


@dataclass(frozen=True)
class SimConfig:
    """One simulated walk: the walking configuration, and the scene it walks in."""

    walk: WalkConfig = field(default_factory=WalkConfig)
    terrain: str = "flat"
    seed: int = 0
    video_fps: float | None = None  # record frames for a video at this rate
    servo_profile: ServoProfile | None = None  # the servos' model (--servo-profile; none: the model as built)
    # the servos as the walk's sag compensation knows them (none: servo_profile's): a robot whose
    # servos differ from what its controller was told (optimize --randomize, benchmarks)
    sag_profile: ServoProfile | None = None
    excite: bool = False  # the excitation for identify (--excite; hexcpg.locomotion.excite), not the walk

    def __post_init__(self) -> None:
        parse_terrain(self.terrain)
        if int(self.seed) != self.seed or self.seed < 0:
            raise ParameterError("--seed", self.seed, "a whole number >= 0")

    @classmethod
    def of(cls, terrain: str = "flat", seed: int = 0, video_fps: float | None = None, **walk: Any) -> SimConfig:
        """``SimConfig(WalkConfig(**walk), terrain, seed, video_fps)``."""
        return cls(walk=WalkConfig(**walk), terrain=terrain, seed=seed, video_fps=video_fps)


@dataclass(frozen=True)
class SimLog:
    """Per tick (leading axis T): world base position (3), true roll/pitch/yaw (3), IMU
    reading (3), COM (3), feet (6, 3) and their velocities, true contacts (6), the
    mapping's swing (6), joint loads (6, n), commanded and measured joint angles (6, n);
    ``frames`` (F, nq) qpos recorded for a video."""

    t: np.ndarray
    base_pos: np.ndarray
    rpy: np.ndarray
    imu_rpy: np.ndarray
    com: np.ndarray
    foot_pos: np.ndarray
    foot_vel: np.ndarray
    contact: np.ndarray
    swing: np.ndarray
    load: np.ndarray
    q_cmd: np.ndarray
    q_meas: np.ndarray
    frames: np.ndarray


@dataclass(frozen=True)
class SimResult:
    """Metrics of a walk over its measured window (after the first CPG cycle)."""

    config: SimConfig
    duration_s: float
    fell: bool
    fell_at_s: float | None
    speed_mps: float
    ideal_speed_mps: float
    speed_ratio: float
    heading_drift_deg_per_m: float
    lateral_drift_m: float
    body_height_m: float
    roll_rms_deg: float
    roll_max_deg: float
    pitch_rms_deg: float
    pitch_max_deg: float
    duty_factor: dict[str, float]
    stability_margin_min_m: float
    foot_slip_mps: float
    torque_max_nm: float
    torque_clamp_share: float
    torque_demand_max_nm: float
    torque_demand_p99_nm: float
    touch_accuracy: dict[str, float]
    command_step_max_rad: float
    realtime_factor: float
    controller_share: float
    run: RunResult = field(repr=False)
    log: SimLog = field(repr=False)
    probes: tuple[Observer, ...] = field(default=(), repr=False)
    stall_torque_nm: tuple[float, ...] = (THESIS_STALL_TORQUE_NM,)  # each joint's servo, N m

    def to_dict(self) -> dict[str, object]:
        w = self.config.walk
        return {
            "gait": w.gait,
            "preset": w.preset,
            "terrain": parse_terrain(self.config.terrain).spec,
            "duration_s": self.duration_s,
            "attitude_control": w.attitude_control,
            "heading_hold": w.heading_hold,
            "touch_feedback": w.touch_feedback,
            "speed_mps": self.speed_mps,
            "ideal_speed_mps": self.ideal_speed_mps,
            "speed_ratio": self.speed_ratio,
            "heading_drift_deg_per_m": self.heading_drift_deg_per_m,
            "lateral_drift_m": self.lateral_drift_m,
            "body_height_m": self.body_height_m,
            "roll_rms_deg": self.roll_rms_deg,
            "roll_max_deg": self.roll_max_deg,
            "pitch_rms_deg": self.pitch_rms_deg,
            "pitch_max_deg": self.pitch_max_deg,
            "fell": self.fell,
            "fell_at_s": self.fell_at_s,
            "duty_factor": self.duty_factor,
            "stability_margin_min_m": self.stability_margin_min_m,
            "foot_slip_mps": self.foot_slip_mps,
            "touch_accuracy": self.touch_accuracy,
            "torque_max_nm": self.torque_max_nm,
            "torque_stall_ratio": self.torque_max_nm / max(self.stall_torque_nm),
            "stall_torque_nm": list(self.stall_torque_nm),
            "torque_clamp_share": self.torque_clamp_share,
            "torque_demand_max_nm": self.torque_demand_max_nm,
            "torque_demand_p99_nm": self.torque_demand_p99_nm,
            "command_step_max_rad": self.command_step_max_rad,
            "realtime_factor": self.realtime_factor,
            "controller_share": self.controller_share,
            "reason": self.run.reason,
            "ending": self.run.ending,
        }


_NO_IMU = np.full(3, np.nan)  # the record of a tick without an IMU reading


@numba.njit(cache=True)
def _record_row(  # type: ignore[no-untyped-def]
    i, t, rpy, swing, load, q_cmd, q_meas, t_out, rpy_out, swing_out, load_out, q_cmd_out, q_meas_out
):
    """Row ``i`` of what a tick measured and commanded, in one compiled call. Element by element:
    an array assigned to a slice compiles numba's shape-mismatch message (its string formatting),
    which cost ~25 s of a fresh install's first demo (cold cache: 75.8 -> 50.7 s)."""
    t_out[i] = t
    for a in range(rpy.shape[0]):
        rpy_out[i, a] = rpy[a]
    for leg in range(swing.shape[0]):
        swing_out[i, leg] = swing[leg]
        for j in range(load.shape[1]):
            load_out[i, leg, j] = load[leg, j]
            q_cmd_out[i, leg, j] = q_cmd[leg, j]
            q_meas_out[i, leg, j] = q_meas[leg, j]


class GroundTruth:
    """Observer: records MuJoCo's ground truth every tick and stops the run at a fall."""

    def __init__(self, backend: MujocoBackend, terrain: Terrain, robot: Robot, n_ticks: int, video_every: int = 0):
        self.backend, self.terrain = backend, terrain
        self.stand_h = standing_height_m(robot)
        self.every = video_every
        nq = backend.model.nq
        self.n = 0
        shapes = {
            "t": (),
            "base_pos": (3,),
            "rpy": (3,),
            "imu_rpy": (3,),
            "com": (3,),
            "foot_pos": (N_LEGS, 3),
            "contact": (N_LEGS,),
            "swing": (N_LEGS,),
            "load": (N_LEGS, robot.n_joints),
            "q_cmd": (N_LEGS, robot.n_joints),
            "q_meas": (N_LEGS, robot.n_joints),
        }
        self._rec = {
            k: np.zeros((n_ticks, *s), dtype=bool if k in ("contact", "swing") else float) for k, s in shapes.items()
        }
        self._frames: list[np.ndarray] = []  # filled only when video_every
        self._nq = nq
        self.fell_at: float | None = None
        self._fall_height = FALL_HEIGHT_FRACTION * self.stand_h
        self._fall_cos = math.cos(math.radians(FALL_TILT_DEG))  # tilt of the body's z from the world's
        r = self._rec  # load the compiled recorders before the walk (row 0 is written again at tick 0)
        self._rows = tuple(r[k] for k in ("t", "imu_rpy", "swing", "load", "q_cmd", "q_meas"))
        if n_ticks:
            backend.record_truth(0, r["base_pos"], r["rpy"], r["com"], r["foot_pos"], r["contact"])
            n = (N_LEGS, robot.n_joints)
            _record_row(0, 0.0, _NO_IMU, np.zeros(N_LEGS, bool), np.zeros(n), np.zeros(n), np.zeros(n), *self._rows)

    def on_tick(self, k: int, obs: Observation, action: Action) -> None:
        r, i = self._rec, self.n
        self.backend.record_truth(i, r["base_pos"], r["rpy"], r["com"], r["foot_pos"], r["contact"])
        rpy = obs.rpy if obs.rpy is not None else _NO_IMU
        _record_row(i, action.t_s, rpy, action.tick.swing, obs.load, action.q, obs.q, *self._rows)
        self.n = i + 1
        if self.every and k % self.every == 0:
            self._frames.append(self.backend.data.qpos.copy())
        # the physics has not stepped yet: this is the state the tick measured
        x, y, z = r["base_pos"][i]
        roll, pitch = r["rpy"][i, 0], r["rpy"][i, 1]
        height = z - self.terrain.height(x, y)
        if height < self._fall_height or math.cos(roll) * math.cos(pitch) < self._fall_cos:
            self.fell_at = action.t_s
            raise StopRun(f"fell at {action.t_s:.2f} s")

    def close(self) -> None:
        pass

    def log(self, dt: float) -> SimLog:
        arrays = {k: v[: self.n] for k, v in self._rec.items()}
        fp = arrays["foot_pos"]
        arrays["foot_vel"] = np.gradient(fp, dt, axis=0) if len(fp) > 1 else np.zeros_like(fp)
        frames = np.array(self._frames) if self._frames else np.zeros((0, self._nq))
        return SimLog(frames=frames, **arrays)


def scene(robot: Robot, cfg: SimConfig) -> tuple[MujocoBackend, Terrain]:
    """The MuJoCo backend for ``cfg``'s terrain and seed (the IMU's noise from the same seed)."""
    terrain = parse_terrain(cfg.terrain)
    backend = MujocoBackend(
        build_model(robot, terrain, cfg.seed),
        robot,
        1.0 / cfg.walk.control_hz,
        terrain=terrain,
        rng=np.random.default_rng(cfg.seed),
        profile=cfg.servo_profile,
    )
    return backend, terrain


class ActuatorWork:
    """Observer: the actuators' mechanical power at every tick, for the cost of transport.

    ``power_w[k]`` (W) is the sum over the 24 actuators of max(0, torque x joint velocity),
    sampled once per control tick (MuJoCo's ``actuator_force`` and ``actuator_velocity``):
    positive work only, as a servo cannot recover energy. ``mass_kg`` is the model's mass, ``gravity_mps2`` its gravity.
    """

    def __init__(self, backend: MujocoBackend, n_ticks: int):
        self._force, self._vel = backend.data.actuator_force, backend.data.actuator_velocity
        self.mass_kg = float(np.sum(backend.model.body_mass))
        self.gravity_mps2 = float(np.linalg.norm(backend.model.opt.gravity))
        self.power_w = np.zeros(n_ticks)
        self.n = 0

    def on_tick(self, k: int, obs: Observation, action: Action) -> None:
        self.power_w[self.n] = float(np.sum(np.maximum(self._force * self._vel, 0.0)))
        self.n += 1

    def close(self) -> None:
        pass

    def cost_of_transport(self, dt: float, start_s: float, speed_mps: float) -> float:
        """Positive work / (m g distance) after ``start_s``: mean power / (m g speed); inf when not moving."""
        p = self.power_w[int(round(start_s / dt)) : self.n]
        if not p.size or speed_mps <= 0:
            return math.inf
        return float(np.mean(p) / (self.mass_kg * self.gravity_mps2 * speed_mps))


def simulate_walk(
    cfg: SimConfig,
    robot: Robot | None = None,
    observers: Iterable[Observer] = (),
    sources: Iterable[CommandSource] = (),
    probes: Iterable[Callable[[MujocoBackend, int], Observer]] = (),
    report_signal: bool = False,
    signals: StopSignals | None = None,
) -> SimResult:
    """Run ``cfg`` in MuJoCo through the one loop and measure it from ground truth.

    A stop signal (Ctrl-C, SIGTERM, SIGHUP) ends the walk at the stand and is then raised
    again (:class:`~hexcpg.io.signals.StopRequested`), so a caller does not take a walk it cut
    short for a result; ``report_signal`` returns the walk instead (``hexcpg sim`` reports it,
    ``result.run.signal`` says which signal) where it has ticks to measure.

    ``observers`` (e.g. a :class:`~hexcpg.io.telemetry.TelemetryCSV`) and command
    ``sources`` are passed to :func:`hexcpg.io.loop.run` beside the ground truth;
    ``probes`` are observers built from the backend and the walk's tick count (e.g.
    :class:`ActuatorWork`), found afterwards in ``result.probes``. ``signals``: the
    process's :class:`~hexcpg.io.signals.StopSignals`, where the caller owns them (a stop
    then lands between two ticks).
    """
    robot = robot or load_robot()
    sag = sag_compensation(cfg.walk, robot, cfg.sag_profile or cfg.servo_profile)
    controller = ExciteController(cfg.walk, robot) if cfg.excite else Controller(cfg.walk, robot, sag=sag)
    backend, terrain = scene(robot, cfg)
    n_ticks = int(round(cfg.walk.duration_s / controller.dt))
    built = [make(backend, n_ticks) for make in probes]
    observers = [*observers, *built]
    dt = controller.dt
    n = int(round(cfg.walk.duration_s / dt))
    every = every_n_ticks(cfg.walk.control_hz, cfg.video_fps) if cfg.video_fps else 0
    truth = GroundTruth(backend, terrain, robot, n, every)
    result = run(
        backend, controller, cfg.walk.duration_s, [*observers, truth], sources, signals=signals
    )  # truth last: it may stop the run
    if result.signal is not None and not (report_signal and truth.n >= 2):
        raise StopRequested(result.signal)
    if truth.n < 1 or (truth.n < 2 and truth.fell_at is None):  # a fall at once is a result: measured on its tick
        raise ParameterError(
            "walk",
            f"{truth.n} ticks ({result.reason}, ended at the {result.ending})",
            "at least 2 ticks for a measurement",
        )
    return replace(_measure(cfg, controller, terrain, truth.log(dt), dt, truth.fell_at, result), probes=tuple(built))


def streamed_walk(
    cfg: SimConfig,
    robot: Robot,
    logs: Sequence[str] = (),
    foxglove: str | None = None,
    foxglove_public: bool = False,
    observers: Iterable[Observer] = (),
    sources: Iterable[CommandSource] = (),
) -> SimResult:
    """``hexcpg sim``'s walk (:func:`simulate_walk`): the ``--foxglove`` server started first (a
    port in use is refused before anything moves), the ``logs`` and the stream
    (:class:`~.base_pose.TruthStreams`, a bag's recorder starting while the walk is built) fed
    the ground truth; on the main thread a stop signal (SIGINT, SIGTERM, SIGHUP) ends the walk between two
    ticks (:func:`~hexcpg.io.signals.main_thread_signals`, the previous handlers back at its end)
    and the walk it cut short is reported. The streams and the server are closed on the way
    out, whatever ended it (a log that cannot be opened included)."""
    from ..io.foxglove_live import foxglove_server, walk_streams
    from ..io.signals import main_thread_signals
    from .base_pose import TruthStreams

    fox = foxglove_server(foxglove, foxglove_public, robot)
    early = TruthStreams(())
    try:
        if logs or fox is not None:  # a bag's recorder starts while the walk is built
            early = TruthStreams(walk_streams(logs, robot, None, fox, True, fox is None, wait=False))
        with main_thread_signals() as signals:  # a stop signal ends the walk between two ticks
            return simulate_walk(
                cfg,
                robot,
                observers=observers,
                sources=sources,
                probes=[early.probe],
                report_signal=True,
                signals=signals,
            )
    finally:
        try:
            early.close_unprobed()
        finally:
            if fox is not None:
                fox.stop()


@dataclass(frozen=True)
class WalkRef:
    """What ground truth is measured against: the walk's CPG cycle, designed duty factor,
    stroke and walking direction (from the controller, or from a configuration), and the
    stall torque of each joint's servo (N m, (n,) or one for all; the thesis's AX-12A)."""

    period_s: float
    duty_factor: float
    step_length_m: float
    heading_rad: float = 0.0
    stall_torque_nm: tuple[float, ...] = (THESIS_STALL_TORQUE_NM,)

    @classmethod
    def of(cls, controller: Controller) -> WalkRef:
        cal = controller.walker.calibration
        return cls(
            cal.period_s,
            cal.duty_factor,
            controller.step_length_m,
            controller.heading_rad,
            stall_torque_nm(controller.robot),
        )


def stall_torque_nm(robot: Robot) -> tuple[float, ...]:
    """N m, each joint's servo's stall torque (the catalogue's), joint 1 outwards."""
    return tuple(servo_model(name).stall_torque_nm for name in robot.servo_models)


def fall_time(log: SimLog, terrain: Terrain, robot: Robot) -> float | None:
    """The first time the base is below :data:`FALL_HEIGHT_FRACTION` of the standing height or
    tilted beyond :data:`FALL_TILT_DEG` (the same test :class:`GroundTruth` makes online)."""
    if not len(log.t):
        return None
    heights = log.base_pos[:, 2] - np.array([terrain.height(x, y) for x, y in log.base_pos[:, :2]])
    tilt_cos = np.cos(log.rpy[:, 0]) * np.cos(log.rpy[:, 1])
    bad = (heights < FALL_HEIGHT_FRACTION * standing_height_m(robot)) | (
        tilt_cos < math.cos(math.radians(FALL_TILT_DEG))
    )
    return float(log.t[int(np.argmax(bad))]) if bad.any() else None


def measure(
    log: SimLog, dt: float, terrain: Terrain, ref: WalkRef, fell_at: float | None, window: slice | None = None
) -> dict[str, Any]:
    """Ground-truth metrics of a walk over ``window`` of ``log`` (default: after its first CPG cycle).

    The names are those of ``hexcpg sim --json``: speed along the heading and its ratio to the
    kinematic ideal (stroke / (duty x period)), heading drift per metre, attitude, duty factors
    from the true contacts, stability, foot slip, the peak torque and the share of joint-ticks at
    the actuators' torque clamp. The actuator clamps its torque at the stall torque, so the peak
    torque cannot exceed it; ``torque_demand_*`` is what the servo law asks for before the clamp,
    ``kp |q_cmd - q|`` at each tick from the measured angle (quantised: +-0.03 N m), the max and
    the 99th percentile over joint-ticks.
    """
    if window is None:
        start = min(int(round(ref.period_s / dt)), max(len(log.t) - 2, 0))
        window = slice(start, len(log.t))
    w = window
    start = w.start or 0
    n = len(log.t[w])
    heading = (float(log.rpy[start, 2]) if n else 0.0) + ref.heading_rad
    u = np.array([math.cos(heading), math.sin(heading)])
    v = np.array([-u[1], u[0]])
    d = log.base_pos[w][-1, :2] - log.base_pos[w][0, :2]
    span = max(float(log.t[w][-1] - log.t[w][0]), dt)
    along, lateral = float(d @ u), float(d @ v)
    speed = along / span
    ideal = ref.step_length_m / (ref.duty_factor * ref.period_s)
    yaw = np.unwrap(log.rpy[w][:, 2])
    drift = abs(math.degrees(yaw[-1] - yaw[0])) / max(abs(along), 1e-3)
    heights = log.base_pos[w][:, 2] - np.array([terrain.height(x, y) for x, y in log.base_pos[w][:, :2]])
    roll, pitch = np.degrees(log.rpy[w][:, 0]), np.degrees(log.rpy[w][:, 1])
    contact = log.contact[w]
    # stability from the actual contacts, in the body's yaw frame around the true COM
    rel = log.foot_pos[w][:, :, :2] - log.com[w][:, None, :2]
    c, s = np.cos(-log.rpy[w][:, 2]), np.sin(-log.rpy[w][:, 2])
    feet_xy = np.stack(
        [c[:, None] * rel[..., 0] - s[:, None] * rel[..., 1], s[:, None] * rel[..., 0] + c[:, None] * rel[..., 1]],
        axis=-1,
    )
    stab = stability_trace(feet_xy, contact, (0.0, 0.0), ref.heading_rad)
    slip = np.linalg.norm(log.foot_vel[w][..., :2], axis=-1)[contact]
    q = log.q_cmd[w]
    load = np.abs(log.load[w])
    stall = np.asarray(ref.stall_torque_nm, dtype=float)
    # each actuator's gain scales with its stall torque (hexcpg.sim.model._actuator_xml)
    demand = stall / SERVO_RAMP_RAD * np.abs(q - log.q_meas[w])
    return {
        "duration_s": n * dt,
        "fell": fell_at is not None,
        "fell_at_s": fell_at,
        "speed_mps": speed,
        "ideal_speed_mps": ideal,
        "speed_ratio": speed / ideal if ideal > 0 else math.nan,
        "heading_drift_deg_per_m": drift,
        "lateral_drift_m": lateral,
        "body_height_m": float(np.mean(heights)),
        "roll_rms_deg": float(np.sqrt(np.mean(roll**2))),
        "roll_max_deg": float(np.max(np.abs(roll))),
        "pitch_rms_deg": float(np.sqrt(np.mean(pitch**2))),
        "pitch_max_deg": float(np.max(np.abs(pitch))),
        "duty_factor": {name: float(np.mean(contact[:, i])) for i, name in enumerate(LEG_NAMES)},
        "stability_margin_min_m": stab.margin_min_m,
        "foot_slip_mps": float(np.mean(slip)) if slip.size else 0.0,
        "torque_max_nm": float(np.max(load)) if load.size else 0.0,
        "torque_clamp_share": float(np.mean(load >= stall - TORQUE_CLAMP_TOL_NM)) if load.size else 0.0,
        "torque_demand_max_nm": float(np.max(demand)) if demand.size else 0.0,
        "torque_demand_p99_nm": float(np.percentile(demand, 99)) if demand.size else 0.0,
        "touch_accuracy": _touch_detectors(log, w),
        "command_step_max_rad": float(np.max(np.abs(np.diff(q, axis=0)))) if len(q) > 1 else 0.0,
    }


def _measure(
    cfg: SimConfig,
    controller: Controller,
    terrain: Terrain,
    log: SimLog,
    dt: float,
    fell_at: float | None,
    result: RunResult,
) -> SimResult:
    ref = WalkRef.of(controller)
    m = measure(log, dt, terrain, ref, fell_at)
    m["duration_s"] = len(log.t) * dt
    return SimResult(
        config=cfg,
        realtime_factor=result.realtime_factor,
        controller_share=result.controller_share,
        run=result,
        log=log,
        stall_torque_nm=ref.stall_torque_nm,
        **m,
    )


def _touch_detectors(log: SimLog, w: slice) -> dict[str, float]:
    """Balanced accuracy of each detector against MuJoCo's foot contacts."""
    truth = log.contact[w]
    if len(truth) < 2:
        return {}
    load = log.load[w]
    sign = calibrate_direction_sign(load[:, :, 0], truth)
    j1 = touch_from_direction(load[:, :, 0], sign)
    j2 = touch_from_load(load[:, :, 1], JOINT2_TOUCH_NM, JOINT2_HYSTERESIS_NM)
    return {
        "joint1_direction": touch_accuracy(j1, truth)["balanced_accuracy"],
        "joint2_load": touch_accuracy(j2, truth)["balanced_accuracy"],
    }


def replay_walk(
    robot: Robot,
    terrain: str,
    seed: int,
    frames: np.ndarray,
    control_hz: float,
    video_fps: float,
    video: str | None = None,
    size: tuple[int, int] = (640, 480),
    viewer: bool = False,
) -> None:
    """A walk's recorded ``frames`` (recorded every round(rate / fps) ticks) rendered to ``video``
    (.mp4 or .gif, ``size`` pixels) and/or replayed in MuJoCo's interactive ``viewer``."""
    from .model import build_model, parse_terrain
    from .video import every_n_ticks, render_video, view_frames

    model = build_model(robot, parse_terrain(terrain), seed)
    fps = control_hz / every_n_ticks(control_hz, video_fps)
    if video:
        render_video(model, frames, video, fps=fps, width=size[0], height=size[1])
    if viewer:
        view_frames(model, frames, fps)


__all__ = [
    "SimConfig",
    "SimLog",
    "SimResult",
    "GroundTruth",
    "ActuatorWork",
    "simulate_walk",
    "scene",
    "truth_lines",
    "replay_walk",
]


def truth_lines(title: str, m: dict[str, Any]) -> str:
    """The ground-truth summary that ``sim``, ``emulate --sim`` and ``twin-check`` print."""
    fell = f"FELL at {m['fell_at_s']:.1f} s" if m["fell"] else "did not fall"
    # each joint's servo's stall torque (the twin's AX-12A where a truth does not say)
    clamp = "/".join(f"{nm:g}" for nm in sorted(set(m.get("stall_torque_nm") or [1.5])))
    return (
        f"{title}, {m['duration_s']:g} s measured: {fell}\n"
        f"  speed {m['speed_mps']:.4f} m/s = {m['speed_ratio']:.3f} x the kinematic {m['ideal_speed_mps']:.4f}\n"
        f"  heading drift {m['heading_drift_deg_per_m']:.2f} deg/m, "
        f"lateral drift {m['lateral_drift_m']:.3f} m\n"
        f"  roll rms/max {m['roll_rms_deg']:.2f}/{m['roll_max_deg']:.2f} deg, "
        f"pitch rms/max {m['pitch_rms_deg']:.2f}/{m['pitch_max_deg']:.2f} deg\n"
        f"  foot slip {m['foot_slip_mps']:.4f} m/s; peak torque {m['torque_max_nm']:.2f} N m, "
        f"{100 * m['torque_clamp_share']:.2f} % of joint-ticks at the {clamp} N m clamp"
    )
