"""The simulation's ground truth of the body's pose, for the ROS 2 streams' ``odom -> base_link``,
and the streams of ``hexcpg sim``'s walk it feeds (:class:`TruthStreams`)."""

from __future__ import annotations

import contextlib
from collections.abc import Iterable
from typing import Any

import numpy as np

from ..io.loop import Fanout, Observer
from ..io.ros2_topics import BasePose
from .backend import MujocoBackend
from .model import BASE_BODY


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


class TruthStreams:
    """A simulated walk's ``--log`` and ``--foxglove`` observers, started before the walk is built
    (a bag's recorder starts meanwhile) and given the simulation's ground truth of the body once
    its backend exists: :meth:`probe` is ``simulate_walk``'s probe, and from it the loop closes
    them. A walk that never began leaves them to :meth:`close_unprobed`."""

    def __init__(self, streams: Iterable[Any]):
        self.streams, self.probed = list(streams), False

    def probe(self, backend: MujocoBackend, n: int) -> Observer:
        for stream in self.streams:
            if hasattr(stream, "base_pose"):
                stream.base_pose = base_pose(backend)
            getattr(stream, "ready", lambda: None)()  # a bag's recorder: ready before the first tick
        self.probed = True
        return Fanout(self.streams)

    def close_unprobed(self) -> None:
        """Close the streams if the walk never began (whatever it raised); the loop's otherwise."""
        if not self.probed:
            for stream in self.streams:
                with contextlib.suppress(Exception):
                    stream.close()
