"""docs/performance.md, generated from benchmarks/results.json (so the two never disagree).

``python benchmarks/report.py`` rewrites the page from the last results; ``benchmarks/run.py``
calls it after every run.
"""

from __future__ import annotations

import importlib
import json
import os
import sys
import tempfile
from pathlib import Path

DOC = Path(__file__).resolve().parents[1] / "docs" / "performance.md"


def extra_modules() -> list:
    """The section modules ``benchmarks/bench_*.py``, sorted by file name. Each defines ``NAME``,
    ``run(quick: bool) -> dict`` and ``rows(result: dict) -> list[tuple[str, str, str, str, str]]``
    (benchmark, hexcpg, baseline, ratio, goal), and may define ``notes(result) -> str``."""
    here = Path(__file__).resolve().parent
    if str(here) not in sys.path:
        sys.path.insert(0, str(here))
    return [importlib.import_module(f.stem) for f in sorted(here.glob("bench_*.py"))]


def _g(x: float, digits: int = 3) -> str:
    return f"{x:.{digits}g}"


def _load(x: float | None) -> str:
    return "not recorded" if x is None else f"{x:.1f}"


def provenance_table(res: dict) -> str:
    """One row a section: where, when and on what its figures were measured."""
    lines = [
        "| section | measured | commit | cores allowed | load average before / after | libraries |",
        "|---------|----------|--------|---------------|-----------------------------|-----------|",
    ]
    for name, p in res.get("provenance", {}).items():
        if name not in res:
            continue
        when = p["date"] + (f" {p['time_utc']} UTC" if p.get("time_utc") else "") + (" (--quick)" if p["quick"] else "")
        commit = p["commit"] + (" + uncommitted changes" if p.get("uncommitted_changes") else "")
        if p.get("backfilled"):
            commit += " (recorded in; from git history)"
        libs = ", ".join(f"{k} {v}" for k, v in p["libraries"].items())
        load = f"{_load(p['load_average_before'])} / {_load(p['load_average_after'])}"
        lines.append(f"| {name} | {when} | {commit} | {p['cores_allowed']} | {load} | {libs} |")
    return "\n".join(lines)


def _met(ok: bool) -> str:
    return " (met)" if ok else " (not met)"


def _how(sec: dict, key: str) -> str:
    return "median of 3 rounds" if key in sec else "best of 3, measured before the rounds were kept"


def _span(sec: dict, key: str, work: float) -> str:
    """`` (lo-hi)`` of a rate over a section's timed rounds ``key`` (s each, ``work`` done a round)."""
    if key not in sec:
        return ""
    rates = sorted(work / t for t in sec[key])
    return f" ({_g(rates[0])}-{_g(rates[-1])})"


def render(res: dict) -> str:
    b, s, t, sim, bus = (
        res["batch"],
        res["single_step"],
        res["control_tick"],
        res["sim"],
        res["bus"],
    )
    work = b["oscillators"] * b["steps"]  # oscillator-steps a round
    rows = [
        (
            f"batch Euler, 1000 tripod networks = 6,000 oscillators, {b['steps']:,} steps",
            f"{_g(b['compiled_osc_steps_per_s'])} oscillator-steps/s{_span(b, 'compiled_rounds_s', work)}",
            f"the numpy reference `oscillator.step` on the same 1000 networks ({_how(b, 'compiled_rounds_s')}, "
            f"warmed up): {_g(b['numpy_reference_osc_steps_per_s'])}{_span(b, 'numpy_reference_rounds_s', work)}",
            f"{b['speedup']:.0f}x",
            f">= {_g(b['goal_osc_steps_per_s'])} oscillator-steps/s"
            + (" (met)" if b["compiled_osc_steps_per_s"] >= b["goal_osc_steps_per_s"] else " (not met)")
            + "; the old >= 100x was against a pure-Python loop, not this baseline",
        ),
        (
            "one 6-oscillator network step (`CPGNetwork.step`, Euler)",
            f"{s['network_step_median_us']:.2f} us median (p99 {s['network_step_p99_us']:.2f} us; compiled kernel "
            f"alone {s['kernel_only_median_us']:.2f} us)",
            f"the faster simple alternative, here the {s['baseline']}: the numpy reference `oscillator.step` "
            f"{s['numpy_reference_median_us']:.1f} us, the plain Python loop {s['python_loop_median_us']:.1f} us",
            f"{s['speedup']:.1f}x",
            f"<= {s['goal_median_us']:g} us median" + _met(s["network_step_median_us"] <= s["goal_median_us"]),
        ),
    ]
    p = t["pinv"]
    rows.append(
        (
            "one 100 Hz control tick of the controller (`Controller.step`, pinv law): touch detection, "
            "attitude and heading feedback, 10 CPG substeps of 1 ms, mapping and tracking of six legs",
            f"{p['controller_step_median_us']:.1f} us median, "
            + (
                "the median of 3 rounds' medians "
                f"({min(p['controller_step_round_medians_us']):.1f}-{max(p['controller_step_round_medians_us']):.1f}) "
                if "controller_step_round_medians_us" in p
                else "best of 3 rounds (measured before the rounds were kept) "
            )
            + f"(p99 {p['controller_step_p99_us']:.1f} us): "
            f"{p['budget_ratio_100hz']:.0f}x inside the 10 ms budget; the walker's pure tick alone "
            f"(`Walker.tick`) {p['walker_tick_median_us']:.1f} us",
            f"the numpy reference `Walker.tick_reference`: {p['reference_median_us']:.0f} us",
            f"{p['speedup']:.0f}x",
            f"<= {t['goal_median_us']:g} us median" + _met(p["controller_step_median_us"] <= t["goal_median_us"]),
        )
    )
    rows.append(
        (
            "the same controller step, thesis law / DLS",
            f"{t['thesis']['controller_step_median_us']:.1f} / {t['dls']['controller_step_median_us']:.1f} us",
            f"{t['thesis']['reference_median_us']:.0f} / {t['dls']['reference_median_us']:.0f} us",
            f"{t['thesis']['speedup']:.0f}x / {t['dls']['speedup']:.0f}x",
            f"<= {t['goal_median_us']:g} us"
            + _met(max(t[law]["controller_step_median_us"] for law in ("thesis", "dls")) <= t["goal_median_us"]),
        )
    )
    rows.append(
        (
            f"the default tripod walking in MuJoCo, flat ground, the one loop with the controller, sensors and "
            f"ground-truth observer (`simulate_walk`, {sim['sim_s']:g} s, median of 3)",
            f"{sim['realtime_factor']:.0f}x realtime"
            + (
                f" ({min(sim['realtime_factor_rounds']):.0f}-{max(sim['realtime_factor_rounds']):.0f})"
                if "realtime_factor_rounds" in sim
                else ""
            )
            + "; the work outside the physics (read, controller, "
            f"command, observers) is {100 * sim['controller_share']:.0f} % of the loop",
            "the physics alone, same model and 5 ms step, replaying the loop's own commands"
            + (
                f" (median of 3): {sim['physics_replay_realtime_factor']:.0f}x "
                f"({min(sim['physics_replay_realtime_factor_rounds']):.0f}-"
                f"{max(sim['physics_replay_realtime_factor_rounds']):.0f})"
                if "physics_replay_realtime_factor_rounds" in sim
                else f" (best of 3, measured before the rounds were kept): {sim['physics_replay_realtime_factor']:.0f}x"
            )
            + f" (holding the stand: {sim['physics_held_realtime_factor']:.0f}x)",
            f"{sim['ratio_to_physics_replay']:.2f}"
            + (
                f" ({min(sim['ratio_to_physics_replay_rounds']):.2f}-{max(sim['ratio_to_physics_replay_rounds']):.2f}:"
                " each round's walk against its own replay)"
                if "ratio_to_physics_replay_rounds" in sim
                else ""
            )
            + f" ({sim['ratio_to_physics_held']:.2f} against the stand)",
            f">= {sim['goal_ratio']:g}"
            + (" (met)" if sim["ratio_to_physics_replay"] >= sim["goal_ratio"] else " (not met)"),
        )
    )
    for baud, r in bus.items():
        rows.append(
            (
                f"servo bus at {int(baud)} bps against the emulator's timing model (real dynamixel-sdk, real "
                f"bytes): per tick one 24-goal SYNC_WRITE, six joint-1 load reads and {r['positions_per_tick']} "
                "round-robin position reads",
                f"{r['highest_sustained_hz']} Hz sustained with no overrun "
                f"(mean tick {r.get('measured_tick_ms_mean', float('nan')):.2f} ms)",
                f"the wire's limit from packet sizes: {r['theory_runner_tick_hz']:.0f} Hz",
                f"{r['ratio_to_theory']:.2f}",
                "the highest sustainable rate",
            )
        )
    notes = []
    for mod in extra_modules():
        if mod.NAME in res:
            rows += mod.rows(res[mod.NAME])
            if hasattr(mod, "notes"):
                notes.append(mod.notes(res[mod.NAME]))
    table = [
        "| benchmark | hexcpg | baseline in the same run | ratio | goal |",
        "|-----------|--------|--------------------------|-------|------|",
    ]
    table += ["| " + " | ".join(r) + " |" for r in rows]
    return f"""# Performance

Generated by `benchmarks/report.py` from `benchmarks/results.json`; do not edit by hand.
Run: `python benchmarks/run.py --only SECTION` (SECTION one of the names in the provenance
table below). Every figure is a ratio against a baseline measured in the same run, with the absolute
numbers beside it; every time is wall-clock time (`time.perf_counter`), except the bus rows,
which count what crosses the emulated wire on the emulator's bus clock.

Each section was measured on its own date, commit and libraries (`benchmarks/provenance.py`):

{provenance_table(res)}

This machine is shared: timings of the same code vary by 20-50 % from run to run, so
compare the ratios, which are measured in the same run.

{chr(10).join(table)}

The MuJoCo row's honest baseline is the physics doing the same work: the same model and
step driven by the commands the loop itself sent (a walking robot has more contacts to
solve than a standing one, so holding the stand is cheaper physics). The loop pays for
the servo and IMU readings, the controller, the commands and the ground-truth record on
top of it; the controller's share of it is the `Controller.step` row.

`hexcpg sim --json` reports the same realtime factor: it is the one loop's own measurement
(ticks x dt over the loop's wall time, after the compiled kernels are loaded).
{"".join(chr(10) + n for n in notes)}"""


def write_performance_md(results: Path, doc: Path = DOC) -> str:
    """Render ``results`` into ``doc`` atomically; returns the page."""
    text = render(json.loads(Path(results).read_text()))
    fd, tmp = tempfile.mkstemp(dir=doc.parent, prefix=".performance.", suffix=".md")
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.replace(tmp, doc)
    return text


if __name__ == "__main__":
    print(write_performance_md(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).with_name("results.json")))
