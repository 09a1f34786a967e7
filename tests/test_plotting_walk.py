"""The walking figures (thesis Ch. 5) from short real runs: valid PNGs, shape checks."""

from __future__ import annotations

import numpy as np
import pytest

from hexcpg.errors import ParameterError, ShapeError
from hexcpg.experiments.kinematic_walk import kinematic_walk
from hexcpg.experiments.tracking_scenario import track_section_5_3
from hexcpg.plotting import plot_footfall, plot_mapping_cycle, plot_stability, plot_tracking

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def walk():
    return kinematic_walk("tripod", cycles=2)


@pytest.fixture(scope="module")
def track():
    """The Section 5.3 cycle, every 20th tick (1 kHz is plenty for a figure)."""
    tr = track_section_5_3("pinv")
    return tr, slice(None, None, 20)


def _assert_png(path):
    assert path.exists()
    with path.open("rb") as f:
        assert f.read(8) == PNG_SIGNATURE
    assert path.stat().st_size > 10_000


def _stability_t(walk):
    """Times of the stability trace, which covers the cycles after the first."""
    log, n = walk.log, len(walk.stability.longitudinal_m)
    start = int(round(walk.period_s / (log.t[1] - log.t[0])))
    return log.t[start : start + n]


def test_mapping_cycle(walk, tmp_path):
    log, leg = walk.log, 1
    out = plot_mapping_cycle(
        log.t, log.y, log.target, log.target[0, leg], log.swing, tmp_path / "sub" / "mapping.png", leg=leg
    )
    assert out == tmp_path / "sub" / "mapping.png"
    _assert_png(out)


def test_mapping_cycle_accepts_all_legs_p0(walk, tmp_path):
    log = walk.log
    _assert_png(
        plot_mapping_cycle(
            log.t, log.y, log.target, log.target[0], log.swing, tmp_path / "m.png", leg=5, title="all P0"
        )
    )


@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
def test_tracking(track, tmp_path):
    tr, s = track
    log = tr.log
    out = plot_tracking(
        log.t[s],
        log.error[s],
        log.qdot[s],
        log.q[s],
        log.foot[s],
        log.target[s],
        log.swing[s],
        tmp_path / "tracking.png",
        leg=tr.leg,
    )
    _assert_png(out)


@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
def test_tracking_has_a_zoomed_error_panel_that_shows_the_retract_error(track, tmp_path, monkeypatch):
    # Issue 13: scaled to +-12 mm, the sub-millimetre error the claim is about could not be read.
    from hexcpg import plotting

    tr, s = track
    log = tr.log
    axes = {}
    save = plotting._save

    def keep(fig, path):
        axes.update({ax.get_title(): (ax.get_ylim(), [ln.get_ydata() for ln in ax.get_lines()]) for ax in fig.axes})
        return save(fig, path)

    monkeypatch.setattr(plotting, "_save", keep)
    plotting.plot_tracking_log(log, tmp_path / "t.png", leg=tr.leg)
    full = next(v for k, v in axes.items() if k.startswith("(a) "))
    zoom = next(v for k, v in axes.items() if k.startswith("(a') "))
    assert zoom[0] == pytest.approx((-1.0, 1.0))  # +-2x the thesis's 0.5 mm
    assert full[0][1] - full[0][0] > 5.0  # the full panel spans the lift-off's millimetres
    # the retract error (0.04 mm here) is drawn in the zoom at a readable scale: > 1 % of its height
    retract = ~log.swing[:, tr.leg]
    e = np.abs(1e3 * log.error[retract, tr.leg])
    assert 0.01 * 2.0 < e.max() < 1.0


def test_footfall(walk, tmp_path):
    _assert_png(plot_footfall(walk.log.t, walk.log.swing, tmp_path / "footfall.png"))


def test_stability(walk, tmp_path):
    t = _stability_t(walk)
    _assert_png(plot_stability(t, walk.stability.longitudinal_m, tmp_path / "stab.png", title="tripod"))


def test_mapping_cycle_rejects_bad_shapes(walk, tmp_path):
    log, p = walk.log, tmp_path / "x.png"
    p0 = log.target[0, 0]
    with pytest.raises(ShapeError):
        plot_mapping_cycle(log.t[:-1], log.y, log.target, p0, log.swing, p)
    with pytest.raises(ShapeError):
        plot_mapping_cycle(log.t, log.y[:-1], log.target, p0, log.swing, p)
    with pytest.raises(ShapeError):
        plot_mapping_cycle(log.t, log.y, log.target[:, :, :2], p0, log.swing, p)
    with pytest.raises(ShapeError):
        plot_mapping_cycle(log.t, log.y, log.target, p0[:2], log.swing, p)
    for leg in (-1, 6, 1.0, True):
        with pytest.raises(ParameterError):
            plot_mapping_cycle(log.t, log.y, log.target, p0, log.swing, p, leg=leg)
    assert not p.exists()


def test_tracking_rejects_bad_shapes(track, tmp_path):
    tr, s = track
    log, p = tr.log, tmp_path / "x.png"
    args = [log.t[s], log.error[s], log.qdot[s], log.q[s], log.foot[s], log.target[s], log.swing[s]]
    for i in range(len(args)):
        bad = list(args)
        bad[i] = bad[i][:-1]
        with pytest.raises(ShapeError):
            plot_tracking(*bad, p)
    with pytest.raises(ShapeError):
        plot_tracking(args[0], *[a[:, :3] for a in args[1:]], p)
    with pytest.raises(ParameterError):
        plot_tracking(*args, p, leg=6)
    assert not p.exists()


def test_footfall_and_stability_reject_bad_shapes(walk, tmp_path):
    log, p = walk.log, tmp_path / "x.png"
    with pytest.raises(ShapeError):
        plot_footfall(log.t, log.swing[1:], p)
    with pytest.raises(ShapeError):
        plot_footfall(log.t, log.swing[:, :5], p)
    with pytest.raises(ShapeError):
        plot_footfall(log.t[:1], log.swing[:1], p)
    lon = walk.stability.longitudinal_m
    with pytest.raises(ShapeError):
        plot_stability(log.t, lon, p)
    with pytest.raises(ShapeError):
        plot_stability(log.t[: len(lon)], lon[:, None], p)
    with pytest.raises(ShapeError):
        plot_stability(log.t[:3], np.full(3, np.nan), p)
    assert not p.exists()


@pytest.mark.parametrize("gait", ["tripod", "quadruped", "wave"])
@pytest.mark.parametrize("preset", ["default", "thesis"])
def test_footfall_duty_labels_equal_the_metrics(gait, preset, tmp_path, monkeypatch):
    # Issue 13: the tripod's figure said 0.58 where the metrics said 0.50 (it counted the first
    # cycle). The labels must be the walk's measured duty factors, for every gait that walks.
    from hexcpg import plotting
    from hexcpg.errors import HexcpgError

    try:
        res = kinematic_walk(gait, preset, cycles=4)
    except HexcpgError:  # the thesis tripod: its CPG runs away, nothing walks
        assert (gait, preset) == ("tripod", "thesis")
        return
    shown: list[str] = []
    save = plotting._save

    def keep_labels(fig, path):
        shown.extend(t.get_text() for t in fig.axes[0].texts)
        return save(fig, path)

    monkeypatch.setattr(plotting, "_save", keep_labels)
    _assert_png(plot_footfall(res.log.t, res.log.swing, tmp_path / "f.png", period_s=res.period_s))
    labels = [float(s) for s in shown if s != "duty"]
    assert len(labels) == 6
    rows = dict(zip(("L1", "L2", "L3", "R3", "R2", "R1"), labels))
    for leg, duty in res.duty_factor.items():
        assert rows[leg] == pytest.approx(duty, abs=0.005), leg
    # the check can fail: labels over the whole log (the start-up cycle in) miss by more
    # (default gaits measured: 0.106 tripod, 0.065 quadruped, 0.018 wave)
    if preset == "default":
        whole = plotting.footfall_duty(res.log.t, res.log.swing)
        assert max(abs(whole[k] - res.duty_factor[k]) for k in whole) > 0.01


def test_the_gait_transition_and_map_figures_of_the_cli_are_written(tmp_path):
    from hexcpg.cpg.runs import gait_run
    from hexcpg.cpg.sweep import oscillation_map
    from hexcpg.cpg.transition import transition
    from hexcpg.plotting import plot_gait_run, plot_oscillation_map_bounds, plot_transition

    run = gait_run("tripod", "default", 3, None, None, lambda done, total: None)
    r = transition("tripod", "wave", "default")
    beta, w_fe = np.linspace(1.0, 3.0, 2), np.linspace(1.0, 3.0, 2)
    m = oscillation_map(list(beta), list(w_fe))
    paths = [
        plot_gait_run(run, "tripod", "default", tmp_path / "gait.png"),
        plot_transition(r, tmp_path / "switch.png"),
        plot_oscillation_map_bounds(beta, w_fe, m.period_s, tmp_path / "map.png"),
    ]
    for p in paths:
        assert p.stat().st_size > 1000 and p.read_bytes()[:4] == b"\x89PNG"
