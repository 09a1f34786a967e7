"""The library calls the CLI's commands became (issue 24), called directly without argparse: the
output checks (hexcpg.outputs), the command budgets (hexcpg.budgets), optimize's options and
checks (optimize.options, optimize.search.search_request; every option a parser option with its
field's default), serve_dashboard (refusals before anything moves, its socket closed),
measured_walk and streamed_walk (checks first, a real SIGTERM/SIGHUP from a tick ends the walk
at the stand and is reported, the process's handlers as they were, off the main thread too for
measured_walk, the Foxglove server stopped whatever ended the walk). Fast: no rollout."""

from __future__ import annotations

import os
import signal

import pytest

from hexcpg.errors import HexcpgError, ParameterError
from hexcpg.io.signals import STOP_SIGNALS


def test_output_files_lists_every_output_option_once_a_path_and_skips_the_rest():
    from hexcpg.outputs import output_files

    options = {"plot": "a.png", "log": ["w.csv", "w.mcap"], "video": None, "out": "folder", "json": True}
    assert output_files(options) == [("plot", "a.png"), ("log", "w.csv"), ("log", "w.mcap")]
    assert output_files({}) == []


def test_check_outputs_refuses_a_wrong_suffix_naming_the_option_and_a_log_suffix_twice(tmp_path):
    from hexcpg.outputs import check_outputs

    with pytest.raises(ParameterError, match="--plot") as e:
        check_outputs({"plot": str(tmp_path / "a.csv")})
    assert e.value.value == str(tmp_path / "a.csv")
    with pytest.raises(ParameterError, match="--to"):
        check_outputs({"to": str(tmp_path / "a.png")})  # --to is a log: .csv or .mcap
    logs = [str(tmp_path / "a.csv"), str(tmp_path / "b.csv")]
    with pytest.raises(ParameterError, match="one FILE.csv, one FILE.mcap, or one of each") as e:
        check_outputs({"log": logs})
    assert e.value.value == logs
    assert check_outputs({"log": [str(tmp_path / "a.csv"), str(tmp_path / "a.mcap")]}) == []


def test_check_outputs_returns_each_non_empty_folder_with_its_names_unless_resumed(tmp_path):
    from hexcpg.outputs import check_outputs

    full, empty = tmp_path / "full", tmp_path / "empty"
    full.mkdir()
    empty.mkdir()
    (full / "b.txt").write_text("b")
    (full / "a.txt").write_text("a")
    folders = (("out", "--out"), ("mjcf", "--mjcf"))
    options = {"out": str(full), "mjcf": str(empty)}
    assert check_outputs(options, folders) == [(str(full), ["a.txt", "b.txt"])]
    assert check_outputs(options, folders, resume=True) == []
    assert check_outputs(options) == []  # folders only where the command names them
    (tmp_path / "file").write_text("")
    with pytest.raises(ParameterError, match="--mjcf.*a folder, but it is a file"):
        check_outputs({"mjcf": str(tmp_path / "file")}, folders)


def test_written_files_are_the_outputs_that_exist_with_their_sizes(tmp_path):
    from hexcpg.outputs import written_files

    (tmp_path / "a.png").write_bytes(b"12345")
    options = {"plot": str(tmp_path / "a.png"), "log": [str(tmp_path / "missing.csv")]}
    assert written_files(options) == {str(tmp_path / "a.png"): 5}


def test_check_command_refuses_each_commands_budget_and_passes_the_others():
    from hexcpg.budgets import MAX_OSCILLATOR_STEPS, check_command

    check_command("oscillator", {"duration": 30.0, "dt": 1e-3})
    with pytest.raises(ParameterError, match="--duration"):
        check_command("oscillator", {"duration": MAX_OSCILLATOR_STEPS * 1.01e-3, "dt": 1e-3})
    with pytest.raises(ParameterError, match="--dt"):
        check_command("track", {"dt": 1.0})
    with pytest.raises(ParameterError, match="TO"):
        check_command("transition", {"from_gait": "wave", "to_gait": "wave"})
    with pytest.raises(ParameterError, match="--beta-max"):
        check_command("map", {"beta_min": 2.0, "beta_max": 1.0, "wfe_min": 0.0, "wfe_max": 1.0})
    check_command("walk", {})  # no budget of its own here: check_walk_ticks


def test_check_walk_ticks_keeps_the_recording_commands_to_fewer_ticks_and_names_the_schedule():
    from hexcpg.budgets import MAX_LOOP_TICKS, check_walk_ticks
    from hexcpg.locomotion.config import MAX_RECORDED_TICKS, WalkConfig, parse_transitions

    over = WalkConfig(duration_s=MAX_RECORDED_TICKS / 100.0 + 1.0, control_hz=100.0)
    for command in ("walk", "sim"):
        with pytest.raises(ParameterError, match=f"hexcpg {command} keeps at most {MAX_RECORDED_TICKS:,} ticks"):
            check_walk_ticks(over, command, None, None)
    check_walk_ticks(over, "robot", None, None)  # the loop's limit, far higher
    assert MAX_LOOP_TICKS > over.duration_s * 100.0
    late = WalkConfig(duration_s=5.0, schedule=parse_transitions("wave@6"))
    for transitions, script, option in (("wave@6", None, "--transitions"), (None, "s.jsonl", "--script")):
        with pytest.raises(ParameterError, match=option):
            check_walk_ticks(late, "walk", transitions, script)
    with pytest.raises(ParameterError, match="--config"):
        check_walk_ticks(late, "walk", None, None)


def test_parse_int_takes_any_whole_number_and_names_the_option_otherwise():
    from hexcpg.checks import parse_int

    assert parse_int("-3", "--seed") == -3 and parse_int("120", "--budget") == 120
    for text in ("1.5", "inf", "ten", ""):
        with pytest.raises(ValueError, match=rf"--budget must be a whole number \(digits, e.g. 120\), got {text!r}"):
            parse_int(text, "--budget")


def test_search_request_builds_the_seeds_and_the_base_walk_and_checks_before_any_rollout(tmp_path):
    from hexcpg.optimize.options import OptimizeOptions
    from hexcpg.optimize.search import search_request

    out = str(tmp_path / "opt")
    problem, settings = search_request(OptimizeOptions(seed=5, seeds=2, budget=16, popsize=4, out=out))
    assert problem.seeds == (5, 6) and problem.base.gait == "tripod" and problem.servo_profile is None
    assert (settings.budget, settings.popsize, settings.seed) == (16, 4, 5)
    assert not (tmp_path / "opt").exists()  # nothing written: checks only
    for opts, option in (
        (OptimizeOptions(seeds=0, out=out), "--seeds"),
        (OptimizeOptions(resume=True, out=out), "--resume"),
        (OptimizeOptions(ray="auto", workers=2, out=out), "--workers"),
        (OptimizeOptions(bound=("lift=0:0.5",), out=out), "lift"),
        (OptimizeOptions(gait="wave", out=out), "its wave swing"),  # --gait reaches the base walk
    ):
        with pytest.raises(ParameterError) as e:
            search_request(opts)
        assert option in str(e.value)


def test_search_request_refuses_a_missing_cma_before_any_rollout(tmp_path, monkeypatch):
    import sys

    from hexcpg.optimize.options import OptimizeOptions
    from hexcpg.optimize.search import search_request

    monkeypatch.setitem(sys.modules, "cma", None)  # what an environment without the optimize extra finds
    with pytest.raises(ParameterError, match=r"cma missing.*hexcpg\[optimize\]"):
        search_request(OptimizeOptions(out=str(tmp_path / "opt")))


def test_every_optimize_option_is_a_parser_option_with_its_fields_default():
    from dataclasses import fields

    from hexcpg.cli import build_parser
    from hexcpg.cli.common import has_option
    from hexcpg.cli.optimize import options_of
    from hexcpg.optimize.options import OptimizeOptions

    parser = build_parser()
    optimize = parser.commands["optimize"]
    for f in fields(OptimizeOptions):
        assert has_option(optimize, "--" + f.name.replace("_", "-")), f.name
    assert options_of(parser.parse_args(["optimize"])) == OptimizeOptions()  # a field without its option: raises
    typed = options_of(
        parser.parse_args(["optimize", "--bound", "lift=0:0.5", "--bound", "period=1:2", "--seeds", "2"])
    )
    assert typed.bound == ("lift=0:0.5", "period=1:2") and typed.seeds == 2


def test_serve_dashboard_refuses_before_anything_moves_and_frees_its_port_on_the_way_out(tmp_path, monkeypatch):
    import socket

    import hexcpg.serve.server
    from hexcpg.locomotion.config import WalkConfig
    from hexcpg.serve.server import bind, serve_dashboard
    from hexcpg.shipped_robots import resolve_robot

    robot, cfg = resolve_robot(None), WalkConfig()

    def never(url: str) -> None:
        raise AssertionError(f"announced {url}")

    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen(1)
    port = busy.getsockname()[1]
    try:
        with pytest.raises(ParameterError, match="--http-port.*already in use"):
            serve_dashboard(robot, cfg, "127.0.0.1", port, never, dry_run=True)
        with pytest.raises(HexcpgError, match="missing.csv"):  # the replay is read before the port is bound
            serve_dashboard(robot, cfg, "127.0.0.1", port, never, replay=str(tmp_path / "missing.csv"))
    finally:
        busy.close()
    bound: list[socket.socket] = []  # held here, so only serve_dashboard's close can close it

    def binding(host: str, port: int) -> socket.socket:
        bound.append(bind(host, port))
        return bound[-1]

    monkeypatch.setattr(hexcpg.serve.server, "bind", binding)
    with pytest.raises(ParameterError, match="--foxglove"):  # after the bind: the socket is closed again
        serve_dashboard(robot, cfg, "127.0.0.1", port, never, foxglove="1.2.3.4:99999", dry_run=True)
    assert len(bound) == 1 and bound[0].fileno() == -1  # closed


class _KillsItselfAt:
    """An observer that sends this process ``sig`` at tick ``k`` (a real stop signal: its handler
    runs before os.kill returns), as tests/test_one_loop.py's does."""

    def __init__(self, k: int, sig: int) -> None:
        self.k, self.sig = k, sig

    def on_tick(self, k, obs, action):
        if k == self.k:
            os.kill(os.getpid(), self.sig)

    def close(self):
        pass


@pytest.fixture
def caught():
    """SIGTERM and SIGHUP recorded, not fatal, while the test runs: a walk that owned no handler
    would leave the signal here and walk on (the test fails, pytest lives). The names of those
    that reached it; the handlers as they were come back after the test."""
    reached: list[str] = []

    def record(signum, frame):
        reached.append(signal.Signals(signum).name)

    old = {sig: signal.signal(sig, record) for sig in (signal.SIGTERM, signal.SIGHUP)}
    yield reached
    for sig, handler in old.items():
        signal.signal(sig, handler)


def handlers() -> dict:
    return {sig: signal.getsignal(sig) for sig in STOP_SIGNALS}


def test_measured_walk_checks_first_measures_its_walk_and_keeps_one_a_signal_cut_short(caught):
    from hexcpg.experiments.kinematic_walk import measured_walk
    from hexcpg.locomotion.config import WalkConfig
    from hexcpg.shipped_robots import resolve_robot

    robot, made, before = resolve_robot(None), [], handlers()

    def observers(ticks: int) -> list:
        made.append(ticks)
        return []

    with pytest.raises(ParameterError, match="--duration.*two CPG cycles"):
        measured_walk(WalkConfig(duration_s=1.0), robot, observers)
    assert made == []  # refused before any observer (a log file) is made
    walked = measured_walk(WalkConfig(duration_s=4.5), robot, observers)
    assert made == [450] and walked.run.ticks == 450 and walked.unmeasured is None
    assert walked.result.period_s == pytest.approx(2.0, rel=0.05) and len(walked.log.t) == 450
    cut = measured_walk(WalkConfig(duration_s=4.5), robot, lambda ticks: [_KillsItselfAt(30, signal.SIGTERM)])
    assert cut.run.signal == "SIGTERM" and cut.run.ending == "stand" and caught == []
    assert isinstance(cut.measured, ParameterError) and cut.unmeasured is cut.measured
    with pytest.raises(ParameterError) as e:
        _ = cut.result
    assert e.value is cut.unmeasured
    assert handlers() == before  # a library call leaves the process's handlers as it found them


def test_measured_walk_runs_off_the_main_thread_and_leaves_the_signals_to_their_owner():
    import threading

    from hexcpg.experiments.kinematic_walk import measured_walk
    from hexcpg.locomotion.config import WalkConfig
    from hexcpg.shipped_robots import resolve_robot

    before, got = handlers(), []
    walker = threading.Thread(target=lambda: got.append(measured_walk(WalkConfig(duration_s=4.5), resolve_robot(None))))
    walker.start()
    walker.join(60)
    assert len(got) == 1 and got[0].run.ticks == 450 and got[0].run.signal is None  # no ValueError on the thread
    assert handlers() == before


def test_streamed_walk_refuses_its_stream_before_anything_moves_logs_the_truth_and_reports_a_walk_cut_short(
    tmp_path, monkeypatch, caught
):
    from hexcpg.io.telemetry import TelemetryCSV, load_log
    from hexcpg.shipped_robots import resolve_robot
    from hexcpg.sim.run import SimConfig, streamed_walk

    robot, log, before = resolve_robot(None), tmp_path / "walk.csv", handlers()
    cfg = SimConfig.of(duration_s=1.0)
    opened, init = [], TelemetryCSV.__init__

    def opening(self, *args, **kwargs):
        opened.append(args[0])
        init(self, *args, **kwargs)

    monkeypatch.setattr(TelemetryCSV, "__init__", opening)
    with pytest.raises(ParameterError, match="--foxglove"):
        streamed_walk(cfg, robot, [str(log)], foxglove="1.2.3.4:5")  # off loopback without --foxglove-public
    assert opened == [] and list(tmp_path.iterdir()) == []  # refused before the log was made
    res = streamed_walk(cfg, robot, [str(log)], observers=[_KillsItselfAt(30, signal.SIGHUP)])
    assert res.run.signal == "SIGHUP" and res.run.ending == "stand" and caught == []  # reported, not raised
    assert opened == [str(log)] and 30 <= len(load_log(log).t) <= res.run.ticks  # the truth logged up to the stop
    assert handlers() == before


def test_streamed_walk_stops_its_foxglove_server_when_a_log_cannot_be_opened(tmp_path, monkeypatch):
    from hexcpg.io.foxglove_live import FoxgloveServer
    from hexcpg.io.telemetry import TelemetryCSV
    from hexcpg.shipped_robots import resolve_robot
    from hexcpg.sim.run import SimConfig, streamed_walk

    stopped, stop = [], FoxgloveServer.stop

    def stopping(self):
        stopped.append(self)
        stop(self)

    def unopenable(self, path, *args, **kwargs):
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(FoxgloveServer, "stop", stopping)
    monkeypatch.setattr(TelemetryCSV, "__init__", unopenable)
    cfg, logs = SimConfig.of(duration_s=1.0), [str(tmp_path / "w.csv")]
    with pytest.raises(PermissionError):
        streamed_walk(cfg, resolve_robot(None), logs, foxglove="127.0.0.1:0")
    assert len(stopped) == 1  # the server started first is stopped on the way out
