"""Issue 27: a hexcpg run as a ROS 2 bag (MCAP), decoded by an independent reader.

One 20 s ``hexcpg sim`` writes a bag and a CSV of the same run (module scope); the bag is
decoded with ``mcap-ros2-support``'s reader, not hexcpg's encoder, and held against the CSV,
hexcpg's kinematics and the URDF (parsed by yourdfpy).
"""

import io
import json
import shutil

import numpy as np
import pytest
import yourdfpy
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from hexcpg.cli import main
from hexcpg.io.kinematic import KinematicBackend
from hexcpg.io.loop import run
from hexcpg.io.ros2_bag import FLUSH_S, TelemetryMCAP
from hexcpg.io.ros2_bag_reader import read_log
from hexcpg.io.ros2_msgs import TOPICS
from hexcpg.io.telemetry import load_log
from hexcpg.kinematics.body import foot_positions
from hexcpg.legs import LEG_NAMES
from hexcpg.locomotion.config import WalkConfig
from hexcpg.locomotion.controller import Controller
from hexcpg.robot import load_robot

ROBOT = load_robot()
# 6 s: the properties are per tick (one message a tick, the CSV's values, the tf tree) or per
# chunk (12 of FLUSH_S for the truncated bag); 6 s walks the 0.2 m the tf check asks for
DURATION_S, RATE_HZ = 6.0, 100.0
TICKS = int(DURATION_S * RATE_HZ)


class _Decoded:
    """A message as mcap-ros2-support decodes it: ``ros_msg``, ``log_time_ns``."""

    def __init__(self, message, decoded):
        self.log_time_ns, self.ros_msg = message.log_time, decoded


class _Topic(list):
    """A topic's raw messages; indexing decodes (the /tf of 2000 ticks is decoded where looked at)."""

    def __init__(self, decoder):
        super().__init__()
        self.decoder = decoder

    def __getitem__(self, i):
        m = super().__getitem__(i)
        return _Decoded(m, self.decoder(m.data))

    def __iter__(self):
        return (self[i] for i in range(len(self)))


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    """(bag, csv, {topic: messages}) of one 6 s simulated walk logged both ways."""
    d = tmp_path_factory.mktemp("bag")
    bag, csv = d / "run.mcap", d / "run.csv"
    assert main(["sim", "--duration", str(DURATION_S), "--log", str(bag), "--log", str(csv), "--json"]) == 0
    factory = DecoderFactory()
    msgs: dict[str, _Topic] = {}
    with bag.open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if channel.topic not in msgs:
                msgs[channel.topic] = _Topic(factory.decoder_for(channel.message_encoding, schema))
            list.append(msgs[channel.topic], message)
    return bag, csv, msgs


def test_every_topic_one_joint_state_per_tick(walk):
    _, csv, msgs = walk
    assert set(msgs) == set(TOPICS), set(TOPICS) ^ set(msgs)
    n = len(load_log(csv).t)
    assert n == TICKS
    for topic in ("/joint_states", "/joint_commands", "/imu", "/tf", "/hexcpg/cpg", "/hexcpg/stability"):
        assert len(msgs[topic]) == n, topic  # the simulated robot has an IMU: every tick
    assert len(msgs["/robot_description"]) == 1
    kinds = [m.ros_msg.kind for m in msgs["/hexcpg/events"]]
    assert kinds[0] == "start" and kinds[-1] == "stop", kinds
    stamps = [m.log_time for m in list.__iter__(msgs["/joint_states"])]
    assert np.all(np.diff(stamps) == 10_000_000)  # one a tick, 10 ms apart on the run's clock


def test_values_equal_the_same_runs_csv(walk):
    """To the CSV's own precision: 9 significant digits (positions, outputs), 6 (loads, margin)."""
    _, csv, msgs = walk
    lg = load_log(csv)
    names = [f"{leg}_j{k + 1}" for leg in LEG_NAMES for k in range(4)]
    js, jc = msgs["/joint_states"], msgs["/joint_commands"]
    assert list(js[0].ros_msg.name) == names and list(jc[0].ros_msg.name) == names  # the URDF's joint names
    q_meas = np.array([m.ros_msg.position for m in js]).reshape(lg.q_meas.shape)
    load = np.array([m.ros_msg.effort for m in js]).reshape(lg.load.shape)
    q_cmd = np.array([m.ros_msg.position for m in jc]).reshape(lg.q_cmd.shape)
    np.testing.assert_allclose(q_meas, lg.q_meas, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(q_cmd, lg.q_cmd, rtol=1e-11, atol=1e-15)
    np.testing.assert_allclose(load, lg.load, rtol=1e-5, atol=1e-9)
    cpg = [m.ros_msg for m in msgs["/hexcpg/cpg"]]
    np.testing.assert_allclose([c.y for c in cpg], lg.y, rtol=1e-8, atol=1e-12)
    assert np.array_equal([c.swing for c in cpg], lg.swing) and np.array_equal([c.touch for c in cpg], lg.touch)
    assert tuple(c.gait for c in cpg) == lg.gait
    st = [m.ros_msg for m in msgs["/hexcpg/stability"]]
    np.testing.assert_allclose([s.margin_m for s in st], lg.margin_m, rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose([s.attitude_rpy_rad for s in st], lg.rpy, rtol=1e-5, atol=1e-9)
    t = np.array([m.ros_msg.header.stamp.sec + 1e-9 * m.ros_msg.header.stamp.nanosec for m in js])
    np.testing.assert_allclose(t, lg.t, atol=1e-6)


def _tf_chain(transforms, child):
    """(4, 4) the pose of frame ``child`` in the tree's root, and that root's name."""
    parent_of = {t.child_frame_id: t for t in transforms}
    pose, frame = np.eye(4), child
    while frame in parent_of:
        tf = parent_of[frame].transform
        x, y, z, w = tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w
        r = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )
        step = np.eye(4)
        step[:3, :3], step[:3, 3] = r, [tf.translation.x, tf.translation.y, tf.translation.z]
        pose, frame = step @ pose, parent_of[frame].header.frame_id
    return pose, frame


def test_tf_tree_complete_and_the_urdf_parses(walk):
    """Every URDF link hangs from odom in every /tf; the feet it puts where hexcpg's kinematics
    does (1e-9 m: two independent codes, quaternions against DH); the body walks forward."""
    _, _, msgs = walk
    urdf = yourdfpy.URDF.load(io.BytesIO(msgs["/robot_description"][0].ros_msg.data.encode()), load_meshes=False)
    assert {j.name for j in urdf.robot.joints if j.type == "revolute"} == set(msgs["/joint_states"][0].ros_msg.name)
    links = {link.name for link in urdf.robot.links}
    for i in (0, TICKS // 2, TICKS - 1):
        tfs = msgs["/tf"][i].ros_msg.transforms
        assert {t.child_frame_id for t in tfs} == links | {"base_link"}
        q = np.array(msgs["/joint_states"][i].ros_msg.position).reshape(6, 4)
        feet = foot_positions(ROBOT, q)
        base, root = _tf_chain(tfs, "base_link")
        assert root == "odom"
        for leg, name in enumerate(LEG_NAMES):
            pose, root = _tf_chain(tfs, f"{name}_foot")
            assert root == "odom"
            in_base = np.linalg.solve(base, pose)[:3, 3]
            np.testing.assert_allclose(in_base, feet[leg], atol=1e-9)
    x0 = msgs["/tf"][0].ros_msg.transforms[0].transform.translation.x
    x1 = msgs["/tf"][-1].ros_msg.transforms[0].transform.translation.x
    assert x1 - x0 > 0.2, (x0, x1)  # odom -> base_link is the simulation's ground truth: it walked


def test_round_trips_are_exact(walk, tmp_path, capsys):
    """The bag read back as a CSV is the run's CSV byte for byte; CSV -> MCAP -> CSV too (on the
    run's first 300 ticks, to keep the test short)."""
    bag, csv, _ = walk
    capsys.readouterr()
    assert main(["log", str(bag), "--to", str(tmp_path / "back.csv"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["ticks"] == TICKS
    assert (tmp_path / "back.csv").read_bytes() == csv.read_bytes()
    head = tmp_path / "head.csv"
    head.write_bytes(b"".join(csv.read_bytes().splitlines(keepends=True)[:301]))
    assert main(["log", str(head), "--to", str(tmp_path / "conv.mcap")]) == 0
    assert main(["log", str(tmp_path / "conv.mcap"), "--to", str(tmp_path / "again.csv")]) == 0
    assert (tmp_path / "again.csv").read_bytes() == head.read_bytes()


def test_a_truncated_bag_reads_to_its_last_whole_chunk(walk, tmp_path, capsys):
    bag, csv, _ = walk
    cut = tmp_path / "cut.mcap"
    data = bag.read_bytes()
    cut.write_bytes(data[: len(data) * 3 // 5])
    lg, full = read_log(cut), load_log(csv)
    assert "truncated" in lg.note
    n = len(lg.t)
    assert 0.5 * TICKS < n < 0.65 * TICKS, n
    np.testing.assert_allclose(lg.q_cmd, full.q_cmd[:n], rtol=1e-11, atol=1e-15)  # the CSV's 12 digits
    assert lg.gait == full.gait[:n]
    assert main(["log", str(cut)]) == 0
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"hexcpg: {cut}: truncated: read up to its last whole chunk"), err


class _Snapshot:
    """Observer after the bag's: copies the bag as it stands on disk at given ticks (a kill)."""

    def __init__(self, src, dst, at):
        self.src, self.dst, self.at, self.taken = src, dst, set(at), {}

    def on_tick(self, k, obs, action):
        if k in self.at:
            self.taken[k] = self.dst / f"kill-{k}.mcap"
            shutil.copyfile(self.src, self.taken[k])

    def close(self):
        pass


def test_a_killed_run_keeps_all_but_its_last_flush(tmp_path):
    """The file as it is on disk mid-run (a SIGKILL then) holds every tick but at most the last
    FLUSH_S of them (the chunk under way), on the run's clock."""
    cfg = WalkConfig(duration_s=4.0)
    c = Controller(cfg, ROBOT)
    bag = tmp_path / "run.mcap"
    snap = _Snapshot(bag, tmp_path, at=(77, 260, 355))
    run(KinematicBackend(ROBOT, c.dt), c, cfg.duration_s, [TelemetryMCAP(bag, ROBOT), snap])
    bound = int(round(FLUSH_S * cfg.control_hz))
    for k, path in snap.taken.items():
        lg = read_log(path)
        kept = len(lg.t)
        assert k + 1 - bound <= kept <= k + 1, (k, kept)
        assert "truncated" in lg.note
    whole = read_log(bag)
    assert len(whole.t) == 400 and whole.note == ""


def test_bad_bags_are_one_line_exit_2(walk, tmp_path, capsys):
    from mcap_ros2.writer import Writer

    bag, csv, _ = walk
    not_mcap = tmp_path / "text.mcap"
    not_mcap.write_bytes(csv.read_bytes()[:5000])
    foreign = tmp_path / "foreign.mcap"
    with foreign.open("wb") as f:  # a ROS 2 bag, but not hexcpg's: its own /hexcpg/cpg type
        w = Writer(f)
        for topic in ("/joint_states", "/joint_commands", "/hexcpg/cpg", "/hexcpg/stability"):
            schema = w.register_msgdef("other_msgs/msg/Thing", "float64 x")
            w.write_message(topic, schema, {"x": 1.0}, log_time=0)
        w.finish()
    damaged = tmp_path / "damaged.mcap"
    data = bytearray(bag.read_bytes())
    data[200:400] = bytes(200)  # zeros over the first chunk's start
    damaged.write_bytes(bytes(data[:3000]))
    for path, why in (
        (not_mcap, "not MCAP"),
        (foreign, "hexcpg's schema"),
        (damaged, "not valid MCAP"),
        (tmp_path / "missing.mcap", "not found"),
    ):
        capsys.readouterr()
        assert main(["log", str(path)]) == 2, path
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and str(path) in err and why in err, err
    for argv, why in (
        (["sim", "--log", "a.mcap", "--log", "b.mcap"], "one FILE.csv, one FILE.mcap"),
        (["sim", "--log", "a.bag"], "--log"),
        (["log", str(csv), "--to", str(tmp_path / "x.csv")], "the other format"),
    ):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and why in err, err


def _decode(typ, data):
    from mcap.records import Schema

    from hexcpg.io.ros2_msgs import schema_name, schema_text

    schema = Schema(id=1, name=schema_name(typ), encoding="ros2msg", data=schema_text(typ).encode())
    return DecoderFactory().decoder_for("cdr", schema)(data)


@pytest.mark.parametrize("planted", [False, True])
def test_the_tf_check_catches_a_wrong_turn(planted, monkeypatch):
    """The feet check of the TF tree fails on a planted defect: each joint turned the wrong way."""
    from hexcpg.io import ros2_topics

    if planted:
        values = ros2_topics.TfFrames.values
        monkeypatch.setattr(ros2_topics.TfFrames, "values", lambda self, p, quat, q: values(self, p, quat, -q))
    rng = np.random.default_rng(7)
    q = ROBOT.lower + rng.uniform(0.2, 0.8, (6, 4)) * (ROBOT.upper - ROBOT.lower)
    enc = ros2_topics.TickEncoder(ROBOT)
    feet = foot_positions(ROBOT, q)
    msgs = dict(
        enc.encode(
            0.5, "tripod", np.zeros(6), np.zeros(6, bool), np.ones(6, bool), q, q, None, None, 0.0, 0.0, 0.0, feet
        )
    )
    tfs = _decode("tf2_msgs/TFMessage", msgs["/tf"]).transforms
    base, _ = _tf_chain(tfs, "base_link")
    worst = max(
        np.linalg.norm(np.linalg.solve(base, _tf_chain(tfs, f"{name}_foot")[0])[:3, 3] - feet[leg])
        for leg, name in enumerate(LEG_NAMES)
    )
    assert (worst > 1e-3) if planted else (worst < 1e-9), worst


def test_serve_s_log_files_are_a_csv_or_an_mcap_in_an_existing_folder(tmp_path):
    from hexcpg.errors import ParameterError
    from hexcpg.io.ros2_bag import check_log_folders

    check_log_folders([str(tmp_path / "a.csv"), str(tmp_path / "a.mcap")])
    for bad in (tmp_path / "a.txt", tmp_path / "missing" / "a.csv"):
        with pytest.raises(ParameterError, match="--log"):
            check_log_folders([str(bad)])
