"""The closed-loop walk in MuJoCo, and what it achieves (ground truth).

:func:`simulate_walk` runs one synchronous loop at the servo rate: read the sensors,
run the feedback, tick the :class:`~hexcpg.walker.Walker`, command the servos, let the
physics run to the next tick. Everything is recorded in a :class:`SimLog`; a
:class:`SimResult` holds the metrics, computed from MuJoCo's ground truth.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..control.feedback import FeedbackGains, feedback_init, feedback_step
from ..cpg.gaits import gait_spec
from ..cpg.transition import seed_feed
from ..errors import ParameterError
from ..legs import LEG_NAMES, N_LEGS
from ..mapping import Calibration
from ..robot import Robot, load_robot
from ..stability import stability_trace
from ..walk import make_walker, walk_mapping
from ..walker import Walker, WalkerState
from . import sensors
from .backend import MujocoBackend
from .mjcf import Terrain, build_model, parse_terrain, standing_height_m
from .servo import AX12A_STALL_TORQUE_NM

SETTLE_S = 0.5  # standing still after the drop onto the ground
FALL_HEIGHT_FRACTION = 0.5  # fell: base lower than this fraction of the standing height
FALL_TILT_DEG = 45.0  # ... or tilted more than this
# Touch detectors. Joint 1 (the thesis's): the direction of its load; joint 2: its load's
# magnitude (it carries the weight), with hysteresis.
TOUCH_SIGN = np.array(sensors.JOINT1_TOUCH_SIGN)  # tests/test_sim_walk.py re-measures it
JOINT2_TOUCH_NM = 0.2  # best of 0.2-0.7 on flat ground (thesis-notes P4)
JOINT2_HYSTERESIS_NM = 0.1


@dataclass(frozen=True)
class SimConfig:
    """One simulated walk."""

    gait: str = "tripod"
    preset: str = "default"
    terrain: str = "flat"
    duration_s: float = 20.0
    attitude_control: bool = False
    touch_feedback: bool = False  # measured to slow the walk (thesis-notes P6); opt in
    heading_control: bool = True
    seed: int = 0
    control_hz: float = 100.0
    law: str = "pinv"
    period_s: float | None = None  # CPG cycle (default: the preset's, 2 s)
    step_length_m: float | None = None
    lift_gain_m: float | None = None
    heading_rad: float = 0.0
    transitions: tuple[tuple[float, str], ...] = ()  # (time s, gait) switches
    video_fps: float | None = None  # record frames for a video at this rate

    def __post_init__(self) -> None:
        if not math.isfinite(self.duration_s) or self.duration_s <= 0:
            raise ParameterError("duration", self.duration_s, "> 0 s")
        if self.period_s is not None and not (math.isfinite(self.period_s) and self.period_s > 0):
            raise ParameterError("period", self.period_s, "> 0 s")
        parse_terrain(self.terrain)

    @property
    def touch(self) -> bool:
        return bool(self.touch_feedback)


@dataclass(frozen=True)
class SimLog:
    """Per tick (leading axis T): world base position (3), true roll/pitch/yaw (3), IMU
    reading (3), COM (3), feet (6, 3) and their velocities, true contacts (6), the
    mapping's swing (6), joint loads (6, 4), commanded and measured joint angles (6, 4);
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
    duty_factor: dict
    stability_margin_min_m: float
    foot_slip_mps: float
    torque_max_nm: float
    touch_accuracy: dict
    command_step_max_rad: float
    realtime_factor: float
    controller_share: float
    log: SimLog = field(repr=False)

    def to_dict(self) -> dict:
        c = self.config
        return {"gait": c.gait, "preset": c.preset, "terrain": parse_terrain(c.terrain).spec,
                "duration_s": self.duration_s, "attitude_control": c.attitude_control, "touch_feedback": c.touch,
                "speed_mps": self.speed_mps, "ideal_speed_mps": self.ideal_speed_mps,
                "speed_ratio": self.speed_ratio, "heading_drift_deg_per_m": self.heading_drift_deg_per_m,
                "lateral_drift_m": self.lateral_drift_m, "body_height_m": self.body_height_m,
                "roll_rms_deg": self.roll_rms_deg, "roll_max_deg": self.roll_max_deg,
                "pitch_rms_deg": self.pitch_rms_deg, "pitch_max_deg": self.pitch_max_deg,
                "fell": self.fell, "fell_at_s": self.fell_at_s, "duty_factor": self.duty_factor,
                "stability_margin_min_m": self.stability_margin_min_m, "foot_slip_mps": self.foot_slip_mps,
                "touch_accuracy": self.touch_accuracy, "torque_max_nm": self.torque_max_nm,
                "torque_stall_ratio": self.torque_max_nm / AX12A_STALL_TORQUE_NM,
                "command_step_max_rad": self.command_step_max_rad,
                "realtime_factor": self.realtime_factor, "controller_share": self.controller_share}


def _walker_for(cfg: SimConfig, gait: str, robot: Robot) -> tuple[Walker, WalkerState]:
    changes = {}
    if cfg.step_length_m is not None:
        changes["step_length_m"] = cfg.step_length_m
    if cfg.lift_gain_m is not None:
        changes["lift_gain_m"] = cfg.lift_gain_m
    mapping = walk_mapping(cfg.preset, heading_rad=cfg.heading_rad, **changes)
    if cfg.period_s is None:
        return make_walker(gait, cfg.preset, cfg.law, cfg.control_hz, mapping, robot)
    from ..control.tracking import TrackingParams
    from ..cpg.gaits import gait_network

    net = gait_network(gait, cfg.preset)
    base = make_walker(gait, cfg.preset, cfg.law, cfg.control_hz, mapping, robot)[0].calibration.period_s
    net = net.with_period_scale(cfg.period_s / base)
    return Walker.create(robot, net, gait_spec(gait, cfg.preset).duty_factor, mapping,
                         TrackingParams(law=cfg.law, dt=1.0 / cfg.control_hz))


def _mixed(old: Walker, new: Walker, use_new: np.ndarray) -> Walker:
    """``new`` with ``old``'s mapping calibration and strokes kept for legs not yet switched."""
    a, b = old.calibration, new.calibration
    pick = lambda x, y: np.where(use_new, y, x)  # noqa: E731
    cal = Calibration(period_s=b.period_s, duty_factor=b.duty_factor, threshold=pick(a.threshold, b.threshold),
                      peak=pick(a.peak, b.peak), swing_s=pick(a.swing_s, b.swing_s),
                      stance_s=pick(a.stance_s, b.stance_s))
    return replace(new, calibration=cal, stroke=np.where(use_new[:, None], new.stroke, old.stroke))


def _rpy(quat: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (rad) of a w, x, y, z quaternion, R = Rz(yaw) Ry(pitch) Rx(roll)
    (:func:`hexcpg.sim.sensors.quat_to_rpy` without its checks, for the loop)."""
    w, x, y, z = quat
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.array([roll, pitch, yaw])


def simulate_walk(cfg: SimConfig, robot: Robot | None = None) -> SimResult:
    """Run ``cfg`` in MuJoCo and measure it."""
    robot = robot or load_robot()
    terrain = parse_terrain(cfg.terrain)
    rng = np.random.default_rng(cfg.seed)
    model = build_model(robot, terrain, cfg.seed)
    dt = 1.0 / cfg.control_hz
    backend = MujocoBackend(model, robot, dt)
    walker, ws = _walker_for(cfg, cfg.gait, robot)
    backend.reset(terrain, ws.q)
    for _ in range(int(round(SETTLE_S / dt))):
        backend.step()
    imu_model = sensors.ImuModel.mysen_m()
    imu = sensors.imu_init(imu_model, rng)
    imu, first = sensors.imu_read(imu_model, imu, -dt, _rpy(backend.read().quat), rng)
    fs = feedback_init(first[2])  # hold the heading the IMU reads at the start (its bias cancels)
    gains = FeedbackGains(attitude=cfg.attitude_control, heading=cfg.heading_control, touch=cfg.touch)
    stand_h = standing_height_m(robot)
    pending = sorted(cfg.transitions)
    switch_at: float | None = None
    seeding: tuple[float, np.ndarray, float, float] | None = None
    old_walker, target_walker, use_new = walker, walker, np.ones(N_LEGS, bool)
    touch_state = np.zeros(N_LEGS, bool)
    every = max(1, int(round(cfg.control_hz / cfg.video_fps))) if cfg.video_fps else 0
    rec: dict[str, list] = {k: [] for k in SimLog.__dataclass_fields__}
    n = int(round(cfg.duration_s / dt))
    fell_at = None
    t_ctrl = 0.0
    wall0 = time.perf_counter()
    for k in range(n):
        t = k * dt
        c0 = time.perf_counter()
        reading = backend.read()
        true_rpy = _rpy(reading.quat)
        imu, imu_rpy = sensors.imu_read(imu_model, imu, t, true_rpy, rng)
        touch_state = sensors.touch_direction_step(reading.load[:, 0], touch_state, TOUCH_SIGN)
        # gait transitions: at the first L1 swing onset after the requested time
        if pending and t >= pending[0][0] and switch_at is None:
            switch_at = pending[0][0]
        if switch_at is not None and ws.mapper.swing[0] and ws.mapper.phase_start_s[0] >= ws.t - 1.5 * dt:
            gait_new = pending.pop(0)[1]
            new_walker, _ = _walker_for(cfg, gait_new, robot)
            old_walker, target_walker, use_new = walker, new_walker, ~ws.mapper.swing
            walker = _mixed(old_walker, target_walker, use_new)
            m = ws.mapper  # re-anchor every leg on the ground so its new durations start now
            start_off = np.where(use_new[:, None], m.offset, m.start_offset)
            start = np.where(use_new, m.t, m.phase_start_s)
            ws = replace(ws, mapper=replace(m, start_offset=start_off, phase_start_s=start))
            spec = gait_spec(gait_new, cfg.preset)
            seeding = (ws.t, spec.target_phase(), new_walker.calibration.period_s, new_walker.network.params.u0)
            switch_at = None
        if not use_new.all():  # legs still finishing an old swing take the new rows at touchdown
            landed = ~ws.mapper.swing & ~use_new
            if landed.any():
                use_new = use_new | landed
                walker = _mixed(old_walker, target_walker, use_new)
        feed = None
        if seeding is not None:
            t0s, phase, period, u0 = seeding
            if ws.t - t0s < period:
                feed = seed_feed(phase, ws.t - t0s, period, u0)
            else:
                seeding = None
        feet_z = walker.feet(reading.q)[:, 2] - walker.feet0[:, 2] if gains.touch else None
        fs, ws, ov = feedback_step(gains, fs, walker, ws, imu_rpy, touch_state, dt, feet_z)
        swing_now = ws.mapper.swing.copy()
        ws, _tick = walker.tick(ws, feet0=ov.feet0, feed=feed, stroke=ov.stroke)
        backend.command(ws.q)
        t_ctrl += time.perf_counter() - c0
        backend.step()
        tr = backend.truth()
        for key, val in (("t", t), ("base_pos", tr.base_pos), ("rpy", true_rpy), ("imu_rpy", imu_rpy),
                         ("com", tr.com), ("foot_pos", tr.foot_pos),
                         ("contact", tr.contact), ("swing", swing_now), ("load", reading.load),
                         ("q_cmd", ws.q), ("q_meas", reading.q)):
            rec[key].append(val)
        if every and k % every == 0:
            rec["frames"].append(backend.data.qpos.copy())
        height = tr.base_pos[2] - terrain.height(tr.base_pos[0], tr.base_pos[1])
        tilt = math.degrees(math.acos(max(-1.0, min(1.0, 1 - 2 * (tr.base_quat[1] ** 2 + tr.base_quat[2] ** 2)))))
        if height < FALL_HEIGHT_FRACTION * stand_h or tilt > FALL_TILT_DEG:
            fell_at = t
            break
    wall = time.perf_counter() - wall0
    frames = np.array(rec.pop("frames")) if rec["frames"] else np.zeros((0, model.nq))
    arrays = {k: np.array(v) for k, v in rec.items() if k not in ("frames", "foot_vel")}
    fp = arrays["foot_pos"]
    arrays["foot_vel"] = np.gradient(fp, dt, axis=0) if len(fp) > 1 else np.zeros_like(fp)
    log = SimLog(frames=frames, **arrays)
    sim_t = len(log.t) * dt
    return _measure(cfg, walker, terrain, log, dt, fell_at, sim_t / wall, t_ctrl / wall)


def _measure(cfg: SimConfig, walker: Walker, terrain: Terrain, log: SimLog, dt: float, fell_at: float | None,
             rtf: float, ctrl_share: float) -> SimResult:
    period = walker.calibration.period_s
    start = min(int(round(period / dt)), max(len(log.t) - 2, 0))
    w = slice(start, len(log.t))
    heading = _rpy_yaw0(log, start) + cfg.heading_rad
    u = np.array([math.cos(heading), math.sin(heading)])
    v = np.array([-u[1], u[0]])
    d = log.base_pos[w][-1, :2] - log.base_pos[w][0, :2]
    span = max((len(log.t) - 1 - start) * dt, dt)
    along, lateral = float(d @ u), float(d @ v)
    speed = along / span
    ideal = walker.mapping.step_length_m / (walker.calibration.duty_factor * period)
    yaw = np.unwrap(log.rpy[w][:, 2])
    drift = abs(math.degrees(yaw[-1] - yaw[0])) / max(abs(along), 1e-3)
    heights = log.base_pos[w][:, 2] - np.array([terrain.height(x, y) for x, y in log.base_pos[w][:, :2]])
    roll, pitch = np.degrees(log.rpy[w][:, 0]), np.degrees(log.rpy[w][:, 1])
    contact = log.contact[w]
    duty = {name: float(np.mean(contact[:, i])) for i, name in enumerate(LEG_NAMES)}
    # stability from the actual contacts, in the body's yaw frame around the true COM
    rel = log.foot_pos[w][:, :, :2] - log.com[w][:, None, :2]
    c, s = np.cos(-log.rpy[w][:, 2]), np.sin(-log.rpy[w][:, 2])
    feet_xy = np.stack([c[:, None] * rel[..., 0] - s[:, None] * rel[..., 1],
                        s[:, None] * rel[..., 0] + c[:, None] * rel[..., 1]], axis=-1)
    stab = stability_trace(feet_xy, contact, (0.0, 0.0), cfg.heading_rad)
    slip = np.linalg.norm(log.foot_vel[w][..., :2], axis=-1)[contact]
    det = _touch_detectors(log, w)
    q = log.q_cmd
    step = float(np.max(np.abs(np.diff(q, axis=0)))) if len(q) > 1 else 0.0
    torque = float(np.max(np.abs(log.load))) if len(log.load) else 0.0
    return SimResult(config=cfg, duration_s=len(log.t) * dt, fell=fell_at is not None, fell_at_s=fell_at,
                     speed_mps=speed, ideal_speed_mps=ideal, speed_ratio=speed / ideal, heading_drift_deg_per_m=drift,
                     lateral_drift_m=lateral, body_height_m=float(np.mean(heights)),
                     roll_rms_deg=float(np.sqrt(np.mean(roll ** 2))), roll_max_deg=float(np.max(np.abs(roll))),
                     pitch_rms_deg=float(np.sqrt(np.mean(pitch ** 2))), pitch_max_deg=float(np.max(np.abs(pitch))),
                     duty_factor=duty, stability_margin_min_m=stab.margin_min_m,
                     foot_slip_mps=float(np.mean(slip)) if slip.size else 0.0, torque_max_nm=torque,
                     touch_accuracy=det, command_step_max_rad=step, realtime_factor=rtf,
                     controller_share=ctrl_share, log=log)


def _rpy_yaw0(log: SimLog, start: int) -> float:
    return float(log.rpy[start, 2]) if len(log.rpy) else 0.0


def _touch_detectors(log: SimLog, w: slice) -> dict:
    """Balanced accuracy of each detector against MuJoCo's foot contacts."""
    truth = log.contact[w]
    if len(truth) < 2:
        return {}
    load = log.load[w]
    sign = sensors.calibrate_direction_sign(load[:, :, 0], truth)
    j1 = sensors.touch_from_direction(load[:, :, 0], sign)
    j2 = sensors.touch_from_load(load[:, :, 1], JOINT2_TOUCH_NM, JOINT2_HYSTERESIS_NM)
    return {"joint1_direction": sensors.touch_accuracy(j1, truth)["balanced_accuracy"],
            "joint2_load": sensors.touch_accuracy(j2, truth)["balanced_accuracy"]}
