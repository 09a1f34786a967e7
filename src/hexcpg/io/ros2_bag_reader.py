"""A hexcpg ROS 2 bag (MCAP) read back as telemetry, and the conversions CSV <-> MCAP.

:func:`load_bag` decodes the bag with ``mcap-ros2-support`` into the
:class:`~hexcpg.io.telemetry.TelemetryLog` that ``load_log`` gives of a CSV. It refuses, as
one :class:`~hexcpg.errors.ConfigError` naming the file, a file that is not MCAP, one whose
channels or schemas are not hexcpg's, and one without a tick; a file cut short (a killed run)
is read up to its last whole chunk, and the log's ``note`` says so.
"""

from __future__ import annotations

import csv
import math
import struct
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..inputs import MAX_LOG_BYTES, check_size
from ..kinematics.body import foot_positions
from ..legs import LEG_NAMES, N_LEGS
from ..outputs import atomic_output
from ..robot import Robot
from .ros2_bag import BagWriter
from .ros2_msgs import TOPICS, schema_name, schema_text
from .ros2_topics import TickEncoder, stamp_ns
from .telemetry import N_JOINTS, TelemetryLog, columns, format_row, load_log

MCAP_MAGIC = b"\x89MCAP0\r\n"
# The topics a bag needs to be read back as telemetry (the others are for the viewers).
NEEDED_TOPICS = ("/joint_states", "/joint_commands", "/hexcpg/cpg", "/hexcpg/stability")
_JOINT = {f"{leg}_j{k + 1}": (i, k) for i, leg in enumerate(LEG_NAMES) for k in range(N_JOINTS)}


def _read_errors() -> tuple[type[BaseException], ...]:
    """What a cut or damaged file raises in the reader (a record or chunk that ends early)."""
    from mcap.exceptions import McapError

    errors: list[type[BaseException]] = [McapError, struct.error, EOFError, ValueError]
    try:
        import zstandard

        errors.append(zstandard.ZstdError)
    except ImportError:  # pragma: no cover - mcap's dependency
        pass
    return tuple(errors)


def _check_schemas(path: Path, channels: dict[int, Any], schemas: dict[int, Any]) -> dict[str, int]:
    """topic -> channel id of the hexcpg topics, each with hexcpg's schema (ConfigError if not)."""
    by_topic = {c.topic: c for c in channels.values()}
    missing = [t for t in NEEDED_TOPICS if t not in by_topic]
    if missing:
        raise ConfigError(
            str(path), "topics", f"not a hexcpg bag: no {', '.join(missing)} (write one with --log FILE.mcap)"
        )
    out = {}
    for topic, ch in by_topic.items():
        typ = TOPICS.get(topic)
        if typ is None:
            continue
        schema = schemas.get(ch.schema_id)
        if ch.message_encoding != "cdr" or schema is None or schema.encoding != "ros2msg":
            raise ConfigError(str(path), topic, "CDR messages with a ros2msg schema (a hexcpg bag)")
        if schema.name != schema_name(typ) or (
            typ.startswith("hexcpg_msgs/") and schema.data != schema_text(typ).encode()
        ):
            raise ConfigError(
                str(path), topic, f"hexcpg's schema {schema_name(typ)}, got {schema.name} (another writer's bag?)"
            )
        out[topic] = ch.id
    return out


def _records(path: Path) -> tuple[dict[int, Any], dict[int, Any], list[Any], str]:
    """(channels, schemas, messages, note): every message of the file's whole chunks; ``note``
    says where a file cut short ended."""
    from mcap.records import Channel, Footer, Message, Schema
    from mcap.stream_reader import StreamReader

    with path.open("rb") as f:
        if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise ConfigError(str(path), "file", "not MCAP (no MCAP magic); expected a hexcpg bag (--log FILE.mcap)")
        f.seek(0)
        channels: dict[int, Any] = {}
        schemas: dict[int, Any] = {}
        messages: list[Any] = []
        note, footer = "", False
        try:
            for rec in StreamReader(f, validate_crcs=True).records:
                if isinstance(rec, Message):
                    messages.append(rec)
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Footer):
                    footer = True
        except _read_errors() as e:
            if not messages:
                raise ConfigError(str(path), "file", f"not valid MCAP ({type(e).__name__}: {e})") from None
        if not footer:
            last = max(m.log_time for m in messages) / 1e9 if messages else math.nan
            note = f"truncated: read up to its last whole chunk (t = {last:.3f} s)"
    return channels, schemas, messages, note


def load_bag(path: str | Path) -> TelemetryLog:
    """The telemetry of a hexcpg bag (see the module's docstring for what is refused)."""
    from mcap_ros2.decoder import DecoderFactory

    p = Path(path)
    if not p.is_file():
        raise ConfigError(str(p), "file", "not found")
    check_size(p, "a telemetry log", MAX_LOG_BYTES)
    channels, schemas, messages, note = _records(p)
    ids = _check_schemas(p, channels, schemas)
    topic_of = {cid: t for t, cid in ids.items() if t in NEEDED_TOPICS}
    factory = DecoderFactory()
    decoders = {}
    for cid, topic in topic_of.items():
        decoder = factory.decoder_for("cdr", schemas[channels[cid].schema_id])
        if decoder is None:  # pragma: no cover - _check_schemas admitted only CDR with ros2msg
            raise ConfigError(str(p), topic, "CDR messages with a ros2msg schema (a hexcpg bag)")
        decoders[cid] = decoder
    ticks: dict[int, dict[str, Any]] = {}
    try:
        for m in messages:
            name = topic_of.get(m.channel_id)
            if name is not None:
                ticks.setdefault(m.log_time, {})[name] = decoders[m.channel_id](m.data)
    except _read_errors() as e:
        raise ConfigError(str(p), "messages", f"CDR that decodes with hexcpg's schemas ({e})") from None
    whole = sorted(ns for ns, d in ticks.items() if len(d) == len(NEEDED_TOPICS))
    if not whole:
        raise ConfigError(str(p), "ticks", "none; a log needs at least one tick")
    return _as_log([ticks[ns] for ns in whole], np.array(whole), note)


def _joints(msg: Any, field: str, out: np.ndarray) -> None:
    values = getattr(msg, field)
    if len(values):
        for name, v in zip(msg.name, values):
            i, k = _JOINT[name]
            out[i, k] = v


def _as_log(rows: list[dict[str, Any]], stamps: np.ndarray, note: str) -> TelemetryLog:
    n = len(rows)
    q_cmd, q_meas, load = (np.full((n, N_LEGS, N_JOINTS), np.nan) for _ in range(3))
    y, swing, touch = np.zeros((n, N_LEGS)), np.zeros((n, N_LEGS), bool), np.zeros((n, N_LEGS), bool)
    rpy, margin, heading, yaw_rate = np.zeros((n, 3)), np.zeros(n), np.zeros(n), np.zeros(n)
    gait = []
    for r, d in enumerate(rows):
        _joints(d["/joint_commands"], "position", q_cmd[r])
        _joints(d["/joint_states"], "position", q_meas[r])
        _joints(d["/joint_states"], "effort", load[r])
        cpg, st = d["/hexcpg/cpg"], d["/hexcpg/stability"]
        gait.append(cpg.gait)
        y[r], swing[r], touch[r] = cpg.y, cpg.swing, cpg.touch
        heading[r], yaw_rate[r] = cpg.heading_rad, cpg.yaw_rate_rad_s
        margin[r], rpy[r] = st.margin_m, st.attitude_rpy_rad
    return TelemetryLog(
        t=stamps / 1e9,
        gait=tuple(gait),
        y=y,
        swing=swing,
        q_cmd=q_cmd,
        q_meas=q_meas,
        load=load,
        touch=touch,
        rpy=rpy,
        margin_m=margin,
        heading_rad=heading,
        yaw_rate_rad_s=yaw_rate,
        note=note,
    )


def joints_per_leg(log: TelemetryLog) -> int:
    """The joints a log commanded per leg (a 3-joint robot's fourth column stays empty)."""
    return int(np.isfinite(log.q_cmd).any(axis=(0, 1)).sum())


def write_csv(log: TelemetryLog, path: str | Path) -> Path:
    """``log`` as a telemetry CSV (the format of :class:`~hexcpg.io.telemetry.TelemetryCSV`),
    written atomically."""
    out = Path(path)
    with atomic_output(out) as tmp, tmp.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns())
        for i in range(len(log.t)):
            meas = log.q_meas[i] if np.isfinite(log.q_meas[i]).any() else None
            ld = log.load[i] if np.isfinite(log.load[i]).any() else None
            rpy = log.rpy[i] if np.isfinite(log.rpy[i]).any() else None
            w.writerow(
                format_row(
                    float(log.t[i]),
                    log.gait[i],
                    log.y[i],
                    log.swing[i].astype(int),
                    log.q_cmd[i],
                    meas,
                    ld,
                    log.touch[i].astype(int),
                    rpy,
                    float(log.margin_m[i]),
                    float(log.heading_rad[i]),
                    float(log.yaw_rate_rad_s[i]),
                )
            )
    return out


def write_bag(log: TelemetryLog, robot: Robot, path: str | Path) -> Path:
    """``log`` as a hexcpg bag for ``robot`` (its URDF and TF tree), written atomically; the
    TF tree from the measured joints where there are, else the commanded ones, at the stand's
    height (a CSV holds no ground truth)."""
    from .ros2_bag import EventTracker

    n = joints_per_leg(log)
    if n != robot.n_joints:
        raise ConfigError(
            "--robot", robot.name, f"a robot of {n} joints per leg, as the log commanded (it has {robot.n_joints})"
        )
    out = Path(path)
    encoder, events = TickEncoder(robot), EventTracker()
    with atomic_output(out) as tmp, tmp.open("wb") as f:
        bag = BagWriter(f, robot, float(log.t[0]))
        for i in range(len(log.t)):
            t = float(log.t[i])
            for kind, detail in events.changes(log.gait[i], float(log.heading_rad[i]), float(log.yaw_rate_rad_s[i])):
                bag.event(t, kind, detail)
            meas = log.q_meas[i] if np.isfinite(log.q_meas[i]).any() else None
            ld = log.load[i] if np.isfinite(log.load[i]).any() else None
            rpy = log.rpy[i] if np.isfinite(log.rpy[i]).any() else None
            msgs = encoder.encode(
                t,
                log.gait[i],
                log.y[i],
                log.swing[i],
                log.touch[i],
                log.q_cmd[i],
                meas,
                ld,
                rpy,
                float(log.margin_m[i]),
                float(log.heading_rad[i]),
                float(log.yaw_rate_rad_s[i]),
                foot_positions(robot, log.q_cmd[i, :, :n]),
            )
            bag.write(stamp_ns(t), msgs)
        bag.finish()
    return out


def read_log(path: str | Path) -> TelemetryLog:
    """A telemetry log, whichever its format: a ``.mcap`` file as a hexcpg ROS 2 bag
    (:func:`load_bag`), any other as a telemetry CSV (:func:`~hexcpg.io.telemetry.load_log`)."""
    return load_bag(path) if Path(path).suffix == ".mcap" else load_log(path)


def convert_log(src: str | Path, dst: str | Path, robot: Robot) -> tuple[TelemetryLog, Path]:
    """Read the log ``src`` (CSV or MCAP) and write it as ``dst`` (the other format, by its
    suffix): the log read and the path written."""
    log = read_log(src)
    if Path(dst).suffix == ".mcap":
        return log, write_bag(log, robot, dst)
    return log, write_csv(log, dst)
