"""What both exports share: names, each link's frame, mass and inertia, and the servo limits.

Link ``k`` of a leg sits at DH frame ``k - 1`` and turns about its own z, so the joint
angle is the DH theta (thesis eq. 2.5)::

    body --mount--> link1 --row1--> link2 --row2--> ... linkN --rowN--> foot
             (joint j1 turns link1)      (j2 turns link2)

where ``row k`` is ``dh_transform(0, d_k, a_k, alpha_k)``. Each link is modelled as a
solid rod of radius :data:`LINK_RADIUS_M` from its origin to the next frame's origin,
unless the description gives its principal moments (``leg.link_inertia_kg_m2``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics.dh import dh_transform
from ..legs import LEG_NAMES
from ..robot import Robot
from ..servos import ServoModel, servo_model

# The same sizes as the simulation's model (hexcpg.sim.model), so both exports look alike.
LINK_RADIUS_M = 0.012
FOOT_RADIUS_M = 0.010
FOOT_MASS_KG = 0.005  # a rubber foot cap (as hexcpg.sim.model)
BODY_HALF_HEIGHT_M = 0.02
BODY_NAME = "body"


def joint_names(robot: Robot) -> list[str]:
    """``{leg}_j{k}`` for every leg (L1 .. R1) and joint (1 .. n), leg by leg."""
    return [f"{leg}_j{k + 1}" for leg in LEG_NAMES for k in range(len(robot.dh))]


def body_half_size_m(robot: Robot) -> np.ndarray:
    """(3,) m, half the body box: length L, 0.8 of the wider of E and W, 2 BODY_HALF_HEIGHT_M."""
    return np.array([robot.L_m / 2, max(robot.E_m, robot.W_m) / 2 * 0.8, BODY_HALF_HEIGHT_M])


def box_inertia(mass_kg: float, half: np.ndarray) -> np.ndarray:
    """(3, 3) kg m^2, a solid box's inertia about its centre."""
    x, y, z = 2 * np.asarray(half)
    return mass_kg / 12.0 * np.diag([y * y + z * z, x * x + z * z, x * x + y * y])


def rod_inertia(mass_kg: float, end: np.ndarray, radius: float = LINK_RADIUS_M) -> np.ndarray:
    """(3, 3) kg m^2 about the centre, a solid cylinder from 0 to ``end`` (a sphere if ``end`` ~ 0)."""
    length = float(np.linalg.norm(end))
    if length < 1e-9:
        return np.eye(3) * 0.4 * mass_kg * radius**2
    u = np.asarray(end) / length
    axial = 0.5 * mass_kg * radius**2
    transverse = mass_kg * (3 * radius**2 + length**2) / 12.0
    return transverse * (np.eye(3) - np.outer(u, u)) + axial * np.outer(u, u)


@dataclass(frozen=True)
class LinkFrame:
    """One leg link: its frame in the parent's, its rod's end, mass and servo."""

    leg: str
    k: int  # 1-based joint number
    parent: str
    origin: np.ndarray  # (4, 4) this link's frame in the parent link's frame
    end_m: np.ndarray  # (3,) the next frame's origin in this frame (rod end, or the foot)
    next_frame: np.ndarray  # (4, 4) the next frame (link k + 1 or the foot) in this one
    mass_kg: float
    inertia_kg_m2: np.ndarray  # (3, 3) about the link's centre (end_m / 2), link axes
    lower_rad: float
    upper_rad: float
    servo: ServoModel

    @property
    def name(self) -> str:
        return f"{self.leg}_link{self.k}"

    @property
    def joint(self) -> str:
        return f"{self.leg}_j{self.k}"


def leg_links(robot: Robot, leg: int) -> list[LinkFrame]:
    """The links of leg ``leg`` (0-based), joint 1 outwards."""
    name = LEG_NAMES[leg]
    links = []
    origin = robot.mount_transform(leg)
    parent = BODY_NAME
    for j, row in enumerate(robot.dh):
        nxt = dh_transform(0.0, row.d_m, row.a_m, row.alpha_rad)
        links.append(
            LinkFrame(
                leg=name,
                k=j + 1,
                parent=parent,
                origin=origin,
                end_m=nxt[:3, 3].copy(),
                next_frame=nxt,
                mass_kg=float(robot.link_mass_kg[j]),
                inertia_kg_m2=(
                    rod_inertia(float(robot.link_mass_kg[j]), nxt[:3, 3])
                    if robot.link_inertia_kg_m2 is None
                    else np.diag(robot.link_inertia_kg_m2[j])
                ),
                lower_rad=float(robot.lower[j]),
                upper_rad=float(robot.upper[j]),
                servo=servo_model(robot.servo_models[j]),
            )
        )
        origin, parent = nxt, f"{name}_link{j + 1}"
    return links
