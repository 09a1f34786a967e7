"""Sensor models: attitude conversions, the mySen-M IMU, and touch from AX-12A loads.

Tolerances: conversions are a few float64 trig operations on unit quaternions, so
round-off is ~1e-15; 1e-9 rad is used where arctan2 near gimbal lock loses digits
(pitch is kept 1e-3 rad away from +-pi/2, which costs at most ~1e-13 in roll/yaw).
IMU readings must be whole 0.1 deg steps to 1e-9 of a step (k * step in float64 is
exact to ~1e-16 relative).
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexcpg.errors import ParameterError, ShapeError
from hexcpg.locomotion.touch import (
    DIRECTION_DEADBAND_NM,
    LOAD_DIRECTION_BIT,
    LOAD_RESOLUTION,
    calibrate_direction_sign,
    load_register,
    quantise_load,
    touch_accuracy,
    touch_direction_step,
    touch_from_direction,
    touch_from_load,
    touch_tick,
)
from hexcpg.sim.sensors import (
    IMU_RATE_HZ,
    IMU_RESOLUTION_RAD,
    IMU_ROLL_PITCH_ACCURACY_RAD,
    IMU_YAW_ACCURACY_RAD,
    ImuModel,
    ImuSampler,
    ImuState,
    imu_init,
    imu_read,
    quat_to_rpy,
    rpy_to_quat,
    wrap_angle,
)

TOL = 1e-9
SPEC = np.array([IMU_ROLL_PITCH_ACCURACY_RAD, IMU_ROLL_PITCH_ACCURACY_RAD, IMU_YAW_ACCURACY_RAD])


def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def quat_to_matrix(q):
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


angle = st.floats(-math.pi + 1e-6, math.pi, allow_nan=False)
pitch_angle = st.floats(-math.pi / 2 + 1e-3, math.pi / 2 - 1e-3, allow_nan=False)


# ----------------------------------------------------------------- attitude conventions


def test_90_deg_yaw_turns_the_nose_left():
    q = rpy_to_quat(0.0, 0.0, math.pi / 2)
    np.testing.assert_allclose(q, [math.sqrt(0.5), 0, 0, math.sqrt(0.5)], atol=TOL)
    np.testing.assert_allclose(quat_to_matrix(q) @ [1, 0, 0], [0, 1, 0], atol=TOL)  # x -> y (left)
    np.testing.assert_allclose(quat_to_rpy(q), [0, 0, math.pi / 2], atol=TOL)


def test_positive_pitch_is_nose_down_and_positive_roll_lifts_the_left_side():
    p = math.radians(10)
    nose = quat_to_matrix(rpy_to_quat(0.0, p, 0.0)) @ [1, 0, 0]
    np.testing.assert_allclose(nose, [math.cos(p), 0, -math.sin(p)], atol=TOL)
    assert nose[2] < 0
    left = quat_to_matrix(rpy_to_quat(math.radians(10), 0.0, 0.0)) @ [0, 1, 0]
    assert left[2] > 0
    np.testing.assert_allclose(quat_to_rpy([math.cos(p / 2), 0, math.sin(p / 2), 0]), [0, p, 0], atol=TOL)


@given(angle, pitch_angle, angle)
def test_quaternion_is_rz_ry_rx(r, p, y):
    np.testing.assert_allclose(quat_to_matrix(rpy_to_quat(r, p, y)), rot_z(y) @ rot_y(p) @ rot_x(r), atol=TOL)


@given(angle, pitch_angle, angle)
def test_rpy_round_trip(r, p, y):
    back = np.array(quat_to_rpy(rpy_to_quat(r, p, y)))
    np.testing.assert_allclose(wrap_angle(back - [r, p, y]), 0.0, atol=TOL)


@given(st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4))
def test_quat_round_trip_up_to_sign(v):
    q = np.array(v)
    if np.linalg.norm(q) < 1e-3:
        return
    q = q / np.linalg.norm(q)
    q2 = rpy_to_quat(*quat_to_rpy(q))
    # q and -q are one rotation, and near gimbal lock roll and yaw are not unique, so
    # compare |<q, q2>|; GIMBAL_LOCK_TOL keeps the rotation within ~1e-8 rad, and
    # |<q, q2>| = cos(angle / 2) then differs from 1 by ~1e-17, so 1e-6 is loose.
    assert abs(float(q @ q2)) == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("r, p, y", [(0.3, math.pi / 2, 1.0), (-0.7, -math.pi / 2, 2.0), (0.0, math.pi / 2, 0.0)])
def test_gimbal_lock_gives_roll_zero_and_the_defined_combination(r, p, y):
    q = rpy_to_quat(r, p, y)
    r2, p2, y2 = quat_to_rpy(q)
    # exactly at lock, cos(pitch) is ~1e-16 and every formula is a few float64 operations
    assert r2 == 0.0 and p2 == pytest.approx(p, abs=1e-12)
    assert wrap_angle(y2 - (y - r if p > 0 else y + r)) == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(quat_to_matrix(rpy_to_quat(r2, p2, y2)), quat_to_matrix(q), atol=1e-12)


def test_half_turn_about_x_plus_z_is_pitch_minus_90():
    # found by hypothesis: R31 = 1 and R32 = R33 = 0, where plain atan2 formulas give (0, -90, 0) deg
    q = np.array([0.0, 1.0, 0.0, 1.0])
    r, p, y = quat_to_rpy(q)
    assert p == pytest.approx(-math.pi / 2, abs=1e-12)
    np.testing.assert_allclose(quat_to_matrix(rpy_to_quat(r, p, y)), quat_to_matrix(q), atol=1e-12)


def test_quat_to_rpy_is_vectorised_and_normalises():
    rpy = np.array([[0.1, -0.2, 3.0], [-1.0, 0.5, -2.5]])
    q = rpy_to_quat(rpy[:, 0], rpy[:, 1], rpy[:, 2])
    assert q.shape == (2, 4)
    r, p, y = quat_to_rpy(np.stack([q, 3.0 * q]))  # (2, 2, 4); scale must not matter
    assert r.shape == (2, 2)
    np.testing.assert_allclose(np.stack([r, p, y], axis=-1), np.stack([rpy, rpy]), atol=TOL)


@pytest.mark.parametrize("bad", [[1, 0, 0], [0, 0, 0, 0], [np.nan, 0, 0, 1], "abcd", [[1, 0], [0, 0]]])
def test_quat_to_rpy_rejects_bad_input(bad):
    with pytest.raises(ShapeError):
        quat_to_rpy(bad)


def test_wrap_angle_is_half_open():
    np.testing.assert_allclose(wrap_angle([math.pi, -math.pi, 3 * math.pi, 0.5]), [math.pi, math.pi, math.pi, 0.5])


# ------------------------------------------------------------------------------ the IMU


def read_series(model, state, ts, true, rng):
    out = []
    states = []
    for t, tr in zip(ts, true):
        state, reading = imu_read(model, state, t, tr, rng)
        out.append(reading)
        states.append(state)
    return np.array(out), states


def test_mysen_m_defaults_fit_the_spec():
    m = ImuModel.mysen_m()
    assert m == ImuModel()
    assert m.rate_hz == IMU_RATE_HZ == 100.0
    assert m.resolution_rad == pytest.approx(math.radians(0.1))
    bias, sigma = np.array(m.bias_limit_rad), np.array(m.noise_std_rad)
    np.testing.assert_allclose(bias, 0.3 * SPEC)
    # bias + 2.576 sigma + res/2 == spec (to round-off)
    np.testing.assert_allclose(bias + 2.576 * sigma + IMU_RESOLUTION_RAD / 2, SPEC, rtol=1e-12)


def test_sample_and_hold_at_100_hz_when_called_at_500_hz(rng):
    m = ImuModel.mysen_m()
    state = imu_init(m, rng)
    ts = np.arange(500) * 0.002  # 1 s at 500 Hz
    readings, states = read_series(m, state, ts, np.zeros((500, 3)), rng)
    idx = np.array([s.sample_index for s in states])
    np.testing.assert_array_equal(idx, np.arange(500) // 5)  # a new sample every 5th call
    for k in range(100):
        block = readings[5 * k : 5 * k + 5]
        assert np.all(block == block[0])
        assert states[5 * k].t_sample_s == pytest.approx(k * 0.01, abs=1e-12)


def test_sampled_value_is_the_truth_at_the_sample_time():
    m = ImuModel.ideal()
    rng = np.random.default_rng(0)
    state = imu_init(m, rng)
    ts = np.arange(50) * 0.002
    true = np.stack([ts, -ts, 2 * ts], axis=1)
    readings, _ = read_series(m, state, ts, true, rng)
    held_at = (np.arange(50) // 5) * 5
    np.testing.assert_allclose(readings, true[held_at], atol=1e-15)


def test_slow_caller_gets_a_new_sample_every_call_and_mean_rate_holds():
    m = ImuModel.ideal()
    rng = np.random.default_rng(0)
    state = imu_init(m, rng)
    # 333 Hz: the grid keeps the 100 Hz mean rate (100 +- 1 samples in 1 s), where
    # re-anchoring at each call would give 83 Hz.
    ts = np.arange(333) * 0.003
    _, states = read_series(m, state, ts, np.zeros((333, 3)), rng)
    assert len({s.sample_index for s in states}) in (99, 100, 101)
    # 50 Hz: each call is past the next grid point
    state = imu_init(m, rng)
    _, states = read_series(m, state, np.arange(10) * 0.02, np.zeros((10, 3)), rng)
    assert [s.sample_index for s in states] == list(range(0, 20, 2))


def test_imu_read_is_pure(rng):
    m = ImuModel.mysen_m()
    s0 = imu_init(m, rng)
    s1, r1 = imu_read(m, s0, 0.0, [0.1, 0.2, 0.3], rng)
    assert s0.reading_rad is None and s0.sample_index == -1 and s0.t_sample_s is None
    assert s1 is not s0 and s1.sample_index == 0
    with pytest.raises(ValueError):
        r1[0] = 1.0  # read-only
    s2, r2 = imu_read(m, s1, 0.005, [9.9, 9.9, 9.9], rng)  # not due: held, truth ignored
    assert s2 is s1 and np.array_equal(r1, r2)


def test_error_within_spec_in_99_percent_of_20000_samples(rng):
    m = ImuModel.mysen_m()
    n = 20000
    true = np.column_stack([rng.uniform(-0.5, 0.5, n), rng.uniform(-0.5, 0.5, n), rng.uniform(-np.pi, np.pi, n)])
    # a drawn bias over 20000 samples, and the largest bias either way over 5000 each
    for bias, k in ((None, n), (0.3 * SPEC, 5000), (-0.3 * SPEC, 5000)):
        state = imu_init(m, rng, bias_rad=bias)
        readings, _ = read_series(m, state, np.arange(k) / 100.0, true[:k], rng)
        err = np.abs(wrap_angle(readings - true[:k]))
        within = np.mean(err <= SPEC, axis=0)
        # >= 99.5 % expected even at the largest bias (one 2.576-sigma tail); the binomial
        # sd of the fraction is 0.05 % at 20000 samples and 0.1 % at 5000, so 99 % is
        # 5 sd or more below what the model gives.
        assert np.all(within >= 0.99), within


def test_readings_are_multiples_of_the_resolution_and_wrapped(rng):
    m = ImuModel.mysen_m()
    state = imu_init(m, rng)
    n = 2000
    true = rng.uniform(-np.pi, np.pi, (n, 3))
    true[:100, 2] = np.pi - 1e-4  # heading near +-180 deg, where wrapping meets quantising
    readings, _ = read_series(m, state, np.arange(n) / 100.0, true, rng)
    steps = readings / IMU_RESOLUTION_RAD
    np.testing.assert_allclose(steps, np.round(steps), atol=TOL)
    assert np.all(readings > -np.pi) and np.all(readings <= np.pi + 1e-12)


@settings(max_examples=200)
@given(st.floats(-50, 50, allow_nan=False))
def test_quantised_wrap_on_any_angle(a):
    m = ImuModel(bias_limit_rad=(0, 0, 0), noise_std_rad=(0, 0, 0))
    s, r = imu_read(m, imu_init(m, np.random.default_rng(0)), 0.0, [a, a, a], np.random.default_rng(0))
    steps = r / IMU_RESOLUTION_RAD
    assert np.allclose(steps, np.round(steps), atol=TOL)
    assert np.all(np.abs(steps) <= 1800) and np.all(steps > -1800)
    # the reading is the truth to within half a step, modulo a full turn
    assert np.all(np.abs(wrap_angle(r - a)) <= IMU_RESOLUTION_RAD / 2 + 1e-12)


def test_same_seed_same_readings():
    m = ImuModel.mysen_m()
    ts = np.arange(200) * 0.002
    true = np.zeros((200, 3))

    def run(seed):
        rng = np.random.default_rng(seed)
        return read_series(m, imu_init(m, rng), ts, true, rng)[0]

    np.testing.assert_array_equal(run(7), run(7))
    assert not np.array_equal(run(7), run(8))


@pytest.mark.parametrize(
    "model",
    [
        ImuModel.mysen_m(),  # 0.1 deg: the wrap on the step count
        ImuModel.ideal(),  # no quantisation
        ImuModel(resolution_rad=0.007),  # a step that does not divide the turn: the float wrap
    ],
    ids=["mysen-m", "ideal", "odd-step"],
)
def test_compiled_sampler_equals_imu_read(model):
    """The loop's compiled ImuSampler reads what imu_read reads (same bias, same draws, same wrap and
    quantisation) over 3000 reads at 200 Hz of angles that cross +-pi: bit for bit where the reading
    is quantised; unquantised, to 1e-12 rad (the two wrap by fmod and by a floored modulo, which may
    differ in the last bit of 2 pi, ~1e-15)."""
    tol = 1e-12 if model.resolution_rad == 0.0 else 0.0
    rng_a, rng_b = np.random.default_rng(7), np.random.default_rng(7)
    sampler, state = ImuSampler(model, rng_a), imu_init(model, rng_b)
    truth = np.random.default_rng(8).uniform(-4.0, 4.0, size=(3000, 3))
    truth[::7] = [math.pi - 1e-4, -math.pi + 1e-4, math.pi]  # at the wrap
    for k, tr in enumerate(truth):
        got = sampler.read(k * 0.005, tr.copy())
        state, want = imu_read(model, state, k * 0.005, tr, rng_b)
        assert np.max(np.abs(got - want)) <= tol, (k, got, want)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(rate_hz=0.0),
        dict(rate_hz=math.inf),
        dict(rate_hz=True),
        dict(bias_limit_rad=(0.1, -0.1, 0.0)),
        dict(noise_std_rad=(0.1, 0.1)),
        dict(resolution_rad=-1e-3),
        dict(resolution_rad=math.nan),
    ],
)
def test_imu_model_rejects_bad_parameters(kwargs):
    with pytest.raises(ParameterError):
        ImuModel(**kwargs)


def test_imu_read_rejects_bad_input(rng):
    m = ImuModel.mysen_m()
    s = imu_init(m, rng)
    with pytest.raises(ShapeError):
        imu_read(m, s, 0.0, [0.0, 0.0], rng)
    with pytest.raises(ShapeError):
        imu_read(m, s, 0.0, [0.0, np.nan, 0.0], rng)
    with pytest.raises(ParameterError):
        imu_read(m, s, math.nan, [0.0, 0.0, 0.0], rng)
    with pytest.raises(ParameterError):
        imu_read(m, s, 0.0, [0.0, 0.0, 0.0], 42)  # a seed is not a Generator
    with pytest.raises(ParameterError):
        imu_init(m, 42)
    s1, _ = imu_read(m, s, 1.0, [0.0, 0.0, 0.0], rng)
    with pytest.raises(ParameterError):
        imu_read(m, s1, 0.5, [0.0, 0.0, 0.0], rng)  # time runs backwards
    with pytest.raises(ParameterError):
        imu_read(m, "state", 0.0, [0.0, 0.0, 0.0], rng)
    assert isinstance(s1, ImuState)


# ------------------------------------------------------------------------ touch detection

SIGN = np.array([1, -1, 1, -1, 1, -1])


def test_direction_detector_deadband_holds_the_previous_decision():
    db = 0.05
    leg0 = np.array([0.0, 0.2, 0.03, -0.03, -0.2, 0.01, 0.06])
    want = np.array([False, True, True, True, False, False, True])  # inside +-db: hold
    load = np.zeros((7, 6))
    load[:, 0] = leg0
    load[:, 1] = -leg0  # leg 1 has sign -1: the same decisions
    got = touch_from_direction(load, SIGN, db)
    np.testing.assert_array_equal(got[:, 0], want)
    np.testing.assert_array_equal(got[:, 1], want)
    assert not got[:, 2:].any()
    # a single sample inside the deadband is False (or `initial`)
    assert not touch_from_direction(np.full(6, 0.01), SIGN, db).any()
    np.testing.assert_array_equal(touch_from_direction(np.full(6, 0.01), SIGN, db, initial=True), np.ones(6, bool))
    np.testing.assert_array_equal(touch_from_direction(np.full(6, 0.1), SIGN, db), SIGN > 0)


def test_direction_detector_in_chunks_equals_whole(rng):
    load = rng.normal(0, 0.05, (100, 6))
    whole = touch_from_direction(load, SIGN)
    first = touch_from_direction(load[:40], SIGN)
    second = touch_from_direction(load[40:], SIGN, initial=first[-1])
    np.testing.assert_array_equal(np.vstack([first, second]), whole)


def test_touch_tick_equals_the_step_and_keeps_the_state_when_nothing_was_read(rng):
    """The controller's compiled touch (joint-1 column of the loads) decides as touch_direction_step,
    legs not read (NaN) included; with no joint-1 load read at all it says so (None)."""
    sign = np.array([1.0, 1.0, 1.0, -1.0, -1.0, -1.0])
    prev = np.zeros(6, bool)
    for _ in range(500):
        load = rng.normal(0.0, 3 * DIRECTION_DEADBAND_NM, size=(6, 4))
        load[rng.random(6) < 0.2, 0] = np.nan
        got = touch_tick(load, prev, sign)
        assert got is not None and got is not prev
        assert np.array_equal(got, touch_direction_step(load[:, 0], prev, sign))
        prev = got
    assert touch_tick(np.full((6, 4), np.nan), prev, sign) is None


@given(st.lists(st.floats(-1, 1, allow_nan=False), min_size=6, max_size=60))
def test_flipping_sign_and_load_gives_the_same_decisions(v):
    load = np.array(v[: len(v) // 6 * 6]).reshape(-1, 6)
    np.testing.assert_array_equal(touch_from_direction(load, SIGN, 0.1), touch_from_direction(-load, -SIGN, 0.1))


def test_load_detector_hysteresis():
    thr, hys = 1.0, 0.4  # on at |load| >= 1.0, off below 0.6
    leg0 = np.array([0.0, 0.8, 1.0, 0.8, 0.61, 0.59, 0.8, -1.2, 0.7])
    want = np.array([False, False, True, True, True, False, False, True, True])
    load = np.zeros((9, 6))
    load[:, 3] = leg0
    got = touch_from_load(load, thr, hys)
    np.testing.assert_array_equal(got[:, 3], want)
    assert not np.delete(got, 3, axis=1).any()
    # without hysteresis it is memoryless
    np.testing.assert_array_equal(touch_from_load(load, thr)[:, 3], np.abs(leg0) >= thr)
    assert touch_from_load(np.full(6, 0.8), thr, hys).sum() == 0
    assert touch_from_load(np.full(6, 0.8), thr, hys, initial=True).all()


def test_quantise_load_matches_the_register():
    step = 1.5 / 1023
    assert LOAD_RESOLUTION == pytest.approx(1 / 1023)
    np.testing.assert_allclose(
        quantise_load([0.0, 0.4 * step, 0.6 * step, -0.6 * step, 512 * step + 1e-6]),
        [0.0, 0.0, step, -step, 512 * step],
        rtol=1e-12,
    )
    np.testing.assert_allclose(quantise_load([2.0, -5.0]), [1.5, -1.5])  # saturates at stall
    np.testing.assert_allclose(quantise_load(1.0, stall_nm=2.0), round(1.0 / (2.0 / 1023)) * 2.0 / 1023)
    np.testing.assert_array_equal(
        load_register([0.0, 0.75, -0.75, -9.0, -1e-9]), [0, 512, 512 | LOAD_DIRECTION_BIT, 1023 | 1024, 0]
    )
    assert quantise_load(np.zeros((3, 6))).shape == (3, 6)
    with pytest.raises(ParameterError):
        quantise_load(0.1, stall_nm=0.0)
    with pytest.raises(ShapeError):
        quantise_load([0.1, np.inf])


def test_default_deadband_is_ten_register_units():
    assert DIRECTION_DEADBAND_NM == pytest.approx(10 * 1.5 / 1023)


def test_touch_accuracy_on_hand_made_cases():
    truth = np.zeros((4, 6), bool)
    truth[:2] = True  # 12 positives, 12 negatives
    perfect = touch_accuracy(truth, truth)
    assert perfect == {"accuracy": 1.0, "balanced_accuracy": 1.0, "precision": 1.0, "recall": 1.0, "n": 24.0}
    always = touch_accuracy(np.ones_like(truth), truth)
    assert always == {"accuracy": 0.5, "balanced_accuracy": 0.5, "precision": 0.5, "recall": 1.0, "n": 24.0}
    never = touch_accuracy(np.zeros_like(truth), truth)
    assert never == {"accuracy": 0.5, "balanced_accuracy": 0.5, "precision": 1.0, "recall": 0.0, "n": 24.0}
    # 3 of 12 positives missed, 2 of 12 false alarms
    det = truth.copy()
    det[0, :3] = False
    det[3, :2] = True
    m = touch_accuracy(det, truth)
    assert m["accuracy"] == pytest.approx(19 / 24)
    assert m["recall"] == pytest.approx(9 / 12)
    assert m["precision"] == pytest.approx(9 / 11)
    assert m["balanced_accuracy"] == pytest.approx((9 / 12 + 10 / 12) / 2)
    assert all(isinstance(v, float) for v in m.values())


def test_touch_accuracy_with_one_class_absent_is_finite():
    none = np.zeros((5, 6), bool)
    m = touch_accuracy(none, none)
    assert m == {"accuracy": 1.0, "balanced_accuracy": 1.0, "precision": 1.0, "recall": 1.0, "n": 30.0}
    m = touch_accuracy(np.ones_like(none), none)  # all false alarms, no contact to find
    assert m == {"accuracy": 0.0, "balanced_accuracy": 0.0, "precision": 0.0, "recall": 1.0, "n": 30.0}
    m = touch_accuracy(none, ~none)  # every contact missed
    assert m == {"accuracy": 0.0, "balanced_accuracy": 0.0, "precision": 1.0, "recall": 0.0, "n": 30.0}
    assert not any(math.isnan(v) for v in m.values())


def test_touch_accuracy_rejects_bad_input():
    with pytest.raises(ShapeError):
        touch_accuracy(np.zeros((3, 6), bool), np.zeros((4, 6), bool))
    with pytest.raises(ShapeError):
        touch_accuracy(np.zeros((3, 5), bool), np.zeros((3, 5), bool))
    with pytest.raises(ShapeError):
        touch_accuracy(np.zeros((0, 6), bool), np.zeros((0, 6), bool))
    with pytest.raises(ShapeError):
        touch_accuracy(np.full((2, 6), 0.5), np.zeros((2, 6), bool))


def test_calibrate_direction_sign_recovers_a_known_sign(rng):
    T = 400
    phase = np.arange(T)[:, None] / 50.0 + np.arange(6)[None, :] / 6.0
    truth = np.mod(phase, 1.0) < 0.6  # duty factor 0.6, legs staggered
    sign = np.array([1, 1, -1, -1, 1, -1])
    magnitude = rng.uniform(0.05, 0.3, (T, 6))
    load = np.where(truth, sign * magnitude, -sign * magnitude) + rng.normal(0, 0.01, (T, 6))
    got = calibrate_direction_sign(load, truth)
    np.testing.assert_array_equal(got, sign)
    m = touch_accuracy(touch_from_direction(load, got), truth)
    assert m["accuracy"] > 0.99  # |load| >= 0.05 N m vs 0.01 noise: a 3.5-sigma deadband miss at worst
    # a tie (no information) gives +1
    tie = calibrate_direction_sign(np.zeros((10, 6)), np.zeros((10, 6), bool))
    np.testing.assert_array_equal(tie, np.ones(6))


@pytest.mark.parametrize(
    "call",
    [
        lambda: touch_from_direction(np.zeros((3, 5)), SIGN),
        lambda: touch_from_direction(np.zeros((3, 6)), np.array([1, 0, 1, 1, 1, 1])),
        lambda: touch_from_direction(np.full((3, 6), np.nan), SIGN),
        lambda: touch_from_direction(np.zeros((2, 3, 6)), SIGN),
        lambda: touch_from_direction(np.zeros((3, 6)), SIGN, initial=np.zeros(5, bool)),
        lambda: touch_from_load(np.zeros(7), 1.0),
        lambda: calibrate_direction_sign(np.zeros(6), np.zeros(6, bool)),
        lambda: calibrate_direction_sign(np.zeros((3, 6)), np.zeros((4, 6), bool)),
    ],
)
def test_detectors_reject_bad_shapes(call):
    with pytest.raises(ShapeError):
        call()


@pytest.mark.parametrize(
    "call",
    [
        lambda: touch_from_direction(np.zeros(6), SIGN, -0.1),
        lambda: touch_from_load(np.zeros(6), 0.0),
        lambda: touch_from_load(np.zeros(6), 1.0, -0.1),
        lambda: touch_from_load(np.zeros(6), 1.0, 1.5),
        lambda: touch_from_load(np.zeros(6), math.nan),
    ],
)
def test_detectors_reject_bad_parameters(call):
    with pytest.raises(ParameterError):
        call()
