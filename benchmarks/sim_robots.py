"""Issue 12's MuJoCo goals for every shipped robot: ``python benchmarks/sim_robots.py``.

Each robot walks each gait (wave, quadruped, tripod) with its default stroke for 30 s on
flat ground, and with attitude control on a 10 deg slope (hexcpg.experiments.every_robot).
Prints a Markdown table (docs/robots-in-mujoco.md quotes it) and a summary line; ``--json FILE``
also writes every row; ``--robots A,B`` walks those only. About 6 walks of 30 s a robot,
~20 s a robot on a quiet core (MuJoCo ~40x real time).
"""

import argparse
import json
import time

from hexcpg.experiments.every_robot import GOAL_DURATION_S, every_robot_walks, walk_table
from hexcpg.outputs import check_output_file, json_safe, write_bytes_atomic
from hexcpg.shipped_robots import SHIPPED_ROBOTS


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=GOAL_DURATION_S, metavar="S", help="seconds per walk")
    p.add_argument("--json", metavar="FILE", help="also write the rows as JSON")
    p.add_argument("--robots", metavar="NAME,...", help="these shipped robots only (default: every one)")
    args = p.parse_args()
    robots = tuple(SHIPPED_ROBOTS) if args.robots is None else tuple(args.robots.split(","))
    unknown = [r for r in robots if r not in SHIPPED_ROBOTS]
    if unknown:
        p.error(f"--robots: {', '.join(unknown)} not shipped; one of {', '.join(SHIPPED_ROBOTS)}")
    if args.json:
        check_output_file(args.json, "--json", (".json",))
    t0 = time.perf_counter()
    rows = every_robot_walks(robots, duration_s=args.duration)
    wall = time.perf_counter() - t0
    print(walk_table(rows))
    met = sum(r.meets_goals for r in rows)
    print(f"\n{met} of {len(rows)} walks meet issue 12's goals ({args.duration:g} s each, {wall:.0f} s wall)")
    if args.json:
        write_bytes_atomic(args.json, json.dumps(json_safe([r.to_dict() for r in rows]), indent=1).encode())


if __name__ == "__main__":
    main()
