"""The simulation's ground truth of the body's pose, for the ROS 2 streams' ``odom -> base_link``."""

from __future__ import annotations

import numpy as np

from ..io.ros2_topics import BasePose
from .backend import MujocoBackend
from .mjcf import BASE_BODY


def base_pose(backend: MujocoBackend) -> BasePose:
    """A callable giving the base body's (3,) m position and (4,) quaternion (w, x, y, z) in
    the world frame now (views of MuJoCo's state, read at each tick)."""
    body = backend.model.body(BASE_BODY).id
    views: list = [None, None, None]  # the MjData they view, and its rows (each access of d.xpos makes a new view)

    def pose() -> tuple[np.ndarray, np.ndarray]:
        d = backend.data
        if d is not views[0]:
            views[:] = d, d.xpos[body], d.xquat[body]
        return views[1], views[2]

    return pose
