"""Gait switching, the tuner, and the single-parameter analysis of Ch. 3.2."""

import itertools

import numpy as np
import pytest

from hexcpg.cpg.gaits import GAIT_NAMES, gait_network
from hexcpg.cpg.oscillator import KimuraParams
from hexcpg.cpg.sweep import check_thesis_trends, oscillation_map, sweep
from hexcpg.cpg.theory import matsuoka_period_s, predicts_oscillation
from hexcpg.cpg.transition import switch_continuity, transition
from hexcpg.cpg.tuning import tune
from hexcpg.errors import NotOscillatingError, ParameterError, UnknownNameError


@pytest.mark.parametrize("a,b", list(itertools.permutations(GAIT_NAMES, 2)))
def test_every_transition_settles_within_3_cycles_continuously(a, b):
    r = transition(a, b)
    assert r.settle_cycles <= 3.0
    # Continuity: the step across the switch is no larger than the run's steps outside it.
    assert r.continuity.continuous, r.continuity


def test_continuity_check_catches_a_planted_jump():
    # The same run with the outputs after the switch shifted by a quarter of the amplitude
    # (a state reset would do this): the check must fail. The run's own largest step is
    # ~0.04, so 0.2 is 5x beyond it; a shift of half that step must still pass.
    r = transition("quadruped", "tripod")
    k = int(np.searchsorted(r.t, r.t_switch_s))
    assert r.t[k] == r.t_switch_s
    assert switch_continuity(r.y, k).continuous
    for shift, continuous in ((0.2, False), (0.5 * r.continuity.other_step_max, True)):
        y = r.y.copy()
        y[k + 1 :, 2] += shift
        assert switch_continuity(y, k).continuous is continuous, shift
    # a jump elsewhere in the run is an ordinary step, not the switch's
    y = r.y.copy()
    y[k // 2 :, 0] += 0.2
    c = switch_continuity(y, k)
    assert c.continuous and c.other_step_max >= 0.2 - r.continuity.other_step_max


def test_weights_alone_switch_five_of_six_pairs_and_tripod_to_wave_dies():
    # G7: without the feed seeding, tripod -> wave never reaches the wave: the network
    # holds the tripod's two anti-phase triples (an invariant set of the cyclic wave
    # network) for ~8 slow cycles, then falls into another pattern.
    for a, b in itertools.permutations(GAIT_NAMES, 2):
        r = transition(a, b, seeding=False)
        assert not r.seeded
        if (a, b) == ("tripod", "wave"):
            assert r.settle_cycles == float("inf")
            held = r.y[(r.t > r.t_switch_s) & (r.t < r.t_switch_s + 15.0)]
            # L1 L3 R2 move together, opposite to L2 R3 R1
            np.testing.assert_allclose(held[:, [0, 2, 4]], -held[:, [1, 3, 5]], atol=0.05)
        else:
            assert r.settle_cycles <= 3.0, (a, b)


@pytest.mark.parametrize("period,amp", [(2.0, None), (2.0, 1.0), (0.5, 0.3), (5.0, 2.0)])
def test_tuner_single_oscillator(period, amp):
    r = tune(period, amp)
    assert abs(r.period_s / period - 1) <= 0.005
    if amp is not None:
        assert abs(r.amplitude / amp - 1) <= 0.01


@pytest.mark.parametrize("gait", GAIT_NAMES)
def test_tuner_coupled_network(gait):
    # Coupling changes the period: the tuner must measure the network, not one oscillator.
    net = gait_network(gait, params=KimuraParams())
    r = tune(2.0, 0.8, net)
    assert abs(r.period_s / 2.0 - 1) <= 0.005 and abs(r.amplitude / 0.8 - 1) <= 0.01


def test_tuner_refuses_bad_targets_and_dead_oscillators():
    with pytest.raises(ParameterError, match="period"):
        tune(-1.0)
    with pytest.raises(ParameterError, match="amplitude"):
        tune(2.0, float("nan"))
    from hexcpg.cpg.network import CPGNetwork

    with pytest.raises(NotOscillatingError):
        tune(2.0, network=CPGNetwork(np.zeros((1, 1)), KimuraParams(w_fe=0.5)))


def test_every_thesis_trend_is_checked_and_holds():
    checks = check_thesis_trends()
    assert len(checks) == 9
    assert all(c.holds for c in checks), [c.claim for c in checks if not c.holds]
    # each says how many of its values oscillate (beta = 1, w_fe = 0.5 and 1 do not: measured)
    counts = {c.claim: (c.n_oscillating, c.n_values) for c in checks}
    assert counts["larger beta: the period becomes smaller"] == (4, 5)
    assert counts["larger w_fe: the amplitude becomes larger"] == (3, 5)
    assert counts["larger tau: the period becomes larger"] == (5, 5)
    for c in checks:
        if c.n_oscillating < c.n_values and c.section != "3.2.1":
            assert c.measured.startswith(f"{c.n_oscillating} of {c.n_values} values oscillate"), c.measured


def test_a_trend_on_too_few_oscillating_values_does_not_hold():
    # np.all over an empty (or one-point) difference would pass vacuously: it must not
    from hexcpg.cpg.analysis import Oscillation
    from hexcpg.cpg.sweep import MIN_TREND_VALUES, monotone_trend

    def osc(period):
        ok = np.isfinite(period)
        return Oscillation(bool(ok), period, 1.0 if ok else 0.0, 0.0, 0.5, "" if ok else "decays")

    rising = [osc(p) for p in (1.0, 2.0, 3.0, 4.0)]
    assert monotone_trend([1, 2, 3, 4], rising, "period_s", 1) == (True, 4)
    assert monotone_trend([1, 2, 3, 4], rising, "period_s", -1) == (False, 4)
    planted = [osc(1.0), osc(3.0), osc(2.0), osc(4.0)]  # one value out of order
    assert monotone_trend([1, 2, 3, 4], planted, "period_s", 1) == (False, 4)
    few = [osc(np.nan), osc(np.nan), osc(2.0), osc(3.0)]
    assert MIN_TREND_VALUES == 3 and monotone_trend([1, 2, 3, 4], few, "period_s", 1) == (False, 2)
    assert monotone_trend([1, 2], [osc(np.nan), osc(np.nan)], "period_s", 1) == (False, 0)


def test_sweep_flags_non_oscillation():
    res = sweep("u0", [-1.0, 0.0, 2.0])
    assert [r.oscillates for r in res.results] == [False, False, True]
    assert np.isnan(res.results[0].period_s)
    with pytest.raises(UnknownNameError, match="tau_prime"):
        sweep("gamma", [1.0])


def test_oscillation_map_agrees_with_matsuoka():
    m = oscillation_map(np.linspace(0.5, 10, 6), np.linspace(0.25, 6, 8))
    assert m.agreement >= 0.95
    assert m.oscillates.any() and (~m.oscillates).any()


def test_matsuoka_estimates():
    p = KimuraParams()
    assert predicts_oscillation(p) and not predicts_oscillation(p.replace(u0=0.0))
    assert matsuoka_period_s(p) == pytest.approx(0.6273, rel=0.05)  # simulated 0.6273 s
