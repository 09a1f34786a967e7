"""hexcpg optimize: the speed and cost-of-transport gains (re-measured on held-out seeds) and the
local scaling of rollouts/s from 1 to 2 worker processes.

Run it alone, on both cores (the scaling needs them): ``python benchmarks/run.py --only optimize``.
Each search starts from the default walk (CMA-ES's mean is the default's parameters), scores
every candidate on 2 terrain-and-noise seeds, and keeps the default's torque limit and clamp
bound; the best candidate and the default are then walked again on 3 seeds the search never saw.
"""

from __future__ import annotations

import glob
import math
import statistics
import time
from dataclasses import replace

import numpy as np

from hexcpg.optimize import LocalPool, Problem, SearchSpace, Settings, optimize, remeasure
from hexcpg.optimize.options import DEFAULT_TORQUE_MARGIN, HOLDOUT_SEED_OFFSET

NAME = "optimize"
SEARCH_SEEDS = (0, 1)
HOLDOUT_SEEDS = tuple(range(HOLDOUT_SEED_OFFSET, HOLDOUT_SEED_OFFSET + 3))
ROLLOUT_S = 6.0  # the longest searched cycle (2.5 s) and 3.5 s measured
# The speed search pushes the peak torque to its limit, and a walk's peak varies by a few
# hundredths of a N m from seed to seed: searched under 1.05 N m, the best peaked at 1.040 N m on
# the search seeds and 1.064 held out; under 1.02, at 1.017 and 1.052. So it searches 0.075 N m
# below the limit that the held-out walk is judged by.
SPEED_SEARCH_MARGIN = DEFAULT_TORQUE_MARGIN + 0.05


def _search(objective: str, budget: int, out: str, search_margin: float = DEFAULT_TORQUE_MARGIN) -> dict:
    """Search with a torque margin of ``search_margin``; re-measure under the default margin."""
    problem = Problem(
        objective, SearchSpace.default(), seeds=SEARCH_SEEDS, rollout_s=ROLLOUT_S, torque_margin=search_margin
    )
    pool = LocalPool(2)
    try:
        res = optimize(problem, Settings(budget=budget, popsize=8, seed=0), pool, out)
        judged = replace(res.problem, torque_margin=DEFAULT_TORQUE_MARGIN)
        held = remeasure(res, pool, HOLDOUT_SEEDS, problem=judged)
    finally:
        pool.close()
    base, best = held["baseline"], held["best"]
    return {
        "budget": budget,
        "evaluations": len(res.evaluations),
        "wall_s": res.wall_s,
        "rollouts": res.rollouts,
        "rollouts_per_s": res.rollouts_per_s,
        "failed": sum(e.failed is not None for e in res.evaluations),
        "infeasible": sum(e.failed is None and not e.feasible for e in res.evaluations),
        "torque_limit_nm": judged.torque_limit_nm,
        "search_torque_limit_nm": res.problem.torque_limit_nm,
        "best_params": res.best.params if res.best else None,
        "search_best": res.best.to_dict() if res.best else None,
        "holdout_seeds": list(HOLDOUT_SEEDS),
        "holdout_baseline": base,
        "holdout_best": best,
    }


def _schedstat(pids: tuple[int, ...]) -> tuple[float, float]:
    """Seconds the processes ``pids`` (every thread) ran on a CPU and waited, runnable, for one
    (Linux ``/proc/PID/task/TID/schedstat``): the wait is the time other processes held the cores."""
    run = wait = 0.0
    for pid in pids:
        for f in glob.glob(f"/proc/{pid}/task/*/schedstat"):
            on_cpu_ns, waiting_ns, _ = open(f).read().split()
            run, wait = run + int(on_cpu_ns) / 1e9, wait + int(waiting_ns) / 1e9
    return run, wait


def _load() -> float:
    return float(open("/proc/loadavg").read().split()[0])


def _throughput(n: int, rounds: int) -> dict:
    """Rollouts/s of 1 and of 2 warm worker processes over the same ``n`` candidates, in
    alternating rounds (so a change of the machine's load hits both alike), with where the
    workers' time went: on a CPU, waiting for one (other processes held the cores), or idle
    (waiting for a job: the last candidate's tail, the parent's dispatch)."""
    from hexcpg.optimize import evaluate

    problem = Problem("speed", SearchSpace.default(), seeds=(0,), rollout_s=4.0)
    xs = np.random.default_rng(0).uniform(0.2, 0.8, (n, len(problem.space.bounds)))
    jobs = [(i, x) for i, x in enumerate(xs)]
    pools = {1: LocalPool(1), 2: LocalPool(2)}
    runs: dict[int, list[dict]] = {1: [], 2: []}
    try:
        for w, pool in pools.items():
            pool.map(evaluate, problem, jobs[:w])  # start and warm every worker
        for _ in range(rounds):
            for w, pool in pools.items():
                cpu0, wait0 = _schedstat(pool.pids)
                parent0, t0 = time.process_time(), time.perf_counter()
                out = pool.map(evaluate, problem, jobs)
                wall, parent = time.perf_counter() - t0, time.process_time() - parent0
                cpu1, wait1 = _schedstat(pool.pids)
                cpu, wait = cpu1 - cpu0, wait1 - wait0
                runs[w].append(
                    {
                        "rollouts_per_s": sum(e.rollouts for e in out) / wall,
                        "wall_s": wall,
                        "parent_cpu_s": parent,  # dispatching the jobs and unpickling the results
                        "workers_cpu_s": cpu,
                        "on_cpu_share": cpu / (w * wall),
                        "runqueue_share": wait / (w * wall),
                        "idle_share": max(0.0, 1.0 - (cpu + wait) / (w * wall)),
                        # the wall time less the workers' mean wait for a core: as if they had had them
                        "rollouts_per_s_unwaited": sum(e.rollouts for e in out) / (wall - wait / w),
                        "load": _load(),
                    }
                )
    finally:
        for pool in pools.values():
            pool.close()
    return runs


def _cold_start(problem: Problem) -> dict:
    """A new worker's first candidate against its second (the start-up a pool pays once per worker)."""
    from hexcpg.optimize import evaluate

    x = np.full(len(problem.space.bounds), 0.5)
    pool = LocalPool(1)
    try:
        t0 = time.perf_counter()
        (first,) = pool.map(evaluate, problem, [(0, x)])
        t1 = time.perf_counter()
        (second,) = pool.map(evaluate, problem, [(1, x)])
        t2 = time.perf_counter()
    finally:
        pool.close()
    return {"first_s": t1 - t0, "first_evaluate_s": first.wall_s, "warm_s": t2 - t1, "load": _load()}


def run(quick: bool) -> dict:
    import tempfile

    n, rounds = (8, 2) if quick else (24, 5)
    runs = _throughput(n, rounds)

    def med(w: int, key: str) -> float:
        return statistics.median(r[key] for r in runs[w])

    one, two = med(1, "rollouts_per_s"), med(2, "rollouts_per_s")
    scaling = {
        "candidates": n,
        "rollout_s": 4.0,
        "rounds": rounds,
        "one_worker_rollouts_per_s": one,
        "two_workers_rollouts_per_s": two,
        "ratio": two / one,  # median against median
        "paired_ratios": [b["rollouts_per_s"] / a["rollouts_per_s"] for a, b in zip(runs[1], runs[2])],
        "runqueue_share": {str(w): med(w, "runqueue_share") for w in runs},
        "idle_share": {str(w): med(w, "idle_share") for w in runs},
        "unwaited_ratio": med(2, "rollouts_per_s_unwaited") / med(1, "rollouts_per_s_unwaited"),
        "parent_cpu_s": med(2, "parent_cpu_s"),
        "workers_cpu_s": med(2, "workers_cpu_s"),
        "load": statistics.median(r["load"] for w in runs for r in runs[w]),
        "runs": {"one": runs[1], "two": runs[2]},
        "cold_start": _cold_start(Problem("speed", SearchSpace.default(), seeds=(0,), rollout_s=4.0)),
    }
    budget = 24 if quick else 96
    with tempfile.TemporaryDirectory() as d:
        speed = _search("speed", budget, f"{d}/speed", SPEED_SEARCH_MARGIN)
        cot = _search("cot", budget, f"{d}/cot")
    hb, hs = speed["holdout_baseline"], speed["holdout_best"]
    speed["ratio"] = hs["speed_mps"] / hb["speed_mps"]
    cb, cs = cot["holdout_baseline"], cot["holdout_best"]
    cot["ratio"] = cs["cost_of_transport"] / cb["cost_of_transport"]
    cot["speed_ratio"] = cs["speed_mps"] / cb["speed_mps"]
    return {"scaling": scaling, "speed": speed, "cot": cot}


def _met(ok: bool) -> str:
    return " (met)" if ok else " (not met)"


def rows(r: dict) -> list[tuple[str, str, str, str, str]]:
    s, c, k = r["speed"], r["cot"], r["scaling"]
    sb, sd = s["holdout_best"], s["holdout_baseline"]
    cb, cd = c["holdout_best"], c["holdout_baseline"]
    return [
        (
            f"optimize --objective speed ({s['evaluations']} candidates x 2 seeds, 6 s rollouts), "
            "re-measured on 3 held-out seeds",
            f"{sb['speed_mps']:.3f} m/s, peak torque {sb['torque_max_nm']:.3f} N m (searched under "
            f"{s['search_torque_limit_nm']:.3f}); within the limit held out: {'yes' if sb['feasible'] else 'no'}",
            f"the default tripod: {sd['speed_mps']:.3f} m/s, peak {sd['torque_max_nm']:.3f} N m "
            f"(limit {s['torque_limit_nm']:.2f} for both)",
            f"{s['ratio']:.2f}x",
            ">= 1.3x" + _met(s["ratio"] >= 1.3 and bool(sb["feasible"])),
        ),
        (
            f"optimize --objective cot ({c['evaluations']} candidates x 2 seeds), re-measured on 3 held-out seeds",
            f"CoT {cb['cost_of_transport']:.3f} at {cb['speed_mps']:.3f} m/s",
            f"the default tripod: CoT {cd['cost_of_transport']:.3f} at {cd['speed_mps']:.3f} m/s",
            f"{c['ratio']:.2f}x CoT at {c['speed_ratio']:.2f}x speed",
            "<= 0.8x at >= 1x speed" + _met(c["ratio"] <= 0.8 and c["speed_ratio"] >= 1.0),
        ),
        (
            f"rollouts/s of warm worker processes ({k['candidates']} candidates, 4 s rollouts, "
            f"median of {k['rounds']} alternating rounds, load average {k['load']:.1f} on 2 cores)",
            f"2 workers: {k['two_workers_rollouts_per_s']:.2f} rollouts/s; waiting for a core "
            f"{100 * k['runqueue_share']['2']:.0f} % of their time, idle {100 * k['idle_share']['2']:.1f} %",
            f"1 worker: {k['one_worker_rollouts_per_s']:.2f} rollouts/s; waiting for a core "
            f"{100 * k['runqueue_share']['1']:.0f} %",
            f"{k['ratio']:.2f}x (without the waiting: {k['unwaited_ratio']:.2f}x)",
            ">= 1.7x" + _met(k["ratio"] >= 1.7),
        ),
    ]


def notes(r: dict) -> str:
    s, c = r["speed"], r["cot"]

    def fmt(p: dict | None) -> str:
        return ", ".join(f"{k} {v:.3g}" for k, v in (p or {}).items())

    k = r["scaling"]
    cold = k["cold_start"]
    return (
        f"Best speed walk: {fmt(s['best_params'])}; best CoT walk: {fmt(c['best_params'])} "
        f"(SI units: s, m, rad, cycles, 1/s). Search wall time {s['wall_s']:.0f} s and {c['wall_s']:.0f} s "
        f"on 2 workers ({s['rollouts_per_s']:.1f} and {c['rollouts_per_s']:.1f} rollouts/s of 6 s). "
        f"Scaling: the paired rounds gave {', '.join(f'{x:.2f}' for x in k['paired_ratios'])}x. A worker's time is "
        "on a CPU, waiting for one (the cores held by other processes: /proc/PID/schedstat) or idle (waiting for "
        "a job: the last candidate's tail, the parent's dispatch); the 2 workers' idle share is what the pool "
        "itself loses, and 'without the waiting' is the ratio with each run's mean wait for a core taken out of "
        f"its wall time. The parent's CPU per 2-worker round: {k.get('parent_cpu_s', math.nan):.3f} s, the "
        f"workers' {k.get('workers_cpu_s', math.nan):.1f} s. A new worker's first "
        f"candidate took {cold['first_s']:.2f} s (its evaluation {cold['first_evaluate_s']:.2f} s) against "
        f"{cold['warm_s']:.2f} s warm: LocalPool starts every worker with the first generation."
    )
