"""A logged run (a :mod:`hexcpg.io.telemetry` CSV from any backend) replayed in the dashboard.

:func:`read_replay` checks the whole file before anything is served (over
:data:`MAX_REPLAY_BYTES`, not CSV, wrong columns, a truncated or unreadable row: one
:class:`~hexcpg.errors.ConfigError` naming the file, the row and what is allowed);
:meth:`Replay.frame_at` gives the frame the page shows at a time of the slider, with the
plots' recent history.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ConfigError

if TYPE_CHECKING:  # imported where used: `hexcpg --help` needs only MAX_REPLAY_BYTES of this module
    from ..io.telemetry import TelemetryLog
    from ..robot import Robot

HISTORY_S = 6.0  # s of history sent with a replayed frame (the live plots' window)
# The largest telemetry CSV replayed: 64 MiB, about 82,000 ticks (14 min at 100 Hz; a row is
# ~820 bytes). Reading one takes ~0.1 s and ~5.5 MB of memory per MB of file (measured on a
# 60 s dry-run log, 2 cores), so ~7 s and ~350 MB at the limit.
MAX_REPLAY_BYTES = 64 * 1024 * 1024


@dataclass(frozen=True)
class Replay:
    """A telemetry log ready for the slider: ``log`` and the times it spans."""

    path: Path
    log: TelemetryLog

    @property
    def t0(self) -> float:
        return float(self.log.t[0])

    @property
    def t1(self) -> float:
        return float(self.log.t[-1])

    @property
    def joints_per_leg(self) -> int:
        """The joints the log commanded per leg (the CSV has 4 columns a leg; a 3-joint robot's
        fourth stays empty)."""
        return int(np.isfinite(self.log.q_cmd).any(axis=(0, 1)).sum())

    def index_at(self, t_s: float) -> int:
        """The last tick at or before ``t_s`` (the first one before the log starts)."""
        i = int(np.searchsorted(self.log.t, t_s, side="right")) - 1
        return min(max(i, 0), len(self.log.t) - 1)

    def frame_at(self, robot: Robot, t_s: float) -> dict[str, Any]:
        """The frame at ``t_s`` with ``hist``: t, y, stance, contact, rpy and margin of the
        :data:`HISTORY_S` before it, for the plots."""
        from .frames import make_frame

        lg, i = self.log, self.index_at(t_s)
        n = robot.n_joints  # the log's columns past the robot's joints are empty
        load = lg.load[i, :, :n] if np.isfinite(lg.load[i]).any() else None
        rpy = lg.rpy[i] if np.isfinite(lg.rpy[i]).all() else None
        contact = lg.touch[i] if load is not None else ~lg.swing[i]
        f = make_frame(
            robot,
            lg.t[i],
            lg.gait[i],
            lg.y[i],
            lg.swing[i],
            lg.q_cmd[i, :, :n],
            contact,
            rpy,
            float(lg.margin_m[i]),
            float(lg.heading_rad[i]),
            float(lg.yaw_rate_rad_s[i]),
            load,
        )
        j = self.index_at(lg.t[i] - HISTORY_S)
        step = max(1, (i - j) // 300)  # at most ~300 points per plot
        sl = slice(j, i + 1, step)

        def rows(a: np.ndarray) -> list[Any]:
            return [[None if not math.isfinite(v) else round(float(v), 5) for v in np.atleast_1d(r)] for r in a[sl]]

        f["type"] = "replay"
        f["index"] = i
        f["hist"] = {
            "t": [round(float(v), 6) for v in lg.t[sl]],
            "y": rows(lg.y),
            "stance": rows((~lg.swing).astype(float)),
            "contact": rows((lg.touch if load is not None else ~lg.swing).astype(float)),
            "rpy": rows(lg.rpy),
            "margin": rows(lg.margin_m[:, None]),
        }
        return f


def read_replay(path: str | Path, robot: Robot | None = None) -> Replay:
    """A checked :class:`Replay` of the telemetry CSV at ``path`` (ConfigError if it is not one,
    or if given, not a log of a robot with ``robot``'s joints per leg)."""
    from ..io.ros2_bag_reader import read_log

    p = Path(path)
    if not p.is_file():
        raise ConfigError(str(p), "file", "not found (a telemetry CSV written with --log)")
    size = p.stat().st_size
    if size > MAX_REPLAY_BYTES:
        raise ConfigError(
            str(p), "file", f"{size / 2**20:.1f} MiB; a replay is at most {MAX_REPLAY_BYTES / 2**20:g} MiB"
        )
    log = read_log(p)  # a telemetry CSV or a hexcpg ROS 2 bag
    if not np.all(np.isfinite(log.t)) or np.any(np.diff(log.t) < 0):
        raise ConfigError(str(p), "t_s", "finite times that never decrease")
    replay = Replay(p, log)
    if robot is not None and replay.joints_per_leg != robot.n_joints:
        raise ConfigError(
            str(p),
            "robot",
            f"a log of {replay.joints_per_leg} joints per leg, but --robot {robot.name} has {robot.n_joints}: "
            "give --robot the robot that walked it",
        )
    return replay
