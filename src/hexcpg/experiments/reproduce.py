"""``hexcpg reproduce``: the thesis's results regenerated, checked, in one HTML report.

Every number in the report is computed in the run that writes it. Each section adds
figures (PNG files beside ``index.html``) and rows to the closing claim table: the
thesis's value, ours, whether they agree, and the note in ``docs/thesis-notes.md`` that
explains it (copied next to the report so the links work offline).
"""

from __future__ import annotations

import html
import re
import shutil
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from ..cpg.report import GaitReport
    from ..sim.run import SimConfig

SECTIONS = (
    "sweeps",
    "gaits",
    "mapping",
    "tracking",
    "slope",
    "stability",
    "transitions",
    "tuner",
    "touch",
    "rough",
    "claims",
)
NOTES = Path(__file__).resolve().parents[3] / "docs" / "thesis-notes.md"


@dataclass(frozen=True)
class Claim:
    """One row of the claim table."""

    claim: str
    thesis: str
    ours: str
    agree: bool
    note: str  # a row ID of docs/thesis-notes.md (e.g. "C4") or a section name


class Report:
    """Collects the HTML of the sections, the figures and the claims."""

    def __init__(self, out: Path, quick: bool):
        self.out, self.quick = out, quick
        self.parts: list[str] = []
        self.claims: list[Claim] = []
        self.figures: list[str] = []

    def section(self, key: str, title: str, text: str) -> None:
        self.parts.append(f'<h2 id="{key}">{html.escape(title)}</h2>\n<p>{text}</p>')

    def figure(self, name: str, caption: str) -> None:
        self.figures.append(name)
        self.parts.append(
            f'<figure><img src="{name}" alt="{html.escape(caption)}" style="max-width:100%">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>"
        )

    def table(self, header: Sequence[str], rows: Sequence[Sequence[object]]) -> None:
        head = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
        body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>" for r in rows)
        self.parts.append(f"<table><tr>{head}</tr>{body}</table>")

    def claim(self, claim: str, thesis: str, ours: str, agree: bool, note: str) -> None:
        self.claims.append(Claim(claim, thesis, ours, bool(agree), note))


def _fmt(v: float, unit: str = "", digits: int = 3) -> str:
    return f"{v:.{digits}g}{(' ' + unit) if unit else ''}"


def _sweeps(rep: Report) -> None:
    from ..cpg.sweep import THESIS_SWEEP_VALUES, check_thesis_trends, sweep
    from ..plotting import plot_sweep

    rep.section(
        "sweeps",
        "Ch. 3.2 and Figs. 3.2-3.6: one parameter at a time",
        "Table 5.1's oscillator (eq. 3.2), each parameter swept over the values of the thesis's figures.",
    )
    fig = {"u0": "3.2", "beta": "3.3", "w_fe": "3.4", "tau": "3.5", "tau_prime": "3.6"}
    for param, values in THESIS_SWEEP_VALUES.items():
        res = sweep(param, values, duration_s=15.0 if rep.quick else 30.0)
        name = f"sweep_{param}.png"
        plot_sweep(res.t, res.y, res.values, param, rep.out / name)
        rep.figure(name, f"Output of the CPG for several {param} (cf. Fig. {fig[param]})")
    checks = check_thesis_trends()
    rep.table(["section", "thesis", "measured", "holds"], [[c.section, c.claim, c.measured, c.holds] for c in checks])
    notes = {"3.2.1": "C4", "3.2.2": "C5", "3.2.3": "C6", "3.2.4": "C7", "3.2.5": "C7"}
    for c in checks:
        rep.claim(f"{c.section}: {c.claim}", c.claim, c.measured, c.holds, notes.get(c.section[:5], "C4"))


def _gaits(rep: Report) -> dict[tuple[str, str], GaitReport]:
    from ..cpg.gaits import GAIT_NAMES, gait_network, gait_spec
    from ..cpg.network import simulate
    from ..cpg.report import analyse_run, single_amplitude
    from ..cpg.theory import run_length_s
    from ..plotting import plot_network_output

    rep.section(
        "gaits",
        "Figs. 5.1-5.3: the gait networks (eqs. 5.1-5.3) and hexcpg's designed ones",
        "Each network from Table 5.1's initial state. The swing order and phases are measured from "
        "the outputs' upward zero crossings.",
    )
    fig = {"wave": "5.1", "quadruped": "5.2", "tripod": "5.3"}
    rows, reports = [], {}
    for preset in ("thesis", "default"):
        for gait in GAIT_NAMES:
            net = gait_network(gait, preset)
            tr = simulate(net, run_length_s(net.params, 15 if rep.quick else 30), record_dt=2e-3)
            r = analyse_run(tr, gait_spec(gait, preset), single_amplitude(net), gait, preset)
            reports[(gait, preset)] = r
            name = f"gait_{gait}_{preset}.png"
            plot_network_output(
                tr.t,
                tr.y,
                rep.out / name,
                f"Output of CPG network for {gait} gait ({preset})",
                last_s=min(tr.t[-1], 4 * r.period_s) if r.healthy else None,
            )
            rep.figure(name, f"{gait} gait, {preset} preset (cf. Fig. {fig[gait]})")
            rows.append(
                [
                    gait,
                    preset,
                    r.healthy,
                    _fmt(r.period_s, "s") if r.healthy else "-",
                    r.order_text() or "-",
                    r.intended,
                    r.matches_intended,
                ]
            )
    rep.table(["gait", "preset", "healthy", "period", "measured order", "intended", "matches"], rows)
    note = {"wave": "G2", "quadruped": "G4", "tripod": "G6"}
    for gait in GAIT_NAMES:
        r = reports[(gait, "thesis")]
        rep.claim(
            f"eq. {fig[gait]} gives the {gait} gait",
            r.intended,
            (r.order_text() or "-") if r.healthy else f"no gait: {r.reason}",
            r.matches_intended,
            note[gait],
        )
        d = reports[(gait, "default")]
        rep.claim(
            f"a {gait} gait with a 2 s cycle (Fig. 5.4)",
            "2 s",
            _fmt(d.period_s, "s"),
            abs(d.period_s - 2.0) < 0.02 and d.matches_intended,
            "C2",
        )
    return reports


def _mapping(rep: Report) -> None:
    from ..plotting import plot_mapping_cycle
    from .tracking_scenario import track_section_5_3

    res = track_section_5_3("pinv")
    lg = res.log
    rep.section(
        "mapping",
        "Figs. 5.4-5.6: one tripod cycle and its transformed foot trajectories",
        "The thesis's mapping (eqs. 4.2-4.3, Table 5.2: r = 70 mm, k_z = 0.05, beta = 0) applied to one "
        "2 s cycle of Table 5.1's oscillator, for leg L1.",
    )
    name = "mapping_cycle.png"
    plot_mapping_cycle(
        lg.t,
        lg.y,
        lg.target,
        lg.target[0],
        lg.swing,
        rep.out / name,
        leg=0,
        title="One tripod cycle of L1: CPG output, forward and lift targets (cf. Figs. 5.4-5.6)",
    )
    rep.figure(name, "CPG output, transformed y (forward) and z trajectories")
    swing_s = float(np.mean(lg.swing[:, 0])) * res.period_s
    lift = float(np.max(lg.target[:, 0, 2] - lg.target[0, 0, 2]))
    rep.claim(
        "one tripod cycle lasts 2 s (Fig. 5.4)", "2 s", _fmt(res.period_s, "s"), abs(res.period_s - 2) < 0.02, "C2"
    )
    rep.claim("the tripod's swing lasts 1 s (5.2)", "1 s", _fmt(swing_s, "s"), abs(swing_s - 1.0) < 0.05, "M1")
    rep.claim(
        "the lift rises in swing and is flat in retract (Fig. 5.6)",
        "> 0 in swing, 0 in retract",
        f"peak {1e3 * lift:.1f} mm",
        lift > 0 and np.allclose(lg.target[~lg.swing[:, 0], 0, 2], lg.target[0, 0, 2], atol=2e-3),
        "M3",
    )


def _tracking(rep: Report) -> None:
    from ..kinematics.dh import foot_position_leg
    from ..plotting import plot_tracking_log
    from .tracking_scenario import TABLE_5_4_FOOT_M, track_section_5_3

    rep.section(
        "tracking",
        "Figs. 5.7-5.11 and Tables 5.3-5.4: one leg tracking the cycle",
        "Differential-kinematics tracking of L1 (eq. 4.15 and the pseudo-inverse with feedforward), "
        "AX-12A limits on, 0.1 ms sample time.",
    )
    rows = []
    for law in ("thesis", "pinv"):
        res = track_section_5_3(law)
        lg = res.log
        name = f"tracking_{law}.png"
        plot_tracking_log(lg, rep.out / name, leg=0, title=f"Section 5.3, L1, {law} law")
        rep.figure(
            name, f"Tracking errors, joint velocities, joint angles and foot path, {law} law (cf. Figs. 5.8-5.11)"
        )
        q = lg.q[:, 0]
        dq = [float(q[np.argmax(np.abs(q[:, j] - q[0, j])), j] - q[0, j]) for j in range(4)]
        rows.append(
            [
                law,
                _fmt(res.converge_time_s, "s"),
                _fmt(1e3 * res.retract_error_max_m, "mm"),
                " / ".join(f"{v:+.2f}" for v in dq),
                res.saturated_ticks,
            ]
        )
        if law == "thesis":
            rep.claim(
                "the error converges within 0.3 s (Fig. 5.8)",
                "0.3 s",
                _fmt(res.converge_time_s, "s"),
                res.converge_time_s <= 0.3,
                "T1",
            )
            rep.claim(
                "retract error within +-0.5 mm (Fig. 5.8)",
                "0.5 mm",
                _fmt(1e3 * res.retract_error_max_m, "mm"),
                res.retract_error_max_m <= 5e-4,
                "T2",
            )
            rep.claim(
                "joint 3 stays at 0 (Fig. 5.10)",
                "0 rad",
                _fmt(res.joint3_max_abs_rad, "rad", 2),
                res.joint3_max_abs_rad <= 1e-3,
                "T4",
            )
            for j, (word, thesis_v) in enumerate(
                [
                    ("joint 1 up by 0.25 rad", 0.25),
                    ("joint 2 down by 0.2 rad", -0.2),
                    (None, None),
                    ("joint 4 up by 0.4 rad", 0.4),
                ]
            ):
                if word is None or thesis_v is None:
                    continue
                ours = dq[j]
                agree = np.sign(ours) == np.sign(thesis_v) and abs(abs(ours) - abs(thesis_v)) <= 0.5 * abs(thesis_v)
                rep.claim(f"in the cycle, {word} (Fig. 5.10)", f"{thesis_v:+.2f} rad", f"{ours:+.2f} rad", agree, "T6")
    rep.table(["law", "converges", "retract max |e|", "largest change of theta1..4 (rad)", "saturated ticks"], rows)
    printed = foot_position_leg(np.array([0.0, -np.pi / 2, 0.0, 0.0]))
    rep.claim(
        "Table 5.4: theta = [0, -pi/2, 0, 0] puts the foot at [0.129, 0, -0.188] m",
        str(list(TABLE_5_4_FOOT_M)),
        "[" + ", ".join(f"{v:.3f}" for v in printed) + "]",
        np.allclose(printed, TABLE_5_4_FOOT_M, atol=5e-3),
        "K3",
    )


def _slope(rep: Report) -> None:
    from ..plotting import plot_sim_log
    from ..sim.run import SimConfig, simulate_walk

    dur = 10.0 if rep.quick else 30.0
    rep.section(
        "slope",
        "The slope experiment (Ch. 1.3, 5), in physics",
        f"The default tripod walking up a 10 deg slope in MuJoCo for {dur:g} s, with and without IMU "
        "attitude stabilisation.",
    )
    rows = []
    for att in (False, True):
        cfg = SimConfig.of(terrain="slope:10:0", duration_s=dur, attitude_control=att, video_fps=5.0 if att else None)
        res = simulate_walk(cfg)
        lg = res.log
        name = f"slope_{'attitude' if att else 'none'}.png"
        plot_sim_log(lg, rep.out / name, title=f"10 deg uphill, attitude control {'on' if att else 'off'}")
        rep.figure(name, f"Path, attitude, contacts and torques; attitude control {'on' if att else 'off'}")
        rows.append(
            [
                "on" if att else "off",
                res.fell,
                _fmt(res.speed_mps, "m/s"),
                _fmt(res.pitch_max_deg, "deg"),
                _fmt(res.pitch_rms_deg, "deg"),
            ]
        )
        if att:
            rep.claim(
                "the robot walks up a slope (Ch. 5)", "walks", "walks" if not res.fell else "fell", not res.fell, "P7"
            )
            rep.claim(
                "attitude stabilising control keeps the body level (1.3)",
                "level",
                f"pitch max {res.pitch_max_deg:.2f} deg",
                res.pitch_max_deg <= 2.0,
                "P6",
            )
            _still(rep, cfg, lg.frames)
    rep.table(["attitude control", "fell", "speed", "pitch max", "pitch RMS"], rows)


def _still(rep: Report, cfg: SimConfig, frames: np.ndarray) -> None:
    """One frame of the slope walk as a PNG (offscreen rendering; skipped without GL)."""
    from ..errors import HexcpgError

    try:
        import imageio.v3 as iio
        import mujoco

        from ..robot import load_robot
        from ..sim.mjcf import build_model, parse_terrain

        model = build_model(load_robot(), parse_terrain(cfg.terrain), cfg.seed)
        data = mujoco.MjData(model)
        data.qpos[:] = frames[len(frames) // 2]
        mujoco.mj_forward(model, data)
        with mujoco.Renderer(model, 360, 480) as r:
            cam = mujoco.MjvCamera()
            cam.lookat[:] = data.body("base").xpos
            cam.distance, cam.elevation, cam.azimuth = 0.9, -20.0, 120.0
            r.update_scene(data, cam)
            iio.imwrite(rep.out / "slope_still.png", r.render())
        rep.figure("slope_still.png", "A still of the walk up the 10 deg slope, attitude control on")
    except (HexcpgError, RuntimeError, ImportError) as exc:  # no offscreen GL: say so, keep the report
        rep.parts.append(f"<p>(no video still: {html.escape(str(exc))})</p>")


def _stability(rep: Report) -> None:
    from ..cpg.gaits import GAIT_NAMES
    from ..errors import HexcpgError
    from ..plotting import plot_footfall
    from .kinematic_walk import kinematic_walk

    rep.section(
        "stability",
        "Stability margins of each gait (Ch. 2.3)",
        "Kinematic six-leg walks, measured after the first cycle; COG at the body centre.",
    )
    rows: list[list[object]] = []
    for preset in ("default", "thesis"):
        for gait in GAIT_NAMES:
            try:
                res = kinematic_walk(gait, preset, cycles=4)
            except HexcpgError as exc:
                rows.append([gait, preset, "-", "-", f"no walk: {exc}"])
                continue
            duty = list(res.duty_factor.values())
            rows.append(
                [
                    gait,
                    preset,
                    f"{min(duty):.3f}-{max(duty):.3f} ({res.designed_duty_factor:.3f})",
                    _fmt(1e3 * res.stability.margin_min_m, "mm"),
                    res.stability.statically_stable,
                ]
            )
            if preset == "default":
                name = f"footfall_{gait}.png"
                plot_footfall(res.log.t, res.log.swing, rep.out / name, title=f"{gait} gait: feet on the ground")
                rep.figure(name, f"Footfall diagram of the {gait} gait (default preset)")
                rep.claim(
                    f"the {gait} gait has duty factor {res.designed_duty_factor:.3f} (5.1)",
                    f"{res.designed_duty_factor:.3f}",
                    f"{min(duty):.3f}-{max(duty):.3f}",
                    max(abs(d - res.designed_duty_factor) for d in duty) <= 0.03,
                    "M1",
                )
                rep.claim(
                    f"the {gait} gait is statically stable (2.3)",
                    "stable",
                    f"margin {1e3 * res.stability.margin_min_m:.1f} mm",
                    res.stability.statically_stable,
                    "S1",
                )
    rep.table(["gait", "preset", "duty factor (designed)", "stability margin", "statically stable"], rows)


def _transitions(rep: Report) -> None:
    from ..cpg.transition import transition
    from ..plotting import plot_network_output

    rep.section(
        "transitions",
        "Gait transitions (1.4, 6.2)",
        "Weights switched at an L1 swing onset, with one cycle of seeding through the feed input.",
    )
    rows = []
    for a, b in (("tripod", "wave"), ("wave", "quadruped"), ("quadruped", "tripod")):
        r = transition(a, b)
        rows.append(
            [a, b, _fmt(r.settle_cycles, "cycles"), f"{r.max_output_jump:.3g} (step {r.typical_output_step:.3g})"]
        )
        if (a, b) == ("tripod", "wave"):
            plot_network_output(
                r.t,
                r.y,
                rep.out / "transition_tripod_wave.png",
                "Tripod to wave",
                switch_s=r.t_switch_s,
                last_s=min(r.t[-1], r.t[-1] - r.t_switch_s + 4.0),
            )
            rep.figure("transition_tripod_wave.png", "CPG outputs across a tripod -> wave switch")
        rep.claim(
            f"{a} -> {b} by changing the weights",
            "achieved",
            _fmt(r.settle_cycles, "cycles"),
            np.isfinite(r.settle_cycles) and r.settle_cycles < 5,
            "G7",
        )
    rep.table(["from", "to", "settles in", "output jump at the switch"], rows)


def _tuner(rep: Report) -> None:
    from ..cpg.gaits import gait_network
    from ..cpg.tuning import tune

    r = tune(2.0, network=gait_network("tripod", "default"))
    rep.section("tuner", "Reaching the 2 s cycle of Fig. 5.4", "hexcpg's tuner on the default tripod network.")
    rep.table(
        ["target", "reached", "first guess", "iterations"],
        [["2 s", _fmt(r.period_s, "s", 4), _fmt(r.first_guess_period_s, "s"), r.iterations]],
    )
    rep.claim("a 2 s cycle with the CPG (Fig. 5.4)", "2 s", _fmt(r.period_s, "s", 4), abs(r.period_s - 2) <= 0.01, "C2")


def _touch_and_rough(rep: Report) -> None:
    from ..sim.run import SimConfig, simulate_walk

    dur = 10.0 if rep.quick else 60.0
    flat = simulate_walk(SimConfig.of(duration_s=dur))
    rep.section(
        "touch",
        "Touch detection from the joint-1 load (2.2.2)",
        "Balanced accuracy against MuJoCo's foot contacts, flat ground, default tripod.",
    )
    rep.table(["detector", "balanced accuracy"], [[k, f"{v:.3f}"] for k, v in flat.touch_accuracy.items()])
    acc = flat.touch_accuracy["joint1_direction"]
    rep.claim("the direction of the joint-1 load detects touch (2.2.2)", "detects", f"{acc:.3f}", acc >= 0.9, "P3")
    rough = simulate_walk(SimConfig.of(terrain="rough:0.02", duration_s=dur, seed=3))
    rep.section("rough", "Rough terrain (future work, 6.2)", f"2 cm seeded bumps, {dur:g} s.")
    rep.table(
        ["fell", "speed", "speed / ideal"], [[rough.fell, _fmt(rough.speed_mps, "m/s"), f"{rough.speed_ratio:.3f}"]]
    )
    rep.claim(
        "walking over rough terrain (6.2, future work)",
        "future work",
        f"{rough.speed_mps:.3f} m/s, fell: {rough.fell}",
        not rough.fell,
        "P8",
    )


def _anchors() -> dict[str, str]:
    """Row ID -> the slug of the thesis-notes section that holds it."""
    if not NOTES.exists():
        return {}
    out, slug = {}, ""
    for line in NOTES.read_text().splitlines():
        if line.startswith("## "):
            title = line[3:].strip().lower()
            slug = re.sub(r"[^a-z0-9 \-]", "", title).replace(" ", "-")
        m = re.match(r"(?:\| |- )([A-Z]\d+)(?: \||:)", line)
        if m:
            out[m.group(1)] = slug
    return out


def run_reproduce(out: Path, quick: bool = False, progress: bool = True) -> dict[str, Any]:
    """Write ``out/index.html`` and its figures; returns a summary."""
    from tqdm import tqdm

    out.mkdir(parents=True, exist_ok=True)
    started = time.time()
    rep = Report(out, quick)
    steps = [_sweeps, _gaits, _mapping, _tracking, _slope, _stability, _transitions, _tuner, _touch_and_rough]
    for step in tqdm(steps, desc="reproduce", disable=not progress):
        step(rep)
    anchors = _anchors()
    if NOTES.exists():
        shutil.copy(NOTES, out / "thesis-notes.md")
    rep.section("claims", "The claims, one by one", "Thesis value, ours (computed in this run), and the note.")
    rows = "".join(
        f"<tr><td>{html.escape(c.claim)}</td><td>{html.escape(c.thesis)}</td><td>{html.escape(c.ours)}</td>"
        f'<td>{"agree" if c.agree else "disagree"}</td><td><a href="thesis-notes.md#{anchors.get(c.note, "")}">'
        f"{html.escape(c.note)}</a></td></tr>"
        for c in rep.claims
    )
    rep.parts.append(
        '<table id="claim-table"><tr><th>claim</th><th>thesis</th><th>hexcpg</th><th>verdict</th>'
        f"<th>note</th></tr>{rows}</table>"
    )
    agree = sum(c.agree for c in rep.claims)
    doc = f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>hexcpg reproduce</title>
<style>body{{font-family:sans-serif;max-width:1000px;margin:auto}}table{{border-collapse:collapse;margin:1em 0}}
td,th{{border:1px solid #999;padding:3px 6px;font-size:90%}}figure{{margin:1em 0}}</style></head><body>
<h1>The thesis's results, regenerated by hexcpg</h1>
<p>Sheng, "Locomotion Control of a Six-Legged Walking Robot Based on Central Pattern Generator Network",
Pukyong National University, 2016. {len(rep.claims)} claims checked, {agree} agree. Run took
{time.time() - started:.0f} s{" (--quick)" if quick else ""}. Sections:
{", ".join(f'<a href="#{s}">{s}</a>' for s in SECTIONS)}.</p>
{chr(10).join(rep.parts)}
</body></html>"""
    (out / "index.html").write_text(doc)
    return {
        "out": str(out),
        "claims": len(rep.claims),
        "agree": agree,
        "figures": rep.figures,
        "elapsed_s": round(time.time() - started, 1),
        "quick": quick,
    }
