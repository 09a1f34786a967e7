"""The owner's robot as it comes out of the box: servos at unknown IDs and baud rates, horn
offsets and directions unknown (``hexcpg emulate --scramble SEED --truth F.json``).

:func:`scramble` draws, from a seed, what a robot's servos are really like:

* each joint's servo answers at a bus ID in 0..:data:`SCRAMBLE_MAX_ID` (IDs distinct) and one of
  its protocol's standard baud rates (:data:`~.bauds.P1_BAUDS_BPS`, :data:`~.bauds.P2_BAUDS_BPS`);
* :data:`FACTORY_FRESH` of them are factory-fresh: ID 1 at the model's factory baud rate;
* each horn sits up to :data:`HORN_OFFSET_MAX_DEG` off the description's zero (as far as keeps
  the joint's range inside the servo's travel), and each servo turns either way (``direction``
  +1 or -1 at random).

The result, :class:`Scramble`, is the truth a test checks a procedure against (:meth:`Scramble.to_dict`,
written to ``--truth F.json``); :meth:`Scramble.truth_robot` is the description that would be
right for these servos, and :meth:`Scramble.apply` leaves an emulator's servos so.

The owner's hands (the test channel): :func:`hand_pose` turns a leg's torque-off servos to the
ticks that a pose in joint angles is on *this* robot (through the truth), as an owner holding the
leg there does; a servo holding with its torque on resists.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import HexcpgError, ParameterError
from ..legs import LEG_NAMES
from ..robot import Robot
from ..servo_units import ServoMap
from ..servos import robot_protocol, servo_model
from .bauds import P1_BAUDS_BPS, P2_BAUDS_BPS, baud_register, register_baud
from .emulator import Emulator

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

    def apply(self, emulator: Emulator) -> None:
        """Leave ``emulator``'s servos (keyed by the description's IDs) at their bus IDs and baud rates."""
        for j in self.joints:
            raw = baud_register(servo_model(j.model), j.baud_bps)
            if raw is None:
                raise ParameterError("baud_bps", j.baud_bps, f"a rate {j.model} runs")
            emulator.preset(j.description_id, id=j.bus_id, baud_rate=raw)


def scramble_from_dict(d: Any, robot: Robot, where: str) -> Scramble:
    """The :class:`Scramble` a ``--truth`` file holds (ConfigError unless it is one of ``robot``'s)."""
    from ..errors import ConfigError

    try:
        joints = tuple(ScrambledJoint(**j) for j in d["joints"])
        drawn = Scramble(str(d["robot"]), int(d["seed"]), float(d["protocol"]), joints)
    except (KeyError, TypeError, ValueError):
        raise ConfigError(where, "joints", "a truth file that hexcpg emulate --scramble --truth wrote") from None
    if len(joints) != robot.servo_id.size:
        raise ConfigError(where, "joints", f"{robot.servo_id.size} joints, as {robot.name} has")
    return drawn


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
        direction = int(rng.choice((-1, 1)))
        lo, hi = _offsets_that_fit(robot, leg, j, direction)
        offset = float(rng.uniform(lo, hi))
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


def _offsets_that_fit(robot: Robot, leg: int, j: int, direction: int) -> tuple[float, float]:
    """deg, the horn offsets within +-HORN_OFFSET_MAX_DEG that keep the joint's whole range inside
    its servo's travel (a robot is built so: its joint limits are ticks its servos can reach)."""
    m = servo_model(robot.servo_models[j])
    below, above = m.centre_tick * m.rad_per_tick, (m.max_tick - m.centre_tick) * m.rad_per_tick
    if direction < 0:
        below, above = above, below
    zero, lower, upper = float(robot.servo_zero[leg, j]), float(robot.lower[j]), float(robot.upper[j])
    lo = max(-HORN_OFFSET_MAX_DEG, math.degrees(upper - above - zero))
    hi = min(HORN_OFFSET_MAX_DEG, math.degrees(lower + below - zero))
    if lo > hi:
        raise ParameterError(
            "--robot", robot.name, f"joint ranges its servos can reach ({LEG_NAMES[leg]} joint {j + 1})"
        )
    return lo, hi


def _runnable(model: str, bauds: Sequence[int]) -> list[int]:
    """The standard rates ``model`` can run (its baud register has a value for)."""
    return [b for b in bauds if baud_register(servo_model(model), b) is not None]


def _factory_baud(model: str) -> int:
    m = servo_model(model)
    return register_baud(m, m.register("baud_rate").initial or 0)


def hand_pose(emulator: Emulator, truth: Robot, leg: int, q: Sequence[float]) -> list[bool]:
    """The owner's hands hold leg ``leg`` at joint angles ``q`` (rad, joint 1 first): each of its
    torque-off servos is turned to the ticks that ``q`` is on the true robot ``truth``. Returns,
    per joint, whether the servo followed (False: its torque was on)."""
    units = ServoMap.of(truth)
    if len(q) != truth.n_joints or not all(math.isfinite(a) for a in q):
        raise ParameterError("q", list(q), f"{truth.n_joints} finite joint angles, rad")
    moved = []
    for j, angle in enumerate(q):
        tick = (
            units.centre[j] + truth.servo_direction[leg, j] * (angle - truth.servo_zero[leg, j]) / units.rad_per_tick[j]
        )
        moved.append(emulator.hand_move(int(truth.servo_id[leg, j]), int(round(float(tick)))))
    return moved


class HandsChannel:
    """The owner's hands as a test channel of ``hexcpg emulate --hands SOCKET``: a Unix socket
    (its own path, so nothing listens on the network) that takes one JSON line a request,
    ``{"leg": 0, "q_deg": [0, 0, 90]}`` (the leg by index, L1 0 ... R1 5, its joint angles in
    degrees), moves that leg's torque-off servos by :func:`hand_pose` and answers one line,
    ``{"moved": [true, true, true]}`` (or ``{"error": "..."}``). Served without a thread:
    :meth:`serve_for` waits on the socket."""

    def __init__(self, path: str | Path, emulator: Emulator, truth: Robot):
        import socket

        self.path, self.emulator, self.truth = Path(path), emulator, truth
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self.sock.bind(str(self.path))
        self.sock.listen(1)
        self.clients: list[Any] = []

    def serve_for(self, timeout_s: float) -> None:
        import select

        readable, _, _ = select.select([self.sock, *self.clients], [], [], timeout_s)
        for r in readable:
            if r is self.sock:
                self.clients.append(self.sock.accept()[0])
                continue
            data = r.recv(65536)
            if not data:
                self.clients.remove(r)
                r.close()
                continue
            for line in data.decode(errors="replace").splitlines():
                r.sendall((json.dumps(self.answer(line)) + "\n").encode())

    def answer(self, line: str) -> dict[str, Any]:
        try:
            req = json.loads(line)
            q = [math.radians(float(a)) for a in req["q_deg"]]
            return {"moved": hand_pose(self.emulator, self.truth, int(req["leg"]), q)}
        except (HexcpgError, KeyError, TypeError, ValueError, IndexError) as exc:
            return {"error": str(exc)}

    def close(self) -> None:
        for c in self.clients:
            c.close()
        self.sock.close()
        self.path.unlink(missing_ok=True)


__all__ = [
    "HandsChannel",
    "FACTORY_FRESH",
    "HORN_OFFSET_MAX_DEG",
    "SCRAMBLE_MAX_ID",
    "Scramble",
    "ScrambledJoint",
    "hand_pose",
    "scramble",
    "scramble_from_dict",
]
