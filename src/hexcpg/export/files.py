"""``hexcpg export``: a robot's URDF, its ros2_control settings and its MJCF, written where asked."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import ParameterError

if TYPE_CHECKING:
    from ..robot import Robot


def check_export(urdf: str | None, mjcf: str | None, ros2_control_yaml: str | None, rate_hz: float) -> None:
    """At least one file asked for; the ros2_control settings only beside a URDF; a rate in 10..1000 Hz."""
    if urdf is None and mjcf is None:
        raise ParameterError("--urdf", None, "a FILE.urdf, or give --mjcf DIR (at least one of the two)")
    if ros2_control_yaml is not None and urdf is None:
        raise ParameterError("--ros2-control-yaml", ros2_control_yaml, "given with --urdf (it drives its joints)")
    if not (10.0 <= rate_hz <= 1000.0):
        raise ParameterError("--rate", rate_hz, "a control rate in 10..1000 Hz")


def export_files(
    robot: Robot,
    urdf: str | Path | None = None,
    mjcf: str | Path | None = None,
    ros2_control_yaml: str | Path | None = None,
    rate_hz: float = 100.0,
) -> tuple[dict[str, object], str]:
    """Write what is asked (their paths checked first by the caller, :mod:`hexcpg.outputs`); the
    files written (JSON) and one line each."""
    from .mjcf import export_mjcf
    from .urdf import export_ros2_control_yaml, export_urdf

    out: dict[str, object] = {"robot": robot.name, "source": robot.source}
    lines = [f"{robot.name} ({robot.source}):"]
    if urdf is not None:
        out["urdf"] = str(export_urdf(robot, urdf))
        lines.append(f"URDF {out['urdf']} (with its <ros2_control> block)")
    if ros2_control_yaml is not None:
        out["ros2_control_yaml"] = str(export_ros2_control_yaml(robot, ros2_control_yaml, rate_hz))
        lines.append(f"ros2_control settings {out['ros2_control_yaml']} (joint trajectory controller)")
    if mjcf is not None:
        robot_xml, scene_xml = export_mjcf(robot, mjcf)
        out["mjcf_robot"], out["mjcf_scene"] = str(robot_xml), str(scene_xml)
        lines.append(f"MJCF {robot_xml} and {scene_xml} (python -m mujoco.viewer --mjcf {scene_xml})")
    return out, "\n".join(lines)
