"""``hexcpg export``: write the robot's URDF and/or MJCF (robot.xml + scene.xml)."""

from __future__ import annotations

import argparse
from collections.abc import Callable

from ..errors import ParameterError

EXAMPLE = "hexcpg export --urdf hexapod.urdf --mjcf hexapod-mjcf --json"


def cmd_export(args: argparse.Namespace) -> None:
    from ..cli import _emit, _robot
    from .mjcf import export_mjcf
    from .urdf import export_ros2_control_yaml, export_urdf

    if args.urdf is None and args.mjcf is None:
        raise ParameterError("--urdf", None, "a FILE.urdf, or give --mjcf DIR (at least one of the two)")
    if args.ros2_control_yaml is not None and args.urdf is None:
        raise ParameterError("--ros2-control-yaml", args.ros2_control_yaml, "given with --urdf (it drives its joints)")
    if not (10.0 <= args.rate <= 1000.0):
        raise ParameterError("--rate", args.rate, "a control rate in 10..1000 Hz")
    # --urdf and the --mjcf folder are checked before the command runs (hexcpg.cli._check_outputs)
    robot = _robot(args)
    out: dict[str, object] = {"robot": robot.name, "source": robot.source}
    lines = [f"{robot.name} ({robot.source}):"]
    if args.urdf is not None:
        out["urdf"] = str(export_urdf(robot, args.urdf))
        lines.append(f"URDF {out['urdf']} (with its <ros2_control> block)")
    if args.ros2_control_yaml is not None:
        out["ros2_control_yaml"] = str(export_ros2_control_yaml(robot, args.ros2_control_yaml, args.rate))
        lines.append(f"ros2_control settings {out['ros2_control_yaml']} (joint trajectory controller)")
    if args.mjcf is not None:
        robot_xml, scene_xml = export_mjcf(robot, args.mjcf)
        out["mjcf_robot"], out["mjcf_scene"] = str(robot_xml), str(scene_xml)
        lines.append(f"MJCF {robot_xml} and {scene_xml} (python -m mujoco.viewer --mjcf {scene_xml})")
    _emit(args, out, "\n".join(lines))


def add_export_parser(add: Callable[[str, str], argparse.ArgumentParser]) -> None:
    """Register ``export`` through the CLI's ``add(name, help)`` (which adds --json)."""
    p = add("export", "write the robot as URDF (ROS, RViz, PyBullet, Isaac) and MJCF (MuJoCo)")
    p.add_argument(
        "--robot", metavar="NAME|TOML", default=None, help="shipped robot or description file (default thesis-hexapod)"
    )
    p.add_argument("--urdf", metavar="FILE", default=None, help="write the URDF here (.urdf)")
    p.add_argument("--mjcf", metavar="DIR", default=None, help="write robot.xml and scene.xml into this folder")
    p.add_argument(
        "--ros2-control-yaml",
        metavar="FILE",
        default=None,
        help="with --urdf: write the controller manager's settings for a joint trajectory controller (.yaml)",
    )
    p.add_argument(
        "--rate", type=float, default=100.0, help="the controller manager's update rate, Hz (default %(default)s)"
    )
    p.set_defaults(func=cmd_export, output_folders=(("mjcf", "--mjcf"),))
