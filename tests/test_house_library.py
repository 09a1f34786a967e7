"""The library code that left the CLI (issue 24): budgets, the emulator process and its threads,
twin-check's pure steps, the log summary, the IMU and bus-plan checks. Fast; each a measured property."""

from __future__ import annotations

import math
import os
import select
import time

import numpy as np
import pytest

from hexcpg.budgets import (
    MAX_OSCILLATOR_STEPS,
    MAX_TRACK_DT_S,
    MAX_TRACK_STEPS,
    check_map_grid,
    check_oscillator_steps,
    check_track_dt,
    check_transition,
    check_walk_budget,
)
from hexcpg.errors import HexcpgError, ParameterError


def test_the_oscillator_budget_names_dt_below_its_default_and_duration_otherwise():
    check_oscillator_steps(MAX_OSCILLATOR_STEPS * 1e-3, 1e-3, 1e-3)  # exactly the limit: runs
    with pytest.raises(ParameterError, match="--duration") as e:
        check_oscillator_steps(MAX_OSCILLATOR_STEPS * 1e-3 * 1.01, 1e-3, 1e-3)
    assert e.value.value == pytest.approx(MAX_OSCILLATOR_STEPS * 1e-3 * 1.01)
    with pytest.raises(ParameterError, match="--dt"):
        check_oscillator_steps(10.0, 1e-7, 1e-3)  # 1e8 steps, dt under the default


def test_track_dt_map_grid_and_transition_checks_refuse_their_edges():
    check_track_dt(None)
    check_track_dt(MAX_TRACK_DT_S)
    check_track_dt(2.0 / MAX_TRACK_STEPS)
    for dt in (MAX_TRACK_DT_S * 1.01, 2.0 / MAX_TRACK_STEPS / 2):
        with pytest.raises(ParameterError, match="--dt"):
            check_track_dt(dt)
    check_map_grid(0, 1, 0, 1)
    for grid, option in (((-1, 1, 0, 1), "--beta-min"), ((0, 1, -1, 1), "--wfe-min"), ((1, 1, 0, 1), "--beta-max")):
        with pytest.raises(ParameterError, match=option):
            check_map_grid(*grid)
    with pytest.raises(ParameterError, match="--wfe-max"):
        check_map_grid(0, 1, 2, 1)
    with pytest.raises(ParameterError, match="TO"):
        check_transition("tripod", "tripod")


def test_the_walk_budget_refuses_too_many_ticks_and_a_command_after_the_end():
    check_walk_budget(10.0, 100.0, [None, 9.99], 1000, "walk", "--script")  # 1000 ticks: the limit
    with pytest.raises(ParameterError, match=r"--duration.*<= 10 s at --rate 100 Hz"):
        check_walk_budget(10.01, 100.0, [], 1000, "walk", "--script")
    with pytest.raises(ParameterError, match="--transitions") as e:
        check_walk_budget(10.0, 100.0, [3.0, 10.0], 10_000, "sim", "--transitions")
    assert e.value.value == 10.0  # the first time outside the walk


def test_catch_up_steps_close_the_lag_in_steps_of_at_most_the_maximum():
    from hexcpg.hardware.emulate_process import PACER_MAX_STEP_S, catch_up_steps

    steps = catch_up_steps(0.0537)
    assert math.isclose(sum(steps), 0.0537) and max(steps) <= PACER_MAX_STEP_S and len(steps) == 6
    assert catch_up_steps(0.0) == [] and catch_up_steps(-0.1) == []


class _FakeEmulator:
    def __init__(self) -> None:
        self.time_s = 5.0
        self.steps: list[float] = []

    def idle(self, dt_s: float) -> None:
        self.steps.append(dt_s)
        self.time_s += dt_s


def test_the_pacer_keeps_the_bus_clock_on_the_wall_clock_it_is_given():
    from hexcpg.hardware.emulate_process import PACER_MAX_STEP_S, BusClockPacer

    now = [100.0]
    emu = _FakeEmulator()
    pacer = BusClockPacer(emu, clock=lambda: now[0])
    try:
        now[0] += 0.25  # a quarter second of wall clock at once
        deadline = time.monotonic() + 5.0
        while emu.time_s < 5.25 - 1e-9 and time.monotonic() < deadline:
            time.sleep(0.005)
    finally:
        pacer.stop()
    assert emu.time_s == pytest.approx(5.25)
    assert max(emu.steps) <= PACER_MAX_STEP_S + 1e-12  # packets are served between the steps


def test_the_imu_pty_writes_the_plants_attitude_as_frames_the_reader_parses():
    from hexcpg.hardware.emulate_process import ImuPty
    from hexcpg.hardware.imu import FrameParser

    class Plant:
        def rpy(self):
            return 1.5, np.array([0.1, -0.2, 0.3])

    pty = ImuPty(Plant())
    try:
        fd = os.open(pty.device, os.O_RDONLY | os.O_NOCTTY)
        parser, samples = FrameParser(), []
        deadline = time.monotonic() + 5.0
        while len(samples) < 2 and time.monotonic() < deadline:
            if select.select([fd], [], [], 0.1)[0]:
                samples += parser.feed(os.read(fd, 4096))
        os.close(fd)
    finally:
        pty.stop()
    assert len(samples) >= 2 and parser.bad_frames == 0
    assert np.allclose(samples[-1].rpy, [0.1, -0.2, 0.3], atol=1e-3)


def test_the_emulator_process_serves_a_device_and_reports_its_statistics_when_stopped():
    from hexcpg.hardware.emulate_process import EmulatorProcess, last_json

    with EmulatorProcess({"duration_s": 30.0}) as emu:
        assert emu.device.startswith("/dev/")
        code, line = emu.stop()
    assert code == 0 and "timing" in last_json(line)


def test_an_emulator_process_that_cannot_start_says_why():
    from hexcpg.hardware.emulate_process import EmulatorProcess, EmulatorStartError

    with pytest.raises(EmulatorStartError, match="poll-ms"):
        EmulatorProcess({"poll_ms": -1.0})


def test_emulate_options_refuse_twin_options_without_the_twin(tmp_path):
    from hexcpg.emulation import EmulateOptions

    EmulateOptions(sim=True, truth_log=str(tmp_path / "t.csv")).check()
    with pytest.raises(ParameterError, match="--truth-log"):
        EmulateOptions(truth_log=str(tmp_path / "t.csv")).check()
    with pytest.raises(ParameterError, match="--poll-ms"):
        EmulateOptions(poll_ms=math.inf).check()


def test_twin_check_lines_the_truth_up_with_the_walks_ticks():
    from hexcpg.experiments.twin_check import walk_window

    wall = np.arange(0.0, 10.0, 0.01)  # truth rows every 10 ms from t = 0
    window = walk_window(wall, [2.0, 2.01, 8.0], period_s=1.0)
    assert wall[window.start] == pytest.approx(3.0) and wall[window.stop] == pytest.approx(8.0)
    assert walk_window(wall, [2.0], 1.0) == slice(0, 0)


def test_twin_check_slices_the_truth_to_the_walk_on_the_controllers_clock():
    from hexcpg.experiments.twin_check import truth_of_walk
    from hexcpg.sim.run import SimLog

    n = 500
    log = SimLog(
        t=np.arange(n) * 0.01,
        base_pos=np.zeros((n, 3)),
        rpy=np.zeros((n, 3)),
        imu_rpy=np.zeros((n, 3)),
        com=np.zeros((n, 3)),
        foot_pos=np.zeros((n, 6, 3)),
        foot_vel=np.zeros((n, 6, 3)),
        contact=np.zeros((n, 6), dtype=bool),
        swing=np.zeros((n, 6), dtype=bool),
        load=np.zeros((n, 6, 4)),
        q_cmd=np.zeros((n, 6, 4)),
        q_meas=np.zeros((n, 6, 4)),
        frames=np.zeros((0, 7)),
    )
    wall = 1000.0 + np.arange(n) * 0.01
    sub, sub_wall = truth_of_walk(log, wall, [1001.0, 1002.0, 1003.0])
    assert sub.t[0] == pytest.approx(0.0) and sub.t[-1] == pytest.approx(2.0)
    assert len(sub.t) == len(sub_wall) == len(sub.base_pos) == 201


def test_twin_check_judges_a_fall_a_slow_twin_and_a_drift_as_failures():
    from hexcpg.experiments.twin_check import TWIN_HEADING_DRIFT_MAX_DEG_PER_M, TWIN_SPEED_RATIO_MIN, judge

    good = {"walked": True, "fell": False, "speed_mps": 0.1, "heading_drift_deg_per_m": 0.5}
    assert judge(good, 0.1, "stand") == {
        "walked": True,
        "speed_vs_sim": 1.0,
        "speed_vs_sim_wall": 1.0,
        "host_pace": 1.0,
        "passed": True,
    }
    assert not judge({**good, "fell": True}, 0.1, "stand")["passed"]
    assert not judge(good, 0.1, "hold")["passed"]  # a walk that ended in a hold
    slow = judge({**good, "speed_mps": 0.1 * TWIN_SPEED_RATIO_MIN * 0.99}, 0.1, "stand")
    assert not slow["passed"] and slow["speed_vs_sim"] < TWIN_SPEED_RATIO_MIN
    drift = {**good, "heading_drift_deg_per_m": TWIN_HEADING_DRIFT_MAX_DEG_PER_M * 1.01}
    assert not judge(drift, 0.1, "stand")["passed"]
    assert math.isnan(judge({**good, "walked": False}, 0.1, "stand")["speed_vs_sim"])


def test_twin_check_judges_the_speed_on_the_controllers_clock_and_refuses_a_slow_host():
    from hexcpg.experiments.twin_check import TWIN_PACE_MIN, TWIN_SPEED_RATIO_MIN, host_pace, judge

    dt, period = 0.01, 2.0
    on_time = 100.0 + np.arange(1000) * dt
    assert host_pace(on_time, period, dt) == pytest.approx(1.0)
    # every fifth tick 10 ms late (an overrun): 1000 ticks over 12 s of wall time after the first cycle
    late = 100.0 + np.cumsum(np.where(np.arange(1200) % 5 == 4, 2 * dt, dt))
    pace = host_pace(late, period, dt)
    assert pace == pytest.approx(1 / 1.2, rel=0.01)
    # the twin walked at the sim's speed per tick, so 1 / 1.2 of it on the wall clock: passed
    good = {"walked": True, "fell": False, "speed_mps": 0.1 * pace, "heading_drift_deg_per_m": 0.5}
    v = judge(good, 0.1, "stand", pace)
    assert v["passed"] and v["speed_vs_sim"] == pytest.approx(1.0) and v["speed_vs_sim_wall"] == pytest.approx(pace)
    # slower than the sim per tick as well: failed
    assert not judge({**good, "speed_mps": 0.1 * pace * TWIN_SPEED_RATIO_MIN * 0.99}, 0.1, "stand", pace)["passed"]
    # a host under the pace cannot judge it, however it walked per tick
    slow_host = TWIN_PACE_MIN * 0.99
    assert not judge({**good, "speed_mps": 0.1 * slow_host}, 0.1, "stand", slow_host)["passed"]
    assert math.isnan(host_pace(on_time[:1], period, dt))


def test_the_log_summary_measures_whole_cycles_after_the_first(tmp_path):
    from hexcpg.cli import main
    from hexcpg.experiments.log_summary import summarise_log
    from hexcpg.io.ros2_bag_reader import read_log

    log = tmp_path / "walk.csv"
    assert main(["walk", "--duration", "6", "--log", str(log), "--json"]) == 0
    res = summarise_log(read_log(log))
    assert res.ticks == 600 and res.gaits == ["tripod"]
    assert res.period_s == pytest.approx(2.0, rel=0.02) and res.cycles_measured == 2
    assert all(v == pytest.approx(0.5, abs=0.05) for v in res.duty_factor.values())  # tripod: half on the ground
    assert "2 whole cycles" in res.summary()


def test_the_log_conversion_goes_to_the_other_format():
    from hexcpg.experiments.log_summary import check_conversion

    check_conversion("a.csv", "b.mcap")
    with pytest.raises(ParameterError, match="--to"):
        check_conversion("a.csv", "b.csv")


def test_an_imu_is_refused_on_the_dry_run_and_required_for_attitude_control():
    from hexcpg.io.run_report import check_imu_request

    check_imu_request(False, "/dev/ttyUSB1", True)
    check_imu_request(True, None, False)
    with pytest.raises(ParameterError, match="--imu-port"):
        check_imu_request(True, "/dev/ttyUSB1", False)
    for dry in (True, False):
        with pytest.raises(ParameterError, match="--attitude-control"):
            check_imu_request(dry, None, True)


def test_bus_plan_refuses_a_baud_the_servos_do_not_speak_and_plans_the_rest():
    from hexcpg.hardware.bus_plan import bus_plan, check_request
    from hexcpg.hardware.plan import BusModel
    from hexcpg.shipped_robots import resolve_robot

    robot = resolve_robot(None)
    with pytest.raises(ParameterError, match="--baud"):
        check_request(robot, 12345, None, None)
    with pytest.raises(ParameterError, match="--rate"):
        check_request(robot, 1_000_000, None, 0.0)
    rep = bus_plan(robot, BusModel(1e6), rate_hz=100.0)
    assert rep.data["rate_hz"] == 100.0 and rep.data["loop_rate_hz"] <= 100.0
    assert rep.data["read_interval_ms"] <= rep.data["max_read_interval_ms"]
    with pytest.raises(HexcpgError, match="bring-up refuses"):
        bus_plan(robot, BusModel(57600.0), rate_hz=1000.0)


def test_the_robot_backend_refuses_its_ports_before_opening_any(tmp_path):
    from hexcpg.hardware.backend import open_robot_backend
    from hexcpg.shipped_robots import resolve_robot

    robot = resolve_robot(None)
    with pytest.raises(ParameterError, match="--port"):
        open_robot_backend(None, robot, 0.01)
    with pytest.raises(ParameterError, match="--imu-baud"):
        open_robot_backend("/dev/ttyUSB0", robot, 0.01, imu_baud=0)
    dev = tmp_path / "tty"
    dev.write_text("")
    with pytest.raises(ParameterError, match="--imu-port.*other than the servo bus"):
        open_robot_backend(str(dev), robot, 0.01, imu_port=str(tmp_path / "." / "tty"))


def test_the_percent_bar_draws_nothing_until_its_first_update_and_none_when_off(capsys):
    import sys

    from hexcpg.experiments.progress import close_bars, progress

    quiet = progress("quiet", False)
    quiet(1, 2)
    assert capsys.readouterr().err == ""
    bar = progress("half", True)
    assert capsys.readouterr().err == ""  # nothing before the first update
    bar(1, 2)
    err = capsys.readouterr().err
    assert "half" in err and "50%" in err  # drawn at the first update
    tqdm = sys.modules["tqdm"].tqdm
    assert len(getattr(tqdm, "_instances", ())) >= 1
    close_bars()
    assert len(getattr(tqdm, "_instances", ())) == 0


def test_the_tick_bar_updates_every_50_ticks_and_at_the_last():
    from hexcpg.experiments.progress import TickBar

    seen: list[tuple[float, float]] = []
    bar = TickBar("walk", 120)
    bar.update = lambda done, total: seen.append((done, total))
    for k in range(120):
        bar.on_tick(k, None, None)
    bar.close()
    assert seen == [(1, 120), (51, 120), (101, 120), (120, 120), (120, 120)]


def test_optimize_seed_checks_name_the_option_and_holdout_seeds_are_ones_the_search_never_walks():
    from hexcpg.optimize.options import HOLDOUT_SEED_OFFSET, check_seeds, holdout_seeds

    check_seeds(0, 1, 0)
    for args, option in (((0, 0, 0), "--seeds"), ((0, 1, -1), "--holdout"), ((-1, 1, 0), "--seed")):
        with pytest.raises(ParameterError, match=option):
            check_seeds(*args)
    assert holdout_seeds(3, 2) == (3 + HOLDOUT_SEED_OFFSET, 4 + HOLDOUT_SEED_OFFSET)
    assert holdout_seeds(3, 0) == ()


def test_the_generation_bar_shows_the_best_score_in_the_objective_s_unit(capsys):
    from types import SimpleNamespace

    from hexcpg.optimize.search import generation_bar

    for objective, score, shown in (("speed", -0.25, "best 0.25 m/s"), ("cot", 1.5, "best CoT 1.5")):
        bar = generation_bar(8, True, objective)
        bar(2, 8, None)
        assert "no feasible candidate yet" in capsys.readouterr().err
        bar(4, 8, SimpleNamespace(score=score))
        assert shown in capsys.readouterr().err
        bar(-1, 8, None)
        capsys.readouterr()  # the closed bar's clearing
    quiet = generation_bar(8, False, "speed")
    quiet(4, 8, SimpleNamespace(score=-1.0))
    quiet(-1, 8, None)
    assert capsys.readouterr().err == ""


def test_a_run_s_exit_code_puts_a_failed_stop_before_a_signal_before_a_hold_and_its_line_says_where():
    from dataclasses import replace

    from hexcpg.io.loop import RunResult

    r = RunResult("kinematic", 200, 2.0, 0.1, 20.0, 100.0, 100.0, 0.0, 0, "duration reached", "stand")
    assert r.exit_code == 0
    assert r.summary() == "  200 ticks (2 s) on kinematic; duration reached; ended at the stand"
    held = replace(r, ending="hold", rejected=2)
    assert held.exit_code == 3
    assert held.summary().endswith("ended in a HOLD; 2 commands rejected")
    assert replace(held, signal="SIGTERM").exit_code == 143 and replace(r, signal="SIGINT").exit_code == 130
    assert replace(held, signal="SIGHUP", stop_failed="torque off: no reply").exit_code == 4


def test_output_suffixes_by_kind_a_figure_s_from_matplotlib_and_a_csv_otherwise():
    from hexcpg.outputs import LOG_SUFFIXES, output_suffixes

    assert ".png" in output_suffixes("plot") and ".svg" in output_suffixes("plot")
    assert output_suffixes("log") == LOG_SUFFIXES == (".csv", ".mcap")
    assert output_suffixes("video") == (".mp4", ".gif") and output_suffixes("urdf") == (".urdf",)
    assert output_suffixes("ros2_control_yaml") == (".yaml", ".yml") and output_suffixes("export") == (".npz",)
    assert output_suffixes("truth_log") == (".csv",)


def test_demo_summary_lists_the_files_and_each_failed_output():
    from hexcpg.experiments.demo import demo_summary

    assert demo_summary({"files": ["a.png", "metrics.json"], "failed": []}, "out") == (
        "wrote 2 files to out: a.png, metrics.json"
    )
    assert demo_summary({"files": ["a.png"], "failed": ["video: no GL"]}, "o").endswith("a.png\n  FAILED: video: no GL")


def test_typed_numbers_are_parsed_or_refused_with_the_option_the_range_and_the_text():
    from hexcpg.checks import parse_finite, parse_in_range, parse_measure, parse_positive, parse_size, parse_whole

    assert parse_finite("-1.5e3", "--x") == -1500.0 and parse_positive("0.25", "--d") == 0.25
    assert parse_whole("7", "--n", 2, 9) == 7 and parse_measure("-3", "--heading", "rad") == -3.0
    assert parse_in_range("100", "--fps", 1, 100) == 100.0 and parse_size("640X480", "--size", 16, 3840) == (640, 480)
    refusals = [
        (parse_finite, ("abc", "--x"), "--x must be a number, got 'abc'"),
        (parse_finite, ("inf", "--x"), "--x must be finite, got 'inf'"),
        (parse_positive, ("0", "--d"), "--d must be > 0, got '0'"),
        (parse_whole, ("1.5", "--n", 2), "--n must be a whole number >= 2, got '1.5'"),
        (parse_whole, ("10", "--n", 2, 9, " (too long)"), "--n must be a whole number in 2..9 (too long), got '10'"),
        (parse_measure, ("nan", "--rate", "Hz"), "--rate must be a finite number (Hz), got 'nan'"),
        (parse_in_range, ("0.5", "--fps", 1, 100), "--fps must be a number in 1..100, got '0.5'"),
        (parse_size, ("15x20", "--size", 16, 3840), "--size must be WIDTHxHEIGHT, 16..3840 pixels each, got '15x20'"),
        (parse_size, ("640", "--size", 16, 3840), "--size must be WIDTHxHEIGHT, 16..3840 pixels each, got '640'"),
    ]
    for parse, args, message in refusals:
        with pytest.raises(ValueError) as e:
            parse(*args)
        assert str(e.value) == message


def test_a_simulated_walks_early_streams_get_the_truth_and_are_closed_once():
    """sim's --log/--foxglove streams (sim.base_pose.TruthStreams): the probe gives each the
    body's true pose and readies it, and the loop closes them; a walk that never began closes
    them here, and one that began leaves them to the loop (a second close would lose nothing, but
    the first belongs to the loop)."""
    from hexcpg.robot import load_robot
    from hexcpg.sim.backend import MujocoBackend
    from hexcpg.sim.base_pose import TruthStreams
    from hexcpg.sim.model import BASE_BODY, build_model, parse_terrain

    class Stream:
        def __init__(self) -> None:
            self.base_pose, self.readied, self.closed = None, 0, 0

        def ready(self) -> None:
            self.readied += 1

        def on_tick(self, k, obs, action) -> None:
            pass

        def close(self) -> None:
            self.closed += 1

    never = [Stream(), Stream()]
    TruthStreams(never).close_unprobed()
    assert [s.closed for s in never] == [1, 1] and all(s.base_pose is None for s in never)
    began = [Stream()]
    early = TruthStreams(began)
    robot = load_robot()
    terrain = parse_terrain("flat")
    backend = MujocoBackend(build_model(robot, terrain, seed=0), robot, 0.01)
    backend.reset(terrain)
    fan = early.probe(backend, 10)
    xyz, quat = began[0].base_pose()
    body = backend.model.body(BASE_BODY).id
    assert began[0].readied == 1
    assert np.allclose(xyz, backend.data.xpos[body]) and np.allclose(quat, backend.data.xquat[body])
    early.close_unprobed()
    assert began[0].closed == 0
    fan.close()
    assert began[0].closed == 1
