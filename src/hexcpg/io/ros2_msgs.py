"""The ROS 2 message definitions hexcpg's bags and live stream use, as ``ros2msg`` text.

A schema is the message's own definition followed by each type it uses, each after a line
of 80 ``=`` and ``MSG: pkg/Type`` (the concatenation ``ros2 bag record`` stores in MCAP,
which Foxglove, PlotJuggler and ``mcap-ros2-support`` parse). Comments and constants are
left out; the fields are those of ROS 2 (Humble to Rolling; unchanged since Foxy):

* ``builtin_interfaces/msg/Time``: ros2/rcl_interfaces ``builtin_interfaces/msg/Time.msg``;
* ``std_msgs/msg/{Header,String}``: ros2/common_interfaces ``std_msgs/msg/*.msg``;
* ``geometry_msgs/msg/{Vector3,Quaternion,Transform,TransformStamped,Point32,Polygon}``:
  ros2/common_interfaces ``geometry_msgs/msg/*.msg``;
* ``sensor_msgs/msg/{JointState,Imu}``: ros2/common_interfaces ``sensor_msgs/msg/*.msg``;
* ``tf2_msgs/msg/TFMessage``: ros2/geometry2 ``tf2_msgs/msg/TFMessage.msg``.

``hexcpg_msgs/msg/{CpgState,Stability,Event}`` are hexcpg's own, defined here.
"""

from __future__ import annotations

_SEPARATOR = "=" * 80

# type -> (its fields, the types they use)
_FIELDS: dict[str, tuple[str, tuple[str, ...]]] = {
    "builtin_interfaces/Time": ("int32 sec\nuint32 nanosec", ()),
    "std_msgs/Header": ("builtin_interfaces/Time stamp\nstring frame_id", ("builtin_interfaces/Time",)),
    "std_msgs/String": ("string data", ()),
    "geometry_msgs/Vector3": ("float64 x\nfloat64 y\nfloat64 z", ()),
    "geometry_msgs/Quaternion": ("float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1", ()),
    "geometry_msgs/Point32": ("float32 x\nfloat32 y\nfloat32 z", ()),
    "geometry_msgs/Polygon": ("geometry_msgs/Point32[] points", ("geometry_msgs/Point32",)),
    "geometry_msgs/Transform": (
        "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation",
        ("geometry_msgs/Vector3", "geometry_msgs/Quaternion"),
    ),
    "geometry_msgs/TransformStamped": (
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform",
        ("std_msgs/Header", "geometry_msgs/Transform"),
    ),
    "sensor_msgs/JointState": (
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort",
        ("std_msgs/Header",),
    ),
    "sensor_msgs/Imu": (
        "std_msgs/Header header\n"
        "geometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\n"
        "geometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\n"
        "geometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance",
        ("std_msgs/Header", "geometry_msgs/Quaternion", "geometry_msgs/Vector3"),
    ),
    "tf2_msgs/TFMessage": ("geometry_msgs/TransformStamped[] transforms", ("geometry_msgs/TransformStamped",)),
    # hexcpg's own: one tick of the CPG and the mapping (legs L1 L2 L3 R3 R2 R1)
    "hexcpg_msgs/CpgState": (
        "std_msgs/Header header\n"
        "string gait\n"
        "float64[6] y\n"  # the CPG outputs (y > 0: swing, thesis eq. 3.2)
        "bool[6] swing\n"  # the mapping's schedule: the leg is in the air
        "bool[6] touch\n"  # the touch detector: the foot is on the ground
        "float64 heading_rad\n"  # the walking direction commanded
        "float64 yaw_rate_rad_s",  # the turning applied
        ("std_msgs/Header",),
    ),
    # the static stability of the commanded stance (hexcpg.stability)
    "hexcpg_msgs/Stability": (
        "std_msgs/Header header\n"
        "float64 margin_m\n"  # the longitudinal static margin along the heading
        "float64[3] attitude_rpy_rad\n"  # the IMU's roll, pitch, yaw (NaN without one), as the CSV has them
        "geometry_msgs/Polygon support_polygon",  # the feet on the ground, body frame, counter-clockwise
        ("std_msgs/Header", "geometry_msgs/Polygon"),
    ),
    # what happened in the run: a gait change, a command, the stop, a fault
    "hexcpg_msgs/Event": ("std_msgs/Header header\nstring kind\nstring detail", ("std_msgs/Header",)),
}


def _closure(name: str) -> list[str]:
    """``name``'s dependencies, each once, depth first in the order they are used."""
    out: list[str] = []

    def visit(n: str) -> None:
        for dep in _FIELDS[n][1]:
            if dep not in out:
                out.append(dep)
                visit(dep)

    visit(name)
    return out


def schema_name(short: str) -> str:
    """``sensor_msgs/JointState`` -> ``sensor_msgs/msg/JointState`` (the name ROS 2 bags use)."""
    pkg, _, typ = short.partition("/")
    return f"{pkg}/msg/{typ}"


def schema_text(short: str) -> str:
    """The ``ros2msg`` schema of ``short`` (e.g. ``sensor_msgs/JointState``): its fields, then
    each dependency's."""
    parts = [_FIELDS[short][0]]
    for dep in _closure(short):
        parts.append(f"{_SEPARATOR}\nMSG: {dep}\n{_FIELDS[dep][0]}")
    return "\n".join(parts) + "\n"


# topic -> its message type: what a hexcpg bag holds and the live stream publishes
TOPICS: dict[str, str] = {
    "/joint_states": "sensor_msgs/JointState",
    "/joint_commands": "sensor_msgs/JointState",
    "/imu": "sensor_msgs/Imu",
    "/tf": "tf2_msgs/TFMessage",
    "/robot_description": "std_msgs/String",
    "/hexcpg/cpg": "hexcpg_msgs/CpgState",
    "/hexcpg/stability": "hexcpg_msgs/Stability",
    "/hexcpg/events": "hexcpg_msgs/Event",
}
LATCHED_TOPICS = ("/robot_description",)  # sent once; a late subscriber gets it (transient local)

# The QoS ros2 bag stores for a latched topic, so `ros2 bag play` offers it transient local
# (rosbag2 qos.cpp's YAML keys; durability 1 = transient local, reliability 1 = reliable).
LATCHED_QOS_YAML = (
    "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 1\n"
    "  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  avoid_ros_namespace_conventions: false"
)

# Frames (REP 105): odom is the world the run starts in; base_link the body's centre.
ODOM_FRAME = "odom"
BASE_FRAME = "base_link"
