"""The CLI contract of issue 2: JSON keys, and one-line errors with exit code 2."""

import json

import pytest

from hexcpg.cli import main


def run_json(capsys, *argv):
    assert main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_oscillator_json(capsys):
    d = run_json(capsys, "oscillator")
    assert d["oscillates"] is True and abs(d["period_s"] - 0.627) < 0.002 and d["amplitude"] > 0.7
    d = run_json(capsys, "oscillator", "--u0", "-1")
    assert d["oscillates"] is False and d["period_s"] is None and d["reason"]


def test_gait_json(capsys, tmp_path):
    plot = tmp_path / "g.png"
    d = run_json(capsys, "gait", "tripod", "--seed", "3", "--plot", str(plot))
    assert {"gait", "preset", "period_s", "amplitude", "phase", "healthy", "settle_cycles"} <= d.keys()
    assert d["healthy"] and abs(d["phase"]["L2"] - 0.5) < 0.05 and abs(d["phase"]["L3"]) < 0.05
    assert plot.stat().st_size > 10_000
    d = run_json(capsys, "gait", "tripod", "--preset", "thesis")
    assert d["healthy"] is False


def test_sweep_tune_transition_json(capsys):
    d = run_json(capsys, "sweep", "u0", "-1", "0", "1", "2", "4")
    assert d["param"] == "u0" and [r["oscillates"] for r in d["results"]] == [False, False, True, True, True]
    assert {"value", "period_s", "amplitude", "oscillates"} <= d["results"][0].keys()
    d = run_json(capsys, "tune", "--period", "2", "--amplitude", "1", "--gait", "tripod")
    assert abs(d["period_s"] - 2) < 0.01 and abs(d["amplitude"] - 1) < 0.01
    assert {"tau", "tau_prime", "beta", "u0", "w_fe"} <= d.keys()
    d = run_json(capsys, "transition", "tripod", "wave")
    assert d["settle_cycles"] <= 3


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["gait", "trot"], "invalid choice"),
        (["oscillator", "--tau", "0"], "--tau=0.0 is not allowed: --tau must be > 0"),
        (["oscillator", "--beta", "nan"], "--beta must be finite"),
        (["oscillator", "--u0", "abc"], "--u0 must be a number"),
        (["sweep", "gamma", "1"], "invalid choice"),
        (["tune", "--period", "-2"], "--period=-2.0 is not allowed"),
        (["oscillator", "--dt", "0.5"], "--dt=0.5 is not allowed"),
    ],
)
def test_bad_input_is_one_line_exit_2(argv, needle, capsys):
    # in process (tests/README.md): the same code as `python -m hexcpg.cli`; the contract seen from
    # a shell, in a real process, is tests/test_bad_input.py's test_in_a_real_process_...
    rc = main(argv)
    out, err = capsys.readouterr()
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], err
    assert "Traceback" not in err and out == ""


def test_every_command_has_help_with_an_example(capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "80")  # argparse wraps to the terminal: a pipe's width, as a subprocess sees
    for cmd in ("oscillator", "gait", "sweep", "tune", "transition", "map", "demo"):
        rc = main([cmd, "--help"])  # in process: argparse's --help exit 0 is main's return value
        assert rc == 0 and "example: hexcpg" in capsys.readouterr().out, cmd


def test_demo_writes_figures_and_metrics(tmp_path, capsys, monkeypatch):
    from hexcpg.experiments import demo

    # a small video of 3 s of physics, the 2 s default cycle the sim's metrics skip and 1 s they
    # measure (the default 20 s at 640x480 and 25 fps is CI's own `hexcpg demo`, and
    # test_sim_video's): every file, every gait and both laws, as the full demo writes
    monkeypatch.setattr(demo, "SIM_DURATION_S", 3.0)
    monkeypatch.setattr(demo, "DEMO_CYCLES", 15)  # each network's run, as `reproduce --quick`'s
    d = run_json(capsys, "demo", "--out", str(tmp_path), "--video-size", "320x240", "--video-fps", "10")
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["complete"] and metrics["gaits"]["default/tripod"]["matches_intended"]
    assert not metrics["gaits"]["thesis/tripod"]["healthy"]
    for name in d["files"]:
        assert (tmp_path / name).stat().st_size > 0
    import imageio.v3 as iio

    video = tmp_path / "sim_tripod.mp4"
    assert iio.imread(video, index=None).shape[1:3] == (240, 320)
    assert iio.immeta(video)["fps"] == pytest.approx(10.0)


def test_gait_with_a_user_sequence(capsys):
    d = run_json(capsys, "gait", "wave", "--sequence", "R1,L3,R2,L1,R3,L2", "--seed", "1")
    assert d["matches_intended"] and d["order"] == [["L1"], ["R3"], ["L2"], ["R1"], ["L3"], ["R2"]]
    assert main(["gait", "wave", "--sequence", "L1,L2"]) == 2
    assert "exactly once" in capsys.readouterr().err


def test_tune_that_misses_its_target_says_so_and_exits_non_zero(capsys, monkeypatch):
    from hexcpg.cpg import tuning

    monkeypatch.setattr(tuning, "MAX_ITERATIONS", 0)  # only the first guess: u0 = 2 gives no amplitude of 1
    with pytest.raises(SystemExit) as exc:
        main(["tune", "--period", "2", "--amplitude", "1"])
    out = capsys.readouterr().out
    assert exc.value.code == 1 and "MISSED the target" in out and "amplitude" in out
    with pytest.raises(SystemExit):
        main(["tune", "--period", "2", "--amplitude", "1", "--json"])
    d = json.loads(capsys.readouterr().out)
    assert d["converged"] is False and abs(d["amplitude"] - 1) > 2e-3  # the miss is real, beyond the tolerance
    assert "after 0 refinements" in d["reason"]
    monkeypatch.undo()  # the refinements reach it: converged, exit 0
    d = run_json(capsys, "tune", "--period", "2", "--amplitude", "1")
    assert d["converged"] is True and d["reason"] == "" and abs(d["amplitude"] - 1) <= 2e-3


def test_a_demo_whose_video_failed_exits_non_zero(tmp_path, capsys, monkeypatch):
    from hexcpg.experiments import demo
    from hexcpg.sim import video

    def no_gl(*args, **kwargs):
        raise video.VideoError("no offscreen OpenGL here (planted)")

    monkeypatch.setattr(video, "render_video", no_gl)
    # a short demo: one gait (both presets), no tracking (both laws are the full demo test's), 3 s
    # of physics (the 2 s cycle the sim's metrics skip and 1 s measured): the failed video is the
    # first step, and the CPG and walk steps after it show the demo goes on
    monkeypatch.setattr(demo, "GAIT_NAMES", ("tripod",))
    monkeypatch.setattr(demo, "TRACK_LAWS", ())
    monkeypatch.setattr(demo, "SIM_DURATION_S", 3.0)
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "metrics.json").write_text("{}")  # a previous run's
    with pytest.raises(SystemExit) as exc:
        main(["demo", "--out", str(tmp_path / "d")])
    cap = capsys.readouterr()
    assert exc.value.code == 1 and "sim_tripod.mp4" in cap.err and "planted" in cap.err
    assert "is not empty (1 entries): files of the same names there are replaced" in cap.err
    metrics = json.loads((tmp_path / "d" / "metrics.json").read_text())
    assert metrics["failed"] and "sim_tripod.mp4" not in metrics["files"]
    assert metrics["complete"]  # every step after the failed one ran
    # the rest was written
    for name in ("sim_tripod.png", "cpg_tripod_default.png", "walk_tripod_default_footfall.png"):
        assert name in metrics["files"] and (tmp_path / "d" / name).stat().st_size > 10_000, name


def test_help_shows_every_default():
    """Issue 13: every option of every command says its default in --help."""
    import argparse

    from hexcpg.cli import build_parser

    parser = build_parser()
    missing = []
    for name, sub in parser.commands.items():
        for action in sub._actions:
            if not action.option_strings or action.default is argparse.SUPPRESS:
                continue
            shown = sub._get_formatter()._get_help_string(action) or ""
            if "default" not in shown:  # the string argparse prints for the option
                missing.append(f"{name} {action.option_strings[0]}")
    assert missing == []


def test_help_gives_the_duration_each_command_uses():
    from hexcpg.cli import build_parser
    from hexcpg.locomotion.config import WalkConfig
    from hexcpg.serve import SERVE_DURATION_S

    parser = build_parser()
    for name, used_s in (("walk", WalkConfig().duration_s), ("serve", SERVE_DURATION_S)):
        sub = parser.commands[name]
        (action,) = [a for a in sub._actions if "--duration" in a.option_strings]
        assert f"(default: {used_s:g})" in sub._get_formatter()._get_help_string(action), name
