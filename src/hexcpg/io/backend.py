"""The backend interface: what the one loop needs of a robot, simulated or real.

A backend measures (:meth:`Backend.read`), takes 24 joint commands
(:meth:`Backend.command`), lets one control period pass (:meth:`Backend.advance`: the
physics steps, or the wall clock is waited for) and ends safely
(:meth:`Backend.stop`, :meth:`Backend.close`). The kinematic ideal
(:class:`~hexcpg.io.kinematic.KinematicBackend`), MuJoCo
(:class:`~hexcpg.sim.backend.MujocoBackend`), the dry run
(:class:`~hexcpg.io.dryrun.DryRunBackend`) and the Dynamixel bus
(:class:`~hexcpg.hardware.backend.DynamixelBackend`) implement it; the loop
(:func:`hexcpg.io.loop.run`) and the controller never know which one they drive.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ..errors import HexcpgError, ParameterError, ShapeError
from ..legs import LEG_NAMES, N_LEGS
from ..locomotion.controller import Observation
from ..robot import Robot

ENDINGS = ("stand", "hold")  # every run ends at the stand or in a hold


def check_command(robot: Robot, q: np.ndarray) -> np.ndarray:
    """``q`` as a (6, n) float array (n joints per leg), or an error naming the first bad joint (nothing is sent)."""
    q = np.asarray(q, dtype=float)
    if q.shape != (N_LEGS, robot.n_joints):
        raise ShapeError("q", q.shape, f"({N_LEGS}, {robot.n_joints})")
    if not np.isfinite(q).all():
        raise ParameterError("q", "non-finite", "finite joint angles (nothing was sent)")
    lo, hi = robot.lower - 1e-9, robot.upper + 1e-9
    bad = (q < lo) | (q > hi)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise ParameterError(
            f"q[{LEG_NAMES[i]} joint {j + 1}]",
            float(q[i, j]),
            f"within [{robot.lower[j]:.3f}, {robot.upper[j]:.3f}] rad (nothing was sent)",
        )
    return q


class Backend(Protocol):
    """The small interface every backend implements.

    Attributes
    ----------
    dt_s : s, the control period.  realtime : True where :meth:`advance` waits for the
    wall clock (hardware), False where it runs as fast as it can (simulation).
    name : a short name for summaries ("kinematic", "mujoco", "dry-run", "dynamixel").
    """

    dt_s: float
    realtime: bool
    name: str

    def start(self, q_stand: np.ndarray) -> None:
        """Bring up and move to the stand ``q_stand`` (6, 4) rad; nothing moves before this."""

    def read(self) -> Observation:
        """What the sensors measure now."""

    def command(self, q: np.ndarray) -> None:
        """Send 24 joint angles (6, 4) rad; a non-finite or out-of-limit one is refused."""

    def advance(self) -> None:
        """Let one control period pass."""

    def now(self) -> float:
        """s, the backend's clock (simulated or wall)."""

    def stop(self, hold: bool) -> str:
        """End the walk: back to the stand, or (``hold``) stay where the robot is.

        Returns the ending, one of :data:`ENDINGS`.
        """

    def close(self) -> None:
        """Release ports and threads (idempotent)."""


class BackendFault(HexcpgError):
    """The backend lost something it needs (a servo, the link) mid-run: the loop holds.

    Attributes: ``reason`` (one line) and ``failed`` (what failed, e.g. a servo).
    """

    def __init__(self, reason: str, failed: str | None = None):
        self.reason, self.failed = reason, failed
        super().__init__(reason)


class StopRun(HexcpgError):
    """Raised by an observer to end a run early (a fall, say); ``reason`` says why."""

    def __init__(self, reason: str):
        self.reason = reason
        super().__init__(reason)
