"""The kinematic (ideal) backend behind ``hexcpg walk``: every joint is where it was sent.

No physics and no sensors beyond the joints: ``read`` reports the last command exactly,
there is no IMU (heading and attitude feedback rest) and no load (touch feedback
rests). Its clock is the tick count, so it runs as fast as the controller does.
"""

from __future__ import annotations

import numpy as np

from ..legs import N_LEGS
from ..locomotion.controller import Observation
from ..robot import Robot
from .backend import check_command
from .loop import move_to


class KinematicBackend:
    """The ideal robot: joints follow their commands exactly, nothing else is measured."""

    name = "kinematic"
    realtime = False

    def __init__(self, robot: Robot, dt_s: float):
        self.robot, self.dt_s = robot, float(dt_s)
        self.q = np.tile(robot.standing_q, (N_LEGS, 1)).astype(float)
        self._stand = self.q.copy()
        self._k = 0

    def start(self, q_stand: np.ndarray) -> None:
        self._stand = check_command(self.robot, q_stand).copy()
        self.q = self._stand.copy()

    def read(self) -> Observation:
        return Observation(t_s=self._k * self.dt_s, q=self.q.copy())

    def command(self, q: np.ndarray) -> None:
        self.q = check_command(self.robot, q).copy()

    def advance(self) -> None:
        self._k += 1

    def now(self) -> float:
        return self._k * self.dt_s

    def stop(self, hold: bool) -> str:
        if hold:
            return "hold"
        move_to(self, self.q, self._stand)
        return "stand"

    def close(self) -> None:
        pass
