"""Issue 27: ``--foxglove`` serves the bag's topics live to a Foxglove WebSocket client."""

import asyncio
import json
import os
import socket
import struct
import subprocess
import sys
import time

import pytest
import websockets
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory

from hexcpg.cli import main
from hexcpg.io.foxglove_live import parse_address
from hexcpg.io.ros2_msgs import TOPICS

# foxglove-sdk (0.30) speaks the Foxglove WebSocket protocol under its new name, foxglove.sdk.v1
# ("identical to foxglove.websocket.v1 except for the name": foxglove/discussions 1131), and
# refuses a handshake that offers only the old one (HTTP 400); Foxglove offers both, as this client does.
SUBPROTOCOLS = ["foxglove.websocket.v1", "foxglove.sdk.v1"]
MESSAGE_DATA = 0x01  # the protocol's binary opcode of a message (foxglove ws-protocol spec, v1)


def _start_sim(duration_s: float) -> tuple[subprocess.Popen, str]:
    p = subprocess.Popen(
        [sys.executable, "-m", "hexcpg.cli", "sim", "--foxglove", "0", "--duration", str(duration_s), "--json"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    deadline = time.monotonic() + 60
    assert p.stderr is not None
    while time.monotonic() < deadline:
        line = p.stderr.readline()
        if "Foxglove WebSocket at " in line:
            return p, line.split(" at ")[1].split()[0]
        if not line and p.poll() is not None:
            break
    p.kill()
    pytest.fail(f"sim --foxglove announced no server: {p.stderr.read()}")


async def _listen(url: str, seconds: float):
    """(advertised channels by topic, {topic: [(wall s, log ns, payload)]}) over ``seconds``."""
    async with websockets.connect(url, subprotocols=SUBPROTOCOLS, max_size=None) as ws:
        assert ws.subprotocol in SUBPROTOCOLS
        channels = {}
        while len(channels) < len(TOPICS):
            msg = json.loads(await asyncio.wait_for(ws.recv(), 10))
            if msg["op"] == "advertise":
                channels.update({c["topic"]: c for c in msg["channels"]})
        subs = [{"id": i, "channelId": c["id"]} for i, c in enumerate(channels.values())]
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        topic_of = {s["id"]: t for s, t in zip(subs, channels)}
        got: dict[str, list] = {}
        end = time.monotonic() + 60  # the walk starts once its model is built: then ``seconds`` of it
        while time.monotonic() < end:
            try:
                data = await asyncio.wait_for(ws.recv(), end - time.monotonic())
            except (TimeoutError, websockets.ConnectionClosed):
                break
            if isinstance(data, bytes) and data[0] == MESSAGE_DATA:
                sub, log_ns = struct.unpack_from("<IQ", data, 1)
                if topic_of[sub] == "/joint_states" and "/joint_states" not in got:
                    end = time.monotonic() + seconds
                got.setdefault(topic_of[sub], []).append((time.monotonic(), log_ns, data[13:]))
        return channels, got


@pytest.mark.wallclock  # the rate is the wall clock's: the stream is paced to it
def test_a_foxglove_client_gets_every_topic_at_the_control_rate():
    proc, url = _start_sim(20.0)
    try:
        assert url.startswith("ws://127.0.0.1:")
        channels, got = asyncio.run(_listen(url, 2.5))
    finally:
        proc.terminate()  # SIGTERM: the walk ends at the stand (exit 143)
        assert proc.wait(60) == 143
    assert set(channels) == set(TOPICS)
    factory = DecoderFactory()

    def decode(topic, payload):
        c = channels[topic]
        assert (c["encoding"], c["schemaEncoding"]) == ("cdr", "ros2msg")
        schema = Schema(id=c["id"], name=c["schemaName"], encoding="ros2msg", data=c["schema"].encode())
        return factory.decoder_for("cdr", schema)(payload)

    js = got["/joint_states"]
    wall = js[-1][0] - js[0][0]
    rate = (len(js) - 1) / wall
    assert 70.0 < rate < 115.0, (rate, len(js), wall)  # 100 Hz, paced; a loaded machine delivers in bursts
    steps = {b[1] - a[1] for a, b in zip(js, js[1:])}
    assert steps == {10_000_000}, steps  # every tick, none lost, on the run's 10 ms clock
    state = decode("/joint_states", js[-1][2])
    assert len(state.name) == 24 and len(state.position) == 24
    tf = decode("/tf", got["/tf"][-1][2])
    assert {t.child_frame_id for t in tf.transforms} >= {"base_link", "body", "L1_foot", "R1_foot"}
    assert decode("/hexcpg/cpg", got["/hexcpg/cpg"][-1][2]).gait == "tripod"
    urdf = decode("/robot_description", got["/robot_description"][0][2]).data
    assert "<robot" in urdf and "L1_j1" in urdf  # latched: sent to the late subscriber


def test_foxglove_binds_loopback_unless_told(capsys):
    assert parse_address("9000", False).host == "127.0.0.1"
    assert parse_address("[::1]:9000", False).host == "::1"
    assert parse_address("0.0.0.0:9000", True).public
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        busy = taken.getsockname()[1]
        for value, why in (
            ("0.0.0.0:8766", "--foxglove-public"),
            ("70000", "PORT in 0..65535"),
            ("host:", "PORT in 0..65535"),
            (str(busy), "a free port"),
        ):
            assert main(["sim", "--duration", "1", "--foxglove", value]) == 2
            err = capsys.readouterr().err
            assert err.count("\n") == 1 and "--foxglove" in err and why in err, err


def test_serve_walks_write_their_bags_and_stream(tmp_path):
    """hexcpg serve's session: each walk writes its own bag beside its CSV and streams each
    tick to the --foxglove server (5 messages a tick: no /imu on a backend without an IMU)."""
    from hexcpg.io.dryrun import DryRunBackend
    from hexcpg.io.foxglove_live import Address, FoxgloveServer
    from hexcpg.io.ros2_bag_reader import read_log, write_csv
    from hexcpg.locomotion.config import WalkConfig
    from hexcpg.locomotion.controller import Controller
    from hexcpg.robot import load_robot
    from hexcpg.serve.session import LiveBackend, Session

    robot = load_robot()
    cfg = WalkConfig(duration_s=0.5)
    controller = Controller(cfg, robot)
    backend = LiveBackend(DryRunBackend(robot, controller.dt, paced=False))
    backend.start(controller.q_stand)
    server = FoxgloveServer(Address("127.0.0.1", 0), robot)
    try:
        logs = (tmp_path / "run.mcap", tmp_path / "run.csv")
        session = Session(robot=robot, config=cfg, backend=backend, logs=logs, foxglove=server)
        for _ in range(2):
            session.start_walk()
            session._thread.join(30)
    finally:
        server.stop()
    assert [w.run.reason for w in session.walks] == ["completed", "completed"]
    for stem in ("run", "run-2"):
        bag = read_log(tmp_path / f"{stem}.mcap")
        assert len(bag.t) == 50 and bag.note == ""
        write_csv(bag, tmp_path / f"{stem}-back.csv")
        assert (tmp_path / f"{stem}-back.csv").read_bytes() == (tmp_path / f"{stem}.csv").read_bytes()
    events = 2 * 2  # each walk's start and stop
    assert server.published == 2 * 50 * 5 + events, server.published


def test_walk_streams_are_a_log_observer_a_file_by_its_suffix(tmp_path):
    from hexcpg.io.bag_recorder import BagRecorder
    from hexcpg.io.foxglove_live import walk_streams
    from hexcpg.io.telemetry import TelemetryCSV
    from hexcpg.robot import load_robot

    assert walk_streams([], load_robot()) == []
    csv_log, bag = walk_streams([tmp_path / "a.csv", tmp_path / "a.mcap"], load_robot())
    try:
        assert isinstance(csv_log, TelemetryCSV) and isinstance(bag, BagRecorder)
    finally:
        csv_log.close()
        bag.close()
