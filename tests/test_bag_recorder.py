"""``--log run.mcap`` through the recorder process (hexcpg.io.bag_recorder): the same bag as the
loop's own writer, a finished bag when the run is killed outright, and a recorder that dies
ends the run with its reason."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from hexcpg.io.bag_recorder import BagRecorder, RecorderError
from hexcpg.io.kinematic import KinematicBackend
from hexcpg.io.loop import run
from hexcpg.io.ros2_bag import TelemetryMCAP
from hexcpg.io.ros2_bag_reader import read_log
from hexcpg.locomotion.config import Command, WalkConfig
from hexcpg.locomotion.controller import Controller
from hexcpg.robot import load_robot
from hexcpg.sim.base_pose import base_pose
from hexcpg.sim.run import SimConfig, simulate_walk

ROBOT = load_robot()


def _messages(path):
    import mcap.reader

    with open(path, "rb") as f:
        return [(c.topic, m.log_time, m.data) for _, c, m in mcap.reader.make_reader(f).iter_messages()]


def _same_bag(a, b):
    """Every message of every topic the same bytes at the same stamps (chunks may differ: each
    writer flushes on the wall clock too), and the events in the same place among the ticks (the
    file order of events and joint states: a chunk's stability messages come at its end)."""
    ma, mb = _messages(a), _messages(b)
    assert sorted(ma) == sorted(mb)
    order = [(t, stamp, data) for t, stamp, data in ma if t in ("/hexcpg/events", "/joint_states")]
    assert order == [(t, stamp, data) for t, stamp, data in mb if t in ("/hexcpg/events", "/joint_states")]
    assert sum(t == "/hexcpg/events" for t, _, _ in order) >= 2
    return ma


@pytest.mark.parametrize("defer", [False, True])
def test_the_recorder_writes_the_bag_the_loop_would_on_the_simulated_robot(tmp_path, defer):
    """As it goes, or (``defer``: an unpaced walk's) once the walk has ended: the same bag."""
    a, b = tmp_path / "recorder.mcap", tmp_path / "loop.mcap"
    probes = [
        lambda be, n: BagRecorder(a, ROBOT, base_pose(be), defer=defer),
        lambda be, n: TelemetryMCAP(b, ROBOT, base_pose(be)),
    ]
    res = simulate_walk(SimConfig.of(duration_s=2.0), ROBOT, probes=probes)
    msgs = _same_bag(a, b)
    assert sum(t == "/joint_states" for t, _, _ in msgs) == res.run.ticks == 200
    lg = read_log(a)
    assert len(lg.t) == 200 and lg.note == ""
    assert np.isfinite(lg.q_meas).all()  # the MuJoCo backend measures every joint: carried, not NaN


def test_events_keep_their_place_among_the_ticks_on_a_kinematic_walk(tmp_path):
    """A gait change and a heading command mid-walk, no measured joints, no IMU, no base pose:
    the optional columns are absent in the bag as in the loop's own."""
    schedule = (Command(t_s=0.55, heading_rad=0.4), Command(t_s=1.2, gait="wave"))
    cfg = WalkConfig(duration_s=2.5, schedule=schedule)
    a, b = tmp_path / "recorder.mcap", tmp_path / "loop.mcap"
    c = Controller(cfg, ROBOT)
    run(KinematicBackend(ROBOT, c.dt), c, cfg.duration_s, [BagRecorder(a, ROBOT), TelemetryMCAP(b, ROBOT)])
    msgs = _same_bag(a, b)
    kinds = [m for m in msgs if m[0] == "/hexcpg/events"]
    assert len(kinds) >= 4  # start, the command, the gait, stop
    assert len(read_log(a).t) == 250


def _recorder_of(pid: int) -> int | None:
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    ppid = int(f.read().rsplit(")", 1)[1].split()[1])
                with open(f"/proc/{entry}/cmdline", "rb") as f:
                    cmd = f.read()
            except OSError:
                continue
            if ppid == pid and b"hexcpg.io.bag_recorder" in cmd:
                return int(entry)
    return None


def _wait_until_ended(pid: int, timeout_s: float) -> None:
    """Until process ``pid`` has exited. An orphan is reparented to the nearest subreaper: the
    test process, where the command was forked from tests/cli_zygote.py, which must reap it (it
    stays a zombie in /proc till then); else init, which does."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            if os.waitpid(pid, os.WNOHANG)[0] == pid:
                return
        except ChildProcessError:  # not this process's child
            if not os.path.exists(f"/proc/{pid}"):
                return
        time.sleep(0.05)


@pytest.mark.wallclock
def test_a_run_killed_outright_leaves_a_finished_bag_of_its_ticks(tmp_path):
    """SIGKILL to `hexcpg robot --dry-run` (paced at 100 Hz) mid-walk: the recorder, left with a
    closed pipe, finishes the bag: it reads whole (no truncation), with every tick it was sent."""
    bag = tmp_path / "run.mcap"
    proc = subprocess.Popen(
        [sys.executable, "-m", "hexcpg.cli", "robot", "--dry-run", "--duration", "30", "--log", str(bag)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    try:
        deadline = time.monotonic() + 60
        while not bag.exists() and time.monotonic() < deadline:  # created at the first tick
            time.sleep(0.05)
        assert bag.exists(), proc.stderr.read().decode() if proc.poll() is not None else "no bag after 60 s"
        recorder = _recorder_of(proc.pid)
        assert recorder is not None
        time.sleep(1.5)  # 1.5 s of walking
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        _wait_until_ended(recorder, 30.0)
    finally:
        if proc.poll() is None:
            proc.kill()
    lg = read_log(bag)
    assert lg.note == "", lg.note  # finished: its summary written, nothing cut
    assert 100 <= len(lg.t) <= 300, len(lg.t)  # 1.5 s at 100 Hz, less what was not yet sent
    assert np.all(np.diff(lg.t) > 0)


class _KillRecorder:
    """Observer: kills the bag's recorder process at tick ``at`` (a full disk, say)."""

    def __init__(self, bag: BagRecorder, at: int):
        self.bag, self.at = bag, at

    def on_tick(self, k, obs, action):
        if k == self.at:
            self.bag._proc.kill()

    def close(self):
        pass


def test_a_recorder_that_fails_ends_the_run_at_the_stand_with_its_own_reason(tmp_path):
    """The bag's folder is a file: the recorder fails at the first tick it writes, and the run
    ends at the stand with the recorder's one line, not only its exit status."""
    (tmp_path / "not-a-folder").write_text("")
    cfg = WalkConfig(duration_s=3.0)
    c = Controller(cfg, ROBOT)
    backend = KinematicBackend(ROBOT, c.dt)
    ended = []
    orig_stop = backend.stop
    backend.stop = lambda hold: ended.append(orig_stop(hold)) or ended[-1]  # type: ignore[method-assign]
    bag = BagRecorder(tmp_path / "not-a-folder" / "run.mcap", ROBOT)
    with pytest.raises(RecorderError, match="the bag recorder stopped: (FileExistsError|NotADirectoryError)"):
        run(backend, c, cfg.duration_s, [bag, _Slow()])
    assert ended == ["stand"]


class _Slow:
    """Observer: a paced loop's pace, 2 ms a tick (the recorder's failure reaches the loop)."""

    def on_tick(self, k, obs, action):
        time.sleep(0.002)

    def close(self):
        pass


def test_the_excitation_s_gait_reaches_the_bag_by_its_name(tmp_path):
    """`--excite` walks a gait of no catalogue ("excite"): named to the recorder, the same bag."""
    from hexcpg.locomotion.excite import ExciteController, excite_config

    cfg = excite_config({}, WalkConfig(), ROBOT)
    c = ExciteController(cfg, ROBOT)
    a, b = tmp_path / "recorder.mcap", tmp_path / "loop.mcap"
    # 3 s of its 16.4: the name, and the bags' start and stop events, are there from the first tick
    run(KinematicBackend(ROBOT, c.dt), c, 3.0, [BagRecorder(a, ROBOT), TelemetryMCAP(b, ROBOT)])
    _same_bag(a, b)
    assert set(read_log(a).gait) == {"excite"}


class _Grab:
    """Observer: keeps every tick's observation and action."""

    def __init__(self):
        self.ticks = []

    def on_tick(self, k, obs, action):
        self.ticks.append((obs, action))

    def close(self):
        pass


def _a_tick():
    """(observation, action) of the sixth tick of a kinematic walk."""
    c, grab = Controller(WalkConfig(duration_s=0.1), ROBOT), _Grab()
    run(KinematicBackend(ROBOT, c.dt), c, 0.1, [grab])
    return grab.ticks[5]


@pytest.mark.parametrize(
    "change",
    [{"touch": np.ones(5, bool)}, {"touch": np.ones(7, bool)}, {"q": np.zeros((6, 5))}],
    ids=["a touch short", "a touch long", "a wider q"],
)
def test_a_tick_of_another_shape_is_refused_not_written_over_its_neighbours(tmp_path, change):
    """Nothing is written, in its row or past it (the compiled copy writes without bounds checks:
    a longer value would have run into the next row, or past the last)."""
    obs, action = _a_tick()
    rec = BagRecorder(tmp_path / "run.mcap", ROBOT)
    try:
        rec._rows[:] = 7.0
        rec._n = len(rec._rows) - 1  # the last row: a value too long would write past the buffer
        rec._last = (action.gait, action.heading_rad, action.yaw_rate_rad_s)  # no event: no batch sent
        with pytest.raises(ValueError, match="values where the bag's rows hold"):
            rec.on_tick(0, obs, action._replace(**change))
        assert np.all(rec._rows == 7.0)
        rec._n = 0
    finally:
        rec.close()


def test_a_recorder_that_dies_ends_the_run_at_the_stand_with_its_reason(tmp_path):
    cfg = WalkConfig(duration_s=3.0)
    c = Controller(cfg, ROBOT)
    backend = KinematicBackend(ROBOT, c.dt)
    bag = BagRecorder(tmp_path / "run.mcap", ROBOT)
    ended = []
    orig_stop = backend.stop
    backend.stop = lambda hold: ended.append(orig_stop(hold)) or ended[-1]  # type: ignore[method-assign]
    with pytest.raises(RecorderError, match="the bag recorder stopped"):
        run(backend, c, cfg.duration_s, [_KillRecorder(bag, 50), bag])
    assert ended == ["stand"]


@pytest.mark.wallclock
def test_a_ctrl_c_to_the_whole_process_group_ends_the_walk_and_its_bag_at_the_stand(tmp_path):
    """A terminal's Ctrl-C reaches the recorder too: it ignores it and finishes the bag, whose
    last event is the walk's stop at the stand."""
    bag = tmp_path / "run.mcap"
    proc = subprocess.Popen(
        [sys.executable, "-m", "hexcpg.cli", "robot", "--dry-run", "--duration", "30", "--log", str(bag)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 60
        while not bag.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.0)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err.decode()
    lg = read_log(bag)
    assert lg.note == "" and len(lg.t) >= 50
    events = [m for m in _messages(bag) if m[0] == "/hexcpg/events"]
    assert b"stop" in events[-1][2] and b"at the stand" in events[-1][2]


def test_a_tick_of_other_dtypes_is_recorded_as_float64(tmp_path):
    """A backend's float32 joints and an integer touch take the slow path, with the same row."""
    from hexcpg.io.bag_layout import tick_layout

    obs, action = _a_tick()
    q = np.tile(ROBOT.standing_q, (6, 1))
    rec = BagRecorder(tmp_path / "run.mcap", ROBOT)
    rec._sent_wall = float("inf")  # both ticks in one batch, whatever the pace
    try:
        rec.on_tick(0, obs._replace(q=q.astype(np.float32)), action._replace(touch=np.ones(6, np.int8)))
        rec.on_tick(1, obs._replace(q=q), action._replace(touch=np.ones(6, bool)))
        rows, lay = rec._rows[:2], tick_layout(ROBOT.n_joints)
        for name in ("q_meas", "touch", "q_cmd", "foot"):
            sl = lay[name][0]
            assert np.allclose(rows[0, sl], rows[1, sl], atol=1e-6), name
    finally:
        rec.close()


def test_a_recorder_that_takes_nothing_for_a_while_loses_no_tick_and_repeats_none(tmp_path):
    """The recorder stopped (SIGSTOP) while 5000 ticks go in, more than its pipe holds: each
    batch the pipe could not take waits in its own buffer (a batch's buffer is reused only once
    the pipe took it all), and once resumed the bag has every tick once, in order. Reusing the
    buffer regardless (a review's planted defect) left 1123 of 5000, wrong ones."""
    from hexcpg.io.ros2_bag_reader import read_log

    obs, action = _a_tick()
    rec = BagRecorder(tmp_path / "run.mcap", ROBOT)
    os.kill(rec._proc.pid, signal.SIGSTOP)
    try:
        buffers = set()
        for k in range(5000):
            rec.on_tick(k, obs, action._replace(t_s=k * 0.01))
            buffers.add(id(rec._rows))
        assert rec._pending_bytes > 1 << 20 and len(buffers) > 10, (rec._pending_bytes, len(buffers))
    finally:
        os.kill(rec._proc.pid, signal.SIGCONT)
        rec.close()
    t = np.round(np.asarray(read_log(tmp_path / "run.mcap").t) / 0.01).astype(int)
    assert np.array_equal(t, np.arange(5000)), (len(t), t[:5])


def test_the_compiled_copy_writes_no_row_outside_its_batch():
    """pack_row indexes without numba's bounds checks: a row index past the batch (a batch that
    was not sent, after a failure) or below it writes nothing and says so (-1)."""
    from hexcpg.io.bag_layout import tick_width
    from hexcpg.io.bag_rows import pack_row

    obs, action = _a_tick()
    tk, nan = action.tick, (lambda *shape: np.full(shape, np.nan))
    big = np.full((101, tick_width(ROBOT.n_joints)), 7.0)
    values = (tk.y, tk.swing, action.touch, action.q, obs.q, nan(6, 4), nan(3), tk.foot, nan(3), nan(4))
    for n in (100, -1):
        assert pack_row(big[:100], n, 0.1, 0.0, 0.0, 1, True, False, False, False, *values) == -1
    assert np.all(big == 7.0)
    assert pack_row(big[:100], 99, 0.1, 0.0, 0.0, 1, True, False, False, False, *values) == big.shape[1]
    assert np.all(big[100] == 7.0) and not np.all(big[99] == 7.0)
