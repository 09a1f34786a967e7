"""The telemetry as a ROS 2 bag in MCAP (``--log run.mcap``): the writer.

:class:`BagTicks` writes a run's bag tick by tick (in ``--log run.mcap``'s recorder process,
:mod:`hexcpg.io.bag_recorder`); :class:`TelemetryMCAP` is the same bag written in the loop's own
process, an observer beside :class:`~hexcpg.io.telemetry.TelemetryCSV`: the same tick, as the
ROS 2 messages of :mod:`hexcpg.io.ros2_topics`, in an MCAP file with
the ``ros2`` profile (``ros2msg`` schemas, CDR messages, zstd chunks), which ``ros2 bag``,
Foxglove and PlotJuggler open. A chunk is closed and flushed to the file every
:data:`FLUSH_S` of the run's clock or of the wall clock, whichever comes first, so a run
killed at any moment keeps every tick but those of its last :data:`FLUSH_S` (the chunk under
way); :func:`hexcpg.io.ros2_bag_reader.load_bag` reads such a file up to its last whole
chunk and says so, gives the same :class:`~hexcpg.io.telemetry.TelemetryLog` as ``load_log``
gives of a CSV (decoded with ``mcap-ros2-support``), and ``write_bag`` / ``write_csv`` there
convert a log (CSV -> MCAP -> CSV gives the CSV back byte for byte).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np

from .. import __version__
from ..errors import HexcpgError
from ..outputs import LOG_SUFFIXES
from ..robot import Robot
from .ros2_msgs import LATCHED_QOS_YAML, LATCHED_TOPICS, TOPICS, schema_name, schema_text
from .ros2_topics import BasePose, TickEncoder, encode_event, encode_string, stamp_ns

if TYPE_CHECKING:
    from ..locomotion.controller import Action, Observation

FLUSH_S = 0.5  # s: a chunk is written at least this often (run clock or wall clock), the most a kill loses
METADATA_NAME = "hexcpg"  # the MCAP metadata record: robot, joints per leg, hexcpg version


def _mcap() -> Any:
    try:
        import mcap.writer
    except ImportError:  # pragma: no cover - a dependency
        raise HexcpgError("MCAP logs need mcap and mcap-ros2-support: pip install mcap mcap-ros2-support") from None
    return mcap.writer


def urdf_text(robot: Robot) -> str:
    """The URDF that ``hexcpg export --urdf`` writes, as text (``/robot_description``)."""
    from ..export.urdf import urdf_xml

    return urdf_xml(robot)


class BagWriter:
    """The MCAP file of a run: schemas and channels of every topic, the robot's URDF (latched)
    and metadata at the start; :meth:`write` a tick's messages; :meth:`finish` the summary."""

    def __init__(self, stream: IO[bytes], robot: Robot, t0_s: float, urdf: str | None = None):
        mw = _mcap()
        self._w = mw.Writer(stream, chunk_size=1 << 26, compression=mw.CompressionType.ZSTD)
        self._w.start(profile="ros2", library=f"hexcpg {__version__}")
        schemas: dict[str, int] = {}
        self.channel: dict[str, int] = {}
        for topic, typ in TOPICS.items():
            if typ not in schemas:
                schemas[typ] = self._w.register_schema(schema_name(typ), "ros2msg", schema_text(typ).encode())
            meta = {"offered_qos_profiles": LATCHED_QOS_YAML} if topic in LATCHED_TOPICS else {}
            self.channel[topic] = self._w.register_channel(topic, "cdr", schemas[typ], meta)
        self._w.add_metadata(
            METADATA_NAME, {"robot": robot.name, "joints_per_leg": str(robot.n_joints), "hexcpg": __version__}
        )
        ns = stamp_ns(t0_s)
        text = urdf if urdf is not None else urdf_text(robot)
        self._w.add_message(self.channel["/robot_description"], ns, encode_string(text), ns)
        self.finished = False

    def write(self, t_ns: int, messages: list[tuple[str, bytes]]) -> None:
        add, ch = self._w.add_message, self.channel
        for topic, data in messages:
            add(ch[topic], t_ns, data, t_ns)

    def event(self, t_s: float, kind: str, detail: str) -> None:
        ns = stamp_ns(t_s)
        self._w.add_message(self.channel["/hexcpg/events"], ns, encode_event(t_s, kind, detail), ns)

    def flush(self) -> None:
        """Close the chunk under way and flush the file."""
        self._w.flush()

    def finish(self) -> None:
        if not self.finished:
            self.finished = True
            self._w.finish()


class EventTracker:
    """What changed since the last tick, as (kind, detail) events: the gait and the heading in
    force (the commands that took effect; the yaw rate applied moves with the heading hold's
    correction every tick, so it is not an event)."""

    def __init__(self) -> None:
        self._last: tuple[str, float, float] | None = None

    def changes(self, gait: str, heading_rad: float, yaw_rate_rad_s: float) -> list[tuple[str, str]]:
        now = (gait, heading_rad, yaw_rate_rad_s)
        last, self._last = self._last, now
        if last is None:
            return [("start", f"gait {gait}, heading {heading_rad:.6g} rad, yaw rate {yaw_rate_rad_s:.6g} rad/s")]
        out = []
        if gait != last[0]:
            out.append(("gait", f"{last[0]} -> {gait}"))
        if heading_rad != last[1] and not (math.isnan(heading_rad) and math.isnan(last[1])):
            out.append(("command", f"heading {last[1]:.6g} -> {heading_rad:.6g} rad"))
        return out


def end_events(reason: str, ending: str, failed: str | None) -> list[tuple[str, str]]:
    """The loop's end of a run as events: a ``fault`` for what failed, if anything, then the
    ``stop`` with its reason and where it ended (the bag's and Foxglove's ``/hexcpg/events``)."""
    stop = f"{reason}; ended {'in a hold' if ending == 'hold' else 'at the stand'}"
    return [*([("fault", failed)] if failed else []), ("stop", stop)]


class BagTicks:
    """A run's bag at ``path``, tick by tick: :meth:`tick` a tick's messages, :meth:`event` one
    event, :meth:`close` the rest. A chunk is flushed at least every :data:`FLUSH_S` (run clock or
    wall clock), its ``/hexcpg/stability`` at its end. The file is created at the first tick."""

    def __init__(self, path: str | Path, robot: Robot, urdf: str | None = None):
        self.path = Path(path)
        self.robot = robot
        self.encoder = TickEncoder(robot)
        _mcap()  # imported now, and the URDF built now: not in the first tick (3.5 s at load 10)
        self._urdf = urdf if urdf is not None else urdf_text(robot)
        self._stances: list[tuple[float, np.ndarray, np.ndarray, float, np.ndarray | None]] = []
        self._file: IO[bytes] | None = None
        self._bag: BagWriter | None = None
        self._flushed_t = self._flushed_wall = 0.0

    def _open(self, t_s: float) -> BagWriter:
        self.path.parent.mkdir(parents=True, exist_ok=True)  # missing folders are created (hexcpg.outputs)
        self._file = self.path.open("wb")
        self._bag = BagWriter(self._file, self.robot, t_s, self._urdf)
        self._flushed_t, self._flushed_wall = t_s, time.monotonic()
        return self._bag

    def event(self, t_s: float, kind: str, detail: str) -> None:
        (self._bag or self._open(t_s)).event(t_s, kind, detail)

    def tick(
        self,
        t: float,
        gait: str,
        y: np.ndarray,
        swing: np.ndarray,
        touch: np.ndarray,
        q_cmd: np.ndarray,
        q_meas: np.ndarray | None,
        load: np.ndarray | None,
        rpy: np.ndarray | None,
        heading_rad: float,
        yaw_rate_rad_s: float,
        foot: np.ndarray,
        base: tuple[np.ndarray, np.ndarray] | None,
    ) -> None:
        """One tick's messages (the arguments of :meth:`TickEncoder.encode`, the margin later)."""
        bag = self._bag or self._open(t)
        msgs = self.encoder.encode(
            t, gait, y, swing, touch, q_cmd, q_meas, load, rpy, None, heading_rad, yaw_rate_rad_s, foot, base
        )  # /hexcpg/stability at the chunk's end: the margins of its ticks at once
        bag.write(stamp_ns(t), msgs)
        r = None if rpy is None else np.array(rpy, dtype=float)
        self._stances.append((t, np.array(foot, dtype=float), np.array(swing, bool), heading_rad, r))
        if t - self._flushed_t >= FLUSH_S - 1e-9 or time.monotonic() - self._flushed_wall >= FLUSH_S:
            self._flush(bag)
            self._flushed_t, self._flushed_wall = t, time.monotonic()

    def _flush(self, bag: BagWriter) -> None:
        """The chunk's /hexcpg/stability, then the chunk to the file. The margins are those of
        :func:`~hexcpg.io.telemetry.tick_margin`, the commanded stance's along the heading, from
        :func:`~hexcpg.stability.stability_trace` over the chunk's ticks at once (the same
        margins, 25x cheaper than one hull a tick: benchmarks' stability section)."""
        from ..stability import stability_trace

        ticks, self._stances = self._stances, []
        if ticks:
            margin = np.empty(len(ticks))
            headings = np.array([h for _, _, _, h, _ in ticks])
            feet = np.array([f[:, :2] for _, f, _, _, _ in ticks])
            down = ~np.array([sw for _, _, sw, _, _ in ticks])
            for h in np.unique(headings):  # one trace a heading in force (a command may change it)
                at = np.flatnonzero(headings == h)
                margin[at] = stability_trace(feet[at], down[at], (0.0, 0.0), float(h)).longitudinal_m
            for (t, f, sw, _, rpy), m in zip(ticks, margin):
                bag.write(stamp_ns(t), [("/hexcpg/stability", self.encoder.stability(t, float(m), rpy, f, sw))])
        bag.flush()

    def close(self) -> None:
        if self._bag is not None:
            if self._stances:
                self._flush(self._bag)
            self._bag.finish()
        if self._file is not None and not self._file.closed:
            self._file.close()


class TelemetryMCAP:
    """Observer: the run as a ROS 2 bag (MCAP) written in the loop's own process (a chunk flushed
    at least every :data:`FLUSH_S`). ``--log run.mcap`` writes it from a recorder process instead
    (:class:`hexcpg.io.bag_recorder.BagRecorder`: the same bytes, off the loop), which this is the
    baseline of. ``base_pose``: the ground truth of base_link in odom (the simulation's), else the
    IMU's attitude at the stand's height.
    """

    def __init__(self, path: str | Path, robot: Robot, base_pose: BasePose | None = None):
        self.path = Path(path)
        self.robot = robot
        self.base_pose = base_pose
        self.ticks = BagTicks(path, robot)
        self.events = EventTracker()
        self._t = 0.0
        self.rows = 0

    def on_tick(self, k: int, obs: Observation, action: Action) -> None:
        tk = action.tick
        t = self._t = action.t_s
        for kind, detail in self.events.changes(action.gait, action.heading_rad, action.yaw_rate_rad_s):
            self.ticks.event(t, kind, detail)
        base = self.base_pose() if self.base_pose is not None else None
        self.ticks.tick(
            t,
            action.gait,
            tk.y,
            tk.swing,
            action.touch,
            action.q,
            obs.q,
            obs.load,
            obs.rpy,
            action.heading_rad,
            action.yaw_rate_rad_s,
            tk.foot,
            base,
        )
        self.rows += 1

    def ended(self, reason: str, ending: str, failed: str | None) -> None:
        """The loop's end of the run: a ``stop`` event (and a ``fault`` one for what failed)."""
        if self.rows == 0:
            return
        for kind, detail in end_events(reason, ending, failed):
            self.ticks.event(self._t, kind, detail)

    def close(self) -> None:
        self.ticks.close()


def check_log_folders(paths: list[str]) -> None:
    """Each ``--log`` path a ``.csv`` or ``.mcap`` file in an existing folder (``hexcpg serve``'s:
    walk 1 writes it, walk n > 1 ``STEM-n`` beside it)."""
    from ..errors import ParameterError

    for log in paths:
        if Path(log).suffix not in LOG_SUFFIXES or not Path(log).resolve().parent.is_dir():
            raise ParameterError("--log", log, "a .csv or .mcap file in an existing folder")
