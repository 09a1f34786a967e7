"""Fidelity (issue 11): what the printed tripod does in the long run, where each printed matrix
changes pattern as its coupling is scaled, how many legs are in the air, and the static margin
against the one the gait's geometry allows."""

import re

import numpy as np
import pytest

from hexcpg.cpg.gaits import GAIT_NAMES, gait_network
from hexcpg.cpg.network import CPGNetwork
from hexcpg.cpg.report import COUPLING_GAINS, LongRun, coupling_sweep, long_run
from hexcpg.experiments.fidelity import gait_fidelity

TRIPOD_GROUPS = [["L1", "L3", "R2"], ["L2", "R3", "R1"]]


def test_the_printed_tripod_settles_into_bounded_bursts():
    # G6: eq. 5.3 "runs away" only in its transient (|y| ~1500 in the first 60 s); after it,
    # a bounded relaxation oscillation: bursts of |y| ~430 every 4.06 s, at rest ~70 % of the
    # time, the two tripods in exact anti-phase (Euler at 0.25 ms instead of 1 ms: 416, 4.03 s).
    lr = long_run(gait_network("tripod", "thesis"), 300.0)
    assert lr.peak_transient > 1e3
    assert lr.bounded and 300 < lr.peak < 600 and lr.peak_ratio > 100
    assert lr.period_s == pytest.approx(4.06, abs=0.1) and lr.period_spread < 0.01
    assert 0.6 < lr.quiet_fraction < 0.8
    assert lr.groups == TRIPOD_GROUPS and lr.anti_phase


def test_long_run_tells_bounded_from_runaway_and_healthy():
    # the check can fail both ways: all-excitatory coupling grows without bound; the designed
    # tripod is an ordinary oscillation at the single oscillator's amplitude
    params = gait_network("tripod", "thesis").params
    runaway = long_run(CPGNetwork(np.ones((6, 6)) - np.eye(6), params), 60.0, 20.0)
    assert not runaway.bounded and runaway.groups == []
    healthy = long_run(gait_network("tripod", "default"), 120.0, 30.0)
    assert healthy.bounded and healthy.peak_ratio == pytest.approx(1.08, abs=0.1)
    assert healthy.period_s == pytest.approx(2.0, abs=0.01) and healthy.quiet_fraction < 0.05
    assert healthy.groups == TRIPOD_GROUPS and healthy.anti_phase


@pytest.fixture(scope="module")
def sweeps():
    return {g: coupling_sweep(g) for g in GAIT_NAMES}


@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
def test_coupling_sweep_of_the_printed_matrices(sweeps):
    # G8, measured from Table 5.1's state over gains 0.1-1.0
    assert [p.gain for p in sweeps["tripod"]] == list(COUPLING_GAINS)
    tripod = {p.gain: p.report for p in sweeps["tripod"]}
    for g, r in tripod.items():
        # the tripod's grouping is right at every gain that oscillates; it is healthy up to 0.5
        assert r.matches_intended == (g <= 0.5), g
        if g < 1.0:
            assert r.order == TRIPOD_GROUPS, g
    assert tripod[0.6].amplitude_ratio > 2.0 and not tripod[1.0].healthy
    quad = {p.gain: p.report for p in sweeps["quadruped"]}
    for g, r in quad.items():
        # eq. 5.2 pairs L1-R2, L3-R3, L2-R1 at every gain, never the text's L2-R3, L3-R1
        assert r.order_text() == "{L1 R2} -> {L3 R3} -> {L2 R1}", g
        assert r.healthy == (g <= 0.7) and not r.matches_intended, g
    # eq. 5.1 gives the thesis's wave at no gain, and its pattern changes with the gain
    wave = sweeps["wave"]
    assert not any(p.report.matches_intended for p in wave)
    assert all(p.report.healthy for p in wave)
    assert len({p.report.order_text() for p in wave}) >= 5


@pytest.mark.parametrize("gait", GAIT_NAMES)
def test_no_tick_lifts_more_legs_than_the_design(gait):
    # wave 1, quadruped 2, tripod 3, at every tick from the start, hand-overs included;
    # and the margin is the one the ideal schedule on the same feet gives (within 5 %)
    f = gait_fidelity(gait, "default", cycles=10)
    assert f.designed_lifted == {"wave": 1, "quadruped": 2, "tripod": 3}[gait]
    assert f.max_lifted == f.designed_lifted and f.ticks_over == 0
    assert f.ideal_margin_m > 0.02
    assert f.margin_ratio == pytest.approx(1.0, abs=0.05)


def test_the_lift_count_catches_overlapping_swings():
    # the thesis's "y > 0" rule on eq. 5.1 lifts three legs at once (M1): the check sees it
    f = gait_fidelity("wave", "thesis")
    assert f.max_lifted == 3 and f.ticks_over > 100 and f.margin_m < 0


def test_corrected_eq_2_8_equals_the_dh_product():
    # K2: the printed eq. 2.8 has two wrong signs (c1 s3 - s1 c2 c3, and - d3 s1 s2).
    from hexcpg.kinematics.dh import THESIS_A1_M as a1
    from hexcpg.kinematics.dh import THESIS_A2_M as a2
    from hexcpg.kinematics.dh import THESIS_A3_M as a3
    from hexcpg.kinematics.dh import THESIS_A4_M as a4
    from hexcpg.kinematics.dh import THESIS_D3_M as d3
    from hexcpg.kinematics.dh import foot_position_leg, thesis_eq_2_7_to_2_9

    rng = np.random.default_rng(0)
    worst_printed = 0.0
    for q in rng.uniform(-np.pi, np.pi, (1000, 4)):
        c1, s1, c2, s2, c3, s3, c4, s4 = (f(x) for x in q for f in (np.cos, np.sin))
        y = a1 * s1 + a4 * c4 * (c1 * s3 + s1 * c2 * c3) + a2 * s1 * c2 + a3 * c1 * s3 + d3 * s1 * s2
        y += a3 * s1 * c2 * c3 - a4 * s1 * s2 * s4
        truth = foot_position_leg(q)[1]
        assert y == pytest.approx(truth, abs=1e-12)
        worst_printed = max(worst_printed, abs(thesis_eq_2_7_to_2_9(q)[1] - truth))
    assert worst_printed > 0.1  # the printed one misses by over 10 cm somewhere


def test_hexcpg_walk_prints_the_fidelity_of_its_walk(capsys):
    # thesis-notes S4 cites `hexcpg walk --open-loop ... --json` (key "fidelity") for its numbers:
    # the command's walk is the library's 6-cycle walk, so the two agree to the tick
    import json

    from hexcpg.cli import main

    assert main(["walk", "--open-loop", "--gait", "wave", "--preset", "thesis", "--duration", "3.61", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)["fidelity"]
    f = gait_fidelity("wave", "thesis")
    assert got["ticks"] == f.ticks == 361 and got["max_lifted"] == f.max_lifted == 3
    assert got["ticks_over"] == f.ticks_over and got["ideal_margin_m"] == pytest.approx(f.ideal_margin_m, abs=1e-9)
    # a walk with a transition is not one gait's: no fidelity is claimed for it
    assert main(["walk", "--open-loop", "--transitions", "wave@4", "--duration", "8", "--json"]) == 0
    assert "fidelity" not in json.loads(capsys.readouterr().out)


def _g6_disagreements(notes: str, lr: dict) -> list[str]:
    """Where thesis-notes G6's figures differ from ``hexcpg gait``'s long run, to the digits the note prints."""
    row = next(line for line in notes.splitlines() if line.startswith("| G6 |"))
    after = row[row.index("After the transient") :]
    found = {
        "peak": (float(re.search(r"bursts up to \\\|y\\\| = (\d+)", after).group(1)), round(lr["peak"])),
        "peak_ratio": (float(re.search(r"\((\d+)x a single", after).group(1)), round(lr["peak_ratio"])),
        "period_s": (float(re.search(r"every \*\*([\d.]+) s", after).group(1)), round(lr["period_s"], 2)),
        "quiet %": (
            float(re.search(r"at rest .*? (\d+) % of the time", after).group(1)),
            round(100 * lr["quiet_fraction"]),
        ),
        "transient peak": (float(re.search(r"\\\|y\\\| reaches (\d+)", row).group(1)), round(lr["peak_transient"])),
    }
    out = [f"{k}: notes {a:g}, gait {b:g}" for k, (a, b) in found.items() if a != b]
    groups = " / ".join("{" + " ".join(g) + "}" for g in lr["groups"])
    if f"grouped exactly {groups}" not in after or lr["anti_phase"] != ("anti-phase" in after):
        out.append(f"groups: gait {groups}, anti-phase {lr['anti_phase']}")
    return out


def test_gait_reports_the_long_run_the_notes_give(capsys):
    # issue 26 item 3: the printed tripod's transient passes the health limit, so `hexcpg gait`
    # says what follows it (bounded, period, amplitude, grouping), and that is G6's figures
    import json
    from pathlib import Path

    from hexcpg.cli import main

    assert main(["gait", "tripod", "--preset", "thesis", "--json"]) == 0
    lr = json.loads(capsys.readouterr().out)["long_run"]
    assert lr["bounded"] and lr["groups"] == TRIPOD_GROUPS and lr["anti_phase"]
    notes = (Path(__file__).resolve().parents[1] / "docs" / "thesis-notes.md").read_text()
    assert _g6_disagreements(notes, lr) == []
    planted = notes.replace("every **4.06 s**", "every **4.16 s**")  # the check can fail
    assert _g6_disagreements(planted, lr) == ["period_s: notes 4.16, gait 4.06"]
    text = LongRun(**lr).describe()  # the line the table prints
    assert "bounded, bursts of |y| up to 430" in text and "every 4.058 s" in text and "{L1 L3 R2} / {L2 R3 R1}" in text
    assert main(["gait", "tripod", "--json"]) == 0  # a healthy network needs no long run
    assert "long_run" not in json.loads(capsys.readouterr().out)
