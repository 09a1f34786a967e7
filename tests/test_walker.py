"""The control tick: compiled equals reference, the tick is pure, telemetry survives a crash."""

import csv

import numpy as np
import pytest

from hexcpg.control.tracking import LAWS
from hexcpg.walk import TelemetryCSV, export_log, make_walker, walk_mapping
from hexcpg.walker import WalkLog, run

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


def test_telemetry_rows_are_on_disk_while_running(tmp_path):
    walker, state = make_walker("tripod")
    path = tmp_path / "telemetry.csv"
    seen = []
    with TelemetryCSV(path) as telemetry:
        def on_tick(tk):
            telemetry(tk)
            seen.append(sum(1 for _ in path.open()))  # read back while the file is open
        run(walker, state, 20, on_tick)
    assert seen == list(range(2, 22))  # header + one flushed row per tick
    rows = list(csv.DictReader(path.open()))
    assert len(rows) == 20 and float(rows[-1]["t_s"]) == pytest.approx(0.19)
    assert len(rows[0]) == 1 + 6 + 6 + 24 + 18 + 18 + 6


def test_export_round_trips(tmp_path):
    walker, state = make_walker("wave", mapping=walk_mapping("default"))
    _, log = run(walker, state, 50)
    npz = np.load(export_log(log, tmp_path / "walk.npz"))
    for k in WalkLog.__dataclass_fields__:
        np.testing.assert_array_equal(npz[k], getattr(log, k))
    rows = list(csv.DictReader(export_log(log, tmp_path / "walk.csv").open()))
    q = np.array([[float(r[f"q{j + 1}_{leg}_rad"]) for leg in ("L1", "L2", "L3", "R3", "R2", "R1")
                   for j in range(4)] for r in rows])
    np.testing.assert_allclose(q, log.q.reshape(50, 24), atol=1e-8)
    with pytest.raises(Exception, match="csv or .npz"):
        export_log(log, tmp_path / "walk.txt")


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
