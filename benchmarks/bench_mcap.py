"""What ``--log run.mcap`` costs the loop (issue 27): the same simulated walk (``hexcpg sim``'s
loop: the controller, MuJoCo and the ground truth) with no log, with the CSV log, with the ROS 2
bag as ``--log run.mcap`` writes it (a recorder process beside the loop,
``hexcpg.io.bag_recorder``) and with the same bag written in the loop's own process (the
design before: ``TelemetryMCAP``), in interleaved rounds, each the loop's wall time a tick and
the walk's whole time (the observer built, the walk, the bag finished: a recorder finishes what
it was sent after the walk). Every topic, the TF tree from the simulation's truth, a zstd chunk
every 0.5 s.

The loop's time a tick is the median, over a walk's blocks of :data:`BLOCK_TICKS` ticks, of a
block's wall time: each block holds one of everything a log does every 100 ticks, and a burst
of the shared host's (within a walk: the 90th over the 10th percentile block, recorded) weighs in
a whole walk's time but not in the median block. A share is taken round by round: the walk
without a log against each walk with one in the same round, in both orders round by round (the
bag's walk next to it; the CSV's and the others' two to four walks away)."""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

NAME = "mcap"
LIBRARIES = ("mcap", "mcap-ros2-support", "zstandard")
CONTROL_PERIOD_S = 0.01  # the loop's period at 100 Hz: its time a tick on a robot paced to the clock
BLOCK_TICKS = 100  # ticks a block: the recorder's batch (BATCH_TICKS), the CSV's flush


class _TickStamps:
    """Observer: the wall clock at each tick (the same small cost in every kind of walk)."""

    def __init__(self, n: int) -> None:
        import numpy as np

        self.at, self.k = np.zeros(n), 0

    def on_tick(self, k, obs, action) -> None:
        self.at[self.k] = time.perf_counter()
        self.k += 1

    def close(self) -> None:
        pass

    def blocks_s(self):
        """s a tick of each whole block: its wall time over its ticks."""
        import numpy as np

        return np.diff(self.at[: self.k : BLOCK_TICKS]) / BLOCK_TICKS


def _walk(kind: str, duration_s: float, folder: Path) -> tuple[float, float, float, float, int, int]:
    """(s a tick: the median block's, s a tick: the whole walk's, the blocks' 90th over 10th
    percentile, whole wall s, ticks, bytes written) of one walk with ``kind`` of log ("none",
    "csv", "mcap": the recorder, "inproc": the bag in the loop's process)."""
    import numpy as np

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
    stamps = _TickStamps(int(round(duration_s * 100)) + 1)
    probes.append(lambda backend, n: stamps)
    t0 = time.perf_counter()
    res = simulate_walk(SimConfig.of(duration_s=duration_s), robot, probes=probes)
    whole = time.perf_counter() - t0
    size = path.stat().st_size if path.exists() else 0
    blocks = stamps.blocks_s()
    spread = float(np.percentile(blocks, 90) / np.percentile(blocks, 10))
    return float(np.median(blocks)), res.run.wall_s / res.run.ticks, spread, whole, res.run.ticks, size


def run(quick: bool) -> dict:
    duration_s, rounds = (5.0, 3) if quick else (20.0, 7)
    kinds = ("none", "mcap", "csv", "mcap_live", "inproc")  # the bag's walk next to the one without a log
    walls: dict[str, list[float]] = {k: [] for k in kinds}
    loops: dict[str, list[float]] = {k: [] for k in kinds}
    wholes: dict[str, list[float]] = {k: [] for k in kinds}
    spreads: list[float] = []
    sizes: dict[str, int] = {}
    with tempfile.TemporaryDirectory() as tmp:
        _walk("none", 2.0, Path(tmp))  # compile and warm up
        _walk("mcap", 2.0, Path(tmp))
        for r in range(rounds):  # interleaved: each round walks once of each kind, every other one backwards
            for kind in kinds if r % 2 == 0 else kinds[::-1]:
                wall, loop, spread, whole, ticks, size = _walk(kind, duration_s, Path(tmp))
                walls[kind].append(wall)
                loops[kind].append(loop)
                wholes[kind].append(whole)
                sizes[kind] = size
                if kind == "none":
                    spreads.append(spread)
    med = {k: statistics.median(v) for k, v in walls.items()}
    out: dict = {"ticks": ticks, "rounds": rounds, "duration_s": duration_s, "block_ticks": BLOCK_TICKS}
    out["none_block_spread"] = statistics.median(spreads)  # within one walk: the machine's own noise
    out["none_block_spread_range"] = [min(spreads), max(spreads)]
    for k in kinds:
        out[f"{k}_us_per_tick"] = med[k] * 1e6
        out[f"{k}_us_per_tick_range"] = [min(walls[k]) * 1e6, max(walls[k]) * 1e6]
        out[f"{k}_whole_s"] = statistics.median(wholes[k])
        out[f"{k}_whole_s_range"] = [min(wholes[k]), max(wholes[k])]
    for k in ("csv", "mcap", "mcap_live", "inproc"):
        shares = [a / b - 1.0 for a, b in zip(walls[k], walls["none"])]  # round by round
        costs = [a - b for a, b in zip(walls[k], walls["none"])]
        out[f"{k}_cost_us_per_tick"] = statistics.median(costs) * 1e6
        out[f"{k}_share_of_unpaced_loop"] = statistics.median(shares)
        out[f"{k}_share_of_unpaced_loop_range"] = [min(shares), max(shares)]
        out[f"{k}_share_of_control_period"] = statistics.median(costs) / CONTROL_PERIOD_S
        out[f"{k}_bytes_per_tick"] = sizes[k] / ticks
        whole_walk = [a / b - 1.0 for a, b in zip(loops[k], loops["none"])]  # the statistic before the blocks
        out[f"{k}_walk_share_of_unpaced_loop"] = statistics.median(whole_walk)
        out[f"{k}_walk_share_of_unpaced_loop_range"] = [min(whole_walk), max(whole_walk)]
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
            f"({r['ticks']:,} ticks; its median {r.get('block_ticks', 100)}-tick block; median of {r['rounds']} "
            "interleaved rounds, range)",
            f"{r['mcap_us_per_tick']:.0f} us ({lo:.0f}-{hi:.0f}); the bag costs "
            f"{r['mcap_cost_us_per_tick']:.0f} us a tick, {r['mcap_bytes_per_tick']:.0f} B",
            f"no log {r['none_us_per_tick']:.0f} us ({nlo:.0f}-{nhi:.0f}); the CSV {r['csv_us_per_tick']:.0f} us "
            f"({clo:.0f}-{chi:.0f}), costing {r['csv_cost_us_per_tick']:.0f} us, {r['csv_bytes_per_tick']:.0f} B"
            + _walk_statistic(r),
            f"the bag {100 * r['mcap_share_of_unpaced_loop']:.1f} % of the unpaced loop" + _range_pct(r, "mcap") + ", "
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


def _spread(r: dict) -> str:
    if "none_block_spread" not in r:
        return "not measured"
    lo, hi = r["none_block_spread_range"]
    return f"the 90th percentile block over the 10th: {r['none_block_spread']:.2f}, {lo:.2f}-{hi:.2f} over the rounds"


def _walk_statistic(r: dict) -> str:
    if "mcap_walk_share_of_unpaced_loop" not in r:
        return ""
    lo, hi = r["mcap_walk_share_of_unpaced_loop_range"]
    return (
        f"; by the whole walks' times (the loop's wall time over its ticks, round by round) the bag is "
        f"{100 * r['mcap_walk_share_of_unpaced_loop']:.1f} % ({100 * lo:.1f} to {100 * hi:.1f} %)"
    )


def _range_pct(r: dict, kind: str) -> str:
    lo_hi = r.get(f"{kind}_share_of_unpaced_loop_range")
    return f" (rounds {100 * lo_hi[0]:.1f} to {100 * lo_hi[1]:.1f} %)" if lo_hi else ""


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
        f"tick in {r['none_us_per_tick']:.0f} us, {unpaced:.1f} % (the CSV {csv:.0f} %). A tick's time is "
        f"the median {r.get('block_ticks', 100)}-tick block of a walk, and each share is taken between the "
        "walk without a log and each walk with one in the same round (the bag's next to it), then the "
        "median over the rounds: the shared host's speed changed by 2x between rounds of one run in "
        "this work (no log: 55-121 us a tick, 2026-12-24), which a difference of medians over all rounds "
        f"mixes into the cost. Within a walk the blocks vary less ({_spread(r)}). The walks' whole "
        "times: the recorder's start "
        "(1.5 s: its imports and the URDF, which `hexcpg sim` overlaps with its own start) and its "
        "encoding after the walk; the in-process writer's URDF came from this process's yourdfpy, "
        "imported by the rounds before (a fresh process pays 1.4 s for it too)."
    )
