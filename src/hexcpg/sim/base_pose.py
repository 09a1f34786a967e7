"""The simulation's ground truth of the body's pose, for the ROS 2 streams' ``odom -> base_link``,
and ``hexcpg sim``'s walk with its ``--log`` files and ``--foxglove`` stream fed from it."""

from __future__ import annotations

import contextlib
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ..io.loop import CommandSource, Fanout, Observer
from ..io.ros2_topics import BasePose
from .backend import MujocoBackend
from .model import BASE_BODY

if TYPE_CHECKING:
    from ..robot import Robot
    from .run import SimConfig, SimResult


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


def streamed_walk(
    cfg: SimConfig,
    robot: Robot,
    logs: Sequence[str] = (),
    foxglove: str | None = None,
    foxglove_public: bool = False,
    observers: Iterable[Observer] = (),
    sources: Iterable[CommandSource] = (),
) -> SimResult:
    """``hexcpg sim``'s walk (:func:`~.run.simulate_walk`): the ``--foxglove`` server started
    first (a port in use is refused before anything moves), the ``logs`` and the stream
    (:class:`TruthStreams`, a bag's recorder starting while the walk is built) fed the ground
    truth; on the main thread a stop signal (SIGINT, SIGTERM, SIGHUP) ends the walk between two
    ticks (:func:`~hexcpg.io.signals.main_thread_signals`, the previous handlers back at its end)
    and the walk it cut short is reported. The streams and the server are closed on the way
    out, whatever ended it (a log that cannot be opened included)."""
    from ..io.foxglove_live import foxglove_server, walk_streams
    from ..io.signals import main_thread_signals
    from .run import simulate_walk

    fox = foxglove_server(foxglove, foxglove_public, robot)
    early = TruthStreams(())
    try:
        if logs or fox is not None:  # a bag's recorder starts while the walk is built
            early = TruthStreams(walk_streams(logs, robot, None, fox, True, fox is None, wait=False))
        with main_thread_signals() as signals:  # a stop signal ends the walk between two ticks
            return simulate_walk(
                cfg,
                robot,
                observers=observers,
                sources=sources,
                probes=[early.probe],
                report_signal=True,
                signals=signals,
            )
    finally:
        try:
            early.close_unprobed()
        finally:
            if fox is not None:
                fox.stop()
