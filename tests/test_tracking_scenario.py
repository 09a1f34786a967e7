"""Thesis Section 5.3 reproduced: one leg, Tables 5.2-5.4, one 2 s tripod cycle."""

import numpy as np
import pytest

from hexcpg.cpg.analysis import measure_oscillation
from hexcpg.cpg.network import simulate
from hexcpg.experiments.tracking_scenario import THESIS_RETRACT_BOUND_M, scenario_network, track_section_5_3
from hexcpg.locomotion.tracking import TrackingParams


@pytest.fixture(scope="module")
def results():
    return {law: track_section_5_3(law) for law in ("thesis", "pinv")}


@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
def test_the_signal_is_a_2_s_cycle_and_the_start_has_table_5_4s_error(results):
    tr = simulate(scenario_network(), 20.0)
    assert measure_oscillation(tr.t, tr.y[:, 0]).period_s == pytest.approx(2.0, rel=5e-3)
    log = results["thesis"].log
    # P_0 of Table 5.4 is 7.7 mm above where its (sign-corrected) pose puts the foot
    np.testing.assert_allclose(log.error[0, 0], [0.0, 0.0, 0.1957 - 0.188], atol=1e-4)
    assert log.swing[0, 0] and np.mean(log.swing[:, 0]) == pytest.approx(0.5, abs=0.01)


def test_thesis_law_meets_the_thesis_figures(results):
    r = results["thesis"]
    assert r.converge_time_s <= 0.3  # "after 0.3 s the errors converge"
    assert r.retract_error_max_m <= THESIS_RETRACT_BOUND_M  # "within +-0.5 mm"
    assert r.joint3_max_abs_rad <= 1e-3  # "the angle of joint 3 is zero"
    assert r.unreachable_ticks == 0


def test_pseudo_inverse_with_feedforward_is_ten_times_tighter(results):
    r = results["pinv"]
    assert r.dt_s == results["thesis"].dt_s
    assert r.retract_error_max_m <= 5e-5 and r.joint3_max_abs_rad <= 1e-3
    assert r.retract_error_max_m < results["thesis"].retract_error_max_m / 5


def test_thesis_law_at_a_1_ms_sample_time_lags_the_landing():
    # The gradient law has no feedforward: its lag v / (K sigma^2) at touchdown exceeds the
    # bound unless it samples at ~10 kHz (thesis-notes T3).
    slow = track_section_5_3(tracking=TrackingParams(law="thesis", dt=1e-3))
    fast = track_section_5_3(tracking=TrackingParams(law="pinv", dt=1e-3))
    assert slow.retract_error_max_m > 2 * THESIS_RETRACT_BOUND_M
    assert fast.retract_error_max_m <= 5e-5
