"""The stability margins of a walk, every tick (`stability.stability_trace`, which `hexcpg walk`,
`hexcpg sim` and every `optimize` rollout measure), against the simple alternative in the same
run: one convex hull a tick (`stability._margins`, the per-tick code the trace falls back to),
on the same stances; the two must give the same margins."""

from __future__ import annotations

import statistics
import time

import numpy as np

NAME = "stability"


def run(quick: bool) -> dict:
    from hexcpg.experiments.kinematic_walk import kinematic_walk
    from hexcpg.stability import _margins, stability_trace

    cycles = 10 if quick else 30  # 2 s cycles at 100 Hz: 2,000 or 6,000 ticks
    log = kinematic_walk("tripod", cycles=cycles).log
    feet, down = log.foot[:, :, :2], ~log.swing
    T = len(down)
    c, u = np.zeros(2), np.array([1.0, 0.0])
    at_once, per_tick = [], []
    for _ in range(5):  # interleaved rounds, the median of each kept
        t0 = time.perf_counter()
        trace = stability_trace(feet, down)
        at_once.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        ref = np.array([_margins(feet[k], down[k], c, u).longitudinal_m for k in range(T)])
        per_tick.append(time.perf_counter() - t0)
    fast, slow = statistics.median(at_once), statistics.median(per_tick)
    return {
        "ticks": T,
        "gait": "tripod",
        "trace_us_per_tick": fast / T * 1e6,
        "per_tick_hull_us_per_tick": slow / T * 1e6,
        "speedup": slow / fast,
        "max_abs_difference_m": float(np.max(np.abs(trace.longitudinal_m - ref))),
        "margin_min_m": trace.margin_min_m,
    }


def rows(r: dict) -> list[tuple[str, str, str, str, str]]:
    return [
        (
            f"stability margins of a {r['gait']} walk, every tick ({r['ticks']:,} ticks; median of 5 "
            "interleaved rounds): `stability_trace`, all ticks at once from the supporting lines",
            f"{r['trace_us_per_tick']:.1f} us a tick",
            f"one convex hull a tick (`stability._margins`): {r['per_tick_hull_us_per_tick']:.0f} us a tick",
            f"{r['speedup']:.0f}x",
            f"the same margins (largest difference {r['max_abs_difference_m']:.1e} m)",
        )
    ]
