"""hexcpg optimize: the search space, scoring, local and Ray pools, checkpoints, bad input.

Budgets are tiny (4 candidates a generation, 3 s rollouts on one seed): these tests check
that the machinery is right, not that the search finds good gaits (benchmarks/bench_optimize.py).
"""

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from functools import partial
from pathlib import Path

import numpy as np
import pytest

from hexcpg.errors import ParameterError
from hexcpg.locomotion.config import WalkConfig
from hexcpg.optimize import LocalPool, Problem, RayPool, SearchSpace, Settings, evaluate, optimize
from hexcpg.optimize.objective import FAILED_SCORE, INFEASIBLE_SCORE
from hexcpg.optimize.options import PARAMETER_NAMES
from hexcpg.optimize.space import Bound, check_space, parse_bound
from hexcpg.robot import load_robot

ROLLOUT_S = 3.0  # the 2 s default cycle (not measured) and 1 s measured
SPACE = SearchSpace((Bound("period", 0.9, 2.0), Bound("step_length", 0.04, 0.12), Bound("lift", 0.015, 0.045)))
SETTINGS = Settings(budget=8, popsize=4, seed=3)


def _problem(**kw):
    return Problem(**{"objective": "speed", "space": SPACE, "seeds": (0,), "rollout_s": ROLLOUT_S, **kw})


def _key(result):
    """What a search found: every candidate's parameters and score, and the best one's index."""
    return [(e.index, e.params, e.score) for e in result.evaluations], result.best.index


def _cli(capsys, *argv):
    """``hexcpg ARGV`` in this process (the same code as ``python -m hexcpg.cli``, without a
    process's imports and coverage start-up): its exit code, stdout and stderr."""
    from hexcpg.cli import main  # here: the workers that import this module for its evaluate functions need not

    capsys.readouterr()  # what earlier output the test made is not this command's
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return subprocess.CompletedProcess(["hexcpg", *argv], rc, out, err)


# -- the search space -----------------------------------------------------------------------
def test_decode_encode_round_trip_and_clip():
    space = SearchSpace.default()
    x = np.linspace(0.1, 0.9, len(space.bounds))
    params = space.decode(x)
    assert np.allclose(space.encode(params), x, atol=1e-12)
    lo = space.decode(np.full(len(space.bounds), -3.0))  # CMA-ES points outside the cube are clipped
    assert lo == {b.name: b.low for b in space.bounds}


@pytest.mark.parametrize(
    "text, what",
    [
        ("period=0.5", "NAME=LOW:HIGH"),
        ("step_length=0.05:0.3", "<= 0.2"),
        ("lift=0.04:0.02", "LOW < HIGH"),
        ("stiffness=1:2", "unknown search parameter"),
    ],
)
def test_bad_bounds_are_refused(text, what):
    with pytest.raises(Exception, match=what):
        parse_bound(text)


def test_a_corner_faster_than_the_servos_is_refused_and_a_slower_one_passes():
    robot = load_robot()
    base = Problem("speed", SearchSpace.default()).base
    fast = SearchSpace((Bound("period", 0.4, 2.0), Bound("step_length", 0.04, 0.12)))
    with pytest.raises(ParameterError, match="no-load speed"):
        check_space(fast, base, robot)
    check_space(SearchSpace.default(), base, robot)  # 0.9 s with 0.12 m: 3.3 rad/s, below 6.18


def test_the_declared_space_holds_every_parameter_each_a_key_of_the_walk_file():
    from hexcpg.locomotion.config import CONFIG_KEYS
    from hexcpg.optimize.space import PARAMETERS

    assert tuple(PARAMETERS) == PARAMETER_NAMES  # the CLI's light list is the table's
    assert all(CONFIG_KEYS[name][0] == row[0] for name, row in PARAMETERS.items())
    # the default walk has attitude control off: its gains are left out unless it is on
    assert set(SearchSpace.default().names) == set(PARAMETER_NAMES) - {"attitude_kp", "attitude_ki"}
    assert set(SearchSpace.default(WalkConfig(attitude_control=True)).names) == set(PARAMETER_NAMES)
    wave = {b.name: b for b in SearchSpace.default(WalkConfig(gait="wave")).bounds}
    assert wave["duty_factor"].low == pytest.approx(5 / 6)  # the duty factor searched starts at the gait's


ATTITUDE_ON = SearchSpace.default(WalkConfig(attitude_control=True))  # every parameter


def _commands(cfg, ticks=150):
    """The joint commands (ticks, 6, 4) of a controller fed a tilted IMU whose yaw turns after the first tick."""
    from hexcpg.locomotion.controller import Controller, Observation

    c = Controller(cfg)
    out = []
    for k in range(ticks):
        rpy = np.array([0.05, -0.04, 0.0 if k == 0 else 0.1])
        out.append(c.step(Observation(t_s=k * c.dt, rpy=rpy)).q)
    return np.array(out)


@pytest.mark.parametrize("bound", ATTITUDE_ON.bounds, ids=ATTITUDE_ON.names)
def test_each_searched_parameter_reaches_the_controller(bound):
    """A parameter the controller ignored would give the same commands at both ends of its range."""
    base = WalkConfig(attitude_control=True)
    lo, hi = (_commands(ATTITUDE_ON.apply(base, {bound.name: v})) for v in (bound.low, bound.high))
    assert np.isfinite(lo).all() and np.isfinite(hi).all()
    assert np.abs(lo - hi).max() > 1e-3  # rad: a thousandth of a radian is 1/3 of an AX-12A tick


@pytest.mark.parametrize("attitude", [False, True], ids=["default space", "with attitude gains"])
def test_a_walk_of_every_parameter_runs_unchanged_in_sim_and_robot(attitude, tmp_path, capsys):
    from hexcpg.optimize.space import space_from_bounds

    base = WalkConfig(attitude_control=attitude)  # with attitude control on, its gains are searched too
    space = space_from_bounds([Bound("period", 0.9, 2.0)], base)  # the longest cycle the 3 s rollout measures
    assert len(space.bounds) == len(PARAMETER_NAMES) - (0 if attitude else 2)
    x = np.linspace(0.2, 0.8, len(space.bounds))
    e = evaluate(_problem(space=space, base=base), 0, x)
    assert e.failed is None, e.failed
    path = tmp_path / "walk.toml"
    path.write_text(space.apply(base, e.params).to_toml())
    text = path.read_text()
    assert all(f"{name} = " in text for name in space.names)
    sim = _cli(capsys, "sim", "--config", str(path), "--duration", str(ROLLOUT_S), "--json")
    assert sim.returncode == 0, sim.stderr
    assert json.loads(sim.stdout)["speed_mps"] == pytest.approx(e.speed_mps, rel=1e-9)  # the same walk, seed 0
    robot = _cli(capsys, "robot", "--config", str(path), "--dry-run", "--duration", "0.3", "--json")
    if attitude:  # the robot refuses attitude control without an IMU to level by: one line, exit 2
        assert robot.returncode == 2 and "--imu-port" in robot.stderr
    else:
        assert robot.returncode == 0, robot.stderr
        assert json.loads(robot.stdout)["reason"] == "completed"


# -- scoring --------------------------------------------------------------------------------
def test_base_walk_scores_its_measured_speed_and_a_finite_cost_of_transport():
    e = evaluate(_problem(), -1, None)
    assert e.failed is None and e.feasible
    assert e.score == pytest.approx(-e.speed_mps)
    assert 0.03 < e.speed_mps < 0.12  # the default tripod walks ~0.07 m/s (hexcpg sim)
    assert 0.1 < e.cost_of_transport < 10  # positive work over m g d: order 1 for a small hexapod


def test_actuator_work_uphill_exceeds_the_potential_energy_gained():
    from hexcpg.sim.run import ActuatorWork, SimConfig, simulate_walk

    res = simulate_walk(SimConfig.of(terrain="slope:8", duration_s=4.0), probes=[ActuatorWork])
    work = res.probes[0]
    joules = float(np.sum(work.power_w[: work.n])) / 100.0  # 100 Hz ticks
    rise = float(res.log.com[-1, 2] - res.log.com[0, 2])
    # energy conservation: the servos' positive work pays at least for the height gained
    assert rise > 0.005 and joules > work.mass_kg * work.gravity_mps2 * rise
    assert work.mass_kg == pytest.approx(2.49, abs=0.01)  # the shipped robot's model mass


def test_a_tighter_torque_margin_makes_the_base_walk_infeasible():
    e = evaluate(_problem(torque_margin=0.9), -1, None)  # peak must stay below 0.15 N m: no walk does
    assert not e.feasible and e.failed is None
    assert e.score > INFEASIBLE_SCORE and e.violations["torque"] > 0


def test_static_stability_constraint_separates_a_wave_from_a_tripod():
    # measured on seed 0, 3 s: the default tripod's margin is 0.027 m, the wave's 0.069 m
    tripod = evaluate(_problem(min_stability_m=0.05), -1, None)
    wave = evaluate(_problem(min_stability_m=0.05, base=WalkConfig(gait="wave")), -1, None)
    assert tripod.stability_margin_m < 0.05 <= wave.stability_margin_m
    assert not tripod.feasible and tripod.violations["stability"] > 0
    assert wave.feasible


def test_unstable_physics_is_scored_as_failed_with_its_parameters(monkeypatch):
    from hexcpg.sim import backend

    def unstable(self):
        raise backend.SimulationError(self.t, "mjWARN_BADQACC")

    monkeypatch.setattr(backend.MujocoBackend, "step", unstable)  # a planted instability
    x = np.array([0.2, 0.4, 0.6])
    e = evaluate(_problem(), 5, x)
    assert e.failed is not None and "unstable" in e.failed
    assert e.score >= FAILED_SCORE and e.params == SPACE.decode(x)


# -- pools, determinism, checkpoints ----------------------------------------------------------
def _calls(calls: str | None) -> Path:
    """The folder a planted evaluation leaves its files in: given (a local pool's workers fork from a
    server whose environment is the one of the first pool: hexcpg.workers), or
    HEXCPG_TEST_CALLS (a Ray worker's, set before ``ray.init``)."""
    return Path(calls or os.environ["HEXCPG_TEST_CALLS"])


def _dying_evaluate(problem, index, x, calls=None):
    """evaluate, but the worker running candidate 2 dies the first time (a marker file says so);
    every call leaves a file named after its candidate."""
    calls = _calls(calls)
    (calls / f"{index}.{os.getpid()}.{time.monotonic_ns()}").touch()
    if index == 2 and not (calls / "died").exists():
        (calls / "died").touch()
        os._exit(1)
    return evaluate(problem, index, x)


def _stalled_evaluate(problem, index, x, calls=None):
    """evaluate, but the worker given candidate 2 the first time names itself and waits to be killed."""
    calls = _calls(calls)
    if index == 2 and not (calls / "died").exists():
        (calls / "victim.tmp").write_text(str(os.getpid()))
        os.replace(calls / "victim.tmp", calls / "victim")
        time.sleep(300)
    return evaluate(problem, index, x)


def _raising_evaluate(problem, index, x, calls=None):
    """evaluate, but candidate 1 raises (as numpy's MemoryError did for a 1e9 s rollout)."""
    calls = _calls(calls)
    (calls / f"{index}.{os.getpid()}.{time.monotonic_ns()}").touch()
    if index == 1:
        raise MemoryError("Unable to allocate 745. GiB for an array")  # numpy's _ArrayMemoryError is one
    if index == 2:
        time.sleep(60)  # busy when candidate 1 raises: the pool must not wait for it
    return evaluate(problem, index, x)


def _runs(calls):
    """How many times each candidate was started (the files _dying_evaluate leaves)."""
    runs = {}
    for f in calls.glob("*.*.*"):
        i = int(f.name.split(".")[0])
        runs[i] = runs.get(i, 0) + 1
    return runs


def _unstable_evaluate(problem, index, x):
    """evaluate, with the physics made unstable for candidate 1 (a planted instability)."""
    if index != 1:
        return evaluate(problem, index, x)
    from hexcpg.sim import backend

    real = backend.MujocoBackend.step

    def unstable(self):
        raise backend.SimulationError(self.t, "mjWARN_BADQACC")

    backend.MujocoBackend.step = unstable
    try:
        return evaluate(problem, index, x)
    finally:
        backend.MujocoBackend.step = real


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    pool = LocalPool(2)
    try:
        return optimize(_problem(), SETTINGS, pool, tmp_path_factory.mktemp("local"))
    finally:
        pool.close()


@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
def test_local_search_evaluates_its_budget_and_beats_the_base_walk(local_run):
    assert len(local_run.evaluations) == SETTINGS.budget and local_run.generations == 2
    assert [e.index for e in local_run.evaluations] == list(range(SETTINGS.budget))
    # CMA-ES starts at the default and its first generation spreads a quarter of each range:
    # with 8 candidates one walks faster than the 2 s / 70 mm default (0.07 m/s)
    assert local_run.best.speed_mps > local_run.baseline.speed_mps


def test_batched_workers_find_what_single_candidate_workers_find(local_run, tmp_path):
    """With --batch, each worker walks its share of a generation's rollouts together (sim.batch):
    the same scores, to the bit, as one candidate at a time."""
    from hexcpg.optimize.objective import evaluate_many

    # the batch kernel compiled here first: the pool's 2 workers then load it from numba's cache,
    # instead of both compiling it at once (a fresh clone's CI: 53 s for this test)
    assert evaluate_many(_problem(), [(-1, None)])[0].failed is None
    pool = LocalPool(2, batch=4)
    try:
        result = optimize(_problem(), SETTINGS, pool, tmp_path / "batched")
    finally:
        pool.close()
    assert _key(result) == _key(local_run)
    assert [e.to_dict() | {"wall_s": 0} for e in result.evaluations] == [
        e.to_dict() | {"wall_s": 0} for e in local_run.evaluations
    ]


def test_a_worker_killed_mid_run_loses_only_its_candidate(local_run, tmp_path):
    calls = tmp_path / "calls"
    calls.mkdir()
    pool = LocalPool(2)
    try:
        result = optimize(_problem(), SETTINGS, pool, tmp_path / "run", fn=partial(_dying_evaluate, calls=str(calls)))
    finally:
        pool.close()
    assert (calls / "died").exists()
    assert _runs(calls) == {i: 2 if i == 2 else 1 for i in range(-1, SETTINGS.budget)}  # only candidate 2 ran twice
    assert result.reruns == 1
    assert _key(result) == _key(local_run)


def test_every_local_worker_starts_with_the_first_generation():
    pool = LocalPool(2)
    try:
        (base,) = pool.map(evaluate, _problem(), [(-1, None)])  # the base walk: one job
        assert base.failed is None
        assert len(pool.pids) == 2  # the second worker starts up while the first walks the base
    finally:
        pool.close()


@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
def test_a_worker_process_killed_from_outside_loses_only_its_candidate(local_run, tmp_path):
    calls = tmp_path / "calls"
    calls.mkdir()
    killed = []

    def kill_the_victim():  # SIGKILL, as the kernel's OOM killer or a user would
        victim, deadline = calls / "victim", time.monotonic() + 300
        while not victim.exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        pid = int(victim.read_text())
        (calls / "died").touch()
        os.kill(pid, signal.SIGKILL)
        killed.append(pid)

    killer = threading.Thread(target=kill_the_victim, daemon=True)
    killer.start()
    pool = LocalPool(2)
    try:
        result = optimize(_problem(), SETTINGS, pool, tmp_path / "run", fn=partial(_stalled_evaluate, calls=str(calls)))
    finally:
        pool.close()
    killer.join(timeout=5)
    assert len(killed) == 1 and result.reruns == 1
    assert all(e.failed is None for e in result.evaluations)
    assert _key(result) == _key(local_run)


@pytest.fixture(scope="class")
def ray_calls(tmp_path_factory):
    """One local Ray instance (2 CPUs) for the Ray tests, shut down after them (before the bad
    input tests, whose ``--ray ADDRESS`` must find none in this process). Its workers inherit
    HEXCPG_TEST_CALLS, set before ``ray.init``: the folder where _dying_evaluate leaves its files."""
    ray = pytest.importorskip("ray")
    calls = tmp_path_factory.mktemp("ray-calls")
    this = sys.modules[__name__]
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("HEXCPG_TEST_CALLS", str(calls))
        ray.cloudpickle.register_pickle_by_value(this)  # Ray's workers cannot import this test module by name
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
        try:
            yield calls
        finally:
            ray.shutdown()
            ray.cloudpickle.unregister_pickle_by_value(this)


class TestRay:
    def test_ray_returns_the_same_best_candidate_as_the_local_run(self, ray_calls, local_run, tmp_path):
        pool = RayPool(None)
        assert pool.workers == 2
        result = optimize(_problem(), SETTINGS, pool, tmp_path / "ray")
        assert _key(result) == _key(local_run)
        assert result.best.params == local_run.best.params

    @pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
    def test_a_ray_worker_that_dies_loses_only_its_candidate(self, ray_calls, local_run, tmp_path):
        calls = ray_calls  # only this test's candidates leave files there
        result = optimize(_problem(), SETTINGS, RayPool(None), tmp_path / "ray", fn=_dying_evaluate)
        assert (calls / "died").exists()  # the worker of candidate 2 did exit; Ray ran it again on another
        assert _runs(calls) == {i: 2 if i == 2 else 1 for i in range(-1, SETTINGS.budget)}
        assert all(e.failed is None for e in result.evaluations)
        assert _key(result) == _key(local_run)


def test_a_candidate_that_raises_ends_the_search_at_once_and_is_not_run_again(tmp_path):
    """Not a dying worker: the same candidate would raise again, so it is run once and the search ends."""
    from hexcpg.optimize.pool import CandidateRaised

    calls = tmp_path / "calls"
    calls.mkdir()
    pool = LocalPool(2)
    t0 = time.monotonic()
    try:
        with pytest.raises(CandidateRaised, match="candidate 1 raised MemoryError: Unable to allocate") as exc:
            optimize(_problem(), SETTINGS, pool, tmp_path / "run", fn=partial(_raising_evaluate, calls=str(calls)))
    finally:
        pool.close()
    assert _runs(calls)[1] == 1 and pool.reruns == 0 and exc.value.kind == "MemoryError"
    assert time.monotonic() - t0 < 45  # candidate 2's 60 s sleep was not waited for
    assert "Traceback" in "".join(exc.value.__notes__)  # the worker's, for HEXCPG_DEBUG=1


@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
def test_an_unstable_candidate_is_logged_and_the_search_goes_on(tmp_path):
    pool = LocalPool(1)
    try:
        result = optimize(_problem(), SETTINGS, pool, tmp_path, fn=_unstable_evaluate)
    finally:
        pool.close()
    assert len(result.evaluations) == SETTINGS.budget
    rows = [json.loads(line) for line in (tmp_path / "evaluations.jsonl").read_text().splitlines()]
    failed = [r for r in rows if r["failed"]]
    assert [r["index"] for r in failed] == [1]
    assert "unstable" in failed[0]["failed"] and set(failed[0]["params"]) == {"period", "step_length", "lift"}
    assert sum(r["failed"] is None for r in rows) == SETTINGS.budget - 1


# Two generations of two: the kill lands after the first generation's checkpoint and the resumed
# run must restore what the second one samples from (CMA-ES's state and random stream). More
# generations repeat the same restore; the budget's size is not what resuming tests.
OPT_ARGS = ["--budget", "4", "--popsize", "2", "--seeds", "1", "--rollout", "3", "--seed", "3", "--json"]
OPT_ARGS += ["--bound", "period=0.9:2"]


@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
def test_a_killed_run_resumed_from_its_checkpoint_ends_where_an_uninterrupted_one_ends(tmp_path, capsys):
    whole = _cli(capsys, "optimize", *OPT_ARGS, "--out", str(tmp_path / "whole"))
    assert whole.returncode == 0, whole.stderr
    want = json.loads(whole.stdout)
    out = tmp_path / "killed"
    p = subprocess.Popen(  # a process: what is killed is the run and its workers, as a user's kill -9
        [sys.executable, "-m", "hexcpg.cli", "optimize", *OPT_ARGS, "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    ckpt = out / "checkpoint.pkl"
    deadline = time.monotonic() + 120
    while not ckpt.exists() and time.monotonic() < deadline and p.poll() is None:
        time.sleep(0.05)
    os.killpg(p.pid, signal.SIGKILL)  # the run and its workers, after its first generation's checkpoint
    p.wait()
    assert ckpt.exists() and not (out / "result.json").exists()  # killed before it finished
    done = [json.loads(line) for line in (out / "evaluations.jsonl").read_text().splitlines()]
    # the first generation's two at least; its second's too where the host ran the run on before the
    # kill landed (the suite's parallel part runs at idle priority: this poll can wake late). Killed
    # before its result either way, the resumed run must end where the uninterrupted one ended (no
    # upper bound: all 4 done is a run killed before its result, which the line above asserts)
    assert len(done) >= 2
    resumed = _cli(capsys, "optimize", *OPT_ARGS, "--out", str(out), "--resume")
    assert resumed.returncode == 0, resumed.stderr
    got = json.loads(resumed.stdout)
    assert got["best"] == {**want["best"], "wall_s": got["best"]["wall_s"]}
    assert got["evaluations"] == want["evaluations"] == 4
    best_toml = Path(got["files"]["best"]).read_text()
    assert best_toml == Path(want["files"]["best"]).read_text()


def test_a_rerun_says_it_replaces_files_and_the_summary_lists_every_file_written(tmp_path, capsys):
    out = tmp_path / "opt"
    # one generation of two: the files a run writes do not depend on its size
    argv = ["optimize", "--budget", "2", "--popsize", "2", "--seeds", "1", "--rollout", "3.5", "--out", str(out)]
    first = _cli(capsys, *argv)
    assert first.returncode == 0, first.stderr
    assert "is not empty" not in first.stderr  # a new folder
    written = sorted(p.name for p in out.iterdir())
    listed = first.stdout.strip().splitlines()[-1]
    assert listed.startswith(f"wrote {out}: ") and sorted(listed.split(": ", 1)[1].split(", ")) == written, listed
    again = _cli(capsys, *argv)
    assert again.returncode == 0, again.stderr
    assert f"{out} is not empty ({len(written)} entries): files of the same names there are replaced" in again.stderr
    resumed = _cli(capsys, *argv, "--resume")  # goes on in its folder: nothing is replaced, nothing to say
    assert resumed.returncode == 0 and "is not empty" not in resumed.stderr, resumed.stderr


def test_the_best_walk_file_runs_in_hexcpg_sim_unchanged(local_run, tmp_path, capsys):
    from hexcpg.optimize import write_results

    files = write_results(local_run, tmp_path)
    for name in ("candidates.csv", "convergence.png", "result.json", "best.toml"):
        assert (tmp_path / name).stat().st_size > 0
    p = _cli(capsys, "sim", "--config", files["best"], "--duration", str(ROLLOUT_S), "--json")
    assert p.returncode == 0, p.stderr
    sim = json.loads(p.stdout)
    assert sim["speed_mps"] == pytest.approx(local_run.best.speed_mps, rel=1e-9)  # the same walk, seed 0
    assert math.isfinite(sim["speed_mps"])


# -- bad input: one line, exit 2, before any rollout -----------------------------------------
@pytest.mark.parametrize(
    "argv, says",
    [
        (["--objective", "fastest"], "invalid choice: 'fastest'"),
        (["--bound", "period=0.3:2"], "no-load speed"),
        (["--bound", "lift=0:0.5"], "<= 0.08 m"),
        (["--bound", "stand_tibia=-0.9:0"], "joint 3's limits"),
        (["--bound", "stand_femur=-1.5:0"], "every foot below its hip"),
        (["--bound", "duty_factor=0.4:0.6"], "for the tripod gait"),
        (["--bound", "duty_factor=0.5:0.95"], "no-load speed"),
        (["--bound", "heading_gain=0:200"], "the control rate"),
        (["--bound", "coupling_lag=0.2:1.5"], "<= 1 cycles"),
        (["--budget", "4", "--popsize", "8"], "--budget must be a whole number >= the population (8)"),
        (["--ray", "127.0.0.1:9"], "127.0.0.1:9"),
        (["--objective", "terrain"], "slope:DEG or rough:HEIGHT_M"),
        (["--rollout", "2"], "--rollout must be >= 3.5 s"),
        (["--resume"], "an existing checkpoint"),
    ],
)
def test_bad_input_is_one_line_exit_2_before_any_rollout(argv, says, tmp_path, capsys):
    p = _cli(capsys, "optimize", *argv, "--out", str(tmp_path / "out"))
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hexcpg: error:") and says in lines[0], p.stderr
    assert not (tmp_path / "out" / "evaluations.jsonl").exists()
