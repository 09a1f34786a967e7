"""The digital twin: the MuJoCo robot behind the servo emulator.

:class:`MujocoPlant` is a plant for the emulator of :mod:`hexcpg.hardware.emulator` (either
protocol; it meets its ``Plant`` protocol without importing it):
the emulator's servos take their goal positions from SYNC_WRITEs and report present
position, speed and load from MuJoCo, while the emulator's bus clock advances the physics.
The robot runner then walks the simulated robot through the real SDK and the real bytes.
Every register is in its servo's own units, on either protocol: the catalogue's
(:class:`hexcpg.servo_units.ServoMap` for positions, :class:`hexcpg.servo_units.FeedbackUnits`
for speeds and loads).

As a Dynamixel does, a servo moves towards its goal at its goal speed (moving speed or
profile velocity: the position it is driven to slews at that speed; 0 means as fast as it
can) and goes limp with the torque off (its actuator's gain is zero). The twin starts
standing with the torque on, as a robot a previous run left holding.
"""

from __future__ import annotations

import csv
import math
import os
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ParameterError
from ..io.telemetry import columns, format_row, load_log
from ..legs import LEG_NAMES, N_LEGS
from ..robot import Robot
from ..servo_units import FeedbackUnits, ServoMap
from ..servos import servo_model
from . import sensors
from .backend import MujocoBackend
from .model import TIMESTEP_S, Terrain, build_model, parse_terrain
from .profile import ServoProfile
from .run import SimLog, WalkRef, fall_time, measure

TRUTH_DT_S = 0.01  # the twin records its ground truth every 10 ms (two physics steps)
_TRUTH_KEYS = {
    "t": (),
    "wall_s": (),
    "base_pos": (3,),
    "rpy": (3,),
    "com": (3,),
    "foot_pos": (N_LEGS, 3),
    "contact": (N_LEGS,),
}
_JOINT_KEYS = ("load", "q_cmd", "q_meas")  # (N_LEGS, joints per leg) each
TRUTH_COLUMNS = ["wall_s", "base_x_m", "base_y_m", "base_z_m", "com_x_m", "com_y_m", "com_z_m"] + [
    f"foot_{leg}_{a}_m" for leg in LEG_NAMES for a in "xyz"
]


class TruthRecord:
    """The twin's ground truth every :data:`TRUTH_DT_S`: the fields of a :class:`SimLog`
    (``q_cmd`` the servos' goals, ``q_meas`` the true joint angles, ``load`` the actuator
    torques) and ``wall_s``, the machine's monotonic clock (``time.monotonic``), which other
    processes on the machine share, so a client can line its own ticks up with the truth."""

    def __init__(self, capacity: int = 6000, n_joints: int = 4):
        self.n = 0
        shapes = {**_TRUTH_KEYS, **{k: (N_LEGS, n_joints) for k in _JOINT_KEYS}}
        self._a = {k: np.zeros((capacity, *sh), dtype=bool if k == "contact" else float) for k, sh in shapes.items()}

    def row(self) -> dict[str, np.ndarray]:
        """The arrays, grown if full, with room for row ``self.n``."""
        if self.n == len(self._a["t"]):
            self._a = {k: np.concatenate([v, np.zeros_like(v)]) for k, v in self._a.items()}
        return self._a

    def log(self) -> tuple[SimLog, np.ndarray]:
        """(the truth as a :class:`SimLog`, its ``wall_s`` column)."""
        a = {k: v[: self.n].copy() for k, v in self._a.items()}
        wall = a.pop("wall_s")
        fp = a["foot_pos"]
        a["foot_vel"] = np.gradient(fp, TRUTH_DT_S, axis=0) if len(fp) > 1 else np.zeros_like(fp)
        n = len(a["t"])
        return SimLog(
            imu_rpy=np.full((n, 3), np.nan), swing=np.zeros((n, N_LEGS), bool), frames=np.zeros((0, 0)), **a
        ), wall


class MujocoPlant:
    """The robot in MuJoCo, as its 6 x n servos addressed by ID."""

    def __init__(
        self,
        robot: Robot,
        terrain: str = "flat",
        seed: int = 0,
        settle_s: float = 0.5,
        profile: ServoProfile | None = None,
    ):
        self.robot = robot
        self.terrain = parse_terrain(terrain)
        self.backend = MujocoBackend(build_model(robot, self.terrain, seed), robot, TIMESTEP_S, profile=profile)
        self.backend.reset(self.terrain)
        n = robot.n_joints
        self._where = {int(robot.servo_id[i, j]): (i, j) for i in range(N_LEGS) for j in range(n)}
        # each servo's true horn and direction in its model's units (the catalogue's); the range it
        # reports as Python floats, converted once: every READ and goal converts with them
        self._map = ServoMap.of(robot)
        self._units = [FeedbackUnits.of(servo_model(name)) for name in robot.servo_models]
        self._direction = robot.servo_direction.astype(float).tolist()
        self._reported = [(float(robot.lower[j]) - 1.0, float(robot.upper[j]) + 1.0) for j in range(n)]
        self._goal = np.tile(robot.standing_q, (N_LEGS, 1))
        self._setpoint = self._goal.copy()  # where each servo drives now, slewing to its goal
        self._rate = np.full((N_LEGS, n), np.inf)  # rad/s, the moving speed (inf: the servo's maximum)
        self._torque = np.ones((N_LEGS, n), bool)
        self._held: dict[tuple[int, int], float] = {}  # torque-off joints an owner's hand holds, rad
        m = self.backend.model
        self._act = np.array([[m.actuator(f"{leg}_j{j + 1}").id for j in range(n)] for leg in LEG_NAMES])
        self._kp = m.actuator_gainprm[:, 0].copy()  # each servo's gain (it scales with its stall torque)
        self._acc = 0.0
        self.t = 0.0
        self._attitude: tuple[float, np.ndarray] = (0.0, np.zeros(3))
        self.truth = TruthRecord(n_joints=n)
        for _ in range(int(round(settle_s / TIMESTEP_S))):
            self.backend.step()
        self.backend.warm()  # nothing compiles while it serves (its advance commands and records)

    def _angle(self, i: int, j: int, ticks: int) -> float:
        """Joint (i, j)'s angle, rad, at its servo's ``ticks`` (the true horn and direction)."""
        return self._map.tick_to_rad(i, j, int(ticks))

    def set_goal(self, servo_id: int, ticks: int, speed_raw: int = 0) -> None:
        i, j = self._where[int(servo_id)]
        q = self._angle(i, j, ticks)
        self._goal[i, j] = min(self.robot.upper[j], max(self.robot.lower[j], q))
        self._rate[i, j] = self._units[j].goal_rate_rad_s(speed_raw)

    def set_torque(self, servo_id: int, on: bool) -> None:
        """Torque off: the servo's actuator gives no force (limp); on: it drives to its goal again."""
        i, j = self._where[int(servo_id)]
        self._torque[i, j] = bool(on)
        k = self._act[i, j]
        kp = float(self._kp[k]) if on else 0.0
        self.backend.model.actuator_gainprm[k, 0] = kp  # a position actuator: kp (ctrl - q)
        self.backend.model.actuator_biasprm[k, 1] = -kp
        if on:
            self._held.pop((i, j), None)  # the servo holds it now
            q, _, _ = self.backend.joint(i, j)  # from where it is, at its moving speed
            self._setpoint[i, j] = min(self.robot.upper[j], max(self.robot.lower[j], q))

    def move_by_hand(self, servo_id: int, ticks: int) -> None:
        """The owner's hand turns a torque-off servo to ``ticks`` and holds it there, at rest,
        until its torque comes on (ParameterError outside the joint's range, which a hand
        cannot pass either)."""
        i, j = self._where[int(servo_id)]
        q = self._angle(i, j, ticks)
        lo, hi = self.robot.lower[j], self.robot.upper[j]
        if not lo - 1e-9 <= q <= hi + 1e-9:
            raise ParameterError(f"ticks[{servo_id}]", ticks, f"a pose in the joint's range {lo:.3f}..{hi:.3f} rad")
        self._held[(i, j)] = q
        self.backend.place_joint(i, j, q)

    def let_go(self) -> None:
        """The owner's hands let go: the torque-off joints they held fall limp."""
        self._held.clear()

    def advance(self, dt_s: float) -> None:
        """Let ``dt_s`` of physics pass (in whole 5 ms steps; the rest is carried over)."""
        self._acc += dt_s
        while self._acc >= TIMESTEP_S:
            step = self._rate * TIMESTEP_S  # the moving speed: the drive slews towards the goal
            self._setpoint = np.where(
                np.isinf(step), self._goal, self._setpoint + np.clip(self._goal - self._setpoint, -step, step)
            )
            self.backend.command(self._setpoint)
            self.backend.step()
            for (i, j), q in self._held.items():
                self.backend.place_joint(i, j, q)
            self._acc -= TIMESTEP_S
            self.t += TIMESTEP_S
            if int(round(self.t / TIMESTEP_S)) % 2 == 0:
                self._record()

    def _record(self) -> None:
        r, i = self.truth.row(), self.truth.n
        self.backend.record_truth(i, r["base_pos"], r["rpy"], r["com"], r["foot_pos"], r["contact"])
        q, _, torque = self.backend.joint_state()
        r["t"][i], r["wall_s"][i] = self.t, time.monotonic()
        r["load"][i], r["q_cmd"][i], r["q_meas"][i] = torque, self._goal, q
        self._attitude = (self.t, r["rpy"][i].copy())  # what the IMU pump reads, between physics steps
        self.truth.n = i + 1

    def present(self, servo_id: int) -> tuple[int, int, int]:
        """(position ticks, speed register, load register) as the servo reports them, in its
        model's units on its protocol."""
        i, j = self._where[int(servo_id)]
        q, qd, torque = (float(v) for v in self.backend.joint(i, j))  # the backend's public accessors only
        lower, upper = self._reported[j]
        direction, units = self._direction[i][j], self._units[j]
        pos = self._map.rad_to_tick(i, j, q, lower, upper)  # one servo's: plain floats, no numpy
        return pos, units.speed_count(qd * direction), units.load_count(torque * direction)

    def rpy(self) -> tuple[float, np.ndarray]:
        """(t, true roll/pitch/yaw) for an IMU: the last truth record's (every 10 ms), a consistent
        snapshot even while another thread steps the physics."""
        t, rpy = self._attitude
        if t == 0.0:
            return self.t, np.array([float(v) for v in sensors.quat_to_rpy(self.backend.truth().base_quat)])
        return t, rpy

    def speed_mps(self, skip_s: float = 2.0) -> float:
        """Mean forward (x) speed of the base after ``skip_s`` (from the truth record)."""
        n = self.truth.n
        if n < 2:
            return 0.0
        log, _ = self.truth.log()
        keep = log.t >= log.t[0] + skip_s
        if keep.sum() < 2:
            return 0.0
        t, x = log.t[keep], log.base_pos[keep, 0]
        return float((x[-1] - x[0]) / (t[-1] - t[0]))


def walking_window(log: SimLog, period_s: float, settle_cycles: float = 1.0, duration_s: float | None = None) -> slice:
    """The rows of a twin's truth while the servos walked: from one CPG cycle after the goals
    first moved away from the stand to the last goal change, or, where the walk's ``duration_s``
    is known, to its last tick (the emulator alone does not know when the client's walk began;
    ``hexcpg twin-check`` lines it up from the wall clock). Without it the window can take in
    what the bus did after the walk: the return to the stand, and goals that moved 0.9 s after
    it in one of about eight walks on the bus clock, whose speed then read 0.84-0.91 of the
    simulation's where the others read 0.99."""
    q = log.q_cmd.reshape(len(log.t), -1)
    moved = np.flatnonzero(np.any(np.abs(np.diff(q, axis=0)) > 1e-9, axis=1))
    if moved.size < 2:
        return slice(0, 0)
    first, last = int(moved[0]) + 1, int(moved[-1]) + 1
    if duration_s is not None:  # the walk's length from the first goal change (the bring-up's: a few
        last = min(last, first + int(round(duration_s / TRUTH_DT_S)) - 1)  # rows before the walk's first tick)
    start = min(last, first + int(round(settle_cycles * period_s / TRUTH_DT_S)))
    return slice(start, last + 1)


def truth_summary(log: SimLog, terrain: Terrain, robot: Robot, ref: WalkRef, window: slice) -> dict[str, Any]:
    """The twin's metrics over ``window``, by the names ``hexcpg sim`` uses (and a fall anywhere)."""
    fell = fall_time(log, terrain, robot)
    if window.stop is None or window.stop - (window.start or 0) < 2:
        return {"fell": fell is not None, "fell_at_s": fell, "walked": False}
    return {
        "walked": True,
        "window_s": [float(log.t[window][0]), float(log.t[window][-1])],
        **measure(log, TRUTH_DT_S, terrain, ref, fell, window),
    }


def write_truth_log(path: str | Path, log: SimLog, wall: np.ndarray) -> Path:
    """The truth as a telemetry CSV (:func:`hexcpg.io.telemetry.columns`: goals as ``q_cmd``, true
    angles as ``q_meas``, torques as ``load``, contacts as ``touch`` and their complement as
    ``swing``, the true attitude) with the truth's own columns after them (:data:`TRUTH_COLUMNS`);
    written to a temporary file, then renamed."""
    p = Path(path)
    p.resolve().parent.mkdir(parents=True, exist_ok=True)  # missing folders are created (hexcpg.outputs)
    fd, tmp = tempfile.mkstemp(dir=p.resolve().parent, prefix=f".{p.name}.")
    no_cpg = (math.nan,) * N_LEGS
    with os.fdopen(fd, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns() + TRUTH_COLUMNS)
        for k in range(len(log.t)):
            contact = log.contact[k]
            row = format_row(
                log.t[k], "", no_cpg, ~contact, log.q_cmd[k], log.q_meas[k], log.load[k], contact, log.rpy[k]
            )
            row += [f"{wall[k]:.6f}"] + [f"{v:.9g}" for v in (*log.base_pos[k], *log.com[k], *log.foot_pos[k].ravel())]
            w.writerow(row)
    os.replace(tmp, p)
    return p


def read_truth_log(path: str | Path, n_joints: int = 4) -> tuple[SimLog, np.ndarray]:
    """A truth CSV of :func:`write_truth_log` read back: (its :class:`SimLog`, its ``wall_s``), the
    joints' arrays of a robot of ``n_joints`` a leg (the CSV pads 3-joint legs with empty columns)."""
    lg = load_log(path, extra=TRUTH_COLUMNS)
    x = lg.extra
    t = lg.t
    feet = np.stack([x[f"foot_{leg}_{a}_m"] for leg in LEG_NAMES for a in "xyz"], axis=1).reshape(-1, N_LEGS, 3)
    log = SimLog(
        t=t,
        base_pos=np.stack([x["base_x_m"], x["base_y_m"], x["base_z_m"]], axis=1),
        rpy=lg.rpy,
        imu_rpy=np.full((len(t), 3), np.nan),
        com=np.stack([x["com_x_m"], x["com_y_m"], x["com_z_m"]], axis=1),
        foot_pos=feet,
        foot_vel=np.gradient(feet, TRUTH_DT_S, axis=0) if len(t) > 1 else np.zeros_like(feet),
        contact=lg.touch,
        swing=np.zeros((len(t), N_LEGS), bool),
        load=lg.load[:, :, :n_joints],
        q_cmd=lg.q_cmd[:, :, :n_joints],
        q_meas=lg.q_meas[:, :, :n_joints],
        frames=np.zeros((0, 0)),
    )
    return log, x["wall_s"]
