"""How a control tick reads the servos' feedback, the one thing the two protocols' buses do
differently above the codec: a small strategy of :class:`~.driver.DynamixelBus`, chosen by what
the codec can send (:func:`tick_reads_for`).

* :class:`ReadEachServo` (Protocol 1.0, which has no SYNC_READ): one READ a servo, joint 1's
  position to load in one READ (present position, speed and load: 36..41 on the AX and MX series);
* :class:`SyncReadAll` (Protocol 2.0): one SYNC_READ of the feedback block (present load,
  velocity and position, 10 contiguous bytes on the X-series) of every servo asked, which answer
  one after another with no request in between.

Both take and return radians and N m through the bus's catalogue units
(:class:`~hexcpg.servo_units.ServoMap`), and give the tick's traffic plan (:mod:`.plan`, :mod:`.plan2`):
the bus's (:meth:`TickReads.traffic_plan`), or a robot's on a bus model without a bus
(:func:`robot_traffic_plan`, ``hexcpg bus-plan``), the one choice of :func:`tick_reads_class`.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from ..legs import N_LEGS
from ..servo_units import ServoMap
from ..servos import ServoModel, ServoRegister
from . import protocol1 as p1
from .bus_errors import CommError, DriverError
from .codec import codec_for
from .plan import BusModel, BusPlan, ReportedPlan, TrafficPlan
from .plan2 import SyncReadPlan

# Joint 1's feedback in one READ: present position, speed and load (36..41 on the AX and MX series).
POSITION_LOAD_REGISTERS = ("present_position", "present_load")
# The feedback block a tick's SYNC_READ covers: these registers must be contiguous-ish in
# every model (X-series: 126..135).
FEEDBACK_REGISTERS = ("present_load", "present_velocity", "present_position")

Pair = tuple[int, int]  # (leg, joint)
Retries = dict[Pair, int] | None  # further tries of a (leg, joint)'s read, where not the bus's
FailureLog = dict[Pair, tuple[CommError, float]] | None  # a failed read's error, and when it began (watch_clock)
Feedback = tuple[np.ndarray, dict[Pair, float]]  # (6,) N m joint-1 loads (NaN: not read), {(leg, joint): rad}


class Transactions(Protocol):
    """What a tick's reads ask of the bus: its checked transactions and its units."""

    baud: int
    units: ServoMap
    map: ServoMap
    models: list[ServoModel]

    def read_register(self, servo_id: int, name: str, retries: int | None = None, check: bool = True) -> int: ...

    def read_bytes(self, servo_id: int, address: int, length: int, what: str, retries: int | None = None) -> bytes: ...

    def sync_read(
        self, ids: list[int], address: int, length: int, retries: int | None = None
    ) -> tuple[dict[int, bytes], dict[int, CommError]]: ...

    def watch_clock(self) -> float: ...


class TickReads(Protocol):
    """A tick's feedback on one protocol (the bus's methods of the same names)."""

    def traffic_plan(self, touch: str, positions: int) -> BusPlan: ...

    def read_positions(self, legs_joints: list[Pair] | None = None) -> dict[Pair, float]: ...

    def read_position(self, leg: int, joint: int, retries: int | None = None) -> float: ...

    def read_load(self, leg: int, joint: int = 0, retries: int | None = None) -> float: ...

    def read_loads(self, joint: int = 0) -> np.ndarray: ...

    def read_state(
        self, load_legs: list[int], positions: list[Pair], retries: Retries = None, failures: FailureLog = None
    ) -> Feedback: ...


def _all_pairs(bus: Transactions) -> list[Pair]:
    return [(i, j) for i in range(N_LEGS) for j in range(bus.map.ids.shape[1])]


class ReadEachServo:
    """A READ a servo (Protocol 1.0); refuses (DriverError) models whose joint 1 position and load
    are not one READ at one address in every model."""

    def __init__(self, bus: Transactions):
        self.bus = bus
        self._ids: list[list[int]] = bus.map.ids.tolist()  # Python ints: indexed on every READ
        blocks = set()
        for m in bus.models:
            regs = {r.name: r for r in m.registers}
            pos, load = (regs.get(n) for n in POSITION_LOAD_REGISTERS)
            if pos is None or load is None or load.address < pos.address:
                raise DriverError("a servo model lacks present_position before present_load (hexcpg.servos)")
            blocks.add((pos.address, load.address + load.size - pos.address, load.address - pos.address))
        if len(blocks) != 1:
            raise DriverError("the robot's servo models keep their feedback at different addresses")
        self._pos_load = blocks.pop()  # (address, length, the load's offset in it)

    @staticmethod
    def plan_of(model: BusModel, ids_shape: tuple[int, ...], touch: str, positions: int) -> TrafficPlan:
        """:class:`~.plan.TrafficPlan` on ``model``: ``touch`` reads and ``positions`` position reads a tick."""
        return TrafficPlan(model, touch, positions, n_servos=int(np.prod(ids_shape)))

    def traffic_plan(self, touch: str, positions: int) -> BusPlan:
        """:meth:`plan_of` on this bus."""
        return self.plan_of(BusModel(self.bus.baud), self.bus.map.ids.shape, touch, positions)

    def read_positions(self, legs_joints: list[Pair] | None = None) -> dict[Pair, float]:
        pairs = legs_joints if legs_joints is not None else _all_pairs(self.bus)
        ids, read = self._ids, self.bus.read_register
        raw = [read(ids[i][j], "present_position") for i, j in pairs]
        return self._angles(pairs, raw)

    def _angles(self, pairs: list[Pair], raw: list[int]) -> dict[Pair, float]:
        """{(leg, joint): rad} for the position ticks ``raw`` of ``pairs`` (Python floats: a
        numpy call a READ would cost ~20 us)."""
        rad = self.bus.units.tick_to_rad
        return {(i, j): rad(i, j, r) for (i, j), r in zip(pairs, raw)}

    def _load(self, leg: int, joint: int, raw: int) -> float:
        """N m in the joint frame for one servo's present_load register value (sign and magnitude)."""
        return self.bus.units.count_to_nm(leg, joint, p1.signed_magnitude(raw))

    def read_load(self, leg: int, joint: int = 0, retries: int | None = None) -> float:
        return self._load(leg, joint, self.bus.read_register(self._ids[leg][joint], "present_load", retries))

    def read_position(self, leg: int, joint: int, retries: int | None = None) -> float:
        raw = self.bus.read_register(self._ids[leg][joint], "present_position", retries)
        return self.bus.units.tick_to_rad(leg, joint, raw)

    def read_loads(self, joint: int = 0) -> np.ndarray:
        raw = [self.bus.read_register(self._ids[i][joint], "present_load") for i in range(N_LEGS)]
        return np.array([self._load(i, joint, r) for i, r in enumerate(raw)])

    def read_state(
        self, load_legs: list[int], positions: list[Pair], retries: Retries = None, failures: FailureLog = None
    ) -> Feedback:
        """Joint 1's position and load of ``load_legs`` in one READ each, then the positions of
        ``positions``, one READ each (see :meth:`~.driver.DynamixelBus.read_state`)."""
        loads = np.full(N_LEGS, np.nan)
        ids, tries, bus = self._ids, retries or {}, self.bus
        start, length, at = self._pos_load
        read_legs, raw_loads, pairs, raw = [], [], [], []
        for i in load_legs:
            t0 = bus.watch_clock()
            try:
                block = bus.read_bytes(ids[i][0], start, length, "reading position+load", tries.get((i, 0)))
            except CommError as exc:
                if failures is None:
                    raise
                failures[(i, 0)] = (exc, t0)
                continue
            pairs.append((i, 0))
            raw.append(block[0] | block[1] << 8)
            read_legs.append(i)
            raw_loads.append(block[at] | block[at + 1] << 8)
        done = {(i, 0) for i in load_legs}
        for i, j in positions:
            if (i, j) in done:
                continue
            done.add((i, j))
            t0 = bus.watch_clock()
            try:
                raw.append(bus.read_register(ids[i][j], "present_position", tries.get((i, j))))
            except CommError as exc:
                if failures is None:
                    raise
                failures[(i, j)] = (exc, t0)
                continue
            pairs.append((i, j))
        for i, r in zip(read_legs, raw_loads):
            loads[i] = self._load(i, 0, r)
        return loads, self._angles(pairs, raw)


class SyncReadAll:
    """One SYNC_READ of the feedback block a tick (Protocol 2.0); refuses (DriverError) models
    that keep no one block of :data:`FEEDBACK_REGISTERS` at the same addresses."""

    def __init__(self, bus: Transactions):
        self.bus = bus
        self._block = _feedback_block(bus.models)
        self._regs: list[dict[str, ServoRegister]] = [{r.name: r for r in m.registers} for m in bus.models]
        self._joint = {int(sid): (i, j) for (i, j), sid in np.ndenumerate(bus.map.ids)}

    @staticmethod
    def plan_of(model: BusModel, ids_shape: tuple[int, ...], touch: str, positions: int) -> SyncReadPlan:
        """:class:`~.plan2.SyncReadPlan` on ``model`` of the servos ``ids_shape`` (legs, joints):
        ``touch`` and ``positions`` change nothing."""
        n_legs, n_joints = ids_shape
        return SyncReadPlan(model, n_servos=n_legs * n_joints, n_legs=n_legs)

    def traffic_plan(self, touch: str, positions: int) -> BusPlan:
        """:meth:`plan_of` on this bus."""
        return self.plan_of(BusModel(self.bus.baud), self.bus.map.ids.shape, touch, positions)

    def _feedback(
        self, pairs: list[Pair], retries: int | None = None
    ) -> tuple[dict[Pair, tuple[float, float]], dict[Pair, CommError]]:
        """One SYNC_READ of the feedback block of ``pairs``: {(leg, joint): (rad, N m)}, failures."""
        ids_ = self.bus.map.ids
        units = self.bus.units
        ids = [int(ids_[i, j]) for i, j in pairs]
        start, size = self._block
        got, failed = self.bus.sync_read(ids, start, size, retries)
        out: dict[Pair, tuple[float, float]] = {}
        for i, j in pairs:
            block = got.get(int(ids_[i, j]))
            if block is None:
                continue
            pos_reg, load_reg = self._regs[j]["present_position"], self._regs[j]["present_load"]
            pos = int.from_bytes(
                block[pos_reg.address - start : pos_reg.address - start + pos_reg.size], "little", signed=True
            )
            load = int.from_bytes(
                block[load_reg.address - start : load_reg.address - start + load_reg.size], "little", signed=True
            )
            out[(i, j)] = (units.tick_to_rad(i, j, pos, checked=False), units.count_to_nm(i, j, load))
        return out, {self._joint[sid]: exc for sid, exc in failed.items()}

    def read_positions(self, legs_joints: list[Pair] | None = None) -> dict[Pair, float]:
        pairs = legs_joints if legs_joints is not None else _all_pairs(self.bus)
        out, failed = self._feedback(pairs)
        if failed:
            raise next(iter(failed.values()))
        return {p: q for p, (q, _) in out.items()}

    def read_position(self, leg: int, joint: int, retries: int | None = None) -> float:
        out, failed = self._feedback([(leg, joint)], retries)
        if failed:
            raise failed[(leg, joint)]
        return out[(leg, joint)][0]

    def read_load(self, leg: int, joint: int = 0, retries: int | None = None) -> float:
        out, failed = self._feedback([(leg, joint)], retries)
        if failed:
            raise failed[(leg, joint)]
        return out[(leg, joint)][1]

    def read_loads(self, joint: int = 0) -> np.ndarray:
        out, failed = self._feedback([(i, joint) for i in range(N_LEGS)])
        if failed:
            raise next(iter(failed.values()))
        return np.array([out[(i, joint)][1] for i in range(N_LEGS)])

    def read_state(
        self, load_legs: list[int], positions: list[Pair], retries: Retries = None, failures: FailureLog = None
    ) -> Feedback:
        """One tick's feedback in one SYNC_READ: joint 1's position and load of ``load_legs``
        and the positions of ``positions`` (a servo that fails is asked again with the fewest
        tries any of ``retries`` gives)."""
        pairs = list(dict.fromkeys([(i, 0) for i in load_legs] + list(positions)))
        loads = np.full(N_LEGS, np.nan)
        if not pairs:
            return loads, {}
        tries = min(retries.values()) if retries else None
        t0 = self.bus.watch_clock()
        out, failed = self._feedback(pairs, tries)
        if failed and failures is None:
            raise next(iter(failed.values()))
        for pair, exc in failed.items():
            if failures is not None:
                failures[pair] = (exc, t0)
        for i in load_legs:
            if (i, 0) in out:
                loads[i] = out[(i, 0)][1]
        return loads, {p: q for p, (q, _) in out.items()}


def _feedback_block(models: list[ServoModel]) -> tuple[int, int]:
    """(first address, size) of the block holding :data:`FEEDBACK_REGISTERS`, the same in every model."""
    blocks = set()
    for m in models:
        regs = [r for r in m.registers if r.name in FEEDBACK_REGISTERS]
        if len(regs) < len(FEEDBACK_REGISTERS) - 1 or not any(r.name == "present_position" for r in regs):
            raise DriverError(f"servo model {m.name} lacks {', '.join(FEEDBACK_REGISTERS)} (hexcpg.servos)")
        start = min(r.address for r in regs)
        blocks.add((start, max(r.address + r.size for r in regs) - start))
    if len(blocks) != 1:
        raise DriverError("the robot's servo models keep their feedback at different addresses: no single SYNC_READ")
    return blocks.pop()


def tick_reads_class(can_sync_read: bool) -> type[ReadEachServo] | type[SyncReadAll]:
    """How a tick reads on a codec: one SYNC_READ where it can send one, else a READ a servo (the
    one place the two protocols' reads, and their traffic plans, are chosen)."""
    return SyncReadAll if can_sync_read else ReadEachServo


def tick_reads_for(bus: Transactions, can_sync_read: bool) -> TickReads:
    """The tick's reads on ``bus`` (:func:`tick_reads_class`)."""
    return tick_reads_class(can_sync_read)(bus)


def robot_traffic_plan(robot: Any, model: BusModel, touch: str = "all", positions: int = 1) -> ReportedPlan:
    """The tick's traffic plan of ``robot``'s servos on the bus ``model``: the plan its bus's tick
    reads give (:func:`tick_reads_class` by what the codec of its servo models can send), with
    ``touch`` reads and ``positions`` position reads a tick where the plan reads by choice."""
    can_sync_read = codec_for(robot).sync_read_packet is not None
    return tick_reads_class(can_sync_read).plan_of(model, tuple(robot.servo_id.shape), touch, positions)


__all__ = [
    "FEEDBACK_REGISTERS",
    "FailureLog",
    "Feedback",
    "Pair",
    "Retries",
    "POSITION_LOAD_REGISTERS",
    "ReadEachServo",
    "SyncReadAll",
    "TickReads",
    "Transactions",
    "robot_traffic_plan",
    "tick_reads_class",
    "tick_reads_for",
]
