"""One telemetry format for every backend: a CSV row per tick, flushed every tick.

Columns (legs ``L1 L2 L3 R3 R2 R1``, joints counted from 1, SI units)::

    t_s, gait,
    y_{leg}                 CPG output
    swing_{leg}             1 in swing, 0 in stance (the mapping's)
    q_cmd_{leg}_{j}         rad, commanded
    q_meas_{leg}_{j}        rad, measured (empty where the backend did not measure it)
    load_{leg}_{j}          N m (empty where not measured)
    touch_{leg}             the touch detector (1 = on the ground)
    roll_rad, pitch_rad, yaw_rad   the IMU (empty without one)
    margin_m                static stability margin of the commanded stance along the heading
    heading_rad, yaw_rate_rad_s    the walking direction commanded, the turning applied

A log written by any backend reads back with :func:`load_log` and plots with the same
tools (``hexcpg log FILE --plot``).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, TextIO

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ConfigError
from ..inputs import MAX_LOG_BYTES, check_size
from ..legs import LEG_NAMES, N_LEGS
from ..stability import margins

if TYPE_CHECKING:
    from ..locomotion.controller import Action, Observation

N_JOINTS = 4


def columns() -> list[str]:
    """The telemetry header, in order."""
    cols = ["t_s", "gait"] + [f"y_{leg}" for leg in LEG_NAMES] + [f"swing_{leg}" for leg in LEG_NAMES]
    for kind in ("q_cmd", "q_meas", "load"):
        cols += [f"{kind}_{leg}_{j + 1}" for leg in LEG_NAMES for j in range(N_JOINTS)]
    cols += [f"touch_{leg}" for leg in LEG_NAMES]
    return cols + ["roll_rad", "pitch_rad", "yaw_rad", "margin_m", "heading_rad", "yaw_rate_rad_s"]


def _num(v: float, fmt: str) -> str:
    return format(v, fmt) if math.isfinite(v) else ""


_NAN24 = (math.nan,) * (N_LEGS * N_JOINTS)


def _joints4(a: np.ndarray) -> np.ndarray:
    """(6, 4) from (6, n): a 3-joint robot leaves the joint-4 columns empty (the header is fixed)."""
    a = np.asarray(a, dtype=float)
    if a.ndim == 2 and a.shape[1] < N_JOINTS:
        a = np.hstack([a, np.full((a.shape[0], N_JOINTS - a.shape[1]), math.nan)])
    return a


_NAN3 = (math.nan,) * 3


def format_row(
    t_s: float,
    gait: str,
    y: ArrayLike,
    swing: ArrayLike,
    q_cmd: np.ndarray,
    q_meas: np.ndarray | None,
    load: np.ndarray | None,
    touch: ArrayLike,
    rpy: ArrayLike | None,
    margin_m: float = math.nan,
    heading_rad: float = math.nan,
    yaw_rate_rad_s: float = math.nan,
) -> list[str | int]:
    """One row of :func:`columns` (what was not measured, None or NaN, stays empty)."""
    row: list[str | int] = [f"{t_s:.6f}", gait]
    row += [_num(float(v), ".9g") for v in np.ravel(y)]
    row += [int(s) for s in np.ravel(swing)] + [_num(float(v), ".12g") for v in _joints4(q_cmd).ravel()]
    row += [_num(float(v), ".9g") for v in (_NAN24 if q_meas is None else _joints4(q_meas).ravel())]
    row += [_num(float(v), ".6g") for v in (_NAN24 if load is None else _joints4(load).ravel())]
    row += [int(s) for s in np.ravel(touch)] + [
        _num(float(v), ".6g") for v in (_NAN3 if rpy is None else np.ravel(rpy))
    ]
    return row + [_num(margin_m, ".6g"), _num(heading_rad, ".9g"), _num(yaw_rate_rad_s, ".6g")]


def tick_margin(action: Action) -> float:
    """m, the static stability margin of the tick's commanded feet on the ground."""
    tk = action.tick
    stance = ~np.asarray(tk.swing, bool)
    m = margins(tk.foot[:, :2], stance, (0.0, 0.0), action.heading_rad)
    return float(m.longitudinal_m)


class TickMargins:
    """:func:`tick_margin` of each tick, computed once for the observers that share this one
    (the CSV, the ROS 2 bag and the live stream of one walk: ~60 % of a bag's cost a tick)."""

    def __init__(self) -> None:
        self._action: Action | None = None
        self._margin = math.nan

    def __call__(self, action: Action) -> float:
        if action is not self._action:
            self._action, self._margin = action, tick_margin(action)
        return self._margin


class TelemetryCSV:
    """Observer: one CSV row per tick, flushed every tick (a crash keeps what ran).

    The file is created at the first tick, so a run refused before it starts (or one that
    runs no tick) leaves nothing behind. ``margin``: the tick's stability margin
    (:class:`TickMargins` shares it with the other observers of the walk).
    """

    def __init__(self, path: str | Path, margin: Callable[[Action], float] = tick_margin):
        self.path = Path(path)
        self.margin = margin
        self._file: TextIO | None = None
        self.rows = 0

    def _open(self) -> TextIO:
        self.path.parent.mkdir(parents=True, exist_ok=True)  # missing folders are created (hexcpg.outputs)
        f = self._file = self.path.open("w", newline="")
        self._w = csv.writer(f)
        self._w.writerow(columns())
        f.flush()
        return f

    def on_tick(self, k: int, obs: Observation, action: Action) -> None:
        f = self._file
        if f is None:
            f = self._open()
        tk = action.tick
        self._w.writerow(
            format_row(
                action.t_s,
                action.gait,
                tk.y,
                tk.swing,
                action.q,
                obs.q,
                obs.load,
                action.touch,
                obs.rpy,
                self.margin(action),
                action.heading_rad,
                action.yaw_rate_rad_s,
            )
        )
        f.flush()
        self.rows += 1

    def close(self) -> None:
        if self._file is not None and not self._file.closed:
            self._file.close()


@dataclass(frozen=True)
class TelemetryLog:
    """A telemetry file read back (leading axis T; NaN where a value was not measured)."""

    t: np.ndarray
    gait: tuple[str, ...]
    y: np.ndarray
    swing: np.ndarray
    q_cmd: np.ndarray
    q_meas: np.ndarray
    load: np.ndarray
    touch: np.ndarray
    rpy: np.ndarray
    margin_m: np.ndarray
    heading_rad: np.ndarray
    yaw_rate_rad_s: np.ndarray
    extra: dict[str, np.ndarray] = field(default_factory=dict)  # the ``extra`` columns asked for
    note: str = ""  # what the reader had to say (an MCAP log cut short: where it was read up to)

    def duty_factor(self) -> dict[str, float]:
        """Fraction of all ticks each leg spent on the ground (the mapping's stance), the
        start-up cycle included; the walk's metrics leave it out (:meth:`period_s`)."""
        return {leg: float(1.0 - np.mean(self.swing[:, i])) for i, leg in enumerate(LEG_NAMES)}

    def period_s(self) -> float | None:
        """s, the CPG cycle, estimated from the log (it has no period column): the median time
        between the legs' swing onsets; None when no leg has two."""
        from ..cpg.analysis import onset_period_s

        finite = np.isfinite(self.y).all(axis=1)
        return onset_period_s(self.t[finite], self.y[finite]) if finite.sum() >= 2 else None


def _read_rows(path: Path, extra: Sequence[str]) -> tuple[list[str], list[list[str]]]:
    """The header and rows of a telemetry CSV, read once and refused where it is not one: not
    UTF-8 text (a binary file), not CSV, a missing column, a row of another width than the
    header, a word where a number belongs, or no row."""
    want = columns()
    try:
        with path.open(newline="", encoding="utf-8") as f:
            reader = csv.reader(f)
            header = next(reader, None)
            if header is None:
                raise ConfigError(str(path), "file", "empty; expected a hexcpg telemetry CSV (hexcpg sim --log)")
            missing = [h for h in want if h not in header]
            if missing:
                raise ConfigError(
                    str(path),
                    "columns",
                    f"not a hexcpg telemetry log: missing {', '.join(missing[:3])}"
                    f"{' ...' if len(missing) > 3 else ''} (write one with --log FILE.csv)",
                )
            gait = header.index("gait")
            rows = []
            for n, row in enumerate(reader, 1):
                if len(row) != len(header):
                    raise ConfigError(
                        str(path), f"row {n}", f"has {len(row)} fields, the header {len(header)} (truncated?)"
                    )
                for i, text in enumerate(row):
                    if i != gait and text:
                        try:
                            float(text)
                        except ValueError:
                            raise ConfigError(
                                str(path), f"row {n}, {header[i]}", f"a number or empty, got {text[:20]!r}"
                            ) from None
                rows.append(row)
            if not rows:
                raise ConfigError(str(path), "rows", "none; a log needs at least one tick")
    except UnicodeDecodeError:
        raise ConfigError(str(path), "file", "not text (UTF-8); expected a hexcpg telemetry CSV") from None
    except csv.Error as e:
        raise ConfigError(str(path), "file", f"not CSV ({e})") from None
    except OSError as e:
        raise ConfigError(str(path), "file", f"cannot be read ({e.strerror})") from None
    missing = [h for h in extra if h not in header]
    if missing:
        raise ConfigError(str(path), "columns", f"a hexcpg telemetry log (missing {', '.join(missing[:3])} ...)")
    return header, rows


def load_log(path: str | Path, extra: Sequence[str] = ()) -> TelemetryLog:
    """Read a telemetry CSV, and its ``extra`` columns (numbers) into ``TelemetryLog.extra``;
    a file that is not one, or without them, is a :class:`ConfigError`. (A CSV or a ROS 2 bag:
    :func:`hexcpg.io.ros2_bag_reader.read_log`.)"""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(str(p), "file", "not found")
    check_size(p, "a telemetry log", MAX_LOG_BYTES)  # it is read whole: ~6 bytes of memory a byte
    header, rows = _read_rows(p, extra)
    idx = {h: i for i, h in enumerate(header)}

    def block(names: list[str]) -> np.ndarray:
        out = np.full((len(rows), len(names)), np.nan)
        for r, row in enumerate(rows):
            for c, n in enumerate(names):
                text = row[idx[n]]
                out[r, c] = float(text) if text else np.nan
        return out

    legs = LEG_NAMES
    joints = [f"{leg}_{j + 1}" for leg in legs for j in range(N_JOINTS)]
    return TelemetryLog(
        t=block(["t_s"])[:, 0],
        gait=tuple(row[idx["gait"]] for row in rows),
        y=block([f"y_{g}" for g in legs]),
        swing=block([f"swing_{g}" for g in legs]).astype(bool),
        q_cmd=block([f"q_cmd_{n}" for n in joints]).reshape(-1, N_LEGS, N_JOINTS),
        q_meas=block([f"q_meas_{n}" for n in joints]).reshape(-1, N_LEGS, N_JOINTS),
        load=block([f"load_{n}" for n in joints]).reshape(-1, N_LEGS, N_JOINTS),
        touch=block([f"touch_{g}" for g in legs]).astype(bool),
        rpy=block(["roll_rad", "pitch_rad", "yaw_rad"]),
        margin_m=block(["margin_m"])[:, 0],
        heading_rad=block(["heading_rad"])[:, 0],
        yaw_rate_rad_s=block(["yaw_rate_rad_s"])[:, 0],
        extra={n: block([n])[:, 0] for n in extra},
    )
