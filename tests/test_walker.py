"""The control tick: compiled equals reference, the tick is pure, telemetry survives a crash."""

import numpy as np
import pytest

from hexcpg.locomotion.tracking import LAWS
from hexcpg.locomotion.walker import make_walker

FIELDS = ("y", "q", "qdot", "foot", "target", "error")


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("preset", ["default", "thesis"])
def test_compiled_tick_equals_the_numpy_reference(law, preset):
    gait = "tripod" if preset == "default" else "wave"
    walker, s1 = make_walker(gait, preset, law)
    s2 = s1
    for _ in range(250):  # more than a cycle of a thesis wave, 1.25 of a default tripod
        s1, a = walker.tick(s1)
        s2, b = walker.tick_reference(s2)
        for f in FIELDS:
            np.testing.assert_allclose(getattr(a, f), getattr(b, f), atol=1e-9, err_msg=f)
        for f in ("swing", "saturated", "unreachable", "invalid"):
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    np.testing.assert_allclose(s1.cpg, s2.cpg, atol=1e-12)


def test_tick_is_pure():
    walker, state = make_walker("quadruped")
    copies = {k: np.array(getattr(state, k)) for k in ("cpg", "q", "target")}
    mapper_offset = state.mapper.offset.copy()
    a1, t1 = walker.tick(state)
    a2, t2 = walker.tick(state)
    for k, v in copies.items():
        np.testing.assert_array_equal(getattr(state, k), v)
    np.testing.assert_array_equal(state.mapper.offset, mapper_offset)
    np.testing.assert_array_equal(a1.q, a2.q)


def test_feedback_overrides_match_the_reference():
    walker, s1 = make_walker("tripod")
    s2 = s1
    rng = np.random.default_rng(3)
    for k in range(150):
        feet0 = walker.feet0 + rng.normal(0, 1e-3, (6, 3))
        feed = rng.normal(0, 0.05, (6, 2))
        stroke = walker.stroke * (1 + 0.1 * np.sin(k / 20))
        s1, a = walker.tick(s1, feet0=feet0, feed=feed, stroke=stroke)
        s2, b = walker.tick_reference(s2, feet0=feet0, feed=feed, stroke=stroke)
        for f in FIELDS:
            np.testing.assert_allclose(getattr(a, f), getattr(b, f), atol=1e-9, err_msg=f)


@pytest.mark.parametrize("heading", [True, False])
@pytest.mark.parametrize("yaw_rate", [0.0, 0.3])
def test_the_controllers_one_call_tick_equals_the_python_heading_hold_and_stroke(yaw_rate, heading):
    # Controller.step's plain tick (tick_kernel.lean_tick_kernel: the heading hold's turning, the
    # stroke's ends, the tick) against the Python it stands for: feedback_step's heading hold
    # and stroke (heading only), Walker.stroke_ends, then the tick kernel alone. Yaw errors
    # span the wrap at +-pi and the hold's limit; the rate is exact, the rest bit for bit.
    from hexcpg.locomotion.config import WalkConfig
    from hexcpg.locomotion.controller import Controller
    from hexcpg.locomotion.feedback import (
        HEADING_MAX_RATE_RAD_S,
        FeedbackGains,
        FeedbackState,
        feedback_step,
    )
    from hexcpg.locomotion.tick_kernel import TickBuffers, lean_tick_kernel, tick_kernel

    cfg = WalkConfig(yaw_rate_rad_s=yaw_rate)
    ctl = Controller(cfg)
    lean = ctl.lean()
    assert lean is not None and lean.heading
    walker, gains = ctl.walker, FeedbackGains(heading=heading, heading_gain=lean.heading_gain)
    rng = np.random.default_rng(29)
    cpg1, b1 = lean.cpg.copy(), TickBuffers(*(a.copy() for a in lean.buffers))
    cpg2, b2 = lean.cpg.copy(), TickBuffers(*(a.copy() for a in lean.buffers))
    feed = np.zeros((6, 2))
    limited = 0
    for k in range(300):
        t = lean.t_s + k * ctl.dt
        yaw, yaw_ref = rng.uniform(-np.pi, np.pi, 2)
        fs = FeedbackState(np.zeros(2), float(yaw_ref), np.zeros(6))
        _, _, ov = feedback_step(
            gains, fs, walker, None, np.array([0.0, 0.0, yaw]), None, ctl.dt,
            yaw_rate_cmd=lean.yaw_rate_rad_s, stroke=lean.stroke, stroke_yaw_rate=0.0,
        )  # fmt: skip
        aep_ref, pep_ref = walker.stroke_ends(ov.stroke)
        cpg1 = tick_kernel(cpg1, lean.consts, b1, t, lean.feet0, aep_ref, pep_ref, feed)
        aep, pep = np.empty((6, 3)), np.empty((6, 3))
        cpg2, rate = lean_tick_kernel(
            cpg2, lean.consts, b2, t, lean.feet0, lean.stroke, lean.stance_s, lean.centred, aep, pep, feed,
            float(yaw), float(yaw_ref), lean.yaw_rate_rad_s, heading, lean.heading_gain, HEADING_MAX_RATE_RAD_S,
        )  # fmt: skip
        assert rate == ov.yaw_rate_rad_s, (k, rate, ov.yaw_rate_rad_s)
        limited += abs(rate - lean.yaw_rate_rad_s) == HEADING_MAX_RATE_RAD_S
        np.testing.assert_array_equal(aep, aep_ref)
        np.testing.assert_array_equal(pep, pep_ref)
        np.testing.assert_array_equal(cpg2, cpg1)
        for name, x, y in zip(TickBuffers._fields, b2, b1, strict=True):
            np.testing.assert_array_equal(x, y, err_msg=name)
    # with the hold: some ticks at its limit, some inside it; without it, the commanded turning alone
    assert (0 < limited < 300) if heading else limited == 0
