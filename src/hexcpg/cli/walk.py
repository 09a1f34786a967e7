"""``walk``, ``sim``, ``reproduce``, ``demo``: the controller on the kinematic and MuJoCo backends."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..io.signals import raise_on_stop_signals
from .common import (
    Add,
    add_foxglove_options,
    add_robot_option,
    add_servo_profile_option,
    add_video_format_options,
    add_video_options,
    add_walk_options,
    emit,
    exit_of,
    observers,
    robot_of,
    seed_number,
    servo_profile,
    tick_bar,
    walk_setup,
)


def cmd_walk(args: argparse.Namespace) -> None:
    from ..experiments.fidelity import walk_report
    from ..experiments.kinematic_walk import check_no_imu, export_log, measured_walk

    cfg, sources = walk_setup(args)
    check_no_imu(cfg)
    robot = robot_of(args)
    raise_on_stop_signals()  # from here on SIGTERM and SIGHUP stop the command as Ctrl-C does
    walked = measured_walk(cfg, robot, lambda ticks: observers(args, robot, ticks), sources)
    r = walked.run
    if walked.unmeasured is not None:  # stopped early
        emit(args, {"run": r.to_dict()}, r.summary() + " (too short to measure a cycle)")
        exit_of(r)
    res = walked.result  # raises why it could not be measured
    if args.export:
        export_log(walked.log, args.export)
    if args.plot:
        from ..plotting import plot_footfall

        title = f"{cfg.gait} gait ({cfg.preset}): feet on the ground"
        plot_footfall(walked.log.t, walked.log.swing, args.plot, title=title, period_s=res.period_s)
    d, summary = walk_report(res, r.to_dict(), with_fidelity=not cfg.schedule)  # one gait: its fidelity
    emit(args, d, summary + "\n" + r.summary())
    exit_of(r)


def cmd_sim(args: argparse.Namespace) -> None:
    from ..sim.video import ensure_offscreen_gl

    if args.video:
        ensure_offscreen_gl()  # before mujoco is imported
    from ..sim.run import SimConfig, streamed_walk, truth_lines

    walk, sources = walk_setup(args)
    if args.excite:  # the excitation for identify, checked before anything moves (docs/identify.md)
        from ..locomotion.excite import excite_config

        walk = excite_config(vars(args), walk, robot_of(args))
    video_fps = args.video_fps if (args.video or args.viewer) else None  # frames recorded for them
    profile = servo_profile(args)
    cfg = SimConfig(walk, args.terrain, args.seed, video_fps, profile, excite=args.excite)
    robot = robot_of(args)
    bar = tick_bar(args, int(round(walk.duration_s * walk.control_hz)))
    raise_on_stop_signals()  # from here on SIGTERM and SIGHUP stop the command as Ctrl-C does
    res = streamed_walk(cfg, robot, args.log or [], args.foxglove, args.foxglove_public, bar, sources)
    log = res.log
    if args.plot:
        from ..plotting import plot_sim_log

        plot_sim_log(log, args.plot, title=f"{walk.gait} gait on {res.to_dict()['terrain']} ({walk.duration_s:g} s)")
    if args.video or args.viewer:
        from ..sim.run import replay_walk

        fps, size = args.video_fps, args.video_size
        replay_walk(robot, args.terrain, args.seed, log.frames, walk.control_hz, fps, args.video, size, args.viewer)
    d = {**res.to_dict(), "run": res.run.to_dict()}
    speed = f"; realtime factor {res.realtime_factor:.0f}x\n"
    what = "the excitation (chirps per joint at the stand)" if args.excite else f"{walk.gait} gait"
    emit(args, d, truth_lines(f"{what} on {d['terrain']}", d) + speed + res.run.summary())
    exit_of(res.run)


def cmd_reproduce(args: argparse.Namespace) -> None:
    from ..sim.video import ensure_offscreen_gl

    ensure_offscreen_gl()  # the report has a video still; before mujoco is imported
    from ..experiments.reproduce import reproduce_summary, run_reproduce

    out = run_reproduce(Path(args.out), quick=args.quick, progress=not args.json)
    emit(args, out, reproduce_summary(out, args.out))


def cmd_demo(args: argparse.Namespace) -> None:
    from ..sim.video import ensure_offscreen_gl

    ensure_offscreen_gl()  # the demo renders a video; before mujoco is imported
    from ..experiments.demo import demo_summary, run_demo

    out = run_demo(Path(args.out), progress=not args.json, video_size=args.video_size, video_fps=args.video_fps)
    failed = out["failed"]
    emit(args, out, demo_summary(out, args.out))
    if failed:  # the figures and metrics are there, but the demo is not complete
        sys.stderr.write(f"hexcpg: error: {len(failed)} output(s) failed: {'; '.join(failed)}\n")
        raise SystemExit(1)


def add_walk(add: Add) -> None:
    p = add("walk", "a kinematic six-leg walk: duty factors, stability, tracking, speed")
    add_walk_options(p)
    add_robot_option(p)
    p.add_argument("--export", metavar="FILE.npz", help="every array of the walk")
    p.add_argument("--plot", metavar="FILE", help="footfall diagram")
    p.set_defaults(func=cmd_walk)


def add_sim(add: Add) -> None:
    p = add("sim", "walk the robot in MuJoCo physics and measure it from ground truth")
    add_walk_options(p)
    add_servo_profile_option(p)
    p.add_argument("--terrain", default="flat", help="flat, slope:DEG[:DIR_DEG] or rough:HEIGHT_M (default flat)")
    p.add_argument("--seed", type=seed_number, default=0, help="terrain and sensor noise seed")
    add_robot_option(p)
    add_video_options(p)
    p.add_argument("--viewer", action="store_true", help="replay in MuJoCo's interactive viewer (desktop)")
    p.add_argument("--plot", metavar="FILE", help="path, attitude, contacts and torques")
    p.add_argument("--excite", action="store_true", help="chirps per joint at the stand, for identify")
    add_foxglove_options(p)
    p.set_defaults(func=cmd_sim)


def add_reproduce(add: Add) -> None:
    p = add("reproduce", "regenerate the thesis's results and check its claims in one HTML report")
    p.add_argument("--out", default="hexcpg-report", help="output folder (default %(default)s)")
    p.add_argument("--quick", action="store_true", help="shorter simulations (for CI)")
    p.set_defaults(func=cmd_reproduce, output_folders=(("out", "--out"),))


def add_demo(add: Add) -> None:
    p = add("demo", "the main job: simulate the default gaits and write figures and metrics.json")
    p.add_argument("--out", default="hexcpg-out", help="output folder (default %(default)s)")
    add_video_format_options(p)
    p.set_defaults(func=cmd_demo, output_folders=(("out", "--out"),))
