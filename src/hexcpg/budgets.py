"""Sizes and times that cannot fit, refused before any work with the limit named.

The per-unit costs were measured with ``/usr/bin/time -f "%e s %M KB" hexcpg ...`` (2 cores,
2026-12-15); each limit keeps a run near or under 1-2 GB of memory. The walk's own limits
(period, heading, yaw rate, ...) are :data:`hexcpg.locomotion.config.LIMITS`: WalkConfig and
every Command check them, whichever source they come from.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, Any

from .errors import ParameterError

if TYPE_CHECKING:
    from .locomotion.config import WalkConfig

MAX_OSCILLATOR_STEPS = 50_000_000  # oscillator records every step: ~24 B a step -> ~1.2 GB
MAX_GAIT_CYCLES = 3_000  # gait at 2 ms samples: ~0.3 MB a 2 s cycle -> ~1 GB, ~11 s
MAX_MAP_N = 1_000  # map: ~0.36 ms a grid point -> 1e6 points in ~6 min
MAX_TRACK_STEPS = 200_000  # track: ~4.5 KB a step -> ~0.9 GB, ~20 s (--dt 1e-5 on its 2 s cycle)
MAX_TRACK_DT_S = 0.01  # one 100 Hz control tick: 200 samples on the 2 s cycle
MAX_LOOP_TICKS = 20_000_000  # robot / twin-check: the loop's 24 B a tick -> 480 MB (55 h at 100 Hz)
TRACK_CYCLE_S = 2.0  # the Section 5.3 scenario's one cycle
RECORDING_COMMANDS = ("walk", "sim")  # they keep every tick (locomotion.config.MAX_RECORDED_TICKS)


def check_oscillator_steps(duration_s: float, dt_s: float, default_dt_s: float) -> None:
    """One oscillator's run records every step: at most :data:`MAX_OSCILLATOR_STEPS` of them.
    The error names ``--dt`` where it is below ``default_dt_s``, else ``--duration``."""
    if not (dt_s > 0 and duration_s > 0) or duration_s / dt_s <= MAX_OSCILLATOR_STEPS:
        return
    limit = f"at most {MAX_OSCILLATOR_STEPS:.0e} steps (about 1.2 GB of samples)"
    if dt_s < default_dt_s:
        raise ParameterError(
            "--dt", dt_s, f">= {duration_s / MAX_OSCILLATOR_STEPS:g} s for --duration {duration_s:g}: {limit}"
        )
    raise ParameterError("--duration", duration_s, f"<= {MAX_OSCILLATOR_STEPS * dt_s:g} s at --dt {dt_s:g}: {limit}")


def check_track_dt(dt_s: float | None) -> None:
    """The Section 5.3 scenario's sample time: at most :data:`MAX_TRACK_STEPS` steps, at most one tick."""
    lo = TRACK_CYCLE_S / MAX_TRACK_STEPS
    if dt_s is not None and not lo <= dt_s <= MAX_TRACK_DT_S:
        raise ParameterError(
            "--dt", dt_s, f"in [{lo:g}, {MAX_TRACK_DT_S:g}] s (at most {MAX_TRACK_STEPS:,} steps, about 1 GB)"
        )


def check_transition(from_gait: str, to_gait: str) -> None:
    """A transition goes to another gait."""
    if from_gait == to_gait:
        raise ParameterError("TO", to_gait, f"a gait other than FROM ({from_gait})")


def check_map_grid(beta_min: float, beta_max: float, wfe_min: float, wfe_max: float) -> None:
    """The oscillation map's grid: non-negative gains, each range increasing."""
    if beta_min < 0 or wfe_min < 0:
        option, value = ("--beta-min", beta_min) if beta_min < 0 else ("--wfe-min", wfe_min)
        raise ParameterError(option, value, ">= 0 (eq. 3.2's adaptation and mutual inhibition gains)")
    if beta_min >= beta_max:
        raise ParameterError("--beta-max", beta_max, f"> --beta-min ({beta_min:g})")
    if wfe_min >= wfe_max:
        raise ParameterError("--wfe-max", wfe_max, f"> --wfe-min ({wfe_min:g})")


def check_walk_budget(
    duration_s: float,
    control_hz: float,
    schedule_s: Iterable[float | None],
    max_ticks: int,
    command: str,
    schedule_option: str,
) -> None:
    """A walk's ticks (``duration_s`` x ``control_hz``) must fit in ``max_ticks``, and its schedule's
    times (``schedule_s``; None: at once) in its duration (``schedule_option`` names where the
    schedule came from). The numbers themselves are checked by WalkConfig and Command against
    config.LIMITS."""
    if duration_s * control_hz > max_ticks:
        raise ParameterError(
            "--duration",
            duration_s,
            f"<= {max_ticks / control_hz:g} s at --rate {control_hz:g} Hz "
            f"(hexcpg {command} keeps at most {max_ticks:,} ticks in memory)",
        )
    late = [t for t in schedule_s if t is not None and t >= duration_s]
    if late:
        raise ParameterError(schedule_option, late[0], f"a time inside the walk, < --duration ({duration_s:g} s)")


def check_command(command: str, options: Mapping[str, Any]) -> None:
    """Refuse a run of ``hexcpg COMMAND`` whose memory or time cannot fit, from its parsed
    ``options`` (by argparse's names), naming the option and its limit."""
    if command == "oscillator":
        from .cpg.oscillator import DEFAULT_DT_S

        check_oscillator_steps(options["duration"], options["dt"], DEFAULT_DT_S)
    elif command == "track":
        check_track_dt(options["dt"])
    elif command == "transition":
        check_transition(options["from_gait"], options["to_gait"])
    elif command == "map":
        check_map_grid(options["beta_min"], options["beta_max"], options["wfe_min"], options["wfe_max"])


def check_walk_ticks(cfg: WalkConfig, command: str, transitions: str | None, script: str | None) -> None:
    """:func:`check_walk_budget` of ``hexcpg COMMAND``'s walk: at most MAX_RECORDED_TICKS where the
    command keeps every tick (:data:`RECORDING_COMMANDS`), else :data:`MAX_LOOP_TICKS`; a late
    schedule names ``--transitions`` or ``--script`` where given, else ``--config``."""
    from .locomotion.config import MAX_RECORDED_TICKS

    limit = MAX_RECORDED_TICKS if command in RECORDING_COMMANDS else MAX_LOOP_TICKS
    option = "--transitions" if transitions else "--script" if script else "--config"
    check_walk_budget(cfg.duration_s, cfg.control_hz, [c.t_s for c in cfg.schedule], limit, command, option)
