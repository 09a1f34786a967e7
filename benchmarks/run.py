"""hexcpg benchmarks: ``python benchmarks/run.py [--quick]``.

Every figure is a ratio against a baseline measured in the same run; the absolute
numbers are printed beside it. Results go to stdout and, as JSON, to
``benchmarks/results.json``, each section with its own provenance (``provenance.py``: date,
commit, library versions, cores allowed, load average before and after), so ``--only``
re-measures some sections and leaves the others', figures and provenance, as they were.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

import numpy as np

from hexcpg.cpg import kernels
from hexcpg.cpg.gaits import gait_network
from hexcpg.cpg.network import simulate
from hexcpg.cpg.oscillator import THESIS_INITIAL_STATE, initial_state


def python_loop_step(x, W, p, dt):
    """The straightforward baseline: eq. 3.2 for one network in plain Python loops."""
    n = len(x)
    ye = [max(x[i][0], 0.0) for i in range(n)]
    yf = [max(x[i][2], 0.0) for i in range(n)]
    out = []
    for i in range(n):
        se = sum(W[i][j] * ye[j] for j in range(n))
        sf = sum(W[i][j] * yf[j] for j in range(n))
        ue, ve, uf, vf = x[i]
        due = (-ue - p["w_fe"] * yf[i] - p["beta"] * ve + se + p["u0"]) / p["tau"]
        dve = (-ve + ye[i]) / p["tau_prime"]
        duf = (-uf - p["w_fe"] * ye[i] - p["beta"] * vf + sf + p["u0"]) / p["tau"]
        dvf = (-vf + yf[i]) / p["tau_prime"]
        out.append([ue + dt * due, ve + dt * dve, uf + dt * duf, vf + dt * dvf])
    return out


def _plain_params(net) -> dict:
    p = net.params
    return {"tau": p.tau_eff, "tau_prime": p.tau_prime_eff, "beta": p.beta, "u0": p.u0, "w_fe": p.w_fe}


def _rounds_of(fn, repeats: int = 3) -> list[float]:
    """The wall times of ``repeats`` calls (their median is the figure, their range beside it)."""
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def bench_batch(quick: bool) -> dict:
    """1000 tripod networks integrated together: the compiled batch kernel (``simulate``)
    against the numpy reference (``oscillator.step``, vectorised over the same 1000
    networks), same size, same steps, each warmed up and timed in 3 rounds (the median)."""
    from hexcpg.cpg import oscillator

    net = gait_network("tripod")
    n_networks = 1000  # 6000 oscillators
    x0 = initial_state(6, np.random.default_rng(0), batch=(n_networks,))
    steps = 2000 if quick else 10000
    dt = 1e-3
    simulate(net, 0.01, x0=x0, record_dt=1.0)  # compile and warm up
    fast_rounds = _rounds_of(lambda: simulate(net, steps * dt, x0=x0, dt=dt, record_dt=1.0))
    fast_s = statistics.median(fast_rounds)
    fast = n_networks * 6 * steps / fast_s

    def reference() -> np.ndarray:
        x = x0
        for _ in range(steps):
            x = oscillator.step(x, net.weights, net.params, dt)
        return x

    x = x0
    for _ in range(50):  # warm up
        x = oscillator.step(x, net.weights, net.params, dt)
    ref_rounds = _rounds_of(reference)
    ref_s = statistics.median(ref_rounds)
    slow = n_networks * 6 * steps / ref_s
    # the two compute the same thing: final states agree to rounding
    agree = float(np.max(np.abs(simulate(net, steps * dt, x0=x0, dt=dt, record_dt=1.0).final_state - reference())))
    return {
        "oscillators": n_networks * 6,
        "steps": steps,
        "method": "euler",
        "compiled_osc_steps_per_s": fast,
        "numpy_reference_osc_steps_per_s": slow,
        "compiled_s": fast_s,
        "numpy_reference_s": ref_s,
        "compiled_rounds_s": fast_rounds,
        "numpy_reference_rounds_s": ref_rounds,
        "max_state_difference": agree,
        "speedup": fast / slow,
        "goal_osc_steps_per_s": 1e8,
    }


def bench_single(quick: bool) -> dict:
    net = gait_network("tripod")
    x = THESIS_INITIAL_STATE.copy()
    n = 20000 if quick else 100000
    for _ in range(1000):
        x = net.step(x)
    samples = []
    for _ in range(n):
        t0 = time.perf_counter_ns()
        x = net.step(x)
        samples.append(time.perf_counter_ns() - t0)
    raw = []
    f = np.zeros((6, 2))
    for _ in range(n):
        t0 = time.perf_counter_ns()
        x = kernels.step_single(x, net._w, net.rows, f, 1e-3, False)
        raw.append(time.perf_counter_ns() - t0)
    from hexcpg.cpg import oscillator

    xr = x.copy()
    for _ in range(1000):  # warm up
        xr = oscillator.step(xr, net.weights, net.params, 1e-3)
    ref = []
    for _ in range(n // 10):
        t0 = time.perf_counter_ns()
        xr = oscillator.step(xr, net.weights, net.params, 1e-3)
        ref.append(time.perf_counter_ns() - t0)
    p = _plain_params(net)
    W, xl = net.weights.tolist(), x.tolist()
    base = []
    for _ in range(n // 10):
        t0 = time.perf_counter_ns()
        xl = python_loop_step(xl, W, p, 1e-3)
        base.append(time.perf_counter_ns() - t0)
    med = statistics.median(samples) / 1e3
    return {
        "network_step_median_us": med,
        "network_step_p99_us": float(np.percentile(samples, 99)) / 1e3,
        "kernel_only_median_us": statistics.median(raw) / 1e3,
        "numpy_reference_median_us": statistics.median(ref) / 1e3,
        "python_loop_median_us": statistics.median(base) / 1e3,
        # the baseline is the faster of the two simple alternatives (at 6 oscillators numpy's
        # per-call overhead can lose to plain Python)
        "baseline": "numpy reference" if statistics.median(ref) <= statistics.median(base) else "plain Python loop",
        "speedup": min(statistics.median(ref), statistics.median(base)) / statistics.median(samples),
        "goal_median_us": 10.0,
    }


def bench_tick(quick: bool) -> dict:
    """One full 100 Hz control tick: the controller's step (touch, feedback, 10 CPG substeps,
    mapping and tracking of six legs), the walker's pure tick, and the numpy reference."""
    from hexcpg.locomotion.config import WalkConfig
    from hexcpg.locomotion.controller import Controller, Observation
    from hexcpg.locomotion.walker import make_walker

    out = {}
    n = 5000 if quick else 20000
    for law in ("pinv", "thesis", "dls"):
        walker, state = make_walker("tripod", law=law)
        s = state
        for _ in range(200):  # compile and warm up
            s, _ = walker.tick(s)
        pure = []
        for _ in range(n):
            t0 = time.perf_counter_ns()
            s, _ = walker.tick(s)
            pure.append(time.perf_counter_ns() - t0)
        ctl = Controller(WalkConfig(law=law, duration_s=1e6), None)
        obs = Observation(0.0, q=ctl.q_stand.copy(), load=np.full((6, 4), 0.05), rpy=np.array([0.01, -0.01, 0.0]))
        for _ in range(200):
            ctl.step(obs)
        rounds = []  # three rounds: the median of their medians, their range beside it (the baseline alike)
        for _ in range(3):
            fast = []
            for _ in range(n // 3):
                t0 = time.perf_counter_ns()
                ctl.step(obs)
                fast.append(time.perf_counter_ns() - t0)
            rounds.append(fast)
        fast_medians = sorted(statistics.median(r) / 1e3 for r in rounds)
        fast = sorted(rounds, key=statistics.median)[1]  # the median round
        ref_rounds = []
        for _ in range(3):
            s = state
            slow = []
            for _ in range(n // 60):
                t0 = time.perf_counter_ns()
                s, _ = walker.tick_reference(s)
                slow.append(time.perf_counter_ns() - t0)
            ref_rounds.append(slow)
        slow_medians = sorted(statistics.median(r) / 1e3 for r in ref_rounds)
        slow = sorted(ref_rounds, key=statistics.median)[1]
        med, base = statistics.median(fast) / 1e3, statistics.median(slow) / 1e3
        out[law] = {
            "controller_step_median_us": med,
            "controller_step_p99_us": float(np.percentile(fast, 99)) / 1e3,
            "controller_step_round_medians_us": fast_medians,
            "reference_round_medians_us": slow_medians,
            "walker_tick_median_us": statistics.median(pure) / 1e3,
            "reference_median_us": base,
            "speedup": base / med,
            "budget_ratio_100hz": 1e4 / med,
        }
    out["goal_median_us"] = 10.0  # Controller.step (issue 29; it was 20)
    return out


def bench_sim(quick: bool) -> dict:
    """Realtime factor of the default tripod in MuJoCo, flat ground, controller in the loop
    (``simulate_walk``: the one loop, with the ground-truth observer), against the physics
    alone in the same run: the same model and 5 ms step (a) replaying the very commands the
    loop sent, and (b) holding the stand (the baseline the issue quotes)."""
    import mujoco

    from hexcpg.locomotion.config import WalkConfig
    from hexcpg.robot import load_robot
    from hexcpg.sim.run import SimConfig, scene, simulate_walk

    duration = 10.0 if quick else 30.0
    simulate_walk(SimConfig.of(duration_s=1.0))  # load the compiled kernels
    robot = load_robot()
    runs, replays, helds = [], [], []
    # Three rounds, each the loop's walk and the physics alone on its commands, and each round's
    # ratio: the shared host's speed changes between spells of seconds (a run that
    # timed the three walks, then the three replays, gave 0.57 and, a minute later, 0.96)
    # (the middle round times the physics first, on the first walk's commands: the walk is the same
    # each time, and an order's bias cancels)
    for k in range(3):
        if k != 1:
            runs.append(simulate_walk(SimConfig.of(duration_s=duration)))
        q_cmd = runs[0].log.q_cmd
        for mode in ("replay", "held"):
            be, _ = scene(robot, SimConfig(walk=WalkConfig(duration_s=duration)))
            be.start(q_cmd[0])
            ctrl, act = be.data.ctrl, be._act
            t0 = time.perf_counter()
            if mode == "replay":
                for q in q_cmd:
                    ctrl[act] = q.ravel()
                    be.step()
                replays.append(time.perf_counter() - t0)
            else:
                for _ in range(len(q_cmd)):
                    be.step()
                helds.append(time.perf_counter() - t0)
        if k == 1:
            runs.append(simulate_walk(SimConfig.of(duration_s=duration)))
    sim_s = len(q_cmd) * 0.01
    rtf = statistics.median(r.realtime_factor for r in runs)
    share = statistics.median(r.controller_share for r in runs)
    replay, held = statistics.median(replays), statistics.median(helds)
    ratios = [r.realtime_factor / (sim_s / v) for r, v in zip(runs, replays)]
    ratios_held = [r.realtime_factor / (sim_s / v) for r, v in zip(runs, helds)]
    return {
        "sim_s": duration,
        "realtime_factor": rtf,
        "controller_share": share,
        "physics_replay_realtime_factor": sim_s / replay,
        "physics_held_realtime_factor": sim_s / held,
        "realtime_factor_rounds": [r.realtime_factor for r in runs],
        "physics_replay_realtime_factor_rounds": [sim_s / v for v in replays],
        "ratio_to_physics_replay": statistics.median(ratios),
        "ratio_to_physics_replay_rounds": ratios,
        "ratio_to_physics_held": statistics.median(ratios_held),
        "speed_mps": runs[0].speed_mps,
        "goal_ratio": 0.75,
        "mujoco": mujoco.__version__,
    }


def bench_bus(quick: bool) -> dict:
    """The servo bus, measured against the emulator's timing model (real SDK, real bytes).

    Per tick: one SYNC_WRITE of 24 goals, six joint-1 load reads and four round-robin
    position reads, as the robot runner does. The theoretical limit counts only the
    bytes on the wire (10 bits each) with a zero return delay.
    """
    from hexcpg.hardware.backend import DynamixelBackend
    from hexcpg.hardware.driver import DynamixelBus
    from hexcpg.hardware.emulator import Emulator, EmulatorClock
    from hexcpg.hardware.wire_time import packet_time_s, status_time_s
    from hexcpg.io.loop import run
    from hexcpg.locomotion.config import WalkConfig
    from hexcpg.locomotion.controller import Controller
    from hexcpg.robot import load_robot

    robot = load_robot()
    out = {}
    sync_bytes = 8 + 3 * 24  # FF FF FE LEN 83 ADDR 2 [ID L H] x 24 CHK
    read_bytes, status_bytes = 8, 8  # READ of 2 bytes, and its status
    for baud, positions in ((1_000_000, 4), (230400, 1)):
        per_read = packet_time_s(read_bytes, baud) + status_time_s(status_bytes, baud, 0)
        t_cmd_loads = packet_time_s(sync_bytes, baud) + 6 * per_read
        t_tick = t_cmd_loads + positions * per_read
        res = {
            "positions_per_tick": positions,
            "theory_cmd_and_loads_hz": 1.0 / t_cmd_loads,
            "theory_runner_tick_hz": 1.0 / t_tick,
        }
        best = None
        for rate in (400, 350, 300, 250, 200, 150, 125, 110, 100, 90, 80, 70, 60):
            controller = Controller(WalkConfig(control_hz=rate), robot)
            with Emulator(baud=baud, relayed=baud != 1_000_000) as emu:
                bus = DynamixelBus(emu.device, robot, baud=baud, latency_ms=60.0)  # CPU stalls are not bus time
                try:
                    backend = DynamixelBackend(
                        bus, robot, controller.dt, clock=EmulatorClock(emu), positions_per_tick=positions
                    )
                    rep = run(backend, controller, 1.0 if quick else 3.0)
                finally:
                    bus.close()
                res[f"overruns_at_{rate}_hz"] = rep.overruns
            if rep.overruns == 0 and not rep.held and best is None:
                best = rate
                res["measured_tick_ms_max"] = max(rep.tick_ms)
                res["measured_tick_ms_mean"] = float(np.mean(rep.tick_ms))
        res["highest_sustained_hz"] = best
        res["ratio_to_theory"] = (best or 0) / res["theory_runner_tick_hz"]
        res["mean_tick_ratio_to_theory"] = t_tick * 1e3 / res.get("measured_tick_ms_mean", np.inf)
        out[str(baud)] = res
    return out


CORE = {
    "batch": bench_batch,
    "single_step": bench_single,
    "control_tick": bench_tick,
    "sim": bench_sim,
    "bus": bench_bus,
}


def _extra_modules() -> list:
    from report import extra_modules  # benchmarks/report.py

    return extra_modules()


def sections() -> dict:
    """Every benchmark section: the core ones above plus each ``benchmarks/bench_*.py`` module,
    which defines ``NAME``, ``run(quick) -> dict`` and ``rows(result) -> list`` (see report.py)."""
    found = dict(CORE)
    for mod in _extra_modules():
        found[mod.NAME] = mod.run
    return found


def measure(res: dict, chosen: dict, quick: bool, libraries: dict) -> dict:
    """Run each of ``chosen`` (name -> ``run(quick)``) into ``res`` with its own provenance record;
    every other section of ``res``, figures and provenance, stays as it was."""
    import provenance  # benchmarks/provenance.py

    res.pop("machine", None)  # the one machine block of old runs: now each section has its own provenance
    res.setdefault("provenance", {})
    for name, fn in chosen.items():
        before = provenance.start()
        res[name] = fn(quick)
        res["provenance"][name] = provenance.record(before, quick, libraries.get(name, ()))
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument(
        "--only",
        default="",
        help="comma-separated sections to run; the others keep their last results in results.json",
    )
    args = ap.parse_args()
    from hexcpg.sim.video import ensure_offscreen_gl

    ensure_offscreen_gl()  # before mujoco is imported: the video section renders offscreen
    avail = sections()
    libraries = {mod.NAME: tuple(getattr(mod, "LIBRARIES", ())) for mod in _extra_modules()}
    chosen = [s for s in args.only.split(",") if s] or list(avail)
    unknown = [s for s in chosen if s not in avail]
    if unknown:
        ap.error(f"unknown section(s) {', '.join(unknown)}; allowed: {', '.join(avail)}")
    out = Path(__file__).with_name("results.json")
    res = json.loads(out.read_text()) if args.only and out.exists() else {}
    measure(res, {name: avail[name] for name in chosen}, args.quick, libraries)
    tmp = out.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(res, indent=2))
    os.replace(tmp, out)
    from doc_figures import write_docs  # benchmarks/doc_figures.py: the figures the other docs quote
    from report import write_performance_md  # benchmarks/report.py: docs/performance.md from the results

    print(write_performance_md(out))
    for doc in write_docs(out):
        print(f"re-rendered its figures: {doc}")


if __name__ == "__main__":
    main()
