"""The CLI contract of issue 3: `hexcpg track` and `hexcpg walk` JSON keys, exports,
figures, and one-line errors with exit code 2."""

import csv
import json

import numpy as np
import pytest

from hexcpg.cli import main

TRACK_KEYS = {"law", "converge_time_s", "retract_error_max_m", "joint3_max_abs_rad", "saturated_ticks"}
WALK_KEYS = {
    "gait",
    "duty_factor",
    "stability_margin_min_m",
    "statically_stable",
    "tracking_error_max_m",
    "body_speed_mps",
}


def run_json(capsys, *argv):
    assert main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_track_json_and_plot(capsys, tmp_path):
    plot = tmp_path / "track.png"
    d = run_json(capsys, "track", "--law", "dls", "--plot", str(plot))
    assert TRACK_KEYS <= d.keys() and d["law"] == "dls"
    assert d["retract_error_max_m"] <= 5e-5 and d["joint3_max_abs_rad"] <= 1e-3
    assert isinstance(d["saturated_ticks"], int) and plot.stat().st_size > 10_000


def test_walk_json_export_and_plot(capsys, tmp_path):
    out, plot = tmp_path / "walk.csv", tmp_path / "walk.png"
    d = run_json(capsys, "walk", "--gait", "quadruped", "--duration", "6", "--log", str(out), "--plot", str(plot))
    assert WALK_KEYS <= d.keys() and d["gait"] == "quadruped"
    assert set(d["duty_factor"]) == {"L1", "L2", "L3", "R3", "R2", "R1"}
    assert all(abs(v - 2 / 3) <= 0.03 for v in d["duty_factor"].values())
    assert d["statically_stable"] is True and d["stability_margin_min_m"] > 0
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 600  # 6 s at 100 Hz, one row a tick
    assert plot.stat().st_size > 10_000
    npz = tmp_path / "walk.npz"
    run_json(capsys, "walk", "--gait", "wave", "--duration", "4", "--export", str(npz))
    assert np.load(npz)["q"].shape[1:] == (6, 4)


DUTY_AGREE = 0.005  # issue 13: the log's duty factors equal the walk's metrics to 0.005


@pytest.mark.parametrize("gait", ["wave", "quadruped", "tripod"])
def test_log_counts_duty_factors_as_the_walk_does(capsys, tmp_path, gait):
    log = tmp_path / "walk.csv"
    walk = run_json(capsys, "walk", "--gait", gait, "--duration", "5", "--log", str(log))
    d = run_json(capsys, "log", str(log), "--plot", str(tmp_path / "footfall.png"))
    assert d["cycles_measured"] == walk["cycles"]
    for leg, duty in walk["duty_factor"].items():
        assert abs(d["duty_factor"][leg] - duty) <= DUTY_AGREE, (gait, leg, d["duty_factor"][leg], duty)
    # the start-up cycle, which the walk leaves out, holds other duty factors: counting it shows
    every_tick = d["duty_factor_every_tick"]
    assert max(abs(every_tick[leg] - walk["duty_factor"][leg]) for leg in every_tick) > DUTY_AGREE


@pytest.mark.parametrize(
    "argv, words",
    [
        (["walk", "--preset", "thesis", "--gait", "tripod"], "runs away"),
        (["walk", "--duration", "1"], "cycles"),
        (["walk", "--export", "walk.txt"], ".npz"),
        (["walk", "--log", "walk.txt"], ".csv"),
        (["walk", "--heading", "nan"], "--heading must be a finite number"),
        (["walk", "--rate", "0"], "--rate"),
        (["walk", "--robot", "/no/such/robot.toml"], "cannot be read"),
        (["track", "--law", "jacobian"], "invalid choice"),
        (["track", "--dt", "0.01", "--gain", "300", "--law", "pinv"], "stable Euler step"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(capsys, argv, words):
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse errors
        rc = exc.code
    err = capsys.readouterr().err.strip()
    assert rc == 2 and words in err and len(err.splitlines()) == 1


def test_a_bad_robot_file_names_file_and_key(capsys, tmp_path):
    from pathlib import Path

    from hexcpg.data import __file__ as data_init

    text = (Path(data_init).parent / "default_robot.toml").read_text().replace("a_m = 0.1127", "a_m = -0.1127")
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    assert main(["walk", "--robot", str(bad)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "leg.dh[3].a_m" in err
