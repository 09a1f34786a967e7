"""What ``--log run.mcap`` costs the loop (issue 27): the same simulated walk (``hexcpg sim``'s
loop: the controller, MuJoCo and the ground truth) with no log, with the CSV log and with the
ROS 2 bag, in interleaved rounds, each the loop's own wall time (``RunResult.wall_s``, no
start-up). The bag is written as ``sim --log run.mcap`` writes it: every topic, the TF tree
from the simulation's truth, a zstd chunk every 0.5 s."""

from __future__ import annotations

import statistics
import tempfile
from pathlib import Path

NAME = "mcap"
LIBRARIES = ("mcap", "mcap-ros2-support", "zstandard")
CONTROL_PERIOD_S = 0.01  # the loop's period at 100 Hz: its time a tick on a robot paced to the clock


def _walk(kind: str, duration_s: float, folder: Path) -> tuple[float, int, int]:
    """(loop wall s, ticks, bytes written) of one walk with ``kind`` of log ("none", "csv", "mcap")."""
    from hexcpg.io.ros2_bag import TelemetryMCAP
    from hexcpg.io.telemetry import TelemetryCSV
    from hexcpg.robot import load_robot
    from hexcpg.sim.base_pose import base_pose
    from hexcpg.sim.run import SimConfig, simulate_walk

    robot = load_robot()
    path = folder / f"run.{kind}"
    probes = []
    if kind == "csv":
        probes = [lambda backend, n: TelemetryCSV(path)]
    elif kind == "mcap":
        probes = [lambda backend, n: TelemetryMCAP(path, robot, base_pose(backend))]
    res = simulate_walk(SimConfig.of(duration_s=duration_s), robot, probes=probes)
    size = path.stat().st_size if path.exists() else 0
    return res.run.wall_s, res.run.ticks, size


def run(quick: bool) -> dict:
    duration_s, rounds = (5.0, 3) if quick else (20.0, 7)
    kinds = ("none", "csv", "mcap")
    walls: dict[str, list[float]] = {k: [] for k in kinds}
    sizes: dict[str, int] = {}
    with tempfile.TemporaryDirectory() as tmp:
        _walk("none", 1.0, Path(tmp))  # compile and warm up
        for _ in range(rounds):  # interleaved: each round walks once of each kind
            for kind in kinds:
                wall, ticks, size = _walk(kind, duration_s, Path(tmp))
                walls[kind].append(wall / ticks)
                sizes[kind] = size
    med = {k: statistics.median(v) for k, v in walls.items()}
    out: dict = {"ticks": ticks, "rounds": rounds, "duration_s": duration_s}
    for k in kinds:
        out[f"{k}_us_per_tick"] = med[k] * 1e6
        out[f"{k}_us_per_tick_range"] = [min(walls[k]) * 1e6, max(walls[k]) * 1e6]
    for k in ("csv", "mcap"):
        cost = med[k] - med["none"]
        out[f"{k}_cost_us_per_tick"] = cost * 1e6
        out[f"{k}_share_of_unpaced_loop"] = cost / med["none"]
        out[f"{k}_share_of_control_period"] = cost / CONTROL_PERIOD_S
        out[f"{k}_bytes_per_tick"] = sizes[k] / ticks
    out["mcap_cost_over_csv_cost"] = out["mcap_cost_us_per_tick"] / out["csv_cost_us_per_tick"]
    return out


def rows(r: dict) -> list[tuple[str, str, str, str, str]]:
    lo, hi = r["mcap_us_per_tick_range"]
    clo, chi = r["csv_us_per_tick_range"]
    nlo, nhi = r["none_us_per_tick_range"]
    return [
        (
            f"`sim --log run.mcap`: the loop's wall time a tick of a {r['duration_s']:g} s walk "
            f"({r['ticks']:,} ticks; median of {r['rounds']} interleaved rounds, range)",
            f"{r['mcap_us_per_tick']:.0f} us ({lo:.0f}-{hi:.0f}); the bag costs "
            f"{r['mcap_cost_us_per_tick']:.0f} us a tick, {r['mcap_bytes_per_tick']:.0f} B",
            f"no log {r['none_us_per_tick']:.0f} us ({nlo:.0f}-{nhi:.0f}); the CSV {r['csv_us_per_tick']:.0f} us "
            f"({clo:.0f}-{chi:.0f}), costing {r['csv_cost_us_per_tick']:.0f} us, {r['csv_bytes_per_tick']:.0f} B",
            f"bag / CSV cost {r['mcap_cost_over_csv_cost']:.2f}x; the bag "
            f"{100 * r['mcap_share_of_control_period']:.1f} % of the 10 ms period, "
            f"{100 * r['mcap_share_of_unpaced_loop']:.0f} % of the unpaced loop",
            "<= 10 % of the loop's time",
        )
    ]


def notes(r: dict) -> str:
    return (
        "The bag's cost is its encoding (CDR into per-message templates), the `mcap` writer's "
        "six records a tick, and the stability margins, a chunk's ticks at once (the CSV takes one "
        "hull a tick). Against a robot's "
        f"100 Hz loop, paced to the clock, it is {100 * r['mcap_share_of_control_period']:.1f} % of the "
        f"period; against `hexcpg sim`'s unpaced loop, which runs a tick in {r['none_us_per_tick']:.0f} us, "
        f"it is {100 * r['mcap_share_of_unpaced_loop']:.0f} % (the CSV "
        f"{100 * r['csv_share_of_unpaced_loop']:.0f} %)."
    )
