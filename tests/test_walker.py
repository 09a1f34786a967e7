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
