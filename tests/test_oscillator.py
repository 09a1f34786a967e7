"""Eq. 3.2 itself: the derivative, the integrators, and the exact scalings."""

import math

import numpy as np
import pytest

from hexcpg.cpg import kernels
from hexcpg.cpg.analysis import circular_diff, measure_oscillation, phase_history
from hexcpg.cpg.gaits import gait_network
from hexcpg.cpg.network import CPGNetwork, simulate
from hexcpg.cpg.oscillator import THESIS_INITIAL_STATE, KimuraParams, derivative, initial_state, output, step
from hexcpg.errors import ParameterError, ShapeError, UnknownNameError

ONE = np.zeros((1, 1))
X1 = THESIS_INITIAL_STATE[:1]


def test_derivative_is_eq_3_2_term_by_term():
    # Two oscillators, hand-evaluated right-hand side of eq. 3.2 at a chosen state.
    p = KimuraParams(tau=0.1, tau_prime=0.5, beta=3.0, u0=1.5, w_fe=2.0)
    x = np.array([[0.4, 0.2, -0.3, 0.1], [-0.2, 0.05, 0.6, 0.3]])
    w = np.array([[0.0, -0.7], [0.4, 0.0]])
    feed = np.array([[0.1, -0.2], [0.0, 0.3]])
    ye = np.array([0.4, 0.0])
    yf = np.array([0.0, 0.6])
    due0 = (-0.4 - 2.0 * yf[0] - 3.0 * 0.2 + (-0.7) * ye[1] + 1.5 + 0.1) / 0.1
    dvf1 = (-0.3 + yf[1]) / 0.5
    duf1 = (-0.6 - 2.0 * ye[1] - 3.0 * 0.3 + 0.4 * yf[0] + 1.5 + 0.3) / 0.1
    d = derivative(x, w, p, feed)
    assert d[0, 0] == pytest.approx(due0)
    assert d[1, 3] == pytest.approx(dvf1)
    assert d[1, 2] == pytest.approx(duf1)
    assert output(x) == pytest.approx([-0.4, 0.6])


@pytest.mark.parametrize("method", ["euler", "rk4"])
def test_compiled_kernels_equal_the_numpy_reference(method, rng):
    net = gait_network("wave", "thesis")
    x = initial_state(6, rng)
    feed = rng.normal(0, 0.1, (6, 2))
    ref = x
    for _ in range(200):
        ref = step(ref, net.weights, net.params, 1e-3, method, feed)
    fast = x
    for _ in range(200):
        fast = net.step(fast, 1e-3, method, feed)
    batch = simulate(net, 0.2, x0=x, dt=1e-3, method=method, feed=feed).final_state
    np.testing.assert_allclose(fast, ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(batch, ref, rtol=1e-12, atol=1e-12)


def test_batch_rows_are_independent_networks(rng):
    x0 = initial_state(6, rng, batch=(5,))
    nets = [gait_network("tripod"), gait_network("wave")] * 2 + [gait_network("quadruped")]
    tr = simulate(nets, 1.0, x0=x0)
    for k in range(5):
        alone = simulate(nets[k], 1.0, x0=x0[k])
        np.testing.assert_allclose(tr.y[:, k], alone.y, atol=1e-12)


def _period(p, dt, method="euler"):
    tr = simulate(CPGNetwork(ONE, p), 30 * p.time_scale, x0=X1, dt=dt, method=method)
    return measure_oscillation(tr.t, tr.y[:, 0]).require().period_s


@pytest.mark.parametrize("method", ["euler", "rk4"])
def test_halving_dt_changes_period_and_phase_little(method):
    # Tolerance: 0.2 % of the period and 0.01 cycle of phase (the gait requirement is
    # 0.05 cycle); measured changes are 0.01-0.08 % and < 0.002 cycle.
    net = gait_network("wave")
    runs = []
    for dt in (1e-3, 5e-4):
        tr = simulate(net, 40.0, dt=dt, method=method, record_dt=dt)
        runs.append((measure_oscillation(tr.t, tr.y[:, 0]).period_s, phase_history(tr.t, tr.y).phase[-1]))
    (p1, ph1), (p2, ph2) = runs
    assert abs(p1 / p2 - 1) < 2e-3
    assert np.max(np.abs(circular_diff(ph1, ph2))) < 0.01


def test_time_scale_scales_the_period_exactly():
    base = KimuraParams()
    p1 = _period(base, 2.5e-4, "rk4")
    # dt scaled with k keeps the discrete map identical: the ratio is exact to sampling.
    p3 = _period(base.replace(time_scale=3.0), 7.5e-4, "rk4")
    assert p3 / p1 == pytest.approx(3.0, rel=1e-4)


def test_u0_scales_amplitude_and_not_period():
    def run(u0):
        p = KimuraParams(u0=u0)
        tr = simulate(CPGNetwork(ONE, p), 20.0, x0=X1 * u0 / 2.0)
        return measure_oscillation(tr.t, tr.y[:, 0]).require()

    a, b = run(1.0), run(4.0)
    assert b.amplitude / a.amplitude == pytest.approx(4.0, rel=1e-6)
    assert b.period_s == pytest.approx(a.period_s, rel=1e-6)


def test_thesis_single_oscillator_golden():
    # Table 5.1 parameters, RK4 at 0.25 ms: measured period 0.6273 s, peak 0.745 (Euler at 1 ms: 0.749).
    tr = simulate(CPGNetwork(ONE), 20.0, x0=X1, dt=2.5e-4, method="rk4")
    o = measure_oscillation(tr.t, tr.y[:, 0])
    assert o.period_s == pytest.approx(0.6273, abs=5e-4)
    assert o.amplitude == pytest.approx(0.745, abs=2e-3)
    assert o.fraction_positive == pytest.approx(0.5, abs=0.01)


@pytest.mark.parametrize(
    "field,value",
    [
        ("tau", 0.0),
        ("tau", -1.0),
        ("tau_prime", 0.0),
        ("beta", math.nan),
        ("u0", math.inf),
        ("w_fe", -1.0),
        ("time_scale", 0.0),
    ],
)
def test_bad_parameters_are_refused(field, value):
    with pytest.raises(ParameterError, match=field):
        KimuraParams(**{field: value})


def test_bad_weights_are_refused():
    with pytest.raises(ShapeError, match=r"\(5, 6\)"):
        CPGNetwork(np.zeros((5, 6)))
    w = np.zeros((6, 6))
    w[2, 3] = np.nan
    with pytest.raises(ShapeError, match="NaN"):
        CPGNetwork(w)


def test_bad_step_inputs_are_refused():
    net = gait_network("tripod")
    with pytest.raises(ShapeError):
        net.step(np.zeros((5, 4)))
    with pytest.raises(UnknownNameError, match="rk4"):
        net.step(THESIS_INITIAL_STATE, method="midpoint")
    with pytest.raises(ParameterError, match="dt"):
        net.step(THESIS_INITIAL_STATE, dt=1.0)


def test_step_is_pure():
    net = gait_network("tripod")
    x = THESIS_INITIAL_STATE.copy()
    y = net.step(x)
    assert np.array_equal(x, THESIS_INITIAL_STATE) and not np.array_equal(x, y)
    assert kernels.N_PARAM_ROWS == net.rows.shape[0]
