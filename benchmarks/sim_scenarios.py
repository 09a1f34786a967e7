"""The physics measurements of docs/thesis-notes.md (P6-P10): flat, slopes, rough
terrain, transitions and the speed grid. ``python benchmarks/sim_scenarios.py`` (~2 min);
prints one line per scenario and writes ``benchmarks/sim_scenarios.json``."""

import json
import os
from pathlib import Path

from hexcpg.locomotion.config import parse_transitions
from hexcpg.sim.run import SimConfig, simulate_walk

OUT: dict = {}


def run(name: str, **kw) -> None:
    d = simulate_walk(SimConfig.of(**kw)).to_dict()
    OUT[name] = d
    shown = {
        k: (round(v, 4) if isinstance(v, float) else v)
        for k, v in d.items()
        if k not in ("duty_factor", "gait", "preset")
    }
    print(name, shown, flush=True)


def main() -> None:
    for g in ["tripod", "quadruped", "wave"]:
        run(f"flat/{g}", gait=g, duration_s=60)
    for name, spec in [("uphill", "slope:10:0"), ("downhill", "slope:10:180"), ("across", "slope:10:90")]:
        run(f"{name}/attitude", terrain=spec, duration_s=60, attitude_control=True)
        run(f"{name}/none", terrain=spec, duration_s=60)
    run("rough/none", terrain="rough:0.02", duration_s=60, seed=3)
    run("rough/touch", terrain="rough:0.02", duration_s=60, seed=3, touch_feedback=True)
    run("rough/attitude", terrain="rough:0.02", duration_s=60, seed=3, attitude_control=True)
    run("flat/touch", duration_s=60, touch_feedback=True)
    run("transitions", duration_s=40, schedule=parse_transitions("quadruped@10,wave@20,tripod@30"))
    for period in [2.0, 1.6, 1.2, 1.0, 0.9, 0.8]:
        for stroke in [0.07, 0.085, 0.1, 0.12]:
            run(f"speed/T{period}/r{stroke}", duration_s=20, period_s=period, step_length_m=stroke)
    fastest()
    out = Path(__file__).with_name("sim_scenarios.json")
    tmp = out.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(OUT, indent=1))
    os.replace(tmp, out)  # atomically
    from doc_figures import write_docs  # benchmarks/doc_figures.py: the notes' figures from it

    for doc in write_docs(scenarios=out):
        print(f"re-rendered its figures: {doc}")


def fastest() -> None:
    """The fastest tripods of the speed grid under three readings of "within the servo limits":
    the peak (clamped) torque below stall, which the clamp makes nearly always true; no joint-tick
    at the clamp; and no tick whose demanded (pre-clamp) torque passes stall."""
    from hexcpg.locomotion.touch import THESIS_STALL_TORQUE_NM as STALL

    grid = {k: v for k, v in OUT.items() if k.startswith("speed/") and not v["fell"]}
    tests = {
        "peak torque < stall": lambda d: d["torque_max_nm"] < STALL,
        "no tick at the clamp": lambda d: d["torque_clamp_share"] == 0.0,
        "demand p99 < stall": lambda d: d["torque_demand_p99_nm"] < STALL,
        "demand max < stall": lambda d: d["torque_demand_max_nm"] < STALL,
    }
    for name, ok in tests.items():
        k, d = max(((k, d) for k, d in grid.items() if ok(d)), key=lambda kd: kd[1]["speed_mps"])
        print(
            f"fastest with {name}: {k} {d['speed_mps']:.3f} m/s, peak {d['torque_max_nm']:.2f} N m, "
            f"clamp share {100 * d['torque_clamp_share']:.3f} %, demand max {d['torque_demand_max_nm']:.2f} "
            f"p99 {d['torque_demand_p99_nm']:.2f} N m",
            flush=True,
        )


if __name__ == "__main__":
    main()
