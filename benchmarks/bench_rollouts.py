"""Walking at the physics' speed (issue 29): the one loop's tick in parts, and many robots per process.

Run it on one core: ``taskset -c 0 python benchmarks/run.py --only rollouts``.

* The tick's parts: the one loop's tick on the MuJoCo backend, done by hand in the loop's order
  (read, ``Controller.step``, command, the ground-truth observer, the physics) for a 10 s default
  walk, each part's median in us; the Python of a tick against its physics is what bounds the
  loop's realtime factor against the physics alone (the ``sim`` section measures that ratio).
* Rollouts per second per core: 16 MuJoCo walks of 3 s (a) as today, one ``simulate_walk`` after
  another, and (b) as one ``sim.batch.simulate_batch`` (one thread: one core), side by side in each
  round, for 16 seeds of the default walk (the rollouts of one configuration, as an optimiser's
  seeds) and for 16 walks of 16 different periods (no walker shared: only the batched tick); also
  the walking loop alone (each walk's ticks and physics, not its set-up and measurement).

Medians of 3 rounds with their range; the machine's load average is recorded before and after.
"""

from __future__ import annotations

import os
import statistics
import time

import numpy as np

from hexcpg.sim.batch import simulate_batch
from hexcpg.sim.run import GroundTruth, SimConfig, scene, simulate_walk

NAME = "rollouts"
ROUNDS = 3
BATCH = 16
GOAL_STEP_US = 10.0  # Controller.step, median (issue 29)
GOAL_BATCH_RATIO = 3.0  # a batch of 16 against 16 single rollouts, per core (issue 29)
PARTS = ("read", "controller_step", "command", "ground_truth", "physics")


def _tick_parts(duration_s: float) -> dict[str, float]:
    """Median us of each part of the one loop's tick, on one walk."""
    from hexcpg.locomotion.controller import Controller

    cfg = SimConfig.of(duration_s=duration_s)
    controller = Controller(cfg.walk)
    backend, terrain = scene(controller.robot, cfg)
    n = int(round(duration_s / controller.dt))
    truth = GroundTruth(backend, terrain, controller.robot, n)
    backend.start(controller.q_stand)
    t = np.zeros((n, len(PARTS) + 1))
    clock = time.perf_counter
    for k in range(n):
        t[k, 0] = clock()
        obs = backend.read()
        t[k, 1] = clock()
        action = controller.step(obs)
        t[k, 2] = clock()
        backend.command(action.q)
        t[k, 3] = clock()
        truth.on_tick(k, obs, action)
        t[k, 4] = clock()
        backend.advance()
        t[k, 5] = clock()
    med = np.median(np.diff(t, axis=1), axis=0) * 1e6
    return dict(zip(PARTS, (float(v) for v in med)))


def _rollouts(cfgs: list[SimConfig]) -> dict[str, float]:
    """One round: the walks one by one (today), then batched; rollouts/s and loop-only ticks/s."""
    t0 = time.perf_counter()
    single = [simulate_walk(c) for c in cfgs]
    single_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    batched = simulate_batch(cfgs)
    batch_s = time.perf_counter() - t0
    ticks = sum(r.run.ticks for r in single)
    if any(isinstance(b, Exception) for b in batched) or sum(b.run.ticks for b in batched) != ticks:
        raise RuntimeError("the batch did not walk the same walks")
    return {
        "single_rollouts_per_s": len(cfgs) / single_s,
        "batch_rollouts_per_s": len(cfgs) / batch_s,
        "single_loop_ticks_per_s": ticks / sum(r.run.wall_s for r in single),
        "batch_loop_ticks_per_s": ticks / sum(b.run.wall_s for b in batched),
    }


def _summary(rounds: list[dict[str, float]]) -> dict[str, object]:
    out: dict[str, object] = {}
    for key in rounds[0]:
        vals = [r[key] for r in rounds]
        out[key] = statistics.median(vals)
        out[key + "_range"] = [min(vals), max(vals)]
    ratios = [r["batch_rollouts_per_s"] / r["single_rollouts_per_s"] for r in rounds]
    loop = [r["batch_loop_ticks_per_s"] / r["single_loop_ticks_per_s"] for r in rounds]
    out["ratio"], out["ratio_range"] = statistics.median(ratios), [min(ratios), max(ratios)]
    out["loop_ratio"], out["loop_ratio_range"] = statistics.median(loop), [min(loop), max(loop)]
    return out


def run(quick: bool) -> dict:
    duration = 2.0 if quick else 3.0
    load_before = os.getloadavg()
    simulate_batch([SimConfig.of(duration_s=0.5), SimConfig.of(duration_s=0.5, seed=1)])  # compiled, loaded
    parts = [_tick_parts(4.0 if quick else 10.0) for _ in range(ROUNDS)]
    seeds = [SimConfig.of(duration_s=duration, seed=s) for s in range(BATCH)]
    periods = [SimConfig.of(duration_s=duration, period_s=0.9 + 0.04 * j, seed=j) for j in range(BATCH)]
    same = _summary([_rollouts(seeds) for _ in range(ROUNDS)])
    distinct = _summary([_rollouts(periods) for _ in range(ROUNDS)])
    tick = {p: statistics.median(r[p] for r in parts) for p in PARTS}
    python_us = sum(tick[p] for p in PARTS if p != "physics")
    return {
        "tick_us": tick,
        "tick_us_range": {p: [min(r[p] for r in parts), max(r[p] for r in parts)] for p in PARTS},
        "python_us": python_us,
        "physics_share": tick["physics"] / (tick["physics"] + python_us),
        "same_walk": same,
        "distinct_walks": distinct,
        "batch": BATCH,
        "rollout_s": duration,
        "cores_allowed": len(os.sched_getaffinity(0)),
        "load_before": list(load_before),
        "load_after": list(os.getloadavg()),
        "goal_step_us": GOAL_STEP_US,
        "goal_batch_ratio": GOAL_BATCH_RATIO,
        "goal_loop_ratio": 0.75,
    }


def _met(ok: bool) -> str:
    return " (met)" if ok else " (not met)"


def rows(r: dict) -> list[tuple[str, str, str, str, str]]:
    t, rng = r["tick_us"], r["tick_us_range"]
    parts = ", ".join(f"{p.replace('_', ' ')} {t[p]:.1f} ({rng[p][0]:.1f}-{rng[p][1]:.1f})" for p in t)
    out = [
        (
            "the one loop's tick on the MuJoCo backend, in parts (the default tripod, 10 s, median us of each "
            "part, median of 3 rounds with their range)",
            f"{parts}; Python {r['python_us']:.0f} us a tick",
            f"its physics, {t['physics']:.0f} us: the physics is {100 * r['physics_share']:.0f} % of a tick "
            "(the bound on the loop's realtime factor against the physics alone; the `sim` row measures it)",
            f"{r['physics_share']:.2f}",
            f"the loop >= {r['goal_loop_ratio']:g} of the physics alone"
            + _met(r["physics_share"] >= 0.75)
            + "; `Controller.step`'s goal is judged in its own row (the `control_tick` section: this "
            "section's parts share their rounds' spells of the host's speed with the physics)",
        )
    ]
    for key, what in (
        ("same_walk", f"{r['batch']} seeds of the default walk (an optimiser's seeds: one walker built)"),
        ("distinct_walks", f"{r['batch']} different walks (periods from 0.9 s: no walker shared)"),
    ):
        s = r[key]
        out.append(
            (
                f"{r['batch']} MuJoCo rollouts of {r['rollout_s']:g} s in one process on one core, {what}: "
                f"`sim.batch.simulate_batch` (one compiled call a tick for all {r['batch']}, "
                "the physics robot by robot)",
                f"{s['batch_rollouts_per_s']:.2f} rollouts/s/core ({s['batch_rollouts_per_s_range'][0]:.2f}-"
                f"{s['batch_rollouts_per_s_range'][1]:.2f}); the walking loop alone "
                f"{s['batch_loop_ticks_per_s']:.0f} ticks/s",
                f"{r['batch']} `simulate_walk` calls one after another, as today: "
                f"{s['single_rollouts_per_s']:.2f} rollouts/s "
                f"({s['single_rollouts_per_s_range'][0]:.2f}-{s['single_rollouts_per_s_range'][1]:.2f}); the loop "
                f"alone {s['single_loop_ticks_per_s']:.0f} ticks/s",
                f"{s['ratio']:.2f}x ({s['ratio_range'][0]:.2f}-{s['ratio_range'][1]:.2f}); the loop alone "
                f"{s['loop_ratio']:.2f}x",
                f">= {r['goal_batch_ratio']:g}x" + _met(s["ratio"] >= r["goal_batch_ratio"]),
            )
        )
    return out


def notes(r: dict) -> str:
    lb, la = r["load_before"], r["load_after"]
    return (
        f"The rollouts rows were measured with {r['cores_allowed']} core(s) allowed, load average "
        f"{lb[0]:.1f} before and {la[0]:.1f} after (other work on the machine slows both sides of each "
        "round alike; the ratios are taken round by round). A batch's walks are the walks `simulate_walk` "
        "makes, bit for bit (`tests/test_sim_batch.py`). The batch shares what its walks have in common: "
        "one compiled model a scene, one walker a configuration (so the 16 seeds build one, where the 16 "
        "single rollouts build 16, and the 16 periods build 16 on both sides) and one settling onto the "
        "ground a scene and stand (`MujocoBackend.start_as`)."
    )
