"""Figures laid out like the thesis's, so the two can be compared at a glance.

Every function takes results (never runs a simulation) and writes one PNG.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from numpy.typing import ArrayLike

from .errors import ParameterError, ShapeError
from .legs import LEG_NAMES
from .outputs import atomic_output

plt.rcParams.update({"font.size": 10, "axes.grid": True, "grid.alpha": 0.3})


SAVE_DPI = 120  # every figure's resolution, dots per inch
SAVE_BBOX: str | None = "tight"  # cropped to what is drawn (matplotlib then draws each figure twice)


def _save(fig: Figure, path: str | Path) -> Path:
    path = Path(path)
    try:
        with atomic_output(path) as tmp:  # a temporary file renamed over `path` (hexcpg.outputs)
            fig.savefig(tmp, dpi=SAVE_DPI, bbox_inches=SAVE_BBOX)
    finally:
        plt.close(fig)
    return path


def plot_network_output(
    t: np.ndarray,
    y: np.ndarray,
    path: str | Path,
    title: str,
    last_s: float | None = None,
    switch_s: float | None = None,
    xlabel: str | None = None,
    first_s: float | None = None,
) -> Path:
    """Outputs of six oscillators, one panel per leg (thesis Figs. 5.1-5.3).

    t : (T,) s.  y : (T, 6) CPG outputs y = y_f - y_e.  last_s : show only the last seconds.
    first_s : show only the first seconds (e.g. a network that runs away).
    xlabel : what the time axis is (default "time (s)").
    """
    if last_s is not None:
        keep = t >= t[-1] - last_s
        t, y = t[keep], y[keep]
    if first_s is not None:
        keep = t <= t[0] + first_s
        t, y = t[keep], y[keep]
    fig, axes = plt.subplots(6, 1, figsize=(8, 8), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(t, y[:, i], lw=1.2, color=f"C{i}", label=f"{LEG_NAMES[i]} (oscillator {i + 1})")
        ax.fill_between(t, 0, y[:, i], where=y[:, i] > 0, color=f"C{i}", alpha=0.2)
        ax.set_ylabel("y (-)")
        ax.legend(loc="upper right", fontsize=8)
        if switch_s is not None:
            ax.axvline(switch_s, color="k", ls="--", lw=1)
    axes[-1].set_xlabel(xlabel or "time (s)")
    axes[0].set_title(title)
    return _save(fig, path)


def plot_sweep(
    t: np.ndarray, y: np.ndarray, values: np.ndarray, param: str, path: str | Path, window_s: float = 5.0
) -> Path:
    """Output versus time, one trace per parameter value (thesis Figs. 3.2-3.6)."""
    keep = t <= window_s
    fig, ax = plt.subplots(figsize=(8, 4))
    for k, v in enumerate(values):
        ax.plot(t[keep], y[keep, k], lw=1.2, label=f"{param} = {v:g}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("CPG output y = y_f - y_e")
    ax.set_title(f"Output of CPG according to {param} (cf. thesis Ch. 3.2)")
    ax.legend(loc="upper right", fontsize=8)
    return _save(fig, path)


def plot_gait_run(run: Any, gait: str, preset: str, path: str | Path) -> Path:
    """A gait network's six outputs (``hexcpg gait``, like Figs. 5.1-5.3): the last four periods
    where it oscillates, else the whole run."""
    tr, rep = run.trajectory, run.report
    title = f"Output of CPG network for {gait} gait ({preset} preset)"
    last_s = min(tr.t[-1], 4 * rep.period_s) if rep.healthy else None
    return plot_network_output(tr.t, tr.y, path, title, last_s=last_s)


def plot_transition(r: Any, path: str | Path) -> Path:
    """The six outputs around a gait switch (``hexcpg transition``): from 6 s before it to the end."""
    title, last_s = f"Gait transition {r.from_gait} -> {r.to_gait}", r.t[-1] - r.t_switch_s + 6.0
    return plot_network_output(r.t, r.y, path, title, last_s=last_s, switch_s=r.t_switch_s)


def plot_oscillation_map_bounds(beta: np.ndarray, w_fe: np.ndarray, period: np.ndarray, path: str | Path) -> Path:
    """:func:`plot_oscillation_map` with Matsuoka's bounds of each ``beta`` (``hexcpg map``)."""
    from .cpg.oscillator import KimuraParams
    from .cpg.theory import oscillation_bounds

    bounds = np.array([oscillation_bounds(KimuraParams(beta=b)) for b in beta])
    return plot_oscillation_map(beta, w_fe, period, bounds[:, 0], bounds[:, 1], path)


def plot_oscillation_map(
    beta: np.ndarray, w_fe: np.ndarray, period: np.ndarray, lower: np.ndarray, upper: np.ndarray, path: str | Path
) -> Path:
    """Simulated period over (beta, w_fe) with Matsuoka's bounds drawn on top."""
    fig, ax = plt.subplots(figsize=(7, 5))
    m = ax.pcolormesh(w_fe, beta, period, shading="nearest", cmap="viridis")
    fig.colorbar(m, ax=ax, label="period (s); blank = no oscillation")
    ax.plot(lower, beta, "k:", label="w_fe = 1 + tau/tau' (Matsuoka)")
    ax.plot(upper, beta, "r--", label="w_fe = 1 + beta (Matsuoka)")
    ax.set_xlim(w_fe[0], w_fe[-1])
    ax.set_xlabel("w_fe (-)")
    ax.set_ylabel("beta (-)")
    ax.set_title("Where the oscillator oscillates")
    ax.legend(loc="lower right", fontsize=8)
    return _save(fig, path)


# --- Walking figures (thesis Ch. 5): mapping, tracking, footfall, stability -------------------

# mm, the tracking-error bound the thesis reads off Figs. 5.8-5.9.
THESIS_ERROR_BOUND_MM = 0.5
# mm, the half-height of the zoomed error panel of the tracking figure: twice the bound.
ZOOM_ERROR_MM = 2 * THESIS_ERROR_BOUND_MM
_SWING_COLOUR, _STANCE_COLOUR = "C3", "C0"


def _check_leg(leg: object) -> int:
    """``leg`` as a 0-based index into LEG_NAMES, or ParameterError."""
    if (
        isinstance(leg, (bool, np.bool_))
        or not isinstance(leg, (int, np.integer))
        or not 0 <= int(leg) < len(LEG_NAMES)
    ):
        raise ParameterError("leg", leg, f"an integer in 0..{len(LEG_NAMES) - 1} ({', '.join(LEG_NAMES)})")
    return int(leg)


def _check_series(t: ArrayLike, **arrays: tuple[ArrayLike, tuple[int, ...]]) -> tuple[np.ndarray, ...]:
    """``t`` and each array as numpy arrays, checking they share the leading T axis.

    Each keyword is ``name=(array, trailing_shape)``; ``trailing_shape`` is the shape an
    array must have after its leading axis. Raises ShapeError naming the first misfit.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.shape[0] < 2 or not np.all(np.isfinite(t)):
        raise ShapeError("t", t.shape, "(T,) of finite times with T >= 2")
    T = t.shape[0]
    out = [t]
    for name, (arr, trailing) in arrays.items():
        a = np.asarray(arr)
        if a.shape != (T, *trailing):
            raise ShapeError(name, a.shape, str((T, *trailing)) + " (leading axis = len(t))")
        out.append(a)
    return tuple(out)


def _intervals(t: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    """(start, end) times of the runs where ``mask`` is True; sample k spans [t_k, t_k+1)."""
    m = np.asarray(mask, dtype=bool)
    edges = np.append(t, t[-1] + (t[-1] - t[-2]))
    d = np.diff(np.concatenate(([0], m.astype(np.int8), [0])))
    return [(edges[a], edges[b]) for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1))]


def _shade(ax: Axes, t: np.ndarray, mask: np.ndarray, colour: str, label: str | None) -> None:
    for k, (a, b) in enumerate(_intervals(t, mask)):
        ax.axvspan(a, b, color=colour, alpha=0.12, lw=0, label=label if k == 0 else None)


def _headroom(ax: Axes, frac: float = 0.25) -> None:
    """Raise the top of ``ax``'s y range so that a legend in the upper corner hides no data."""
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo, hi + frac * (hi - lo))


def _grow(mask: np.ndarray) -> np.ndarray:
    """``mask`` widened by one sample on each side, so that split traces join up."""
    m = np.asarray(mask, dtype=bool).copy()
    m[1:] |= mask[:-1]
    m[:-1] |= mask[1:]
    return m


def plot_mapping_cycle(
    t: np.ndarray,
    y: np.ndarray,
    target: np.ndarray,
    p0: np.ndarray,
    swing: np.ndarray,
    path: str | Path,
    leg: int = 0,
    title: str | None = None,
) -> Path:
    """The CPG-to-trajectory mapping of one leg (thesis Figs. 5.4-5.6), three panels.

    Top: the CPG output y(t) with the swing intervals shaded. Middle: the transformed
    trajectory along body x (forward; the thesis's y axis), ``target[:, leg, 0] - p0[0]``.
    Bottom: the lift, ``target[:, leg, 2] - p0[2]``.

    Parameters
    ----------
    t : (T,) s.
    y : (T, 6) CPG outputs y = y_f - y_e.
    target : (T, 6, 3) m, body-frame foot targets.
    p0 : (3,) m, the leg's P_0 of eq. 4.1 (or (6, 3), all legs' P_0; row ``leg`` is used).
    swing : (T, 6) bool, True while a leg swings.
    path : where the PNG goes.
    leg : 0-based leg index (0 = L1 ... 5 = R1, see LEG_NAMES).
    title : figure title (default names the leg).

    Returns
    -------
    Path of the PNG.

    Raises
    ------
    ShapeError : an array does not match ``t``'s length or its expected shape.
    ParameterError : ``leg`` is not a leg index.
    """
    leg = _check_leg(leg)
    t, y, target, swing = _check_series(t, y=(y, (6,)), target=(target, (6, 3)), swing=(swing, (6,)))
    p0 = np.asarray(p0, dtype=float)
    if p0.shape == (6, 3):
        p0 = p0[leg]
    if p0.shape != (3,):
        raise ShapeError("p0", p0.shape, "(3,) or (6, 3)")
    sw = swing[:, leg].astype(bool)
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    panels = [
        (y[:, leg], "CPG output y (-)", f"y of oscillator {leg + 1}"),
        (1e3 * (target[:, leg, 0] - p0[0]), "x - P0,x (mm)\nforward (thesis y)", "target along x"),
        (1e3 * (target[:, leg, 2] - p0[2]), "z - P0,z (mm)\nlift", "target along z"),
    ]
    for k, (ax, (v, ylabel, label)) in enumerate(zip(axes, panels)):
        _shade(ax, t, sw, _SWING_COLOUR, "swing" if k == 0 else None)
        ax.plot(t, v, lw=1.4, color="k", label=label)
        ax.set_ylabel(ylabel)
        ax.legend(loc="upper right", fontsize=8)
    axes[0].axhline(0.0, color="0.5", lw=0.8)
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title(title or f"Mapping of {LEG_NAMES[leg]}: CPG output to foot trajectory (cf. thesis Figs. 5.4-5.6)")
    fig.align_ylabels(axes)
    return _save(fig, path)


def plot_tracking(
    t: np.ndarray,
    error: np.ndarray,
    qdot: np.ndarray,
    q: np.ndarray,
    foot: np.ndarray,
    target: np.ndarray,
    swing: np.ndarray,
    path: str | Path,
    leg: int = 0,
    title: str | None = None,
) -> Path:
    """Tracking of one leg (thesis Figs. 5.8-5.11) in five panels.

    (a) tracking errors e_x, e_y, e_z (mm) with the thesis's +-0.5 mm bound dashed and
    the retract (stance) phase shaded; (a') the same at +-1 mm, where the sub-millimetre
    error the claim is about can be read; (b) joint velocities (rad/s); (c) joint angles
    (rad); (d) the foot path in the body x-z plane (side view, mm), target dashed and
    actual solid, swing and retract in different colours.

    Parameters
    ----------
    t : (T,) s.
    error : (T, 6, 3) m, target - foot.
    qdot : (T, 6, 4) rad/s, joint velocities.
    q : (T, 6, 4) rad, joint angles.
    foot : (T, 6, 3) m, body-frame foot positions.
    target : (T, 6, 3) m, body-frame foot targets.
    swing : (T, 6) bool, True while a leg swings (False = retract/stance).
    path : where the PNG goes.
    leg : 0-based leg index (0 = L1 ... 5 = R1, see LEG_NAMES).
    title : figure title (default names the leg).

    Returns
    -------
    Path of the PNG.

    Raises
    ------
    ShapeError : an array does not match ``t``'s length or its expected shape.
    ParameterError : ``leg`` is not a leg index.
    """
    leg = _check_leg(leg)
    t, error, qdot, q, foot, target, swing = _check_series(
        t,
        error=(error, (6, 3)),
        qdot=(qdot, (6, 4)),
        q=(q, (6, 4)),
        foot=(foot, (6, 3)),
        target=(target, (6, 3)),
        swing=(swing, (6,)),
    )
    sw = swing[:, leg].astype(bool)
    fig = plt.figure(figsize=(12, 12))
    gs = fig.add_gridspec(3, 2)
    ax_e, ax_z = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[0, 1])
    ax_v, ax_q = fig.add_subplot(gs[1, 0]), fig.add_subplot(gs[1, 1])
    ax_p = fig.add_subplot(gs[2, :])

    _plot_error_panels(ax_e, ax_z, t, error, sw, leg)
    _plot_joint_panels(ax_v, ax_q, t, qdot, q, sw, leg)
    _plot_foot_path(ax_p, foot, target, sw, leg)

    fig.suptitle(title or f"Tracking of {LEG_NAMES[leg]} (cf. thesis Figs. 5.8-5.11)")
    fig.tight_layout()
    return _save(fig, path)


def footfall_window(t: np.ndarray, swing: np.ndarray, period_s: float | None, skip_cycles: int = 1) -> slice:
    """The ticks a footfall figure shows and labels: with ``period_s``, the whole cycles after the
    first ``skip_cycles``, exactly those :func:`~hexcpg.experiments.kinematic_walk.summarise_walk`
    measures its duty factors over; without, every tick."""
    if period_s is None:
        return slice(0, len(t))
    from .experiments.kinematic_walk import measurement_window

    return measurement_window(len(t), float(t[1] - t[0]), period_s, skip_cycles)[0]


def footfall_duty(
    t: np.ndarray, swing: np.ndarray, period_s: float | None = None, skip_cycles: int = 1
) -> dict[str, float]:
    """The duty factors a footfall figure prints: those of the walk's metrics (same window, same function)."""
    from .experiments.kinematic_walk import duty_factors

    return duty_factors(np.asarray(swing)[footfall_window(t, swing, period_s, skip_cycles)])


def plot_footfall(
    t: np.ndarray,
    swing: np.ndarray,
    path: str | Path,
    title: str | None = None,
    period_s: float | None = None,
    skip_cycles: int = 1,
) -> Path:
    """Footfall (gait) diagram, Hildebrand style: filled bars = stance (foot on the ground).

    One row per leg in thesis order, L1 at the top, then L2, L3, R3, R2, R1; time on x.
    Each row is labelled on the right with the leg's duty factor, computed as the walk's
    metrics are (:func:`footfall_duty`). With ``period_s`` (the CPG cycle) the figure shows
    the measured cycles only: whole cycles after the first ``skip_cycles``, which hold the
    start-up transient.

    Parameters
    ----------
    t : (T,) s, evenly spaced.
    swing : (T, 6) bool, True while a leg swings.
    path : where the PNG goes.
    title : figure title.
    period_s : s, the CPG cycle; None shows and labels every tick.
    skip_cycles : cycles left out at the start (with ``period_s``).

    Returns
    -------
    Path of the PNG.

    Raises
    ------
    ShapeError : ``swing`` does not have shape (len(t), 6).
    ParameterError : ``period_s`` leaves not one whole cycle after ``skip_cycles``.
    """
    t, swing = _check_series(t, swing=(swing, (len(LEG_NAMES),)))
    if period_s is not None and not (np.isfinite(period_s) and period_s > 0):
        raise ParameterError("period_s", period_s, "a finite period > 0 s, or None")
    w = footfall_window(t, swing, period_s, skip_cycles)
    duty = footfall_duty(t, swing, period_s, skip_cycles)
    t, swing = t[w], swing[w]
    stance = ~swing.astype(bool)
    n = len(LEG_NAMES)
    fig, ax = plt.subplots(figsize=(9, 3.6))
    for i, name in enumerate(LEG_NAMES):
        row = n - 1 - i  # L1 at the top
        spans = [(a, b - a) for a, b in _intervals(t, stance[:, i])]
        ax.broken_barh(spans, (row - 0.35, 0.7), facecolors="k")
        ax.text(1.01, (row + 0.5) / n, f"{duty[name]:.3f}", transform=ax.transAxes, va="center", fontsize=8)
    ax.text(1.01, 1.02, "duty", transform=ax.transAxes, fontsize=8)
    ax.set_yticks(range(n))
    ax.set_yticklabels(LEG_NAMES[::-1])
    ax.set_ylim(-0.6, n - 0.4)
    ax.set_xlim(t[0], t[-1] + (t[-1] - t[-2]))
    ax.grid(axis="y", visible=False)
    if period_s is not None:
        n_cyc = int(round(len(t) * (t[1] - t[0]) / period_s))
        ax.set_xlabel(
            f"time since the walk started (s): the {n_cyc} whole cycles of {period_s:.3g} s after the first "
            f"{skip_cycles}, over which the duty factors are measured"
        )
    else:
        ax.set_xlabel("time (s)")
    ax.set_ylabel("leg")
    ax.set_title(title or "Footfall diagram (filled = stance, foot on the ground; blank = swing)")
    handles = [
        Patch(facecolor="k", label="stance (foot on the ground)"),
        Patch(facecolor="w", edgecolor="k", label="swing (foot in the air)"),
    ]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(0.0, -0.24), ncol=2, fontsize=8, frameon=False)
    return _save(fig, path)


def plot_stability(t: np.ndarray, longitudinal_m: np.ndarray, path: str | Path, title: str | None = None) -> Path:
    """Longitudinal static stability margin (mm) versus time, zero line and minimum marked.

    Parameters
    ----------
    t : (T,) s.
    longitudinal_m : (T,) m, e.g. ``StabilityTrace.longitudinal_m``; negative = unstable.
    path : where the PNG goes.
    title : figure title.

    Returns
    -------
    Path of the PNG.

    Raises
    ------
    ShapeError : ``longitudinal_m`` does not have shape (len(t),) or holds no finite value.
    """
    t, lon = _check_series(t, longitudinal_m=(longitudinal_m, ()))
    lon = lon.astype(float)
    ok = np.isfinite(lon)
    if not ok.any():
        raise ShapeError("longitudinal_m", lon.shape, "at least one finite margin")
    mm = 1e3 * lon
    k = int(np.flatnonzero(ok)[np.argmin(mm[ok])])
    fig, ax = plt.subplots(figsize=(8, 3.6))
    ax.plot(t, mm, lw=1.3, color="C0", label="longitudinal margin")
    if np.any(mm[ok] < 0):
        ax.fill_between(t, mm, 0.0, where=ok & (mm < 0), color="C3", alpha=0.3, label="unstable (< 0)")
    ax.axhline(0.0, color="k", lw=1, label="0 (stability limit)")
    ax.plot(t[k], mm[k], "v", color="C3", ms=8, label=f"minimum {mm[k]:.1f} mm at {t[k]:.2f} s")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("stability margin (mm)")
    ax.set_title(title or "Longitudinal static stability margin")
    ax.legend(loc="best", fontsize=8)
    return _save(fig, path)


def plot_sim(
    t: np.ndarray,
    base_pos: np.ndarray,
    rpy: np.ndarray,
    contact: np.ndarray,
    load: np.ndarray,
    path: str | Path,
    title: str | None = None,
    stall_nm: float = 1.5,
) -> Path:
    """A simulated walk in a 2x2 figure: (a) the base's path seen from above; (b) roll and
    pitch; (c) which feet MuJoCo finds on the ground (filled = contact); (d) the largest
    joint torque against the servos' stall torque.

    t : (T,) s.  base_pos : (T, 3) m, world.  rpy : (T, 3) rad.  contact : (T, 6) bool.
    load : (T, 6, 4) N m, joint torques.
    """
    t, base_pos, rpy, contact, load = _check_series(
        t, base_pos=(base_pos, (3,)), rpy=(rpy, (3,)), contact=(contact, (6,)), load=(load, (6, 4))
    )
    fig, ax = plt.subplots(2, 2, figsize=(11, 7))
    a = ax[0, 0]
    a.plot(base_pos[:, 0], base_pos[:, 1], color="k", lw=1.2)
    a.plot(base_pos[0, 0], base_pos[0, 1], "o", color="C2", label="start")
    a.plot(base_pos[-1, 0], base_pos[-1, 1], "s", color="C3", label="end")
    a.set_xlabel("x (m)")
    a.set_ylabel("y (m)")
    a.set_aspect("equal", adjustable="datalim")
    a.set_title("(a) path of the body, from above")
    a.legend(fontsize=8)
    b = ax[0, 1]
    b.plot(t, np.degrees(rpy[:, 0]), label="roll", color="C0")
    b.plot(t, np.degrees(rpy[:, 1]), label="pitch", color="C1")
    b.set_xlabel("time (s)")
    b.set_ylabel("angle (deg)")
    b.set_title("(b) body attitude")
    b.legend(fontsize=8)
    c = ax[1, 0]
    for i in range(6):
        row = 5 - i
        for s, e in _intervals(t, contact[:, i]):
            c.add_patch(plt.Rectangle((s, row + 0.15), e - s, 0.7, color="k", lw=0))
    c.set_xlim(t[0], t[-1] + (t[-1] - t[-2]))
    c.set_ylim(0, 6)
    c.set_yticks(np.arange(6) + 0.5, LEG_NAMES[::-1])
    c.set_xlabel("time (s)")
    c.set_title("(c) feet on the ground (MuJoCo contacts)")
    d = ax[1, 1]
    d.plot(t, np.max(np.abs(load), axis=(1, 2)), color="C3", lw=0.8, label="largest |joint torque|")
    d.axhline(stall_nm, color="k", ls="--", lw=1, label=f"stall torque {stall_nm:g} N m")
    d.set_xlabel("time (s)")
    d.set_ylabel("torque (N m)")
    d.set_title("(d) servo load")
    d.legend(fontsize=8)
    fig.suptitle(title or "Simulated walk")
    fig.tight_layout()
    return _save(fig, path)


def _plot_error_panels(ax_e: Any, ax_z: Any, t: np.ndarray, error: np.ndarray, sw: np.ndarray, leg: int) -> None:
    """Panels (a) and (a'): the tracking errors, the thesis's bound dashed, retract shaded."""
    for ax in (ax_e, ax_z):
        _shade(ax, t, ~sw, _STANCE_COLOUR, "retract")
        for i, (axis, c) in enumerate(zip("xyz", ("C0", "C1", "C2"))):
            ax.plot(t, 1e3 * error[:, leg, i], lw=1.2, color=c, label=f"$e_{axis}$")
        for s in (1, -1):
            ax.axhline(
                s * THESIS_ERROR_BOUND_MM,
                color="k",
                ls="--",
                lw=1,
                label=f"±{THESIS_ERROR_BOUND_MM:g} mm (thesis)" if s > 0 else None,
            )
        ax.set_xlabel("time (s)")
        ax.set_ylabel("tracking error (mm)")
    ax_e.set_title("(a) tracking error, target - foot (cf. Figs. 5.8-5.9)", fontsize=10)
    _headroom(ax_e)
    ax_e.legend(loc="upper right", fontsize=8, ncol=3)
    # the claim is about sub-millimetre errors: the same traces at +-2x the thesis's bound
    ax_z.set_ylim(-ZOOM_ERROR_MM, ZOOM_ERROR_MM)
    ax_z.set_title(f"(a') zoom: ±{ZOOM_ERROR_MM:g} mm around the ±{THESIS_ERROR_BOUND_MM:g} mm bound", fontsize=10)
    ax_z.legend(loc="upper right", fontsize=8, ncol=3)


def _plot_joint_panels(
    ax_v: Any, ax_q: Any, t: np.ndarray, qdot: np.ndarray, q: np.ndarray, sw: np.ndarray, leg: int
) -> None:
    """Panels (b) and (c): joint velocities and angles, retract shaded."""
    for ax, data, sym, unit, name in (
        (ax_v, qdot, r"\dot\theta", "rad/s", "(b) joint angular velocities (cf. Fig. 5.10)"),
        (ax_q, q, r"\theta", "rad", "(c) joint angles (cf. Fig. 5.11)"),
    ):
        _shade(ax, t, ~sw, _STANCE_COLOUR, "retract")
        for j in range(data.shape[2]):
            ax.plot(t, data[:, leg, j], lw=1.2, color=f"C{j}", label=f"${sym}_{j + 1}$")
        ax.set_xlabel("time (s)")
        ax.set_ylabel(f"${sym}$ ({unit})")
        ax.set_title(name, fontsize=10)
        _headroom(ax)
        ax.legend(loc="upper right", fontsize=8, ncol=5)


def _plot_foot_path(ax_p: Any, foot: np.ndarray, target: np.ndarray, sw: np.ndarray, leg: int) -> None:
    """Panel (d): the foot path in the body x-z plane, target dashed and actual solid."""
    for mask, c, phase in ((sw, _SWING_COLOUR, "swing"), (~sw, _STANCE_COLOUR, "retract")):
        if not mask.any():
            continue
        m = _grow(mask)
        for arr, ls, kind in ((target, "--", "target"), (foot, "-", "actual")):
            x = np.where(m, 1e3 * arr[:, leg, 0], np.nan)
            z = np.where(m, 1e3 * arr[:, leg, 2], np.nan)
            ax_p.plot(x, z, ls=ls, lw=1.6 if ls == "-" else 1.2, color=c, label=f"{phase} {kind}")
    ax_p.plot(1e3 * foot[0, leg, 0], 1e3 * foot[0, leg, 2], "ko", ms=4, label="start (actual)")
    ax_p.set_xlabel("x, forward (mm)")
    ax_p.set_ylabel("z, up (mm)")
    ax_p.set_title("(d) foot path, side view (body frame)", fontsize=10)
    ax_p.set_aspect("equal", adjustable="datalim")
    ax_p.legend(loc="best", fontsize=8)


def plot_tracking_log(log: Any, path: str | Path, leg: int = 0, title: str | None = None) -> Path:
    """:func:`plot_tracking` of a walk log (a :class:`~hexcpg.locomotion.walker.WalkLog`, or any
    object with its ``t``, ``error``, ``qdot``, ``q``, ``foot``, ``target`` and ``swing``)."""
    return plot_tracking(log.t, log.error, log.qdot, log.q, log.foot, log.target, log.swing, path, leg=leg, title=title)


def plot_sim_log(log: Any, path: str | Path, title: str | None = None) -> Path:
    """:func:`plot_sim` of a simulated walk's log (a :class:`~hexcpg.sim.run.SimLog`, or any object
    with its ``t``, ``base_pos``, ``rpy``, ``contact`` and ``load``)."""
    return plot_sim(log.t, log.base_pos, log.rpy, log.contact, log.load, path, title=title)
