"""A telemetry log's commands replayed through the MuJoCo twin under a servo profile.

:func:`replay_input` takes what identification needs from a log (any backend's
:class:`~hexcpg.io.telemetry.TelemetryLog`: ``robot``, ``sim`` or the twin) and refuses, with
one line, a log that cannot be replayed: no measured joints (the kinematic walk), too
short, or other joints than the robot's. :class:`Replayer` then drops the twin at the log's
first command, settles it as every walk starts, and sends the log's commands tick by tick,
reading the joints as the servos would: the replayed trajectory to set beside the measured one.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from ..errors import ConfigError
from ..io.telemetry import TelemetryLog
from ..legs import N_LEGS
from ..robot import Robot
from ..sim.backend import MujocoBackend
from ..sim.model import TIMESTEP_S as PHYSICS_STEP_S
from ..sim.model import build_model, parse_terrain
from ..sim.profile import ServoProfile

MIN_LOG_S = 3.0  # a 2 s cycle and a half: every joint moves both ways under load at least once


@dataclass(frozen=True)
class ReplayInput:
    """What a log gives identification (leading axis T ticks, joints (6, n), SI units)."""

    source: str
    dt_s: float
    t_s: np.ndarray
    q_cmd: np.ndarray
    q_meas: np.ndarray
    load: np.ndarray | None  # None where the log measured no loads; NaN in a joint it did not load on every tick
    rpy: np.ndarray | None  # None without an IMU

    @property
    def load_joints(self) -> np.ndarray:
        """(n,) bool: the joints whose loads the log has, every leg on every tick (hexcpg robot
        reads joint 1's, for the touch detector; sim and the twin's truth every joint's)."""
        if self.load is None:
            return np.zeros(self.q_cmd.shape[2], bool)
        return np.isfinite(self.load).all(axis=(0, 1))

    @property
    def duration_s(self) -> float:
        return float(len(self.t_s) * self.dt_s)

    def window(self, duration_s: float) -> ReplayInput:
        """The first ``duration_s`` of the log (a shorter fit)."""
        k = max(2, int(round(duration_s / self.dt_s)))
        cut = {f: getattr(self, f)[:k] for f in ("t_s", "q_cmd", "q_meas")}
        return ReplayInput(
            self.source,
            self.dt_s,
            cut["t_s"],
            cut["q_cmd"],
            cut["q_meas"],
            None if self.load is None else self.load[:k],
            None if self.rpy is None else self.rpy[:k],
        )


def read_log(path: str | Path) -> TelemetryLog:
    """A telemetry log through the one reader (CSV or a hexcpg ROS 2 bag, ``.mcap``: the same
    :class:`TelemetryLog` from any backend)."""
    from ..io.ros2_bag_reader import read_log as read_any

    return read_any(path)


def replay_input(log: TelemetryLog, robot: Robot, source: str, min_s: float = MIN_LOG_S) -> ReplayInput:
    """Check ``log`` against ``robot`` and take its commands, joints, loads and IMU."""
    n = robot.n_joints
    cmd_cols = np.isfinite(log.q_cmd).all(axis=(0, 1))  # (4,) which joint columns hold commands
    if int(cmd_cols.sum()) != n or not cmd_cols[:n].all():
        raise ConfigError(
            source,
            "joints",
            f"the log commands {int(cmd_cols.sum())} joints a leg, the robot {robot.name!r} has {n}: "
            "a log and its robot must have the same joints",
        )
    q_meas = log.q_meas[:, :, :n]
    if not np.isfinite(q_meas).any():
        raise ConfigError(
            source, "q_meas", "no measured joints (a kinematic walk?): identify needs a log of sim, robot or the twin"
        )
    cmd = log.q_cmd[:, :, :n]
    # the CSV keeps 9 figures of a measured joint: 1e-7 rad, where no servo is that exact (a tick: 5e-3)
    if np.allclose(q_meas[1:], cmd[:-1], rtol=0.0, atol=1e-7) or np.allclose(q_meas, cmd, rtol=0.0, atol=1e-7):
        raise ConfigError(
            source,
            "q_meas",
            "the joints are the commands (a kinematic walk): identify needs a log of sim, robot or the twin",
        )
    if not np.isfinite(q_meas).all():
        raise ConfigError(source, "q_meas", "some ticks lack measured joints: every tick must measure every joint")
    dt = float(np.median(np.diff(log.t))) if len(log.t) > 1 else 0.0
    if not dt > 0 or len(log.t) * dt < min_s:
        raise ConfigError(
            source, "t_s", f"{len(log.t) * max(dt, 0.0):.2f} s of log: identify needs at least {min_s:g} s of walking"
        )
    dt = PHYSICS_STEP_S * max(1, round(dt / PHYSICS_STEP_S))  # the replay's control period: whole physics steps
    load = log.load[:, :, :n]
    loaded = np.isfinite(load).all(axis=(0, 1))  # (n,) the joints loaded on every leg and tick
    rpy = log.rpy
    return ReplayInput(
        source,
        dt,
        log.t.copy(),
        log.q_cmd[:, :, :n].copy(),
        q_meas.copy(),
        np.where(loaded, load, np.nan) if loaded.any() else None,
        rpy.copy() if np.isfinite(rpy).all() else None,
    )


@dataclass(frozen=True)
class Replayed:
    """The twin's joints (T, 6, n) rad and loads (T, 6, n) N m under the log's commands."""

    q: np.ndarray
    load: np.ndarray


class Replayer:
    """Replays one log's commands, on one compiled model, under any profile."""

    def __init__(self, robot: Robot, data: ReplayInput, terrain: str = "flat", model: mujoco.MjModel | None = None):
        self.robot, self.data = robot, data
        self.terrain = parse_terrain(terrain)
        # a model given is reused: each run writes every key of its profile into it
        self.model = model if model is not None else build_model(robot, self.terrain)

    def run(self, profile: ServoProfile) -> Replayed:
        """The log's commands through the twin under ``profile`` (the log's first command is the stand)."""
        d = self.data
        backend = MujocoBackend(self.model, self.robot, d.dt_s, terrain=self.terrain, profile=profile)
        backend.start(d.q_cmd[0])
        n_ticks, n = len(d.q_cmd), self.robot.n_joints
        q, load = np.empty((n_ticks, N_LEGS, n)), np.empty((n_ticks, N_LEGS, n))
        for k in range(n_ticks):
            obs = backend.read()
            q[k], load[k] = obs.q, obs.load
            backend.command(d.q_cmd[k])
            backend.advance()
        return Replayed(q, load)
