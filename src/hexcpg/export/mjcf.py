"""The robot as MJCF, built with :class:`mujoco.MjSpec`: ``robot.xml`` and ``scene.xml``.

As MuJoCo Menagerie lays a robot out: ``robot.xml`` holds the robot alone (the body
``body`` first, with a free joint; six legs of hinge joints ``{leg}_j{k}``; one
position actuator per joint named like it; foot sites ``{leg}_foot``; a ``home``
keyframe at the stand pose), and ``scene.xml`` includes it and adds a floor and a
light, so ``python -m mujoco.viewer --mjcf DIR/scene.xml`` opens it.

Each actuator is its joint's servo from the catalogue: the force limit is the stall
torque, the joint's viscous damping uses the stall torque up at the no-load speed (a
DC motor's torque-speed line), and the gain ramps the torque to its limit over
:data:`SERVO_RAMP_RAD` of error (hexcpg.sim.servo's AX-12A figures).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np

from ..kinematics.body import standing_feet
from ..legs import N_LEGS
from ..outputs import atomic_output
from ..robot import Robot
from ..sim import servo as sim_servo
from .geometry import BODY_NAME, FOOT_MASS_KG, FOOT_RADIUS_M, LINK_RADIUS_M, body_half_size_m, leg_links

ROBOT_FILE = "robot.xml"
SCENE_FILE = "scene.xml"
TIMESTEP_S = 0.005  # as hexcpg.sim.model: two physics steps per 100 Hz tick
SERVO_RAMP_RAD = sim_servo.SERVO_RAMP_RAD  # each servo's gain is its stall torque over it
FOOT_FRICTION = 1.0


def _quat(rot: np.ndarray) -> np.ndarray:
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.asarray(rot, dtype=float).ravel())
    return q


def standing_height_m(robot: Robot) -> float:
    """m, the body's height above flat ground with every foot down at the stand pose."""
    return float(-standing_feet(robot)[:, 2].max() + FOOT_RADIUS_M)


def _default_classes(spec: mujoco.MjSpec) -> tuple[mujoco.MjsDefault, mujoco.MjsDefault]:
    """The joints' defaults (hinges about z, the servos' armature and friction) and the ``link``
    and ``foot`` classes of ``spec``."""
    main = spec.default
    main.joint.type = mujoco.mjtJoint.mjJNT_HINGE
    main.joint.axis = [0.0, 0.0, 1.0]
    main.joint.armature = sim_servo.SERVO_ARMATURE_KG_M2
    main.joint.frictionloss = sim_servo.SERVO_FRICTION_NM
    # Links do not collide (only the feet and the body do); a class keeps that off the scene's floor.
    link_class = spec.add_default("link", main)
    link_class.geom.contype, link_class.geom.conaffinity = 0, 0
    link_class.geom.rgba = [0.25, 0.3, 0.4, 1.0]
    foot = spec.add_default("foot", main)
    foot.geom.type = mujoco.mjtGeom.mjGEOM_SPHERE
    foot.geom.size = [FOOT_RADIUS_M, 0.0, 0.0]
    foot.geom.contype, foot.geom.conaffinity, foot.geom.condim = 1, 1, 3
    foot.geom.friction = [FOOT_FRICTION, 0.005, 0.0001]
    foot.geom.rgba = [0.9, 0.5, 0.1, 1.0]
    return link_class, foot


def robot_spec(robot: Robot) -> mujoco.MjSpec:
    """The robot alone as an :class:`mujoco.MjSpec` (``robot.xml``)."""
    spec = mujoco.MjSpec()
    spec.modelname = robot.name
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    spec.option.timestep = TIMESTEP_S
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    link_class, foot = _default_classes(spec)

    base = spec.worldbody.add_body(name=BODY_NAME, pos=[0.0, 0.0, standing_height_m(robot)])
    base.add_freejoint(name="root")
    base.add_geom(
        name=BODY_NAME,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=body_half_size_m(robot),
        mass=robot.body_mass_kg,
        contype=1,
        conaffinity=1,
        rgba=[0.15, 0.2, 0.3, 1.0],
    )
    base.add_site(name="imu", size=[0.01, 0.0, 0.0])
    joints = []
    for leg in range(N_LEGS):
        parent = base
        chain = leg_links(robot, leg)
        for link in chain:
            body = parent.add_body(name=link.name, pos=link.origin[:3, 3], quat=_quat(link.origin[:3, :3]))
            if robot.link_inertia_kg_m2 is not None:  # the description's inertia, not the rod's
                body.explicitinertial = True
                body.mass = link.mass_kg
                body.ipos = link.end_m / 2
                body.inertia = np.diag(link.inertia_kg_m2)
            body.add_joint(
                name=link.joint,
                range=[link.lower_rad, link.upper_rad],
                damping=link.servo.stall_torque_nm / link.servo.no_load_speed_rad_s,
            )
            if np.linalg.norm(link.end_m) > 1e-9:
                body.add_geom(
                    type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                    fromto=[0.0, 0.0, 0.0, *link.end_m],
                    size=[LINK_RADIUS_M, 0.0, 0.0],
                    mass=link.mass_kg,
                    default=link_class,
                )
            else:
                body.add_geom(
                    type=mujoco.mjtGeom.mjGEOM_SPHERE,
                    size=[LINK_RADIUS_M, 0.0, 0.0],
                    mass=link.mass_kg,
                    default=link_class,
                )
            joints.append(link)
            parent = body
        end = chain[-1].end_m
        parent.add_site(
            name=f"{chain[-1].leg}_foot", pos=end, size=[FOOT_RADIUS_M + 0.002, 0.0, 0.0], rgba=[0, 0, 0, 0]
        )
        parent.add_geom(name=f"{chain[-1].leg}_foot", default=foot, pos=end, mass=FOOT_MASS_KG)
    for link in joints:
        act = spec.add_actuator(name=link.joint, target=link.joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        stall = link.servo.stall_torque_nm
        act.set_to_position(kp=stall / SERVO_RAMP_RAD)
        act.ctrlrange = [link.lower_rad, link.upper_rad]
        act.forcerange = [-stall, stall]
    home = np.tile(robot.standing_q, N_LEGS)
    spec.add_key(name="home", qpos=[0.0, 0.0, standing_height_m(robot), 1.0, 0.0, 0.0, 0.0, *home], ctrl=home)
    return spec


def _f(values: object) -> str:
    return " ".join(f"{float(v):.17g}" for v in np.ravel(np.asarray(values, dtype=float)))


def robot_xml(robot: Robot) -> str:
    """``robot.xml``: :func:`robot_spec`'s XML (:func:`spec_xml`)."""
    return spec_xml(robot_spec(robot))


def spec_xml(spec: mujoco.MjSpec) -> str:
    """A spec's XML, its frames written to full double precision.

    MjSpec.to_xml writes 6 significant digits (0.707107 for a 90 deg quaternion), which
    would move a foot by ~1e-7 m; every body's pos and quat, every site's pos and every
    joint's range are written again from the spec to 17 digits.
    """
    root = ET.fromstring(spec.to_xml())
    for body in spec.bodies:
        if body.name and body.name != "world":
            el = root.find(f".//body[@name='{body.name}']")
            if el is not None:
                el.set("pos", _f(body.pos))
                el.set("quat", _f(body.quat))
    for site in spec.sites:
        el = root.find(f".//site[@name='{site.name}']")
        if el is not None:
            el.set("pos", _f(site.pos))
    for joint in spec.joints:
        el = root.find(f".//joint[@name='{joint.name}']")
        if el is not None and joint.type == mujoco.mjtJoint.mjJNT_HINGE:
            el.set("range", _f(joint.range))
    for key in spec.keys:
        el = root.find(f".//key[@name='{key.name}']")
        if el is not None:
            el.set("qpos", _f(key.qpos))
            el.set("ctrl", _f(key.ctrl))
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


def scene_spec() -> mujoco.MjSpec:
    """Flat ground with a checker floor and a light (``scene.xml`` without its include)."""
    spec = mujoco.MjSpec()
    spec.modelname = "hexcpg scene"
    add_scenery(spec)
    spec.worldbody.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 0.05], material="grid", contype=1, conaffinity=1
    )
    return spec


def add_scenery(spec: mujoco.MjSpec) -> None:
    """The scene around a robot, less its ground: the view's centre and extent, a checker
    material ``grid`` for the ground, and a light from above."""
    spec.stat.center = [0.0, 0.0, 0.1]
    spec.stat.extent = 0.8
    spec.add_texture(
        name="grid",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.55, 0.6, 0.65],
        rgb2=[0.4, 0.45, 0.5],
        width=512,
        height=512,
    )
    material = spec.add_material(name="grid", texrepeat=[4.0, 4.0], texuniform=True, reflectance=0.05)
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    spec.worldbody.add_light(pos=[0.0, 0.0, 3.0], dir=[0.0, 0.0, -1.0], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)


def _scene_xml(robot_file: str) -> str:
    """The scene's XML with ``<include file=robot_file/>`` as its first element."""
    root = ET.fromstring(scene_spec().to_xml())
    # The robot's file sets the compiler and options; the scene's defaults would only repeat them.
    for tag in ("compiler", "option"):
        for element in root.findall(tag):
            root.remove(element)
    root.insert(0, ET.Element("include", {"file": robot_file}))
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


def _write(path: Path, text: str) -> None:
    with atomic_output(path) as tmp:
        tmp.write_text(text)


def export_mjcf(robot: Robot, folder: str | Path) -> tuple[Path, Path]:
    """Write ``robot.xml`` and ``scene.xml`` into ``folder`` (made if missing), each atomically."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    robot_path, scene_path = out / ROBOT_FILE, out / SCENE_FILE
    _write(robot_path, robot_xml(robot))
    _write(scene_path, _scene_xml(ROBOT_FILE))
    return robot_path, scene_path
