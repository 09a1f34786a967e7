"""The digital twin: the MuJoCo robot behind the AX-12A emulator.

:class:`MujocoPlant` is a plant for :class:`hexcpg.hardware.emulator.AX12Emulator`
(it meets the emulator's ``Plant`` protocol without importing it): the emulator's
servos take their goal positions from SYNC_WRITEs and report present position, speed
and load from MuJoCo, while the emulator's bus clock advances the physics. The robot
runner then walks the simulated robot through the real SDK and the real bytes.
"""

from __future__ import annotations

import numpy as np

from .. import ax12a
from ..legs import N_LEGS
from ..robot import Robot
from . import sensors
from .backend import MujocoBackend
from .mjcf import TIMESTEP_S, build_model, parse_terrain


class MujocoPlant:
    """The robot in MuJoCo, as 24 servos addressed by ID."""

    def __init__(self, robot: Robot, terrain: str = "flat", seed: int = 0, settle_s: float = 0.5):
        self.robot = robot
        self.terrain = parse_terrain(terrain)
        self.backend = MujocoBackend(build_model(robot, self.terrain, seed), robot, TIMESTEP_S)
        self.backend.reset(self.terrain)
        self._where = {int(robot.servo_id[i, j]): (i, j) for i in range(N_LEGS) for j in range(4)}
        self._goal = np.tile(robot.standing_q, (N_LEGS, 1))
        self._torque = np.ones((N_LEGS, 4), bool)
        self._acc = 0.0
        self.t = 0.0
        self.base_path: list[np.ndarray] = []
        for _ in range(int(round(settle_s / TIMESTEP_S))):
            self.backend.step()

    def set_goal(self, servo_id: int, ticks: int, speed_raw: int = 0) -> None:
        i, j = self._where[int(servo_id)]
        q = float(ax12a.ticks_to_rad(int(ticks), self.robot.servo_zero[i, j], self.robot.servo_direction[i, j]))
        self._goal[i, j] = min(self.robot.upper[j], max(self.robot.lower[j], q))
        self.backend.command(self._goal)

    def set_torque(self, servo_id: int, on: bool) -> None:
        i, j = self._where[int(servo_id)]
        self._torque[i, j] = bool(on)

    def advance(self, dt_s: float) -> None:
        """Let ``dt_s`` of physics pass (in whole 5 ms steps; the rest is carried over)."""
        self._acc += dt_s
        while self._acc >= TIMESTEP_S:
            self.backend.step()
            self._acc -= TIMESTEP_S
            self.t += TIMESTEP_S
            if int(round(self.t / TIMESTEP_S)) % 2 == 0:
                self.base_path.append(np.array([self.t, *self.backend.truth().base_pos]))

    def present(self, servo_id: int) -> tuple[int, int, int]:
        """(position ticks, speed register, load register) as the servo reports them."""
        i, j = self._where[int(servo_id)]
        q, qd, torque = self.backend.joint_state()  # the backend's public accessors only
        zero, direction = self.robot.servo_zero[i, j], self.robot.servo_direction[i, j]
        pos = int(
            ax12a.rad_to_ticks(np.array(q[i, j]), zero, direction, self.robot.lower[j] - 1.0, self.robot.upper[j] + 1.0)
        )
        speed = int(ax12a.rad_s_to_present_speed(float(qd[i, j]) * direction))
        load = int(ax12a.nm_to_load(float(torque[i, j]) * direction))
        return pos, speed, load

    def rpy(self) -> tuple[float, np.ndarray]:
        """(t, true roll/pitch/yaw) for an :class:`~hexcpg.hardware.imu.EmulatedImu`."""
        q = self.backend.truth().base_quat
        return self.t, np.array([float(v) for v in sensors.quat_to_rpy(q)])

    def speed_mps(self, skip_s: float = 2.0) -> float:
        """Mean forward (x) speed of the base after ``skip_s``."""
        path = np.array(self.base_path)
        if len(path) < 2:
            return 0.0
        keep = path[path[:, 0] >= path[0, 0] + skip_s]
        if len(keep) < 2:
            return 0.0
        return float((keep[-1, 1] - keep[0, 1]) / (keep[-1, 0] - keep[0, 0]))
