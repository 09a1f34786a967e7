"""A robot that stops safely (issue 11): `hexcpg robot` against the byte-level emulator, through
the real dynamixel-sdk, stopped by signals at random moments, brought up over servos left in
any state, walking through noise, and losing a servo, its IMU or its port."""

import json
import os
import signal
import statistics
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from hexcpg.cli import main
from hexcpg.hardware.emulator import Emulator, KinematicPlant
from hexcpg.locomotion.config import WalkConfig
from hexcpg.locomotion.controller import Controller
from hexcpg.robot import load_robot
from hexcpg.servo_units import ServoMap
from hexcpg.servos import servo_model

# The tests with a real-time emulator and `hexcpg robot` processes (signals, holds and stands on
# the wall clock) are marked wallclock: they run alone, after the parallel part. Those on the
# emulator's bus clock (EmulatorClock) run in the parallel part.
WALL = pytest.mark.wallclock

ROBOT = load_robot()
REG = {r.name: r for r in servo_model("AX-12A").registers}  # the catalogue's AX-12A control table
MAP = ServoMap.of(ROBOT)
IDS = [int(v) for v in MAP.ids.ravel()]
STAND_TICKS = MAP.to_ticks(Controller(WalkConfig(), ROBOT).q_stand).ravel()
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def _away(ticks: int) -> dict[int, int]:
    """Servos left ``ticks`` either side of the stand, alternately."""
    return {
        sid: int(np.clip(t + (ticks if k % 2 else -ticks), 0, 1023)) for k, (sid, t) in enumerate(zip(IDS, STAND_TICKS))
    }


# servos left 100 ticks (0.51 rad) either side of the stand: a ~1 s move to it at 0.5 rad/s
AWAY_TICKS = _away(100)


def _goals(emu):
    return np.array([emu.register(sid, "goal_position") for sid in IDS])


def _robot(device, *extra):
    return subprocess.Popen(
        [sys.executable, "-m", "hexcpg.cli", "robot", "--port", device, "--json", *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for_bus(emu, proc, timeout_s=60.0):
    """Wall time (monotonic) of the first packet the robot sends."""
    end = time.monotonic() + timeout_s
    while emu.stats().packets_in == 0:
        assert proc.poll() is None and time.monotonic() < end, proc.communicate()
        time.sleep(0.001)
    return time.monotonic()


RUNS, LANES = 20, 2  # issue 11: 20 of 20; two runs at a time, each with its own emulator and robot process
# servos left 60 ticks (0.31 rad) either side of the stand: a ~0.6 s move to it at 0.5 rad/s
NEAR_TICKS = _away(60)
# s from the first packet: bring-up (~0.3 s), the move to the stand (~0.6 s), then the walk; the
# runs' moments are stratified over the three
PHASES_S = ((0.0, 0.3, 8), (0.3, 0.9, 6), (0.9, 2.6, 6))  # (from, to, runs)
# wall time on the robot: the walk (from ~0.9 s) outlasts the window's end, and a run stopped at
# the stand has ended by its wait for the servos (1.25 x span / speed)
WALK_S = "3"


def _stopped_run(k, delay, sig):
    """One run of `hexcpg robot` against its own emulator, stopped by ``sig`` ``delay`` s after its first packet."""
    with Emulator(realtime=True, plant=KinematicPlant(IDS, NEAR_TICKS)) as emu:
        before = _goals(emu)
        proc = _robot(emu.device, "--duration", WALK_S)
        t0 = _wait_for_bus(emu, proc)
        time.sleep(max(0.0, t0 + delay - time.monotonic()))
        torque_on = emu.register(IDS[-1], "torque_enable") == 1  # the last step of bring-up
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=60)
        return before, _goals(emu), torque_on, proc.returncode, out, err


@WALL
def test_a_stop_signal_at_any_moment_ends_at_the_stand_or_in_a_hold():
    # 20 runs, each stopped by SIGINT, SIGTERM or SIGHUP at a random moment from the robot's
    # first packet, spread over the window. Each must end with all 24 goals at the stand, or in
    # a hold with no goal changed, and exit 128 + the signal's number. The one allowance: a
    # stall of this shared machine (two runs at a time on 2 cores) may make bring-up refuse,
    # or the watchdog hold, before anything moved; that is a hold with no goal changed, what
    # a stop in bring-up must give, so it is checked as one. A hold after the goals moved fails.
    from concurrent.futures import ThreadPoolExecutor

    from hexcpg.io.signals import signal_exit_code

    rng = np.random.default_rng(11)
    u = rng.uniform(size=RUNS)
    # stratified, so every phase is hit: eight in bring-up's 0.3 s, six in the move, six in the walk
    delays: list[float] = []
    for a, b, n in PHASES_S:
        delays += [a + (b - a) * (i + u[len(delays) + i]) / n for i in range(n)]
    assert len(delays) == RUNS
    sigs = [SIGNALS[k % 3] for k in range(RUNS)]
    with ThreadPoolExecutor(LANES) as pool:
        runs = list(pool.map(_stopped_run, range(RUNS), delays, sigs))
    phases = {"bring-up": 0, "move to the stand": 0, "walk": 0}
    stalls = 0
    for k, (before, goals, torque_on, rc, out, err) in enumerate(runs):
        sig, delay = sigs[k], delays[k]
        if not out.strip():  # a stall made bring-up refuse: nothing moved
            assert "refusing to start" in err, (k, sig.name, delay, rc, err)
            moved = f"run {k}, {sig.name} at {delay:.3f} s, rc {rc}: {err}"
            np.testing.assert_array_equal(goals, before, err_msg=moved)
            stalls += 1
            continue
        d = json.loads(out.strip().splitlines()[-1])
        what = (k, sig.name, round(delay, 3), rc, d["reason"], d["ending"], err)
        assert d["stop_failed"] is None, what
        if d["reason"].startswith("watchdog hold"):  # a stall beat the signal: only before anything moved
            assert rc == 3 and d["ending"] == "hold" and d["stopped_in"] == "start", what
            np.testing.assert_array_equal(goals, before, err_msg=str(what))
            stalls += 1
            continue
        assert d["reason"] == f"stopped by the user ({sig.name})" and d["signal"] == sig.name, what
        assert rc == signal_exit_code(sig.name) == 128 + sig.value, what
        if d["ending"] == "stand":
            np.testing.assert_array_equal(goals, STAND_TICKS, err_msg=str(what))
        else:
            assert d["stopped_in"] == "start" and not torque_on, what
            np.testing.assert_array_equal(goals, before, err_msg=str(what))
        phases["walk" if d["stopped_in"] == "walk" else "move to the stand" if torque_on else "bring-up"] += 1
    assert all(n >= 2 for n in phases.values()) and stalls <= 3, (phases, stalls)


@WALL
def test_a_second_signal_on_the_way_to_the_stand_holds():
    with Emulator(realtime=True, plant=KinematicPlant(IDS, AWAY_TICKS)) as emu:
        proc = _robot(emu.device, "--duration", "5")
        t0 = _wait_for_bus(emu, proc)
        time.sleep(max(0.0, t0 + 0.5 - time.monotonic()))  # in the ~1 s move to the stand
        proc.send_signal(signal.SIGINT)
        time.sleep(0.1)  # the way back from 0.5 rad away takes about a second
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=60)
        goals = _goals(emu)
    d = json.loads(out.strip().splitlines()[-1])
    # held on the way, and the exit is the first signal's (128 + 2), as for every signal stop
    assert proc.returncode == 130 and d["ending"] == "hold" and d["stop_failed"] is None, (d, err)
    assert d["reason"] == "stopped by the user (SIGINT)" and d["signal"] == "SIGINT", d
    assert np.any(goals != STAND_TICKS)  # held on the way, short of the stand


def _set_register(emu, name, values):
    """Leave servos as another program might have: ``values`` {ID: raw} written by SYNC_WRITE
    through the SDK (never answered, whatever the status return level)."""
    import dynamixel_sdk as sdk

    reg = REG[name]
    port = sdk.PortHandler(emu.device)
    assert port.openPort() and port.setBaudRate(1_000_000)
    try:
        w = sdk.GroupSyncWrite(port, sdk.PacketHandler(1.0), reg.address, reg.size)
        for sid, v in values.items():
            w.addParam(sid, [v & 0xFF] if reg.size == 1 else [v & 0xFF, v >> 8])
        assert w.txPacket() == sdk.COMM_SUCCESS
        deadline = time.monotonic() + 5.0
        while any(emu.register(s, name) != v for s, v in values.items()):
            assert time.monotonic() < deadline
            time.sleep(0.005)
    finally:
        port.closePort()


def _run(device, *extra):
    """`hexcpg robot` in its own process (the emulator's thread has this one to itself): 0 once
    its bring-up is through (a watchdog hold of the walk after it, from a stall of this shared
    machine, is not what is tested here), and its JSON."""
    proc = _robot(device, "--duration", "0.5", *extra)
    out, err = proc.communicate(timeout=120)
    assert out.strip(), err
    d = json.loads(out.strip().splitlines()[-1])
    walked = d["stopped_in"] == "walk" and (proc.returncode == 0 or d["reason"].startswith("watchdog hold"))
    return 0 if walked else proc.returncode, d


def _bring_up_and_walk(emu) -> dict[str, dict[str, int]]:
    """Bring-up and a 0.5 s walk on the emulator's bus clock (this process's backend, as `hexcpg
    robot`'s): what bring-up changed, as `hexcpg robot`'s summary says it (``bringup_changed``:
    the old value by register and ID)."""
    from hexcpg.hardware.emulator import EmulatorClock
    from hexcpg.io.loop import run
    from hexcpg.io.run_report import robot_run_report

    backend = _backend(emu, clock=EmulatorClock(emu))
    try:
        rep = run(backend, Controller(WalkConfig(), ROBOT), 0.5)
    finally:
        backend.close()
    assert rep.reason == "completed" and rep.ending == "stand", rep
    return robot_run_report(rep, backend, 0.5, with_imu=False)[0]["bringup_changed"]


# on the bus clock: bring-up's changes are the servos' registers, not their timing
def test_bring_up_works_again_whatever_the_servos_were_left_at():
    with Emulator() as emu:
        changed = _bring_up_and_walk(emu)  # factory servos: level 2, return delay 250
        assert changed["status_return_level"] == {str(s): 2 for s in IDS}
        assert changed["return_delay_time"] == {str(s): 250 for s in IDS}
        # servos left by other programs: one at each level, some with a long return delay; every
        # other servo is as the first run left it, and is not written again
        _set_register(emu, "status_return_level", {3: 0, 4: 2})
        _set_register(emu, "return_delay_time", {5: 100, 6: 254})
        assert _bring_up_and_walk(emu) == {
            "status_return_level": {"3": 0, "4": 2},
            "return_delay_time": {"5": 100, "6": 254},
        }
        # every servo at level 0 (they answer PING only; every servo at level 2, which answers every
        # write, is the factory servos' first run above)
        _set_register(emu, "status_return_level", dict.fromkeys(IDS, 0))
        changed = _bring_up_and_walk(emu)
        assert changed["status_return_level"] == {str(s): 0 for s in IDS}
        assert {emu.register(s, "status_return_level") for s in IDS} == {1}
        assert {emu.register(s, "return_delay_time") for s in IDS} == {0}


@WALL
def test_a_servo_cut_mid_walk_holds_within_100_ms_of_wall_time():
    # A joint-1 servo (read every tick) goes silent 1.2 s after the first packet (walking by then:
    # bring-up and the move to the stand from the power-on pose, 0.2-0.5 s measured). The hold is the
    # loop's stop, on the machine's monotonic clock, which both processes share. Expected:
    # <= 10 ms until the servo is read + 3 x 18 ms (its read's tries, the real reply timeout) =
    # 64 ms. Every cut is a measurement (issue 23: no run dropped, no skip): a hold that is not
    # the cut servo's fails, and so does a slow one, with the figures. The same bound for every
    # joint, on the bus model's clock where this machine's load cannot move it:
    # tests/test_every_joint_watched.py.
    from hexcpg.hardware.backend import HOLD_BUDGET_S

    latencies, rates = [], []
    for leg in (4, 1, 2):
        sid = int(MAP.ids[leg, 0])
        with Emulator(realtime=True) as emu:
            proc = _robot(emu.device, "--duration", "5")
            t0 = _wait_for_bus(emu, proc)
            time.sleep(max(0.0, t0 + 1.2 - time.monotonic()))
            t_cut = time.monotonic()
            emu.disconnect(sid)
            out, err = proc.communicate(timeout=60)
        assert out.strip(), err  # a bring-up that refused (the bus too slow to watch every servo) says why
        d = json.loads(out.strip().splitlines()[-1])
        assert proc.returncode == 3 and d["held"] and d["stopped_in"] == "walk", (d, err)
        assert d["failed"] == f"servo {sid}" and f"servo {sid} ({MAP.where(sid)})" in d["reason"], (d, err)
        latencies.append(d["stop_monotonic_s"] - t_cut)
        rates.append(d["achieved_hz"])
    # The goal is the median of the cuts (as benchmarks/bench_robot_wall.py reports it); one cut
    # may pay a slow host's scheduling, up to a quarter more.
    figures = f"hold latencies {[round(x * 1e3, 1) for x in latencies]} ms, loop rates {rates} Hz"
    assert statistics.median(latencies) < HOLD_BUDGET_S and max(latencies) < 1.25 * HOLD_BUDGET_S, figures


TEST_LATENCY_MS = 20.0  # in-process emulator: a reply timeout that outlasts this process's own GIL waits


def _backend(emu, clock=None, imu=None, **kw):
    from hexcpg.hardware.backend import DynamixelBackend
    from hexcpg.hardware.driver import DynamixelBus

    bus = DynamixelBus(emu.device, ROBOT, latency_ms=TEST_LATENCY_MS)
    # no hold budget: with this reply timeout (42 ms a try) none is met on the wall clock, and
    # bring-up would refuse; these tests are of the IMU, the noise and the stop
    return DynamixelBackend(bus, ROBOT, 0.01, imu=imu, clock=clock, hold_budget_s=None, **kw)


# on the bus clock: the ticks on the emulator's, and the watchdog's "failing for" on the driver's
# reply clock (DynamixelBus.watch_clock), which here is tests/quiet_clock.py's: a stall of this host
# while the emulator answers is not a lost servo (on the wall clock, a read stalled 51 ms beside
# xdist's other worker held the walk; tests/run, 2026-12-25: another held it at tick 890)
def test_five_percent_corrupt_replies_do_not_stop_the_walk():
    from hexcpg.hardware.emulator import EmulatorClock
    from hexcpg.io.loop import run

    with Emulator(faults="corrupt=0.05,seed=1") as emu:
        backend = _backend(emu, clock=EmulatorClock(emu))
        try:
            rep = run(backend, Controller(WalkConfig(), ROBOT), 5.0)
        finally:
            backend.close()
    # (5 s of bus time: a tick may not fit where ticks started a packet time late; see test_hw_runner;
    # the bus clock makes the faults' draws the same each run: the first read that failed all its
    # tries came at tick 377, with 293 errors in the 500 ticks, where 10 s held 3 and 561)
    assert rep.reason == "completed" and rep.ending == "stand" and rep.ticks >= 495, rep
    # reads failed all their tries and were tolerated: before the hold budget, each of these held the robot
    assert backend.tolerated_reads >= 1 and backend.comm_errors > 100


_PUMP = """
import os, sys, time
from hexcpg.hardware.imu import format_frame
fd, k = int(sys.argv[1]), 0
while True:
    frame = format_frame(k * 0.01, (0.0, 0.0, 0.0))
    if k % 5 == 4:
        frame = frame.replace(b"*", b"0*")  # a bad checksum
    os.write(fd, frame)
    print(k // 5 + (k % 5 == 4), flush=True)  # the bad frames written so far
    k += 1
    time.sleep(0.01)
"""


class _ImuPump:
    """$IMU frames on a pseudo-terminal at 100 Hz from a process of its own (this one's threads
    wait on the SDK's busy reads), every fifth one with a bad checksum; SIGSTOP silences it."""

    def __init__(self):
        import tty

        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.device = os.ttyname(self._slave)
        self.proc = subprocess.Popen(
            [sys.executable, "-c", _PUMP, str(self._master)],
            pass_fds=(self._master,),
            stdout=subprocess.PIPE,
            text=True,
        )
        self.proc.stdout.readline()  # the first frame is out

    def silence(self):
        self.proc.send_signal(signal.SIGSTOP)

    def close(self):
        self.proc.kill()
        out, _ = self.proc.communicate(timeout=10)
        os.close(self._master)
        os.close(self._slave)
        lines = out.split()
        return int(lines[-1]) if lines else 0


@WALL
def test_a_stale_imu_holds_the_robot_and_bad_frames_are_counted():
    from hexcpg.hardware.imu import SerialImuReader
    from hexcpg.io.loop import run

    pump = _ImuPump()

    class SilenceTheImu:
        def on_tick(self, k, obs, action):
            if k == 50:
                pump.silence()

        def close(self):
            pass

    try:
        with Emulator(realtime=True) as emu:
            backend = _backend(emu, imu=SerialImuReader(pump.device))
            try:
                rep = run(backend, Controller(WalkConfig(), ROBOT), 5.0, [SilenceTheImu()])
            finally:
                backend.close()
    finally:
        bad_written = pump.close()
    assert rep.held and rep.failed == "imu" and "no new frame" in rep.reason, rep
    # 30 ms without a frame: three or four ticks after the last one (ten allowed for stalls)
    assert 51 <= rep.ticks <= 61, rep.ticks
    assert 1 <= backend.imu_bad_frames <= bad_written


def test_a_stop_that_fails_says_what_failed():
    from hexcpg.hardware.emulator import EmulatorClock
    from hexcpg.io.backend import StopRun
    from hexcpg.io.loop import run

    with Emulator() as emu:

        class PullThePlug:  # the bus is gone at tick 20, then the walk is told to stop
            def on_tick(self, k, obs, action):
                if k == 20:
                    emu.stop()
                    raise StopRun("unplugged")

            def close(self):
                pass

        backend = _backend(emu, clock=EmulatorClock(emu), torque_off_at_end=True)
        try:
            rep = run(backend, Controller(WalkConfig(), ROBOT), 2.0, [PullThePlug()])
        finally:
            backend.close()
    assert rep.ticks == 21 and rep.ending == "hold", rep
    assert "the return to the stand failed" in rep.stop_failed and "torque could not be turned off" in rep.stop_failed


@WALL
def test_the_cli_exits_non_zero_when_the_torque_cannot_be_turned_off(capsys):
    with Emulator(realtime=True) as emu:
        timer = threading.Timer(2.5, emu.stop)  # the adapter unplugged mid-walk
        timer.start()
        try:
            with pytest.raises(SystemExit) as stop:
                main(["robot", "--port", emu.device, "--duration", "5", "--torque-off"])
        finally:
            timer.join()
    err = capsys.readouterr().err
    assert stop.value.code == 4 and "the stop failed" in err and "torque could not be turned off" in err, err


def test_every_path_is_checked_before_anything_is_sent(capsys, tmp_path):
    script = tmp_path / "plan.jsonl"
    script.write_text('{"t": 1, "gait": "no-such-gait"}\n')
    (tmp_path / "a-file").write_text("")
    bad = [
        ["--log", str(tmp_path / "a-file" / "run.csv")],  # under a file (a missing folder is created)
        ["--log", str(tmp_path / "run.txt")],
        ["--log", str(tmp_path)],
        ["--script", str(tmp_path / "missing.jsonl")],
        ["--script", str(script)],
        ["--config", str(tmp_path / "missing.toml")],
        ["--imu-port", str(tmp_path / "no-such-device")],
        ["--imu-baud", "-5", "--imu-port", "/dev/null"],
    ]
    with Emulator() as emu:
        for extra in bad:
            assert main(["robot", "--port", emu.device, "--duration", "1", *extra]) == 2, extra
            err = capsys.readouterr().err
            assert err.startswith("hexcpg: error:") and len(err.strip().splitlines()) == 1, (extra, err)
            assert emu.stats().packets_in == 0, extra  # not even a ping went out
        assert main(["robot", "--port", emu.device, "--imu-port", emu.device, "--duration", "1"]) == 2
        assert emu.stats().packets_in == 0
    assert not (tmp_path / "run.txt").exists() and not (tmp_path / "no-such-dir").exists()
