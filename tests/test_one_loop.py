"""One controller, one loop, every backend (issue 10): the same commands everywhere,
transitions in physics, one telemetry format, live commands, safe stops, bad input."""

import csv
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from hexcpg.cli import main
from hexcpg.cpg.gaits import gait_spec
from hexcpg.io.backend import BackendFault
from hexcpg.io.dryrun import DryRunBackend
from hexcpg.io.kinematic import KinematicBackend
from hexcpg.io.loop import run
from hexcpg.io.signals import StopRequested, stop_within
from hexcpg.io.telemetry import TelemetryCSV, columns, load_log
from hexcpg.kinematics.body import foot_positions
from hexcpg.legs import LEG_NAMES
from hexcpg.locomotion.config import Command, WalkConfig, parse_transitions
from hexcpg.locomotion.controller import Controller
from hexcpg.robot import load_robot
from hexcpg.sim.run import SimConfig, simulate_walk

ROBOT = load_robot()
# 12 s, two gait transitions and a heading change (issue 10's "same commands" goal)
SCHEDULE = parse_transitions("quadruped@4,wave@8") + (Command(t_s=6.0, heading_rad=0.3),)
OPEN_LOOP = WalkConfig(duration_s=12.0, schedule=SCHEDULE).open_loop()
Q_CMD = [f"q_cmd_{leg}_{j}" for leg in LEG_NAMES for j in range(1, 5)]


class Recorder:
    def __init__(self):
        self.q, self.gait, self.swing = [], [], []

    def on_tick(self, k, obs, action):
        self.q.append(action.q.copy())
        self.gait.append(action.gait)
        self.swing.append(action.tick.swing.copy())

    def close(self):
        pass


def _q_cmd(path):
    with open(path, newline="") as f:
        return np.array([[float(r[c]) for c in Q_CMD] for r in csv.DictReader(f)])


@pytest.fixture(scope="module")
def three_backends(tmp_path_factory):
    """The open-loop schedule on the kinematic backend, MuJoCo and the dry run, logged."""
    d = tmp_path_factory.mktemp("logs")
    out = {}
    for name in ("kinematic", "mujoco", "dry-run"):
        log, rec = d / f"{name}.csv", Recorder()
        observers = [TelemetryCSV(log), rec]
        if name == "mujoco":
            res = simulate_walk(SimConfig(walk=OPEN_LOOP), ROBOT, observers=observers).run
        else:
            c = Controller(OPEN_LOOP, ROBOT)
            be = KinematicBackend(ROBOT, c.dt) if name == "kinematic" else DryRunBackend(ROBOT, c.dt, paced=False)
            res = run(be, c, OPEN_LOOP.duration_s, observers)
        out[name] = (res, log, rec)
    return out


@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
def test_the_same_commands_on_every_backend(three_backends):
    ref = _q_cmd(three_backends["kinematic"][1])
    assert ref.shape == (1200, 24)
    for name, (res, log, rec) in three_backends.items():
        assert res.ticks == 1200 and res.reason == "completed" and res.ending == "stand", name
        np.testing.assert_allclose(_q_cmd(log), ref, rtol=0, atol=1e-9, err_msg=name)
        assert list(dict.fromkeys(rec.gait)) == ["tripod", "quadruped", "wave"], name
    # the schedule did change the commands: a run without it differs by far more than 1e-9
    c = Controller(WalkConfig(duration_s=12.0).open_loop(), ROBOT)
    rec = Recorder()
    run(KinematicBackend(ROBOT, c.dt), c, 12.0, [rec])
    assert np.max(np.abs(np.array(rec.q).reshape(-1, 24) - ref)) > 0.05


def test_one_telemetry_format_from_every_backend(three_backends):
    logs = {name: load_log(log) for name, (_, log, _) in three_backends.items()}
    for name, (_, path, _) in three_backends.items():
        with open(path) as f:
            assert f.readline().strip().split(",") == columns(), name
    kin, mj = logs["kinematic"], logs["mujoco"]
    assert len(kin.t) == len(mj.t) == 1200
    np.testing.assert_allclose(np.diff(kin.t), 0.01, atol=1e-9)
    # what each backend measures: MuJoCo has an IMU and loads, the ideal backend neither
    assert np.isfinite(mj.rpy).all() and np.isfinite(mj.load).all()
    assert np.isnan(kin.rpy).all() and np.isnan(kin.load).all()
    np.testing.assert_allclose(kin.q_meas[1:], kin.q_cmd[:-1], atol=1e-8)  # the ideal joint follows exactly
    assert np.isfinite(kin.margin_m).all()
    # a log from one backend reads back through another's tools (the CLI's log summary)
    np.testing.assert_array_equal(mj.swing, kin.swing)
    assert kin.gait[0] == "tripod" and kin.gait[-1] == "wave"


@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
def test_transitions_in_physics_with_feedback_on():
    cfg = WalkConfig(
        duration_s=40.0,
        attitude_control=True,
        heading_hold=True,
        schedule=parse_transitions("quadruped@10,wave@20,tripod@30"),
    )
    rec = Recorder()
    r = simulate_walk(SimConfig(walk=cfg), ROBOT, observers=[rec])
    assert not r.fell and r.run.ending == "stand"
    swing, gait, contact = np.array(rec.swing), np.array(rec.gait), r.log.contact
    # each 10 s stretch over its last two cycles (2 s each): a switch comes at the first L1
    # swing onset after the request (up to one cycle late) and the duty factors settle
    # within three cycles of it (the kinematic walk of this schedule shows it cycle by cycle)
    for name, t0 in (("tripod", 6.0), ("quadruped", 16.0), ("wave", 26.0), ("tripod", 36.0)):
        w = slice(int(t0 * 100), int((t0 + 4.0) * 100))
        assert set(gait[w]) == {name}
        designed = gait_spec(name, "default").duty_factor
        duty = 1.0 - swing[w].mean(axis=0)
        assert np.all(np.abs(duty - designed) <= 0.03), (name, duty)
        assert abs(contact[w].mean() - designed) <= 0.03, (name, contact[w].mean())


def test_commands_apply_at_a_safe_phase_and_stop_ends_at_the_stand():
    cfg = WalkConfig(duration_s=20.0, schedule=(Command(t_s=3.0, step_length_m=0.03), Command(t_s=9.0, stop=True)))
    c = Controller(cfg.open_loop(), ROBOT)
    rec = Recorder()
    res = run(KinematicBackend(ROBOT, c.dt), c, cfg.duration_s, [rec])
    assert res.reason == "stopped by a command" and res.ticks == 900 and res.ending == "stand"
    q = np.array(rec.q)
    # a stroke change waits for each leg's next phase: no command step beyond what the
    # steady walk itself takes
    steady = np.max(np.abs(np.diff(q[100:300], axis=0)))
    assert np.max(np.abs(np.diff(q[250:450], axis=0))) <= steady * 1.05
    # and the walk did take the shorter stroke: joint 1 of every leg sweeps less than before
    sweep = [np.ptp(q[w, :, 0], axis=0) for w in (slice(100, 300), slice(700, 900))]
    assert np.all(sweep[1] < 0.7 * sweep[0]), sweep


def test_an_impossible_speed_is_refused_before_anything_moves():
    with pytest.raises(Exception, match="speed"):
        Controller(WalkConfig(schedule=(Command(t_s=1.0, speed_mps=5.0),)), ROBOT)


def _from_c_extension(stop: BaseException) -> SystemError:
    """What the interpreter raises where a C function returns a result with ``stop`` set (seen once
    from a numba dispatcher: a stop signal's handler ran inside it): a SystemError caused by it."""
    exc = SystemError("CPUDispatcher(feet_kernel) returned a result with an exception set")
    exc.__cause__ = stop
    return exc


def test_a_system_error_is_a_stop_only_when_a_stop_caused_it():
    stop = StopRequested("SIGINT")
    assert stop_within(stop) is stop and stop_within(_from_c_extension(_from_c_extension(stop))) is stop
    assert stop_within(SystemError("a bug")) is None and stop_within(_from_c_extension(ValueError())) is None
    c = Controller(WalkConfig(duration_s=5.0), ROBOT)
    be = _FailingBackend(ROBOT, c.dt, SystemError("a bug"))
    with pytest.raises(SystemError, match="a bug"):  # a bug is not a stop: it is raised, after the stop
        run(be, c, 5.0)
    assert np.max(np.abs(be.q - c.q_stand)) < 1e-9


@pytest.mark.parametrize(
    "error, code, line",
    [
        (_from_c_extension(StopRequested("SIGTERM")), 143, "hexcpg: interrupted"),
        (SystemError("a bug"), 1, "hexcpg: internal error: SystemError: a bug"),
    ],
)
def test_the_command_line_tells_a_stop_inside_a_c_call_from_a_bug(monkeypatch, capsys, error, code, line):
    def fail(*_):
        raise error

    monkeypatch.setattr("hexcpg.cli.check_outputs", fail)
    monkeypatch.delenv("HEXCPG_DEBUG", raising=False)
    assert main(["gait", "tripod"]) == code
    assert capsys.readouterr().err.startswith(line)


class _FailingBackend(KinematicBackend):
    """The ideal robot whose 51st read fails: a servo lost, or Ctrl-C arriving there."""

    def __init__(self, robot, dt, error):
        super().__init__(robot, dt)
        self.error, self.reads = error, 0

    def read(self):
        self.reads += 1
        if self.reads == 51:
            raise self.error
        return super().read()


@pytest.mark.parametrize(
    "error, reason, ending",
    [
        (BackendFault("servo 17 (R2 joint 1): no status packet", failed="17"), "watchdog hold", "hold"),
        (KeyboardInterrupt(), "stopped by the user (SIGINT)", "stand"),  # Python's own Ctrl-C
        (StopRequested("SIGHUP"), "stopped by the user (SIGHUP)", "stand"),
        # a stop that landed inside a C extension's call into Python, which returned a result anyway
        (_from_c_extension(StopRequested("SIGTERM")), "stopped by the user (SIGTERM)", "stand"),
    ],
)
def test_every_stop_ends_at_the_stand_or_in_a_hold(error, reason, ending):
    c = Controller(WalkConfig(duration_s=5.0), ROBOT)
    be = _FailingBackend(ROBOT, c.dt, error)
    res = run(be, c, 5.0)
    assert reason in res.reason and res.ending == ending and res.ticks == 50
    assert res.signal == (None if isinstance(error, BackendFault) else getattr(stop_within(error), "signal", "SIGINT"))
    at_stand = np.max(np.abs(be.q - c.q_stand)) < 1e-9
    assert at_stand == (ending == "stand")


class _InterruptedStop(KinematicBackend):
    """The ideal robot whose return to the stand is cut short by a signal (Ctrl-C, SIGTERM)."""

    def stop(self, hold):
        if not hold:
            raise KeyboardInterrupt
        return super().stop(hold)


def test_a_stop_cut_short_by_a_signal_reports_the_user_and_the_hold(capsys):
    """The reason and the ending agree: not "completed ... at the stand" after a failed return."""
    c = Controller(WalkConfig(duration_s=1.0), ROBOT)
    res = run(_InterruptedStop(ROBOT, c.dt), c, 1.0)
    assert res.ending == "hold" and res.held and "KeyboardInterrupt" in res.stop_failed, res
    assert res.reason.startswith("stopped by the user on the way to the stand"), res.reason
    assert "completed" in res.reason and res.ticks == 100  # the walk itself did complete
    assert capsys.readouterr().err.count("\n") == 1  # the one line that says the stop failed


# paced on the wall clock (a dry run, or hexcpg robot against hexcpg emulate): runs alone, after the parallel part
@pytest.mark.wallclock
def test_the_loop_runs_as_fast_as_it_can_in_simulation_and_paces_on_the_dry_run():
    c = Controller(WalkConfig(duration_s=1.0), ROBOT)
    fast = run(KinematicBackend(ROBOT, c.dt), c, 1.0)
    c = Controller(WalkConfig(duration_s=1.0), ROBOT)
    paced = run(DryRunBackend(ROBOT, c.dt), c, 1.0)
    assert fast.realtime_factor > 5.0  # 1 s of walking well under 0.2 s
    assert paced.wall_s >= 0.98 and paced.realtime_factor == pytest.approx(1.0, abs=0.05)


def test_a_bad_config_file_or_script_line_is_one_line_before_anything_moves(tmp_path, capsys):
    log = tmp_path / "run.csv"
    bad_toml = tmp_path / "walk.toml"
    bad_toml.write_text('gait = "tripod"\nstep_lenght = 0.05\n')
    script = tmp_path / "plan.jsonl"
    script.write_text('{"t": 1.0, "gait": "wave"}\n\n{"t": 2.0, "heading": "left"}\n')
    far = tmp_path / "far.jsonl"
    far.write_text('{"t": 1.0, "speed": 9.0}\n')
    for argv, words in [
        (["--config", str(bad_toml)], ["walk.toml", "step_lenght", "step_length"]),
        (["--script", str(script)], ["plan.jsonl:3", "heading"]),
        (["--script", str(far)], ["speed", "m/s"]),
    ]:
        for command in ("walk", "sim", "robot"):
            extra = ["--dry-run"] if command == "robot" else []
            assert main([command, *extra, *argv, "--log", str(log)]) == 2
            err = capsys.readouterr().err.strip()
            assert len(err.splitlines()) == 1 and all(w in err for w in words), (command, err)
            assert not log.exists()  # nothing ran, nothing was written


@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
def test_a_config_file_runs_unchanged_on_walk_sim_and_robot(tmp_path, capsys):
    cfg = WalkConfig(gait="quadruped", duration_s=4.0, heading_rad=0.2, control_hz=100.0)
    path = tmp_path / "walk.toml"
    path.write_text(cfg.to_toml())
    logs = {}
    for command in ("walk", "sim", "robot"):
        logs[command] = tmp_path / f"{command}.csv"
        extra = ["--dry-run"] if command == "robot" else []
        assert (
            main([command, *extra, "--config", str(path), "--open-loop", "--log", str(logs[command]), "--json"]) == 0
        ), command
        json.loads(capsys.readouterr().out)
    ref = _q_cmd(logs["walk"])
    assert ref.shape == (400, 24)
    for command, log in logs.items():
        q = _q_cmd(log)
        # the robot walks --duration of wall time: ticks that overran (a loaded machine) leave fewer
        assert len(q) == len(ref) or (command == "robot" and 0 < len(q) < len(ref)), command
        np.testing.assert_allclose(q, ref[: len(q)], atol=1e-9, err_msg=command)
    assert set(load_log(logs["sim"]).gait) == {"quadruped"}
    assert main(["log", str(logs["sim"]), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["ticks"] == 400 and d["imu"] is True and abs(d["duty_factor"]["L1"] - 2 / 3) < 0.1


def _emulator(duration_s):
    emu = subprocess.Popen(
        [sys.executable, "-m", "hexcpg.cli", "emulate", "--duration", str(duration_s)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    device = emu.stdout.readline().strip()
    assert device.startswith("/dev/"), emu.stderr.read()
    return emu, device


def _robot_cmd(device, *args):
    return [sys.executable, "-m", "hexcpg.cli", "robot", "--port", device, *args]


# paced on the wall clock (a dry run, or hexcpg robot against hexcpg emulate): runs alone, after the parallel part
@pytest.mark.wallclock
def test_the_emulated_robot_runs_the_same_commands(tmp_path, capsys):
    log_walk, log_robot = tmp_path / "walk.csv", tmp_path / "robot.csv"
    script = tmp_path / "plan.jsonl"
    # two transitions and a turn in 4.5 s (`walk` needs two cycles): each command is in force from
    # its tick, which is what is compared
    script.write_text('{"t": 1.5, "heading": 0.3}\n')
    common = ["--open-loop", "--transitions", "quadruped@1,wave@2", "--script", str(script)]
    assert main(["walk", *common, "--duration", "4.5", "--log", str(log_walk), "--json"]) == 0
    capsys.readouterr()
    emu, device = _emulator(60)
    try:
        out = subprocess.run(
            # --duration is wall time on the robot: 4 s holds the wave's stretch where ticks overran
            _robot_cmd(device, *common, "--duration", "4", "--log", str(log_robot), "--json"),
            capture_output=True,
            text=True,
            timeout=120,
        )
    finally:
        emu.terminate()
        emu.wait(10)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    # past the wave transition at 2 s (tick 200), however many ticks overran
    assert 200 < d["ticks"] <= 400 and d["ending"] == "stand" and d["backend"] == "dynamixel"
    q_robot, q_walk = _q_cmd(log_robot), _q_cmd(log_walk)
    n = min(len(q_robot), len(q_walk))
    np.testing.assert_allclose(q_robot[:n], q_walk[:n], atol=1e-9)
    robot = load_log(log_robot)
    assert np.isfinite(robot.q_meas).all() and np.isfinite(robot.load[:, :, 0]).all()


# paced on the wall clock (a dry run, or hexcpg robot against hexcpg emulate): runs alone, after the parallel part
@pytest.mark.wallclock
def test_live_commands_drive_the_emulated_robot(tmp_path):
    log = tmp_path / "live.csv"
    emu, device = _emulator(60)
    try:
        robot = subprocess.Popen(
            # the stop command ends it at tick 950; --duration (wall time) leaves room for overruns
            _robot_cmd(device, "--duration", "55", "--commands", "-", "--log", str(log), "--json"),
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )

        def ticks():
            return max(0, sum(1 for _ in log.open()) - 1) if log.exists() else 0

        def send(obj, at_tick):
            while ticks() < at_tick:
                assert robot.poll() is None, robot.communicate()  # it ended before this tick
                time.sleep(0.02)
            robot.stdin.write((obj if isinstance(obj, str) else json.dumps(obj)) + "\n")
            robot.stdin.flush()
            return ticks()

        sent = {
            "wave": send({"gait": "wave"}, 200),
            "bad": send('{"gait": "gallop"}', 250),
            "heading": send({"heading": 0.4}, 350),
            "stop": send({"stop": True}, 950),  # past the second window below (heading + 550)
        }
        out, err = robot.communicate(timeout=60)
    finally:
        emu.terminate()
        emu.wait(10)
    assert robot.returncode == 0, err
    d = json.loads(out)
    # the bad line was refused on one line of stderr and counted (issue 23), and the robot kept walking
    assert d["reason"] == "stopped by a command" and d["ending"] == "stand" and d["rejected_commands"] == 1
    bad = [line for line in err.splitlines() if "gallop" in line]
    assert len(bad) == 1 and "stdin:2" in bad[0]
    lg = load_log(log)
    gait = np.array(lg.gait)
    first_wave = int(np.argmax(gait == "wave"))
    assert gait[0] == "tripod" and sent["wave"] <= first_wave <= sent["wave"] + 200  # within one 2 s cycle
    assert sent["stop"] <= len(lg.t) <= sent["stop"] + 10  # at once
    # the heading change is in force at once, and every leg's stroke has turned within a cycle
    first_heading = int(np.argmax(lg.heading_rad > 0.39))
    assert lg.heading_rad[0] == 0.0 and sent["heading"] <= first_heading <= sent["heading"] + 10
    # stance feet (from the commanded joints) move against the walking direction: at 0 rad
    # before; each leg takes the new stroke at its next phase (within one cycle), so its
    # first whole stance along 0.4 rad begins within two
    feet = np.array([foot_positions(ROBOT, q) for q in lg.q_cmd])
    for w, heading in (
        (slice(first_heading - 150, first_heading), 0.0),
        (slice(first_heading + 400, first_heading + 550), 0.4),
    ):
        v = np.diff(feet[w, :, :2], axis=0)
        stance = ~lg.swing[w][1:] & ~lg.swing[w][:-1]
        for leg in range(6):
            d = -v[stance[:, leg], leg].sum(axis=0)
            assert abs(np.arctan2(d[1], d[0]) - heading) < 0.05, (leg, heading)


# paced on the wall clock (a dry run, or hexcpg robot against hexcpg emulate): runs alone, after the parallel part
@pytest.mark.wallclock
def test_sigterm_ends_the_dry_run_at_the_stand(tmp_path):
    log = tmp_path / "dry.csv"
    p = subprocess.Popen(
        [sys.executable, "-m", "hexcpg.cli", "robot", "--dry-run", "--duration", "30", "--log", str(log), "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        while not log.exists() or sum(1 for _ in log.open()) < 50:
            assert p.poll() is None, p.communicate()  # it ended before its 50th tick: fail, never hang
            time.sleep(0.05)
        p.send_signal(signal.SIGTERM)
        out, err = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 128 + signal.SIGTERM, err  # at the stand, and the signal's exit: 143
    d = json.loads(out)
    assert "SIGTERM" in d["reason"] and d["ending"] == "stand" and 49 <= d["ticks"] < 3000
    assert sum(1 for _ in log.open()) == d["ticks"] + 1  # every tick that ran is in the log
    assert os.path.getsize(log) > 0


def test_a_speed_is_checked_against_the_gait_it_will_walk():
    # 0.15 m/s is a 0.15 m stroke for the tripod but 0.25 m for the wave scheduled before it
    Controller(WalkConfig(schedule=(Command(t_s=6.0, speed_mps=0.15),)), ROBOT)
    with pytest.raises(Exception, match="wave gait"):
        Controller(WalkConfig(schedule=(Command(t_s=2.0, gait="wave"), Command(t_s=6.0, speed_mps=0.15))), ROBOT)
    c = Controller(WalkConfig(), ROBOT)
    c.submit(Command(gait="wave", speed_mps=0.05))  # one command: the stroke of the wave at 0.05 m/s
    wave = c._build("wave", None)[0].calibration
    assert c.step_length_m == pytest.approx(0.05 * wave.duty_factor * wave.period_s)


class _StopAt:
    def __init__(self, at):
        self.at = at

    def on_tick(self, k, obs, action):
        if k == self.at:
            from hexcpg.io.backend import StopRun

            raise StopRun("planted stop")

    def close(self):
        pass


def test_an_observer_that_stops_the_run_leaves_a_complete_log(tmp_path):
    c = Controller(WalkConfig(duration_s=5.0), ROBOT)
    log = tmp_path / "stop.csv"
    res = run(KinematicBackend(ROBOT, c.dt), c, 5.0, [TelemetryCSV(log), _StopAt(120)])
    assert res.reason == "planted stop" and res.ending == "stand"
    assert res.ticks == 121 == len(load_log(log).t)  # the stopping tick ran, and is logged
    assert len(res.busy_ms) == 121 and np.all(res.busy_ms > 0)  # every tick that ran has its time recorded


@pytest.mark.parametrize(
    "argv, words",
    [
        (["sim", "--seed", "-1"], "--seed"),
        (["walk", "--log", "."], "--log"),
        (["robot", "--dry-run", "--script", "BIG"], "t"),
    ],
)
def test_more_bad_input_is_one_line(tmp_path, capsys, argv, words):
    big = tmp_path / "big.jsonl"
    big.write_text('{"t": 1' + "0" * 400 + ', "gait": "wave"}\n')
    argv = [str(big) if a == "BIG" else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err, err


class _SignalAt:
    """An observer that stands in for a stop signal landing at tick ``k``."""

    def __init__(self, k, name):
        self.k, self.name = k, name

    def on_tick(self, k, obs, action):
        if k == self.k:
            raise StopRequested(self.name)

    def close(self):
        pass


def test_a_signal_in_a_library_walk_ends_it_at_the_stand_and_goes_on_to_the_caller():
    # issue 11: a walk inside reproduce, tune or optimize that a signal cuts short is no result:
    # the stop is raised again after the stand, so the command exits 128 + N (not carry on)
    from hexcpg.experiments.kinematic_walk import kinematic_walk

    with pytest.raises(StopRequested) as exc:
        kinematic_walk("tripod", observers=[_SignalAt(30, "SIGTERM")])
    assert exc.value.signal == "SIGTERM"
    with pytest.raises(StopRequested):
        simulate_walk(SimConfig.of(duration_s=1.0), observers=[_SignalAt(30, "SIGHUP")])
    # hexcpg sim reports the walk it cut short (report_signal), which ended at the stand
    res = simulate_walk(SimConfig.of(duration_s=1.0), observers=[_SignalAt(30, "SIGHUP")], report_signal=True)
    assert res.run.signal == "SIGHUP" and res.run.ending == "stand" and res.run.ticks == 31


class _KillsItselfAt:
    """An observer that sends this process ``sig`` (``times`` times) at tick ``k`` and then
    goes on with its tick: what it records after the kill is the part a signal landing
    mid-tick would lose."""

    def __init__(self, k, sig, times=1):
        self.k, self.sig, self.times, self.finished = k, sig, times, []

    def on_tick(self, k, obs, action):
        if k == self.k:
            for _ in range(self.times):
                os.kill(os.getpid(), self.sig)  # the handler runs before os.kill returns
        self.finished.append(k)

    def close(self):
        pass


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP], ids=["SIGINT", "SIGTERM", "SIGHUP"])
def test_a_real_signal_ends_the_walk_between_ticks_never_inside_one(tmp_path, sig):
    # the CI flakes this replaces: a SIGHUP that landed inside numpy came out as a TypeError
    # (exit 1), and a SIGTERM that landed inside the telemetry observer lost the tick's line
    from hexcpg.io.signals import StopSignals

    c = Controller(WalkConfig(duration_s=5.0), ROBOT)
    log = tmp_path / "t.csv"
    killer = _KillsItselfAt(40, sig)
    with StopSignals() as signals:
        res = run(KinematicBackend(ROBOT, c.dt), c, 5.0, [killer, TelemetryCSV(log)], signals=signals)
    assert res.signal == signal.Signals(sig).name and res.ending == "stand", res
    assert killer.finished[-1] == 40 and res.ticks == 41  # the tick the signal came in completed
    assert len(load_log(log).t) == 41  # ... its telemetry line included, after the observer that was hit


class _FaultAfterSignal(_FailingBackend):
    """The ideal robot whose 51st read gets Ctrl-C inside a bus transaction, and then loses a servo."""

    def __init__(self, robot, dt, signals):
        super().__init__(robot, dt, BackendFault("servo 17 (R2 joint 1): no status packet", failed="17"))
        self.signals = signals

    def read(self):
        if self.reads + 1 < 51:
            return super().read()
        with self.signals.critical:
            os.kill(os.getpid(), signal.SIGINT)
            return super().read()  # the 51st: the fault


def test_a_lost_servo_holds_even_when_ctrl_c_came_during_its_transaction():
    # the fault's hold wins: a Ctrl-C that waited for the transaction must not turn it into
    # "stopped by the user" and a walk back to the stand on a robot with a servo gone
    from hexcpg.io.signals import StopSignals

    c = Controller(WalkConfig(duration_s=5.0), ROBOT)
    with StopSignals() as signals:
        be = _FaultAfterSignal(ROBOT, c.dt, signals)
        res = run(be, c, 5.0, signals=signals)
    assert res.ending == "hold" and "watchdog hold" in res.reason and res.failed == "17", res
    assert signals.received == ["SIGINT"] and res.ticks == 50


@pytest.mark.parametrize("times, finished, ending", [(2, True, "hold"), (3, False, "hold")])
def test_a_second_signal_in_the_tick_holds_and_a_third_stops_the_tick_at_once(times, finished, ending):
    # two: the tick completes, then the run stops now, in a hold (as a second Ctrl-C on the way
    # to the stand does); three: raised where it lands (a tick stuck in a write still stops)
    from hexcpg.io.signals import StopSignals

    c = Controller(WalkConfig(duration_s=5.0), ROBOT)
    killer = _KillsItselfAt(40, signal.SIGINT, times=times)
    with StopSignals() as signals:
        be = KinematicBackend(ROBOT, c.dt)
        res = run(be, c, 5.0, [killer], signals=signals)
    assert (killer.finished[-1] == 40) == finished and killer.finished[-1] == (40 if finished else 39)
    assert res.ending == ending and res.signal == "SIGINT" and "holding" in res.reason, res
    assert np.max(np.abs(be.q - c.q_stand)) > 1e-3  # held where it was, not walked back to the stand
    assert signals.received == ["SIGINT"] * times


def test_the_heap_built_before_a_run_is_frozen_while_it_walks_and_given_back_after():
    # a full collection of serve's heap took 25-75 ms (a tick is 10 ms): during a walk the heap
    # built before it is left out of the collector (gc.freeze), and is the collector's again after
    import gc

    class Seen:
        frozen: list[int] = []

        def on_tick(self, k, obs, action):
            self.frozen.append(gc.get_freeze_count())

        def close(self):
            pass

    assert gc.get_freeze_count() == 0
    seen = Seen()
    ctl = Controller(WalkConfig(duration_s=0.2))
    run(KinematicBackend(ROBOT, ctl.dt), ctl, 0.2, observers=[seen])
    assert len(seen.frozen) == 20 and min(seen.frozen) > 0, seen.frozen[:3]
    assert gc.get_freeze_count() == 0  # given back
    gc.freeze()  # a caller that froze the heap itself (the wall-clock tests do) keeps it frozen
    try:
        run(KinematicBackend(ROBOT, ctl.dt), Controller(WalkConfig(duration_s=0.2)), 0.2)
        assert gc.get_freeze_count() > 0
    finally:
        gc.unfreeze()


def test_a_stop_that_raises_what_the_loop_does_not_catch_still_closes_every_observer():
    """io.loop.run's cleanup: a backend whose stop raises (here SystemExit, which _end leaves to
    propagate) ends the run with that exception, and every observer is still told and closed."""
    robot = load_robot()
    controller = Controller(WalkConfig(duration_s=0.05), robot)
    # unpaced: a paced dry run on a starved host (the parallel part runs at idle priority) could end
    # before its first tick, and observers hear how a run ended only after a tick
    backend = DryRunBackend(robot, controller.dt, paced=False)

    def stop(hold):
        raise SystemExit(3)

    backend.stop = stop
    heard = []

    class Seen:
        def on_tick(self, k, obs, action):
            pass

        def ended(self, reason, ending, failed):
            heard.append(("ended", ending))

        def close(self):
            heard.append(("closed", None))

    with pytest.raises(SystemExit):
        run(backend, controller, 0.05, [Seen()])
    assert heard == [("ended", "hold"), ("closed", None)], heard
