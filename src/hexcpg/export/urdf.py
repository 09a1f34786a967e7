"""The robot as URDF, built with yourdfpy (the ``export`` extra: ``pip install hexcpg[export]``).

The root link is ``body``; each leg is a chain of revolute joints ``{leg}_j{k}`` (axis z
of link ``k``, the DH convention) and ends in a fixed joint to the link ``{leg}_foot``,
whose origin is the foot point of hexcpg's forward kinematics. Each joint's ``effort``
is its servo's stall torque and ``velocity`` its no-load speed (hexcpg.servos). The file
also holds a ``<ros2_control>`` block (:func:`ros2_control_element`), and
:func:`ros2_control_yaml` the settings of a joint trajectory controller over the same joints.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import HexcpgError
from ..legs import N_LEGS
from ..outputs import atomic_output
from ..robot import Robot
from .geometry import (
    BODY_NAME,
    FOOT_MASS_KG,
    FOOT_RADIUS_M,
    LINK_RADIUS_M,
    body_half_size_m,
    box_inertia,
    leg_links,
)

if TYPE_CHECKING:
    import yourdfpy


def _yourdfpy() -> Any:
    try:
        import yourdfpy
    except ImportError:  # pragma: no cover - the test extra installs it
        raise HexcpgError("URDF export needs yourdfpy: pip install 'hexcpg[export]'") from None
    return yourdfpy


def _translation(p: np.ndarray) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = p
    return t


def _z_to(u: np.ndarray) -> np.ndarray:
    """(3, 3) a rotation taking z onto the unit vector ``u`` (a cylinder's axis)."""
    z = np.array([0.0, 0.0, 1.0])
    v, c = np.cross(z, u), float(np.dot(z, u))
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    rot: np.ndarray = np.eye(3) + vx + vx @ vx / (1.0 + c)
    return rot


def urdf_robot(robot: Robot) -> yourdfpy.URDF:
    """The robot as a :class:`yourdfpy.URDF` (not written; see :func:`export_urdf`)."""
    y = _yourdfpy()
    half = body_half_size_m(robot)
    box = y.Geometry(box=y.Box(size=2 * half))
    links = [
        y.Link(
            name=BODY_NAME,
            inertial=y.Inertial(
                origin=np.eye(4), mass=robot.body_mass_kg, inertia=box_inertia(robot.body_mass_kg, half)
            ),
            visuals=[y.Visual(name="body", origin=np.eye(4), geometry=box)],
            collisions=[y.Collision(name="body", origin=np.eye(4), geometry=box)],
        )
    ]
    joints = []
    for leg in range(N_LEGS):
        chain = leg_links(robot, leg)
        for link in chain:
            length = float(np.linalg.norm(link.end_m))
            visuals = []
            if length > 1e-9:
                pose = _translation(link.end_m / 2)
                pose[:3, :3] = _z_to(link.end_m / length)
                rod = y.Geometry(cylinder=y.Cylinder(radius=LINK_RADIUS_M, length=length))
                visuals.append(y.Visual(name=link.name, origin=pose, geometry=rod))
            links.append(
                y.Link(
                    name=link.name,
                    inertial=y.Inertial(
                        origin=_translation(link.end_m / 2),
                        mass=link.mass_kg,
                        inertia=link.inertia_kg_m2,
                    ),
                    visuals=visuals,
                )
            )
            joints.append(
                y.Joint(
                    name=link.joint,
                    type="revolute",
                    parent=link.parent,
                    child=link.name,
                    origin=link.origin,
                    axis=np.array([0.0, 0.0, 1.0]),
                    limit=y.Limit(
                        effort=link.servo.stall_torque_nm,
                        velocity=link.servo.no_load_speed_rad_s,
                        lower=link.lower_rad,
                        upper=link.upper_rad,
                    ),
                )
            )
        last = chain[-1]
        foot = f"{last.leg}_foot"
        sphere = y.Geometry(sphere=y.Sphere(radius=FOOT_RADIUS_M))
        links.append(
            y.Link(
                name=foot,
                inertial=y.Inertial(
                    origin=np.eye(4), mass=FOOT_MASS_KG, inertia=np.eye(3) * 0.4 * FOOT_MASS_KG * FOOT_RADIUS_M**2
                ),
                visuals=[y.Visual(name=foot, origin=np.eye(4), geometry=sphere)],
                collisions=[y.Collision(name=foot, origin=np.eye(4), geometry=sphere)],
            )
        )
        joints.append(y.Joint(name=f"{foot}_fixed", type="fixed", parent=last.name, child=foot, origin=last.next_frame))
    return y.URDF(robot=y.Robot(name=robot.name, links=links, joints=joints), load_meshes=False)


def export_urdf(robot: Robot, path: str | Path) -> Path:
    """Write the robot's URDF to ``path`` atomically (a temporary file, then a rename)."""
    out = Path(path)
    with atomic_output(out) as tmp:  # missing parent folders are created (hexcpg.outputs)
        tmp.write_text(urdf_xml(robot))
    return out


# ros2_control (control.ros.org, ros2_control's URDF tag): one <joint> per servo, commanded in
# position, its position and effort read back; the mock hardware (mock_components/GenericSystem,
# ros2_control's own) until a Dynamixel plugin is named, with each servo's bus ID as "id" (the
# parameter dynamixel_hardware/DynamixelHardware reads).
ROS2_CONTROL_PLUGIN = "mock_components/GenericSystem"
ROS2_CONTROL_NAME = "hexcpg"


def ros2_control_element(robot: Robot) -> ET.Element:
    """The ``<ros2_control>`` block: position command limited to the joint's range (inside what
    its servo reaches about its zero: hexcpg.robot checks that), position and effort state."""
    from .geometry import leg_links

    rc = ET.Element("ros2_control", name=ROS2_CONTROL_NAME, type="system")
    hw = ET.SubElement(rc, "hardware")
    ET.SubElement(hw, "plugin").text = ROS2_CONTROL_PLUGIN
    for leg in range(N_LEGS):
        for link in leg_links(robot, leg):
            j = ET.SubElement(rc, "joint", name=link.joint)
            cmd = ET.SubElement(j, "command_interface", name="position")
            ET.SubElement(cmd, "param", name="min").text = repr(link.lower_rad)
            ET.SubElement(cmd, "param", name="max").text = repr(link.upper_rad)
            for state in ("position", "effort"):
                ET.SubElement(j, "state_interface", name=state)
            ET.SubElement(j, "param", name="id").text = str(int(robot.servo_id[leg, link.k - 1]))
            ET.SubElement(j, "param", name="model").text = link.servo.name
    return rc


def urdf_xml(robot: Robot) -> str:
    """The URDF text ``hexcpg export --urdf`` writes (the bags' ``/robot_description``): the
    links and joints of :func:`urdf_robot` and the ``<ros2_control>`` block."""
    root = ET.fromstring(urdf_robot(robot).write_xml_string())
    root.append(ros2_control_element(robot))
    ET.indent(root)
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def ros2_control_yaml(robot: Robot, rate_hz: float) -> str:
    """The controller manager's settings for a joint trajectory controller over every joint (the
    bags' joint names, ``{leg}_j{k}``), position command, position state (the controller takes
    no effort state), and the joint state broadcaster, at ``rate_hz``."""
    from .geometry import joint_names

    joints = "\n".join(f"      - {name}" for name in joint_names(robot))
    return (
        f"# hexcpg export --ros2-control-yaml: {robot.name}; load with the URDF's <ros2_control> block\n"
        "controller_manager:\n"
        "  ros__parameters:\n"
        f"    update_rate: {rate_hz:g}  # Hz, hexcpg's control rate\n"
        "    joint_state_broadcaster:\n"
        "      type: joint_state_broadcaster/JointStateBroadcaster\n"
        "    joint_trajectory_controller:\n"
        "      type: joint_trajectory_controller/JointTrajectoryController\n"
        "joint_trajectory_controller:\n"
        "  ros__parameters:\n"
        "    joints:\n"
        f"{joints}\n"
        "    command_interfaces:\n"
        "      - position\n"
        "    state_interfaces:\n"
        "      - position\n"
        "    allow_partial_joints_goal: false\n"
        "    interpolation_method: splines\n"
    )


def export_ros2_control_yaml(robot: Robot, path: str | Path, rate_hz: float) -> Path:
    """Write :func:`ros2_control_yaml` to ``path`` atomically."""
    out = Path(path)
    with atomic_output(out) as tmp:
        tmp.write_text(ros2_control_yaml(robot, rate_hz))
    return out
