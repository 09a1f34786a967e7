"""``log``, ``identify``, ``compare``: telemetry logs, read back, converted, replayed, compared."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .common import Add, add_robot_option, emit, robot_of


def cmd_identify(args: argparse.Namespace) -> None:
    from ..identify.fit import identify
    from ..identify.replay import read_log, replay_input
    from ..outputs import check_output_file, write_bytes_atomic
    from ..sim.profile import profile_toml

    out = check_output_file(args.out, "--out", (".toml",))
    robot = robot_of(args)
    data = replay_input(read_log(args.log), robot, args.log)
    res = identify(data, robot, per_joint=args.per_joint, workers=args.workers, max_iterations=args.iterations)
    write_bytes_atomic(out, profile_toml(res.profile, res.header(args.log)).encode())
    emit(args, {**res.to_dict(), "profile": str(out)}, res.summary(args.log, str(out)))


def cmd_compare(args: argparse.Namespace) -> None:
    from ..identify.compare import compare_logs, write_report
    from ..identify.replay import read_log

    a, b = read_log(args.a), read_log(args.b)
    cmp = compare_logs(a, b, args.a, args.b, robot_of(args))
    wrote = write_report(cmp, a, b, (Path(args.a).name, Path(args.b).name), Path(args.out)) if args.out else []
    emit(args, {**cmp.to_dict(), "report": [str(w) for w in wrote]}, cmp.summary(args.a, args.b, wrote))


def cmd_log(args: argparse.Namespace) -> None:
    from ..experiments.log_summary import check_conversion, summarise_log
    from ..io.ros2_bag_reader import convert_log, read_log

    if args.to:
        check_conversion(args.file, args.to)
        lg, _ = convert_log(args.file, args.to, robot_of(args))
    else:
        lg = read_log(args.file)  # a telemetry CSV or a hexcpg ROS 2 bag
    if lg.note:
        sys.stderr.write(f"hexcpg: {args.file}: {lg.note}\n")
    res = summarise_log(lg)
    if args.plot:
        from ..plotting import plot_footfall

        title = f"{Path(args.file).name}: feet on the ground"
        plot_footfall(lg.t, lg.swing, args.plot, title=title, period_s=res.period_s)
    emit(args, {**res.to_dict(), "written": args.to}, res.summary())


def add_log(add: Add) -> None:
    p = add("log", "summarise and plot a telemetry log written by walk, sim or robot")
    p.add_argument("file", help="the --log file: a telemetry CSV or a hexcpg ROS 2 bag (.mcap)")
    p.add_argument("--plot", metavar="FILE", help="footfall diagram")
    p.add_argument(
        "--to", metavar="FILE.mcap|FILE.csv", default=None, help="convert the log to the other format (by the suffix)"
    )
    p.add_argument(
        "--robot",
        metavar="NAME|TOML",
        default=None,
        help="with --to FILE.mcap: the robot that walked it, for the bag's URDF and TF (default thesis-hexapod)",
    )
    p.set_defaults(func=cmd_log)


def add_identify_compare(add: Add) -> None:
    """``identify`` and ``compare`` (issue 28: hexcpg.identify)."""
    p = add("identify", "fit a servo profile to a telemetry log by replaying its commands in MuJoCo")
    p.add_argument("log", help="telemetry log of sim, robot or the twin (--log FILE.csv or .mcap)")
    add_robot_option(p)
    p.add_argument("--out", metavar="FILE.toml", required=True, help="the identified servo profile")
    p.add_argument("--per-joint", action="store_true", help="one row per joint (j1..jn) rather than per servo model")
    p.add_argument("--workers", type=int, default=2, help="processes for the replays (default 2)")
    p.add_argument("--iterations", type=int, default=15, help="least-squares iterations (default 15)")
    p.set_defaults(func=cmd_identify)
    p = add("compare", "the sim-to-real gap: two logs of the same commands side by side (HTML, PNG)")
    p.add_argument("a", help="the first log (e.g. the robot's)")
    p.add_argument("b", help="the second log (e.g. its commands replayed in sim)")
    p.add_argument("--out", metavar="DIR", default=None, help="write index.html and joints.png here")
    add_robot_option(p)  # its kinematics give the legs' odometry (the speed)
    p.set_defaults(func=cmd_compare, output_folders=(("out", "--out"),))
