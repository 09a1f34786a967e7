"""The owner's robot as it comes out of the box: servos at unknown IDs and baud rates, horn
offsets and directions unknown (``hexcpg emulate --scramble SEED --truth F.json``).

:func:`scramble` draws, from a seed, what a robot's servos are really like:

* each joint's servo answers at a bus ID in 0..:data:`SCRAMBLE_MAX_ID` (IDs distinct) and one of
  its protocol's standard baud rates (:data:`~.bauds.P1_BAUDS_BPS`, :data:`~.bauds.P2_BAUDS_BPS`);
* :data:`FACTORY_FRESH` of them are factory-fresh: ID 1 at the model's factory baud rate;
* each horn sits up to :data:`HORN_OFFSET_MAX_DEG` off the description's zero, and each servo
  turns either way (``direction`` +1 or -1 at random).

The result, :class:`Scramble`, is the truth a test checks a procedure against (:meth:`Scramble.to_dict`,
written to ``--truth F.json``); :meth:`Scramble.truth_robot` is the description that would be
right for these servos, and :meth:`Scramble.apply` leaves an emulator's servos so.

The owner's hands (the test channel): :func:`hand_pose` turns a leg's torque-off servos to the
ticks that a pose in joint angles is on *this* robot (through the truth), as an owner holding the
leg there does; a servo holding with its torque on resists.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ParameterError
from ..legs import LEG_NAMES
from ..robot import Robot
from ..servos import ModelServoMap, robot_protocol, servo_model
from .bauds import P1_BAUDS_BPS, P2_BAUDS_BPS, baud_register, register_baud
from .emulator import AX12Emulator

SCRAMBLE_MAX_ID = 30  # issue 25: a scan of IDs 0-30 finds every servo
HORN_OFFSET_MAX_DEG = 30.0  # issue 25: horn offsets within +-30 deg
FACTORY_FRESH = 1  # servos left at ID 1 and the factory baud (two at one ID and baud would collide)
FACTORY_ID = 1  # e-manual: every Dynamixel ships at ID 1


@dataclass(frozen=True)
class ScrambledJoint:
    """One joint's servo as it really is: where it answers, and its true zero and direction."""

    leg: str
    joint: int  # 1-based, joint 1 at the body
    description_id: int  # the ID the description gives it
    bus_id: int
    baud_bps: int
    model: str
    zero_deg: float  # the joint angle at the servo's centre tick, on this robot
    direction: int
    horn_offset_deg: float  # zero_deg minus the description's
    factory_fresh: bool


@dataclass(frozen=True)
class Scramble:
    """The truth of a scrambled robot (:func:`scramble`)."""

    robot: str
    seed: int
    protocol: float
    joints: tuple[ScrambledJoint, ...]  # leg-major, L1 joint 1 first

    def to_dict(self) -> dict[str, Any]:
        return {
            "robot": self.robot,
            "seed": self.seed,
            "protocol": self.protocol,
            "joints": [dataclasses.asdict(j) for j in self.joints],
        }

    def truth_robot(self, robot: Robot) -> Robot:
        """``robot`` with each joint's true zero and direction (its IDs as the description's)."""
        n = robot.n_joints
        zero = np.radians([[j.zero_deg for j in self.joints[i * n : (i + 1) * n]] for i in range(len(LEG_NAMES))])
        direction = np.array([[j.direction for j in self.joints[i * n : (i + 1) * n]] for i in range(len(LEG_NAMES))])
        return dataclasses.replace(
            robot, servo_zero=zero, servo_direction=direction.astype(robot.servo_direction.dtype)
        )

    def apply(self, emulator: AX12Emulator) -> None:
        """Leave ``emulator``'s servos (keyed by the description's IDs) at their bus IDs and baud rates."""
        for j in self.joints:
            raw = baud_register(servo_model(j.model), j.baud_bps)
            if raw is None:
                raise ParameterError("baud_bps", j.baud_bps, f"a rate {j.model} runs")
            emulator.preset(j.description_id, id=j.bus_id, baud_rate=raw)


def scramble(robot: Robot, seed: int) -> Scramble:
    """Draw ``robot``'s servos as they come to their owner (see the module's docstring)."""
    if not isinstance(seed, int) or seed < 0:
        raise ParameterError("--scramble", seed, "a seed, an integer >= 0")
    rng = np.random.default_rng(seed)
    protocol = robot_protocol(robot)
    bauds = P2_BAUDS_BPS if protocol == 2.0 else P1_BAUDS_BPS
    ids = [int(i) for i in robot.servo_id.ravel()]
    if len(ids) > SCRAMBLE_MAX_ID:  # 0..30 less the factory ID: room for 30 servos
        raise ParameterError("--robot", robot.name, f"at most {SCRAMBLE_MAX_ID} servos to scramble")
    fresh = set(rng.choice(len(ids), size=FACTORY_FRESH, replace=False).tolist())
    pool = [i for i in range(SCRAMBLE_MAX_ID + 1) if i != FACTORY_ID]
    bus_ids = rng.permutation(pool)[: len(ids)].tolist()
    joints = []
    for k, (leg, j) in enumerate(np.ndindex(robot.servo_id.shape)):
        model = servo_model(robot.servo_models[j])
        offset = float(rng.uniform(-HORN_OFFSET_MAX_DEG, HORN_OFFSET_MAX_DEG))
        direction = int(rng.choice((-1, 1)))
        is_fresh = k in fresh
        baud = _factory_baud(model.name) if is_fresh else int(rng.choice(_runnable(model.name, bauds)))
        joints.append(
            ScrambledJoint(
                leg=LEG_NAMES[leg],
                joint=j + 1,
                description_id=ids[k],
                bus_id=FACTORY_ID if is_fresh else int(bus_ids[k]),
                baud_bps=baud,
                model=model.name,
                zero_deg=round(math.degrees(float(robot.servo_zero[leg, j])) + offset, 6),
                direction=direction,
                horn_offset_deg=round(offset, 6),
                factory_fresh=is_fresh,
            )
        )
    return Scramble(robot.name, seed, protocol, tuple(joints))


def _runnable(model: str, bauds: Sequence[int]) -> list[int]:
    """The standard rates ``model`` can run (its baud register has a value for)."""
    return [b for b in bauds if baud_register(servo_model(model), b) is not None]


def _factory_baud(model: str) -> int:
    m = servo_model(model)
    return register_baud(m, m.register("baud_rate").initial or 0)


def hand_pose(emulator: AX12Emulator, truth: Robot, leg: int, q: Sequence[float]) -> list[bool]:
    """The owner's hands hold leg ``leg`` at joint angles ``q`` (rad, joint 1 first): each of its
    torque-off servos is turned to the ticks that ``q`` is on the true robot ``truth``. Returns,
    per joint, whether the servo followed (False: its torque was on)."""
    units = ModelServoMap.of(truth)
    if len(q) != truth.n_joints or not all(math.isfinite(a) for a in q):
        raise ParameterError("q", list(q), f"{truth.n_joints} finite joint angles, rad")
    moved = []
    for j, angle in enumerate(q):
        tick = (
            units.centre[j] + truth.servo_direction[leg, j] * (angle - truth.servo_zero[leg, j]) / units.rad_per_tick[j]
        )
        moved.append(emulator.hand_move(int(truth.servo_id[leg, j]), int(round(float(tick)))))
    return moved


__all__ = [
    "FACTORY_FRESH",
    "HORN_OFFSET_MAX_DEG",
    "SCRAMBLE_MAX_ID",
    "Scramble",
    "ScrambledJoint",
    "hand_pose",
    "scramble",
]
