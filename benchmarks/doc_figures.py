"""The benchmark figures quoted in the docs, rendered from the results (so a page never says
what ``benchmarks/results.json`` or ``benchmarks/sim_scenarios.json`` does not hold).

A doc marks each rendered span ``<!-- fig NAME -->...<!-- /fig -->`` (it may sit inside a
table cell); :data:`RENDER` maps NAME to a function of (results, scenarios) giving the span's
text. ``python benchmarks/doc_figures.py`` rewrites every span of :data:`DOCS`;
``benchmarks/run.py`` does so after each run. ``tests/test_performance_page.py`` checks every
doc is its own rendering and that a planted change to a figure changes it.

Every figure is a median over its rounds with the range beside it, and a goal that is not met
says so.
"""

from __future__ import annotations

import json
import os
import re
import statistics
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results.json"
SCENARIOS = ROOT / "benchmarks" / "sim_scenarios.json"
DOCS = ("docs/thesis-notes.md", "src/hexcpg/data/thesis-notes.md", "docs/bus.md", "docs/optimize.md")
SPAN = re.compile(r"<!-- fig (?P<name>[\w-]+) -->(?P<body>.*?)<!-- /fig -->", re.S)
P2_GOAL_WIRE_SHARE = 0.9  # bench_bus_wire.GOAL_WIRE_SHARE: hexcpg >= 0.9 of the wire's limit


def _met(ok: bool) -> str:
    return "met" if ok else "not met"


def _med_range(values: list[float], fmt: str = ".0f") -> str:
    """``median (min-max)`` of ``values``."""
    return f"{statistics.median(values):{fmt}} ({min(values):{fmt}}-{max(values):{fmt}})"


def _rates(bus: dict) -> list[int]:
    return sorted(int(k.split("_")[2]) for k in bus if k.startswith("overruns_at_"))


def _bus_line(r: dict, baud: str) -> str:
    best = r["highest_sustained_hz"]
    above = [f for f in _rates(r) if f > best]
    nxt = f"; {above[0]} Hz overran {r[f'overruns_at_{above[0]}_hz']} times" if above else ""
    return (
        f"{best} Hz sustained with no overrun in 3 s{nxt}, {r['ratio_to_theory']:.2f} of the "
        f"{r['theory_runner_tick_hz']:.0f} Hz limit from packet sizes (mean tick {r['measured_tick_ms_mean']:.2f} ms, "
        f"longest {r['measured_tick_ms_max']:.2f} ms)"
    )


def bus_h2(res: dict, _: dict) -> str:
    """thesis-notes H2: the robot backend's rates on the emulator's bus clock (the ``bus`` section)."""
    fast, slow = res["bus"]["1000000"], res["bus"]["230400"]
    at100 = slow["overruns_at_100_hz"]
    fits = "fits" if at100 == 0 else f"does not fit ({at100} overruns in 3 s at 100 Hz)"
    return (
        f"At 1 Mbps, four position reads a tick: {_bus_line(fast, '1000000')}. Over a 230400 bps link, one "
        f"position read a tick: {_bus_line(slow, '230400')}, so the thesis's 100 Hz loop {fits} "
        f"(`python benchmarks/run.py --only bus`, {res['provenance']['bus']['date']}; the emulator's bus clock, "
        "not the wall clock: issue 16)"
    )


def bus_230400(res: dict, _: dict) -> str:
    """docs/bus.md: what the bus clock measured at 230400 bps, beside the packet-size plan."""
    r = res["bus"]["230400"]
    at100 = r["overruns_at_100_hz"]
    verdict = "fits" if at100 == 0 else f"does not fit: {at100} overruns in 3 s at 100 Hz"
    return (
        f"On the emulator's bus clock (`python benchmarks/run.py --only bus`, {res['provenance']['bus']['date']}), "
        f"the robot backend with one position READ a tick at 230400 bps sustains {r['highest_sustained_hz']} Hz "
        f"(mean tick {r['measured_tick_ms_mean']:.2f} ms, longest {r['measured_tick_ms_max']:.2f} ms): the "
        f"packet-size plan is an upper bound, and the thesis's 100 Hz loop {verdict}"
    )


def touch_p3(_: dict, sc: dict) -> str:
    """thesis-notes P3: the joint-1 detector's balanced accuracy (sim_scenarios.json)."""
    acc = {k: v["touch_accuracy"]["joint1_direction"] for k, v in sc.items() if "touch_accuracy" in v}
    slopes = [acc[f"{d}/none"] for d in ("uphill", "downhill", "across")]
    return (
        f"**{acc['flat/tripod']:.3f} / {acc['flat/quadruped']:.3f} / {acc['flat/wave']:.3f}** (tripod / "
        f"quadruped / wave, 60 s flat), {acc['rough/none']:.3f} on 2 cm bumps, {min(slopes):.2f}-{max(slopes):.2f} "
        "on 10 deg slopes without attitude control (uphill, downhill, across)"
    )


def touch_p4(_: dict, sc: dict) -> str:
    """thesis-notes P4: the joint-2 load threshold's balanced accuracy."""
    a = [sc[f"flat/{g}"]["touch_accuracy"]["joint2_load"] for g in ("tripod", "quadruped", "wave")]
    return "balanced accuracy " + " / ".join(f"{v:.2f}" for v in a)


def tilt_p6(_: dict, sc: dict) -> str:
    """thesis-notes P6: the body's tilt on 10 deg slopes with and without attitude control."""
    up, upn = sc["uphill/attitude"], sc["uphill/none"]
    dn, dnn = sc["downhill/attitude"], sc["downhill/none"]
    ac, acn = sc["across/attitude"], sc["across/none"]
    return (
        f"uphill **{up['pitch_max_deg']:.2f} deg** (without: pitch RMS {upn['pitch_rms_deg']:.1f}, max "
        f"{upn['pitch_max_deg']:.1f} deg), downhill **{dn['pitch_max_deg']:.2f} deg** (without: "
        f"{dnn['pitch_rms_deg']:.1f} / {dnn['pitch_max_deg']:.1f}), across **{ac['roll_max_deg']:.2f} deg** roll "
        f"(without: {acn['roll_max_deg']:.1f} deg)"
    )


def speed_p7(_: dict, sc: dict) -> str:
    """thesis-notes P7: speeds on 10 deg slopes against flat ground."""
    flat = sc["flat/tripod"]["speed_mps"]

    def rel(name: str) -> str:
        v = sc[name]["speed_mps"]
        return f"{v:.4f} ({100 * v / flat:.0f} %)"

    fell = [k for k in ("uphill/attitude", "downhill/attitude", "across/attitude") if sc[k]["fell"]]
    return (
        f"Speed relative to flat ground ({flat:.4f} m/s), with attitude control: uphill **{rel('uphill/attitude')}**, "
        f"downhill {rel('downhill/attitude')}, across {rel('across/attitude')}; "
        + ("none fell" if not fell else f"fell: {', '.join(fell)}")
        + f" in {sc['uphill/attitude']['duration_s']:.0f} s. Without it, uphill manages only {rel('uphill/none')}"
    )


def _p2_rows(res: dict) -> list[tuple[str, dict]]:
    p2 = res["bus_wire"]["protocol2"]
    return [(k, v) for k, v in p2.items() if isinstance(v, dict) and "rates_hz" in v]


def p2_table(res: dict, _: dict) -> str:
    """docs/bus.md: Protocol 2.0's rates, medians of the rounds with their ranges."""
    p2 = res["bus_wire"]["protocol2"]
    prov = res["provenance"]["bus_wire"]
    lines = [
        "",
        f"Measured on the wall clock (`python benchmarks/run.py --only bus_wire`, its `protocol2` rows: "
        "hexcpg's `DynamixelBus` on Protocol 2.0 and the raw SDK's `GroupSyncWrite` + `GroupSyncRead` of the "
        "same packets "
        f"take turns on one `hexcpg emulate --robot {p2['robot']}`, {p2['rounds']} rounds of {p2['round_s']:g} s, "
        f"each the median tick; the median of the rounds, their range in brackets), {prov['date']} "
        f"(load average {prov['load_average_before']:.1f} before the section, {prov['load_average_after']:.1f} "
        "after):",
        "",
        f"| bus | wire's limit | hexcpg | share of the wire (goal >= {P2_GOAL_WIRE_SHARE:g}) | raw dynamixel-sdk "
        "| hexcpg / SDK |",
        "|-----|--------------|--------|-------------------|-------------------|--------------|",
    ]
    for _, r in _p2_rows(res):
        h, s = r["rates_hz"]["hexcpg"], r["rates_hz"]["sdk"]
        share = statistics.median(h) / r["wire_limit_hz"]
        lines.append(
            f"| {r['baud'] / 1e6:g} Mbps, {r['latency_ms']:g} ms | {r['wire_limit_hz']:.0f} Hz "
            f"({r['bytes_per_tick']} bytes a tick) | {_med_range(h)} Hz "
            f"| {share:.3f}: {_met(share >= P2_GOAL_WIRE_SHARE)} "
            f"| {_med_range(s)} Hz | {statistics.median(h) / statistics.median(s):.2f} |"
        )
    return "\n".join(lines) + "\n"


def _opt_runs(scaling: dict, key: str) -> list[float]:
    return [run["rollouts_per_s"] for run in scaling["runs"][key]]


def optimize_scaling(res: dict, _: dict) -> str:
    """docs/optimize.md: 1 against 2 workers, medians of the rounds."""
    s = res["optimize"]["scaling"]
    prov = res["provenance"]["optimize"]
    one, two = _opt_runs(s, "one"), _opt_runs(s, "two")
    ratio = statistics.median(two) / statistics.median(one)
    return "\n".join(
        [
            "",
            "| workers | rollouts/s, median of the rounds (range) | waiting for a core | idle | ratio | goal |",
            "|---------|------------------------------------------|--------------------|------|-------|------|",
            f"| 1 | {_med_range(one, '.2f')} | {100 * s['runqueue_share']['1']:.2f} % | "
            f"{100 * s['idle_share']['1']:.1f} % | | |",
            f"| 2 | {_med_range(two, '.2f')} | {100 * s['runqueue_share']['2']:.1f} % | "
            f"{100 * s['idle_share']['2']:.1f} % | **{ratio:.2f}x** (paired rounds "
            f"{min(s['paired_ratios']):.2f}-{max(s['paired_ratios']):.2f}x) | >= 1.7x: {_met(ratio >= 1.7)} |",
            "",
            f"Measured {prov['date']} at commit {prov['commit']}, {s['rounds']} rounds of {s['candidates']} "
            f"candidates, at a load average of {s['load']:.1f} (each run's own load is in "
            "`benchmarks/results.json`).",
            "",
        ]
    )


def optimize_results(res: dict, _: dict) -> str:
    """docs/optimize.md: the two searches' held-out ratios."""
    sp, cot = res["optimize"]["speed"], res["optimize"]["cot"]
    return "\n".join(
        [
            "",
            "| objective | ratio, held out | goal | searched in | candidates that broke a constraint |",
            "|-----------|-----------------|------|-------------|------------------------------------|",
            f"| `speed` | **{sp['ratio']:.2f}x** speed | >= 1.3x: {_met(sp['ratio'] >= 1.3)} | {sp['wall_s']:.0f} s, "
            f"{sp['rollouts']} rollouts | {sp['infeasible']} of {sp['evaluations']} |",
            f"| `cot` | **{cot['ratio']:.2f}x** CoT at {cot['speed_ratio']:.2f}x speed | <= 0.8x at >= 1x speed: "
            f"{_met(cot['ratio'] <= 0.8 and cot['speed_ratio'] >= 1.0)} | {cot['wall_s']:.0f} s, {cot['rollouts']} "
            f"rollouts | {cot['infeasible']} of {cot['evaluations']} |",
            "",
        ]
    )


P1_BUSES = ("1000000_0ms", "1000000_1ms", "230400_0ms")
P1_GOAL_EMULATOR_RATIO = 1.2  # bench_bus_wire.GOAL_EMULATOR_RATIO: the emulator's reply <= 1.2x the wire


def _where(r: dict) -> str:
    return (f"{r['baud'] / 1e6:g} Mbps" if r["baud"] >= 1e6 else f"{r['baud']} bps") + f", {r['latency_ms']:g} ms"


def p1_table(res: dict, _: dict) -> str:
    """docs/bus.md: Protocol 1.0's rates on the wall clock, medians of the rounds with their ranges."""
    bw, prov = res["bus_wire"], res["provenance"]["bus_wire"]
    lines = [
        "",
        f"The run now in `benchmarks/results.json`, {prov['date']} at commit {prov['commit']} (load average "
        f"{prov['load_average_before']:.1f} before the section, {prov['load_average_after']:.1f} after; "
        f"{bw['rounds']} rounds of {bw['round_s']:g} s: the median of the rounds, their range in brackets). "
        '"Host" is the rate the host\'s floor leaves the traffic: its wire time plus, for each READ, what a '
        f"pty round trip with nothing behind it cost beyond the emulator's hop credit "
        f"({bw['pty_floor']['uncredited_us']:.0f} us of {bw['pty_floor']['rtt_us']:.0f} us in this run):",
        "",
        "| bus | the issue's traffic: wire / host | hexcpg | pypot `DxlIO` | raw dynamixel-sdk | hexcpg / pypot "
        "| swing plan: wire | hexcpg, swing plan |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for key in P1_BUSES:
        r = bw[key]
        rt, tr = r["rates_hz"], r["traffic"]
        lines.append(
            f"| {_where(r)} | {tr['same']['wire_limit_hz']:.0f} / {r['host_ceiling_hz']['same']:.0f} Hz "
            f"| {_med_range(rt['hexcpg_same'])} Hz ({r['share_of_wire']['same']:.2f} of the wire) "
            f"| {_med_range(rt['pypot'])} Hz | {_med_range(rt['sdk'])} Hz "
            f"| {statistics.median(rt['hexcpg_same']) / statistics.median(rt['pypot']):.2f} "
            f"| {tr['swing']['wire_limit_hz']:.0f} Hz | {_med_range(rt['hexcpg_swing'])} Hz "
            f"({r['share_of_wire']['swing']:.2f}) |"
        )
    e = bw["1000000_0ms"]["emulator_reply"]
    lines += [
        "",
        f"The emulator's raw READ round trip at 1 Mbps: {1e3 * e['median_ms']:.0f} us median against "
        f"{1e3 * e['wire_ms']:.0f} us on the wire (**{e['ratio']:.2f}x**, goal <= {P1_GOAL_EMULATOR_RATIO:g}x: "
        f"{_met(e['ratio'] <= P1_GOAL_EMULATOR_RATIO)}), its own processing "
        f"{1e3 * bw['1000000_0ms']['emulator_processing_median_ms']:.0f} us a status.",
        "",
    ]
    return "\n".join(lines)


def p1_driver_goal(res: dict, _: dict) -> str:
    """docs/bus.md: the driver against 0.9 of the wire, on the issue's traffic and the swing plan."""
    bw = res["bus_wire"]
    same = [bw[k]["share_of_wire"]["same"] for k in P1_BUSES]
    swing = [bw[k]["share_of_wire"]["swing"] for k in P1_BUSES]
    host = [bw[k]["share_of_host_ceiling"]["same"] for k in P1_BUSES]
    ok = min(same) >= P2_GOAL_WIRE_SHARE
    return (
        f"**Driver at 0.9 of the wire**: {_met(ok)}: "
        + ", ".join(f"{v:.2f}" for v in same)
        + " (1 Mbps, 1 ms adapter, 230400 bps) on the issue's traffic; "
        + ", ".join(f"{v:.2f}" for v in swing)
        + " on the swing plan (medians of the rounds). Against the rate the host's floor leaves: "
        + ", ".join(f"{v:.2f}" for v in host)
    )


def p1_emulator_goal(res: dict, _: dict) -> str:
    """docs/bus.md: the emulator's reply against 1.2x the wire."""
    r = res["bus_wire"]["1000000_0ms"]
    e = r["emulator_reply"]
    share = r["emulator_processing_median_ms"] / r["emulator_read_wire_ms"]
    return (
        f"**Emulator** (median reply <= {P1_GOAL_EMULATOR_RATIO:g}x the wire): **{e['ratio']:.2f}x** "
        f"({e['poll_ratio']:.2f}x with a polling probe): {_met(e['ratio'] <= P1_GOAL_EMULATOR_RATIO)}. Its "
        f"processing: **{100 * share:.0f} % of a READ's wire time** ({1e3 * r['emulator_processing_median_ms']:.0f} us)"
    )


def p1_pypot_goal(res: dict, _: dict) -> str:
    """docs/bus.md: hexcpg against pypot on the same traffic (medians of the rounds)."""
    bw = res["bus_wire"]
    same = [bw[k]["over_pypot"]["same"] for k in P1_BUSES]
    swing = [bw[k]["over_pypot"]["swing"] for k in P1_BUSES]
    return (
        f"**1.5x pypot**: {_met(min(same) >= 1.5)} on the same traffic ("
        + ", ".join(f"{v:.2f}" for v in same)
        + "x); the swing plan "
        + ", ".join(f"{v:.2f}" for v in swing)
        + "x"
    )


def p2_goal(res: dict, _: dict) -> str:
    """docs/bus.md: Protocol 2.0 against 0.9 of the wire, by the median of the rounds."""
    parts = []
    for _, r in _p2_rows(res):
        share = statistics.median(r["rates_hz"]["hexcpg"]) / r["wire_limit_hz"]
        parts.append(f"{share:.3f} at {_where(r)} ({_met(share >= P2_GOAL_WIRE_SHARE)})")
    return "**Protocol 2.0** (below), the median of the rounds against 0.9 of the wire: " + "; ".join(parts)


def _walk(p: dict) -> str:
    return (
        f"a {p['period']:.2f} s cycle, a {1e3 * p['step_length']:.0f} mm stroke, {1e3 * p['lift']:.1f} mm of lift, "
        f"duty factor {p['duty_factor']:.3f}, the stand's joint 2 turned {p['stand_femur']:+.3f} rad and joint 3 "
        f"{p['stand_tibia']:+.3f} rad, the coupling {p['coupling_scale']:.2f}x the designed inhibition with its peak "
        f"at {p['coupling_lag']:.3f} cycle and sharpness {p['coupling_sharpness']:.2f}, heading gain "
        f"{p['heading_gain']:.2f} /s"
    )


def optimize_best(res: dict, _: dict) -> str:
    """docs/optimize.md: the best walk of each search, held out against the default."""
    sp, cot = res["optimize"]["speed"], res["optimize"]["cot"]
    b, d = sp["holdout_best"], sp["holdout_baseline"]
    c, cd = cot["holdout_best"], cot["holdout_baseline"]
    clamp = "no" if b["torque_clamp_share"] == 0 else f"{100 * b['torque_clamp_share']:.2f} % of"
    return (
        f"The best speed walk, held out: {b['speed_mps']:.3f} m/s against the default's {d['speed_mps']:.3f} m/s, "
        f"peak torque {b['torque_max_nm']:.3f} N m against {d['torque_max_nm']:.3f}, {clamp} torque-clamp ticks; "
        f"{_walk(b['params'])}. The best CoT walk, held out: CoT {c['cost_of_transport']:.3f} at "
        f"{c['speed_mps']:.4f} m/s against the default's {cd['cost_of_transport']:.3f} at {cd['speed_mps']:.4f} m/s, "
        f"peak torque {c['torque_max_nm']:.2f} N m; {_walk(c['params'])}"
    )


RENDER: dict[str, Callable[[dict, dict], str]] = {
    "bus-h2": bus_h2,
    "bus-230400": bus_230400,
    "touch-p3": touch_p3,
    "touch-p4": touch_p4,
    "tilt-p6": tilt_p6,
    "speed-p7": speed_p7,
    "p2-table": p2_table,
    "p2-goal": p2_goal,
    "p1-table": p1_table,
    "p1-driver-goal": p1_driver_goal,
    "p1-emulator-goal": p1_emulator_goal,
    "p1-pypot-goal": p1_pypot_goal,
    "optimize-scaling": optimize_scaling,
    "optimize-results": optimize_results,
    "optimize-best": optimize_best,
}


def render_doc(text: str, results: dict, scenarios: dict) -> str:
    """``text`` with every span rendered from the results; an unknown name is an error."""

    def one(m: re.Match) -> str:
        name = m.group("name")
        if name not in RENDER:
            raise KeyError(f"<!-- fig {name} -->: no such figure; known: {', '.join(RENDER)}")
        return f"<!-- fig {name} -->{RENDER[name](results, scenarios)}<!-- /fig -->"

    return SPAN.sub(one, text)


def spans(text: str) -> list[str]:
    """The names of the rendered spans of a doc, in order."""
    return [m.group("name") for m in SPAN.finditer(text)]


def load(results: Path = RESULTS, scenarios: Path = SCENARIOS) -> tuple[dict, dict]:
    return json.loads(Path(results).read_text()), json.loads(Path(scenarios).read_text())


def write_docs(results: Path = RESULTS, scenarios: Path = SCENARIOS, root: Path = ROOT) -> list[str]:
    """Rewrite each doc's spans atomically; returns the docs that changed."""
    res, sc = load(results, scenarios)
    changed = []
    for rel in DOCS:
        path = root / rel
        old = path.read_text(encoding="utf-8")
        new = render_doc(old, res, sc)
        if new != old:
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(new)
            os.replace(tmp, path)
            changed.append(rel)
    return changed


if __name__ == "__main__":
    print("\n".join(write_docs(*(Path(a) for a in sys.argv[1:3]))) or "every doc already agrees with the results")
