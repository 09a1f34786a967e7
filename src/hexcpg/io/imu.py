"""What a backend needs of an IMU, whichever delivers it: the serial reader of the real
mySen-M (:class:`hexcpg.hardware.imu.SerialImuReader`) or the simulated one
(:class:`hexcpg.sim.sensors.EmulatedImu`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class ImuSample:
    """One IMU reading: device time (s) and roll, pitch, yaw (rad)."""

    t_s: float
    rpy: np.ndarray


class ImuReader(Protocol):
    """What the robot runner needs of an IMU: the newest sample, or None if none yet."""

    def latest(self) -> ImuSample | None: ...

    def close(self) -> None: ...
