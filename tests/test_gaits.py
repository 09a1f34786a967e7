"""The printed thesis matrices, and the designed default gaits meeting issue 2's goals."""

import numpy as np
import pytest

from hexcpg.cpg.analysis import measure_oscillation, phase_history, settle_cycles
from hexcpg.cpg.gaits import (
    DEFAULT_PERIOD_S,
    DEFAULT_SPECS,
    GAIT_NAMES,
    THESIS_WEIGHTS,
    GaitSpec,
    design_weights,
    gait_network,
    gait_spec,
)
from hexcpg.cpg.network import CPGNetwork, simulate
from hexcpg.cpg.oscillator import initial_state
from hexcpg.cpg.report import gait_report
from hexcpg.errors import ParameterError, UnknownNameError


def test_thesis_matrices_follow_principles_a_and_b():
    for w in THESIS_WEIGHTS.values():
        assert np.all(np.diag(w) == 0) and np.array_equal(w, w.T)
        assert set(np.unique(w)) <= {-1.0, 0.0, 1.0}


def test_thesis_tripod_runs_away():
    rep = gait_report(gait_network("tripod", "thesis"), gait_spec("tripod", "thesis"))
    assert not rep.healthy and "runs away" in rep.reason
    assert not rep.matches_intended


def test_thesis_quadruped_pairs_differ_from_the_text():
    rep = gait_report(gait_network("quadruped", "thesis"), gait_spec("quadruped", "thesis"))
    pairs = {frozenset(g) for g in rep.order}
    # eq. 5.2 couples L2-R1 and L3-R3 (text: L2-R3 and L3-R1); the amplitude is 2.5x.
    assert pairs == {frozenset({"L1", "R2"}), frozenset({"L2", "R1"}), frozenset({"L3", "R3"})}
    assert not rep.healthy and rep.amplitude_ratio > 2.0


def test_thesis_wave_is_a_splay_but_not_the_texts_sequence():
    rep = gait_report(gait_network("wave", "thesis"), gait_spec("wave", "thesis"))
    assert rep.healthy and len(rep.order) == 6
    phases = sorted(rep.phase.values())
    assert np.allclose(np.diff(phases), 1 / 6, atol=0.01)
    assert not rep.matches_intended


@pytest.mark.parametrize("gait", GAIT_NAMES)
def test_default_gait_period_is_fig_5_4s_2_s(gait):
    rep = gait_report(gait_network(gait), gait_spec(gait))
    assert rep.healthy and rep.matches_intended
    assert rep.period_s == pytest.approx(DEFAULT_PERIOD_S, rel=5e-3)
    assert 0.5 <= rep.amplitude_ratio <= 2.0


def _settle_batch(net, spec, x0, cycles=20):
    tr = simulate(net, (cycles + 4) * DEFAULT_PERIOD_S, x0=x0, record_dt=4e-3)
    target = spec.target_phase()
    out = []
    for k in range(x0.shape[0]):
        out.append(settle_cycles(phase_history(tr.t, tr.y[:, k]), target, DEFAULT_PERIOD_S))
    return np.array(out)


@pytest.mark.parametrize("gait", GAIT_NAMES)
@pytest.mark.parametrize("scale", [0.03, 1.0])
def test_default_gait_from_100_random_states(gait, scale, rng):
    # Goal: >= 95 % reach the design (every phase within 0.05 cycle) within 20 cycles.
    # Random states like Table 5.1's (scale 0.03) and 30x larger ones.
    x0 = initial_state(6, rng, batch=(100,), scale=scale)
    settle = _settle_batch(gait_network(gait), DEFAULT_SPECS[gait], x0)
    assert np.mean(settle <= 20) >= 0.95


@pytest.mark.parametrize("gait", GAIT_NAMES)
def test_default_gait_recovers_after_a_perturbation(gait, rng):
    net = gait_network(gait)
    locked = simulate(net, 20 * DEFAULT_PERIOD_S).final_state
    kicked = locked + rng.normal(0.0, 0.3, size=locked.shape)  # ~40 % of the amplitude
    settle = _settle_batch(net, DEFAULT_SPECS[gait], kicked[None], cycles=15)
    assert settle[0] <= 10


def test_designed_custom_sequence_and_groups():
    seq = GaitSpec.from_sequence(["R1", "L3", "R2", "L1", "R3", "L2"])
    rep = gait_report(gait_network(seq), seq)
    assert rep.healthy and rep.matches_intended
    groups = GaitSpec("pairs", (("L1", "R3"), ("L2", "R1"), ("L3", "R2")))
    rep = gait_report(gait_network(groups), groups)
    assert rep.matches_intended and {frozenset(g) for g in rep.order} == {frozenset(g) for g in groups.groups}


def test_design_breaks_symmetry_only_where_needed():
    w = design_weights(DEFAULT_SPECS["tripod"])
    assert np.allclose(w, w.T)  # d = 1/2 both ways
    w = design_weights(DEFAULT_SPECS["wave"])
    assert not np.allclose(w, w.T)


def test_bad_gait_input():
    with pytest.raises(UnknownNameError, match="tripod"):
        gait_network("trot")
    with pytest.raises(UnknownNameError, match="leg"):
        GaitSpec.from_sequence(["L1", "L2", "L3", "R3", "R2", "X9"])
    with pytest.raises(ParameterError, match="exactly once"):
        GaitSpec.from_sequence(["L1", "L1", "L3", "R3", "R2", "R1"])
    with pytest.raises(UnknownNameError, match="preset"):
        gait_network("wave", "paper")


def test_runaway_network_is_reported_not_returned():
    rep = gait_report(CPGNetwork(np.full((6, 6), 1.5) - 1.5 * np.eye(6)), DEFAULT_SPECS["tripod"])
    assert not rep.healthy and not rep.matches_intended
    assert measure_oscillation(np.arange(3.0), np.array([0.0, np.inf, 1.0])).reason.startswith("the output runs away")
