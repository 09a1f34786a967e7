"""What ``--log run.mcap`` costs the loop (issue 27): the same simulated walk (``hexcpg sim``'s
loop: the controller, MuJoCo and the ground truth) with no log, with the CSV log, with the ROS 2
bag as ``--log run.mcap`` writes it (a recorder process beside the loop,
``hexcpg.io.bag_recorder``) and with the same bag written in the loop's own process (the
design before: ``TelemetryMCAP``), in interleaved rounds, each the loop's own wall time
(``RunResult.wall_s``, no start-up) and the walk's whole time (the observer built, the walk, the
bag finished: a recorder finishes what it was sent after the walk). Every topic, the TF tree from
the simulation's truth, a zstd chunk every 0.5 s."""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

NAME = "mcap"
LIBRARIES = ("mcap", "mcap-ros2-support", "zstandard")
CONTROL_PERIOD_S = 0.01  # the loop's period at 100 Hz: its time a tick on a robot paced to the clock


def _walk(kind: str, duration_s: float, folder: Path) -> tuple[float, float, int, int]:
    """(loop wall s, whole wall s, ticks, bytes written) of one walk with ``kind`` of log ("none",
    "csv", "mcap": the recorder, "inproc": the bag in the loop's process)."""
    from hexcpg.io.bag_recorder import log_observer
    from hexcpg.io.ros2_bag import TelemetryMCAP
    from hexcpg.io.telemetry import TelemetryCSV
    from hexcpg.robot import load_robot
    from hexcpg.sim.base_pose import base_pose
    from hexcpg.sim.run import SimConfig, simulate_walk

    robot = load_robot()
    path = folder / f"run-{kind}.{'csv' if kind == 'csv' else 'mcap'}"
    probes = []
    if kind == "csv":
        probes = [lambda backend, n: TelemetryCSV(path)]
    elif kind == "mcap":
        probes = [lambda backend, n: log_observer(path, robot, base_pose(backend), unpaced=True)]  # as sim
    elif kind == "mcap_live":  # encoded as it goes, as a paced loop's bag is
        probes = [lambda backend, n: log_observer(path, robot, base_pose(backend))]
    elif kind == "inproc":
        probes = [lambda backend, n: TelemetryMCAP(path, robot, base_pose(backend))]
    t0 = time.perf_counter()
    res = simulate_walk(SimConfig.of(duration_s=duration_s), robot, probes=probes)
    whole = time.perf_counter() - t0
    size = path.stat().st_size if path.exists() else 0
    return res.run.wall_s, whole, res.run.ticks, size


def run(quick: bool) -> dict:
    duration_s, rounds = (5.0, 3) if quick else (20.0, 7)
    kinds = ("none", "csv", "mcap", "mcap_live", "inproc")
    walls: dict[str, list[float]] = {k: [] for k in kinds}
    wholes: dict[str, list[float]] = {k: [] for k in kinds}
    sizes: dict[str, int] = {}
    with tempfile.TemporaryDirectory() as tmp:
        _walk("none", 1.0, Path(tmp))  # compile and warm up
        _walk("mcap", 1.0, Path(tmp))
        for _ in range(rounds):  # interleaved: each round walks once of each kind
            for kind in kinds:
                wall, whole, ticks, size = _walk(kind, duration_s, Path(tmp))
                walls[kind].append(wall / ticks)
                wholes[kind].append(whole)
                sizes[kind] = size
    med = {k: statistics.median(v) for k, v in walls.items()}
    out: dict = {"ticks": ticks, "rounds": rounds, "duration_s": duration_s}
    for k in kinds:
        out[f"{k}_us_per_tick"] = med[k] * 1e6
        out[f"{k}_us_per_tick_range"] = [min(walls[k]) * 1e6, max(walls[k]) * 1e6]
        out[f"{k}_whole_s"] = statistics.median(wholes[k])
        out[f"{k}_whole_s_range"] = [min(wholes[k]), max(wholes[k])]
    for k in ("csv", "mcap", "mcap_live", "inproc"):
        cost = med[k] - med["none"]
        out[f"{k}_cost_us_per_tick"] = cost * 1e6
        out[f"{k}_share_of_unpaced_loop"] = cost / med["none"]
        out[f"{k}_share_of_control_period"] = cost / CONTROL_PERIOD_S
        out[f"{k}_bytes_per_tick"] = sizes[k] / ticks
    out["mcap_cost_over_csv_cost"] = out["mcap_cost_us_per_tick"] / out["csv_cost_us_per_tick"]
    out["mcap_cost_over_inproc_cost"] = out["mcap_cost_us_per_tick"] / out["inproc_cost_us_per_tick"]
    return out


def rows(r: dict) -> list[tuple[str, str, str, str, str]]:
    lo, hi = r["mcap_us_per_tick_range"]
    clo, chi = r["csv_us_per_tick_range"]
    nlo, nhi = r["none_us_per_tick_range"]
    out = [
        (
            f"`sim --log run.mcap`: the loop's wall time a tick of a {r['duration_s']:g} s walk "
            f"({r['ticks']:,} ticks; median of {r['rounds']} interleaved rounds, range)",
            f"{r['mcap_us_per_tick']:.0f} us ({lo:.0f}-{hi:.0f}); the bag costs "
            f"{r['mcap_cost_us_per_tick']:.0f} us a tick, {r['mcap_bytes_per_tick']:.0f} B",
            f"no log {r['none_us_per_tick']:.0f} us ({nlo:.0f}-{nhi:.0f}); the CSV {r['csv_us_per_tick']:.0f} us "
            f"({clo:.0f}-{chi:.0f}), costing {r['csv_cost_us_per_tick']:.0f} us, {r['csv_bytes_per_tick']:.0f} B",
            f"the bag {100 * r['mcap_share_of_unpaced_loop']:.0f} % of the unpaced loop, "
            f"{100 * r['mcap_share_of_control_period']:.1f} % of the 10 ms period; bag / CSV cost "
            f"{r['mcap_cost_over_csv_cost']:.2f}x",
            f"<= 10 % of the loop's time ({'met' if r['mcap_share_of_unpaced_loop'] <= 0.10 else 'not met'})",
        )
    ]
    if "inproc_us_per_tick" in r:
        ilo, ihi = r["inproc_us_per_tick_range"]
        out.append(
            (
                "the same bag written in the loop's own process (the design before the recorder): the loop's "
                "wall time a tick",
                f"recorder: {r['mcap_us_per_tick']:.0f} us; the walk's whole time {r['mcap_whole_s']:.2f} s "
                f"({r['mcap_whole_s_range'][0]:.2f}-{r['mcap_whole_s_range'][1]:.2f}; the recorder finishes "
                "the bag after the walk)",
                f"in the loop: {r['inproc_us_per_tick']:.0f} us ({ilo:.0f}-{ihi:.0f}), costing "
                f"{r['inproc_cost_us_per_tick']:.0f} us = {100 * r['inproc_share_of_unpaced_loop']:.0f} % of the "
                f"loop; its whole time {r['inproc_whole_s']:.2f} s; no log {r['none_whole_s']:.2f} s",
                f"{r['mcap_cost_over_inproc_cost']:.2f}x the cost",
                "-",
            )
        )
    if "mcap_live_us_per_tick" in r:
        llo, lhi = r["mcap_live_us_per_tick_range"]
        out.append(
            (
                "the recorder encoding as the walk goes (as a paced loop's bag is; `sim`'s waits for the walk's "
                "end): the loop's wall time a tick",
                f"{r['mcap_live_us_per_tick']:.0f} us ({llo:.0f}-{lhi:.0f}), costing "
                f"{r['mcap_live_cost_us_per_tick']:.0f} us = {100 * r['mcap_live_share_of_unpaced_loop']:.0f} % "
                "of the loop",
                f"encoded after the walk: {r['mcap_cost_us_per_tick']:.0f} us",
                "-",
                "- (the recorder's work on the other core)",
            )
        )
    return out


def notes(r: dict) -> str:
    period = 100 * r["mcap_share_of_control_period"]
    unpaced, csv = 100 * r["mcap_share_of_unpaced_loop"], 100 * r["csv_share_of_unpaced_loop"]
    return (
        "The bag is encoded (CDR into per-message templates), written by `mcap` (six records a tick) "
        "and its stability margins taken a chunk at a time in a recorder process; the loop copies "
        "each tick's values into a row (one compiled call) and writes up to 100 ticks at a time down "
        "a pipe that never blocks it. `sim`'s recorder holds an unpaced walk's ticks and encodes them "
        "after it (a recorder at work on the other core slows the loop: the row beside it); a paced "
        f"loop's (`robot`, `serve`) is encoded as it goes. Against a robot's 100 Hz loop, paced to the "
        f"clock, the bag is {period:.1f} % of the period; against `hexcpg sim`'s unpaced loop, which runs a "
        f"tick in {r['none_us_per_tick']:.0f} us, {unpaced:.1f} % (the CSV {csv:.0f} %): at the goal's edge, "
        "where this machine's noise decides the verdict. The walks' whole times: the recorder's start "
        "(1.5 s: its imports and the URDF, which `hexcpg sim` overlaps with its own start) and its "
        "encoding after the walk; the in-process writer's URDF came from this process's yourdfpy, "
        "imported by the rounds before (a fresh process pays 1.4 s for it too)."
    )
