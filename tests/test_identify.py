"""hexcpg identify and compare (issue 28) on the twin with a hidden profile: the loads' first guess,
a reduced fit, the bad inputs (one line, exit 2), and the gap report. The full 20 s figures are
the benchmark's (benchmarks/bench_identify.py)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hexcpg.errors import ConfigError, ParameterError
from hexcpg.identify.compare import compare_logs
from hexcpg.identify.fit import identify
from hexcpg.identify.loads import delayed, gain_and_delay, shows_torque_limit
from hexcpg.identify.replay import read_log, replay_input
from hexcpg.io.telemetry import TelemetryCSV
from hexcpg.robot import load_robot
from hexcpg.sim.profile import default_profile, parse_profile
from hexcpg.sim.run import SimConfig, simulate_walk

# a hidden robot well away from the default (0.15 rad, 0.243 N m s/rad, no delay); torque scale 1,
# so the gain's ramp is the ramp
HIDDEN = {
    "ramp_rad": 0.24,
    "damping_nm_s_per_rad": 0.40,
    "friction_nm": 0.02,
    "armature_kg_m2": 5e-3,
    "backlash_rad": 0.0,
    "delay_s": 0.03,
    "torque_scale": 1.0,
}
LOG_S = 4.01  # two 2 s cycles: the shortest walk sim runs


def _log(path: Path, profile: dict | None, gait: str = "tripod") -> Path:
    prof = parse_profile({"models": {"AX-12A": profile}}, "hidden") if profile else None
    cfg = SimConfig(walk=SimConfig.of(gait=gait, duration_s=LOG_S).walk, servo_profile=prof)
    simulate_walk(cfg, observers=[TelemetryCSV(path)])
    return path


@pytest.fixture(scope="module")
def hidden_log(tmp_path_factory) -> Path:
    return _log(tmp_path_factory.mktemp("hidden") / "hidden.csv", HIDDEN)


def test_loads_give_the_gain_and_delay(hidden_log: Path) -> None:
    """From the loads alone (no physics): kp = stall / ramp within 10 % (the sample is 5 ms older
    than the reading) and the delay within 10 ms (one tick) of the hidden robot's."""
    data = replay_input(read_log(hidden_log), load_robot(), "h")
    g = gain_and_delay(data.q_cmd, data.q_meas, data.load, data.dt_s)
    assert 1.5 / g.kp_nm_per_rad == pytest.approx(HIDDEN["ramp_rad"], rel=0.10)
    assert g.delay_s == pytest.approx(HIDDEN["delay_s"], abs=0.010)
    wanted = g.kp_nm_per_rad * (delayed(data.q_cmd, 1.0 + g.delay_s / data.dt_s) - data.q_meas)
    assert not shows_torque_limit(data.load, wanted, 1.5)


def test_torque_limit_is_seen_only_where_loads_are_held_below_the_gain() -> None:
    """A planted clamp (the gain's load clipped at 0.6 of its peak) is a limit; the same loads
    unclipped, or clipped at 1.05 of their peak (never reached), are not."""
    t = np.linspace(0, 20, 2000)
    wanted = np.sin(2 * np.pi * 0.5 * t)[:, None]
    assert not shows_torque_limit(wanted, wanted, 1.0)
    assert not shows_torque_limit(np.clip(wanted, -1.05, 1.05), wanted, 1.0)
    assert shows_torque_limit(np.clip(wanted, -0.6, 0.6), wanted, 1.0)


def test_a_reduced_fit_recovers_the_hidden_servo(hidden_log: Path) -> None:
    """A 4 s log, the three keys the hidden robot changed, 3 iterations on one process (~5 s; the
    benchmark fits all seven from 20 s): ramp and damping within 15 %, delay within half of it,
    the joints' RMS 3x lower than the default's; torque_scale is reported as not identifiable."""
    data = replay_input(read_log(hidden_log), load_robot(), "h")
    keys = ("ramp_rad", "damping_nm_s_per_rad", "delay_s", "torque_scale")
    # one start: from the second, 3 iterations do not converge on 4 s (its uncertainty is the test below's)
    res = identify(data, load_robot(), workers=1, max_iterations=3, coarse_s=LOG_S, keys=keys, starts=1)
    p = res.profile.models["AX-12A"]
    assert p.ramp_rad == pytest.approx(HIDDEN["ramp_rad"], rel=0.15)
    assert p.damping_nm_s_per_rad == pytest.approx(HIDDEN["damping_nm_s_per_rad"], rel=0.15)
    assert abs(p.delay_s - HIDDEN["delay_s"]) <= 0.5 * HIDDEN["delay_s"]
    assert res.joint_rms_default_rad >= 3 * res.joint_rms_rad
    ts = next(e for e in res.estimates if e.key == "torque_scale")
    assert not ts.identifiable and "torque limit" in ts.reason


def test_bad_logs_are_one_line_with_exit_2(hidden_log: Path, tmp_path: Path, capsys) -> None:
    """In process (hexcpg.cli.main, as the command runs): each refused before any replay."""
    from hexcpg.cli import main

    kin, kin3 = tmp_path / "kin.csv", tmp_path / "kin3.csv"
    assert main(["walk", "--duration", "4.01", "--log", str(kin), "--json"]) == 0
    assert main(["walk", "--duration", "4.01", "--log", str(kin3), "--robot", "phantomx-ax12a", "--json"]) == 0
    short = tmp_path / "short.csv"
    short.write_text("".join(hidden_log.read_text().splitlines(keepends=True)[:200]))
    cases = [
        ((str(kin),), "kinematic walk"),
        ((str(short),), "at least 3 s"),
        ((str(kin3),), "same joints"),  # a 3-joint robot's log, the 4-joint default robot
        ((str(hidden_log), "--workers", "0"), "1 to 64"),
    ]
    capsys.readouterr()
    for args, needle in cases:
        assert main(["identify", *args, "--out", str(tmp_path / "p.toml")]) == 2
        err = capsys.readouterr().err
        assert needle in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert not (tmp_path / "p.toml").exists()


def test_replay_input_refuses_a_log_without_measured_joints(hidden_log: Path) -> None:
    log = read_log(hidden_log)
    from dataclasses import replace

    blank = replace(log, q_meas=np.full_like(log.q_meas, np.nan))
    with pytest.raises(ConfigError, match="no measured joints"):
        replay_input(blank, load_robot(), "blank")


def test_compare_reports_the_gap_and_the_lag(hidden_log: Path, tmp_path: Path, capsys) -> None:
    """The hidden robot's log against its commands replayed on the default twin: the hidden one
    lags the default by at least its 30 ms delay (more: its servo is slower too); the gap is the
    difference, and the HTML and PNG are written."""
    from hexcpg.identify.replay import Replayer

    robot = load_robot()
    data = replay_input(read_log(hidden_log), robot, "h")
    rep = Replayer(robot, data).run(default_profile())
    a = read_log(hidden_log)
    from dataclasses import replace

    b = replace(a, q_meas=np.concatenate([rep.q, np.full((len(rep.q), 6, 4 - robot.n_joints), np.nan)], axis=2))
    cmp = compare_logs(a, b, "hidden", "default").to_dict()
    assert cmp["a"]["lag_s_median"] >= cmp["b"]["lag_s_median"] + HIDDEN["delay_s"]
    assert cmp["gap_rms_rad_mean"] > 0.005
    from hexcpg.cli import main

    capsys.readouterr()
    assert main(["compare", str(hidden_log), str(hidden_log), "--out", str(tmp_path / "gap"), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["gap_rms_rad_mean"] == 0.0 and (tmp_path / "gap" / "index.html").exists()
    assert (tmp_path / "gap" / "joints.png").stat().st_size > 1000


def test_a_reused_model_replays_as_a_fresh_one(hidden_log: Path) -> None:
    """identify's workers keep one compiled model and write each replay's profile into it: a replay
    after another profile's is the same, to the bit, as one on a fresh model; and the hidden
    profile replays its own log to within a tenth of a tick (the log's first command stands in
    for the stand, its settle is the same)."""
    from hexcpg.identify.replay import Replayer

    robot = load_robot()
    data = replay_input(read_log(hidden_log), robot, "h")
    hidden = parse_profile({"models": {"AX-12A": HIDDEN}}, "hidden")
    reused = Replayer(robot, data)
    reused.run(default_profile())
    again = reused.run(hidden)
    assert np.array_equal(again.q, Replayer(robot, data).run(hidden).q)
    assert float(np.sqrt(np.mean((again.q - data.q_meas) ** 2))) < 0.1 * 0.00511


def test_a_second_start_widens_the_sd_to_what_the_fit_depends_on_its_start(hidden_log: Path) -> None:
    """Two starts (identify's default): on this log the two fits differ by far more than
    s^2 (J^T J)^-1 says, and some key's sd is at least 10 times one start's (the benchmark: the
    identified keys within 0.7-1.5 sd, the delay 4.5, where one start's sds were about 100x
    smaller than the errors); the RMS reported is the written profile's, replayed."""
    from hexcpg.identify.replay import Replayer

    data = replay_input(read_log(hidden_log), load_robot(), "h")
    keys = ("ramp_rad", "damping_nm_s_per_rad", "delay_s")
    one = identify(data, load_robot(), workers=1, max_iterations=3, coarse_s=LOG_S, keys=keys, starts=1)
    two = identify(data, load_robot(), workers=1, max_iterations=3, coarse_s=LOG_S, keys=keys)
    sd1 = {e.key: e.sd for e in one.estimates if e.key in keys}
    sd2 = {e.key: e.sd for e in two.estimates if e.key in keys}
    assert max(sd2[k] / sd1[k] for k in keys) > 10, (sd1, sd2)
    rep = Replayer(load_robot(), data).run(two.profile)
    n = load_robot().n_joints
    rms = float(np.sqrt(np.mean((rep.q[:, :, :n] - data.q_meas[:, :, :n]) ** 2)))
    assert two.joint_rms_rad == pytest.approx(rms, rel=1e-6), (two.joint_rms_rad, rms)
    with pytest.raises(ParameterError, match="1 or 2"):
        identify(data, load_robot(), workers=1, starts=3)


def test_the_torque_scale_is_identified_by_one_rule_for_the_estimate_and_the_written_gain() -> None:
    """A torque scale whose two fits lie apart (its sd over a quarter of its scale) is reported
    not identifiable and written at the prior, and the written ramp is then the fitted gain's
    ramp at that scale: ramp / torque_scale is the fit's, whatever the torque scale's sd (a
    review: a spread between 0.25 and 1.25 of its scale wrote the gain 20 % too stiff, 0.192 for
    0.24 here)."""
    from hexcpg.identify.fit import KEY_SCALE, _estimates, _groups, _Problem, _written, robot_text

    robot = load_robot()
    keys = tuple(KEY_SCALE)
    groups = _groups(robot, False)
    prior = default_profile()
    start = {g: prior.models[g].to_dict() for g in groups}
    problem = _Problem(robot, robot_text(robot), prior, groups, False, keys, start)
    fit = {**start[groups[0]], "ramp_rad": 0.24, "torque_scale": 0.8}  # x holds the gain's ramp (0.24) and the scale
    x = np.array([fit[k] / KEY_SCALE[k] for k in keys])
    rng = np.random.default_rng(3)
    jac, r = rng.normal(size=(400, len(keys))), 1e-3 * rng.normal(size=400)
    for ts_spread in (0.0, 0.5, 2.0):  # in units of its scale: pinned, between the old two thresholds, loose
        spread = np.zeros(len(keys))
        spread[keys.index("torque_scale")] = ts_spread
        est = _estimates(problem, x, r, jac, spread)
        ts = next(e for e in est if e.key == "torque_scale")
        assert ts.identifiable == (ts_spread < 0.25), (ts_spread, ts)
        written = _written(problem, est).models[groups[0]]
        assert written.ramp_rad / written.torque_scale == pytest.approx(0.24), (ts_spread, written)


def test_a_fit_on_two_worker_processes_is_the_fit_on_one(hidden_log: Path) -> None:
    """identify's default: the replays of its Jacobian on 2 worker processes (forked from a server
    that imported them: hexcpg.workers), each with its own model; the estimates are the one-process
    fit's, bit for bit (each replay is the same computation wherever it runs)."""
    data = replay_input(read_log(hidden_log), load_robot(), "h")
    keys = ("ramp_rad", "delay_s")
    one = identify(data, load_robot(), workers=1, max_iterations=1, coarse_s=LOG_S, keys=keys, starts=1)
    two = identify(data, load_robot(), workers=2, max_iterations=1, coarse_s=LOG_S, keys=keys, starts=1)
    assert [(e.key, e.value, e.sd) for e in two.estimates] == [(e.key, e.value, e.sd) for e in one.estimates]
    assert two.joint_rms_rad == one.joint_rms_rad
