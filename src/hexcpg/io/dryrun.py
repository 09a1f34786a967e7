"""The dry run: the robot runner's path without a port.

Every command goes through the same checks and tick conversion as the servo bus
(:class:`hexcpg.servo_units.ServoMap`, in each joint's servo model's ticks), and the positions
read back are the commanded ones as whole ticks. Paced to the wall clock by default, as the robot is.
"""

from __future__ import annotations

import numpy as np

from ..legs import N_LEGS
from ..locomotion.controller import Observation
from ..robot import Robot
from ..servo_units import ServoMap
from .backend import check_command
from .clock import Pacer, WallClock
from .kinematic import KinematicBackend
from .loop import move_to


class DryRunBackend(KinematicBackend):
    """Commands are checked, turned into ticks and echoed back; no port, no IMU."""

    name = "dry-run"

    def __init__(self, robot: Robot, dt_s: float, paced: bool = True, clock=None):
        super().__init__(robot, dt_s)
        self.realtime = bool(paced)
        self.map = ServoMap.of(robot)
        self.clock = clock or WallClock()
        self._pacer = Pacer(dt_s, self.clock) if paced else None
        self._k = 0
        self.q = self.map.to_rad(self.map.to_ticks(np.tile(robot.standing_q, (N_LEGS, 1))))
        self._stand = self.q.copy()
        self.last_command = self.q.copy()
        self.sent = 0

    def start(self, q_stand: np.ndarray) -> None:
        self._stand = check_command(self.robot, q_stand).copy()
        move_to(self, np.clip(self.q, self.robot.lower, self.robot.upper), self._stand)

    def stop(self, hold: bool) -> str:
        if hold:
            return "hold"
        move_to(self, self.last_command, self._stand)  # from the command, not its rounded echo
        return "stand"

    def read(self) -> Observation:
        return Observation(t_s=self.now(), q=self.q.copy())

    def command(self, q: np.ndarray) -> None:
        q = check_command(self.robot, q)
        ticks = self.map.to_ticks(q)  # the real bus's checks
        self.q, self.last_command = self.map.to_rad(ticks), q.copy()
        self.sent += 1

    def advance(self) -> None:
        self._k += 1
        if self._pacer is not None:
            self._pacer.wait()

    def now(self) -> float:
        return self.clock.now() if self._pacer is not None else self._k * self.dt_s
