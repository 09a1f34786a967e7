"""The Protocol 2.0 servo bus (X-series): dynamixel-sdk's port, hexcpg's own transactions.

:class:`Protocol2Bus` is :class:`~.driver.DynamixelBus` (the port, retries, stale-status
checks, tick timing, bring-up configuration) speaking Protocol 2.0 (:mod:`.protocol2`):

* every register's address and size come from each joint's servo model in the catalogue
  (:mod:`hexcpg.servos`), and so do the units: ticks per radian, the centre tick, the load's
  and the profile velocity's scales (:class:`ModelServoMap`, as on Protocol 1.0);
* each tick, one SYNC_WRITE of the goals, then one SYNC_READ of the feedback block
  (present load, velocity and position, 10 contiguous bytes on the X-series) from every
  servo asked: the servos answer one after another with no request in between, so a
  tick costs one instruction and N statuses instead of N round trips;
* PING answers with the model number: :meth:`ping_all` needs no READ.

The status's error byte is an error number (data range, access, ...) and an alert bit;
an alert is read out of Hardware Error Status and raised as the matching
:class:`~hexcpg.ax12a.ServoError` (overload, overheating, input voltage).

Note: dynamixel-sdk 4.1.0's ``txPacket`` sends a packet that needs byte stuffing (its
data holds ``FF FF FD``) unstuffed; packets here are built by :mod:`.protocol2`, which stuffs.
"""

from __future__ import annotations

import select
import time

import numpy as np

from ..ax12a import OverheatingError, OverloadError, ServoError
from ..legs import N_LEGS
from ..robot import Robot
from ..servos import ModelServoMap, ServoModel, robot_protocol
from . import protocol2 as p2
from .driver import (
    CommError,
    DriverError,
    DynamixelBus,
)
from .frames import BadFrame, Status
from .plan import BusModel, BusPlan
from .plan2 import SyncReadPlan

PROTOCOL = 2.0
# The bit rates dynamixel-sdk's port (PortHandler.getCFlagBaud) and the X-series (e-manual, "Baud
# Rate (8)") have in common; the AX-12A's end at 1 Mbps (driver.SDK_BAUDS).
X_SDK_BAUDS = (9600, 57600, 115200, 1_000_000, 2_000_000, 3_000_000, 4_000_000)
# The feedback block a tick's SYNC_READ covers: these registers must be contiguous-ish in
# every model (X-series: 126..135).
FEEDBACK_REGISTERS = ("present_load", "present_velocity", "present_position")
# Hardware Error Status (X-series, address 70) bits -> the names hexcpg's ServoError uses.
HW_ERROR_FLAGS = {0: "input_voltage", 2: "overheating", 3: "motor_encoder", 4: "electrical_shock", 5: "overload"}


class Protocol2Bus(DynamixelBus):
    """The servos of a Protocol 2.0 robot on one serial port (parameters as :class:`~.driver.DynamixelBus`)."""

    protocol = PROTOCOL
    codec = p2.PROTOCOL_2
    bauds = X_SDK_BAUDS
    speed_register = "profile_velocity"  # X-series: the speed a position goal is moved at; 0 = no limit

    # -- registers and units -----------------------------------------------------------

    def _check_units(self) -> None:
        """Refuse a robot whose models keep no one feedback block or report no load (DriverError)."""
        self._block = _feedback_block(self.models)
        if not np.all(np.isfinite(self.units.load_nm_per_count)):
            names = sorted({m.name for m, s in zip(self.models, self.units.load_nm_per_count) if not np.isfinite(s)})
            raise DriverError(
                f"{self._source}: servos.model: {', '.join(names)} report no present_load in %: the touch "
                "detector needs loads (a current needs the motor's torque constant, not in hexcpg.servos)"
            )

    # -- transactions --------------------------------------------------------------------

    def _raise_error(self, servo_id: int, error: int) -> None:
        """Raise a status's non-zero error byte as the servo's :class:`~hexcpg.ax12a.ServoError`."""
        flags = [p2.describe_error(error & 0x7F)] if error & 0x7F else []
        cls = ServoError
        if error & p2.ALERT_BIT:
            hw = 0
            try:
                hw = self._read_register(servo_id, "hardware_error_status", retries=0, check=False)
            except CommError:
                pass
            flags += [name for bit, name in HW_ERROR_FLAGS.items() if hw & (1 << bit)] or ["hardware alert"]
            cls = OverheatingError if "overheating" in flags else OverloadError if "overload" in flags else ServoError
        raise cls(servo_id, tuple(flags), error)

    def _read_bytes(self, servo_id: int, address: int, length: int, what: str, retries: int | None = None) -> bytes:
        return self._read_checked(servo_id, address, length, what, retries, check=True)

    def _read_checked(
        self, servo_id: int, address: int, length: int, what: str, retries: int | None, check: bool
    ) -> bytes:
        servo_id = int(servo_id)
        result: Status | str = ""
        for _attempt in range((self.retries if retries is None else int(retries)) + 1):
            asked = self._unambiguous_length(servo_id, length)
            result = self._transact(servo_id, p2.read_packet(servo_id, address, asked), asked, what)
            if isinstance(result, Status):
                if result.error and check:
                    self._raise_error(servo_id, result.error)
                self._tick_reads += 1
                return result.params[:length]
            self.errors += 1
        raise CommError(
            servo_id, self.map.where(servo_id), str(result), silent=isinstance(result, str) and "no status" in result
        )

    def _read_register(self, servo_id: int, name: str, retries: int | None = None, check: bool = True) -> int:
        reg = self._reg(servo_id, name)
        data = self._read_checked(servo_id, reg.address, reg.size, f"reading {name}", retries, check)
        return int.from_bytes(data, "little")

    def _read(self, servo_id: int, name: str, retries: int | None = None) -> int:
        return self._read_register(servo_id, name, retries)

    def _write(self, servo_id: int, name: str, value: int) -> None:
        reg = self._reg(servo_id, name)
        servo_id = int(servo_id)
        packet = p2.write_packet(servo_id, reg.address, int(value).to_bytes(reg.size, "little"))
        result: Status | str = ""
        for _attempt in range(self.retries + 1):
            result = self._transact(servo_id, packet, 0, f"writing {name}")
            if isinstance(result, Status):
                if result.error:
                    self._raise_error(servo_id, result.error)
                return
            self.errors += 1
        raise CommError(servo_id, self.map.where(servo_id), str(result), silent="no status" in str(result))

    def _write_tx_only(self, servo_id: int, name: str, value: int) -> None:
        reg = self._reg(servo_id, name)
        self._drain()
        self._send(p2.write_packet(int(servo_id), reg.address, int(value).to_bytes(reg.size, "little")))

    def _goal_ticks(self, q: np.ndarray) -> np.ndarray:
        return self.map.to_ticks(np.asarray(q, dtype=float))

    def _send_goals(self, ticks: np.ndarray) -> None:
        self._sync("goal_position", dict(zip(self.map.ids.ravel(), ticks.ravel())))

    def _sync(self, name: str, values: dict[int, int]) -> None:
        reg = self._sync_reg(name)
        data = {int(sid): int(v).to_bytes(reg.size, "little") for sid, v in values.items()}
        t0 = time.perf_counter()
        self._send(p2.sync_write_packet(reg.address, reg.size, data))
        self._tick_busy += time.perf_counter() - t0

    def sync_read(
        self, ids: list[int], address: int, length: int, retries: int | None = None
    ) -> tuple[dict[int, bytes], dict[int, CommError]]:
        """``length`` bytes at ``address`` of every servo of ``ids`` by SYNC_READ: (data by ID,
        the CommError of each servo that did not answer after ``retries`` further tries (default
        the bus's), asked again in a SYNC_READ of the missing). A status with an error byte is raised."""
        t0 = time.perf_counter()
        try:
            return self._sync_read(ids, address, length, self.retries if retries is None else int(retries))
        finally:
            self._tick_busy += time.perf_counter() - t0

    def _sync_read(
        self, ids: list[int], address: int, length: int, retries: int
    ) -> tuple[dict[int, bytes], dict[int, CommError]]:
        got: dict[int, bytes] = {}
        why: dict[int, str] = {}
        todo = [int(s) for s in dict.fromkeys(ids)]
        for _attempt in range(retries + 1):
            if not todo:
                break
            t0 = time.perf_counter()
            self._drain()
            packet = p2.sync_read_packet(address, length, todo)
            self._send(packet)
            n = len(todo)
            timeout_s = self._byte_s * (len(packet) + n * p2.status_length(length)) + self.reply_timeout_ms * 1e-3
            deadline = t0 + timeout_s
            parser = self.codec.parser(statuses=True)
            waiting = set(todo)
            while waiting:
                left = deadline - time.perf_counter()
                if left <= 0 or not select.select([self._fd], [], [], left)[0]:
                    break
                try:
                    data = self._read_chunk()
                except BlockingIOError:
                    continue
                for ev in parser.feed(data):
                    if isinstance(ev, Status) and ev.servo_id in waiting and len(ev.params) == length:
                        if ev.error:
                            self._raise_error(ev.servo_id, ev.error)
                        waiting.discard(ev.servo_id)
                        got[ev.servo_id] = ev.params
                    elif isinstance(ev, Status):
                        self._skip_stale(ev)
                    elif isinstance(ev, BadFrame) and ev.servo_id in waiting:
                        why[ev.servo_id] = f"corrupt status ({self.codec.bad_frame_text(ev)})"
            self._reads.append(time.perf_counter() - t0)
            self._tick_reads += len(todo) - len(waiting)
            if waiting:
                self.errors += 1
            for sid in waiting:
                why.setdefault(sid, f"sync read: no status within {timeout_s * 1e3:.1f} ms")
            todo = [s for s in todo if s in waiting]
        failures = {sid: CommError(sid, self.map.where(sid), why[sid], silent="no status" in why[sid]) for sid in todo}
        return got, failures

    # -- bring-up --------------------------------------------------------------------

    def ping_all(self) -> dict[int, int | None]:
        """Model number of every servo of the description (a Protocol 2.0 PING's answer), None
        for those that do not answer."""
        found: dict[int, int | None] = {}
        for sid in (int(s) for s in self.map.ids.ravel()):
            found[sid] = None
            for _ in range(self.retries + 1):
                result = self._transact(sid, p2.ping_packet(sid), p2.PING_STATUS_PARAMS, "ping")
                if isinstance(result, Status):
                    found[sid] = result.params[0] | result.params[1] << 8
                    break
                self.errors += 1
        return found

    def answers_ping(self, servo_id: int) -> bool:
        sid = int(servo_id)
        for _ in range(self.retries + 1):
            if isinstance(self._transact(sid, p2.ping_packet(sid), p2.PING_STATUS_PARAMS, "ping"), Status):
                return True
        return False

    def configure(self, return_delay_raw: int = 0, status_return_level: int = 1) -> dict[str, dict[int, int]]:
        """As :meth:`~.driver.DynamixelBus.configure`; a return delay that does not change because
        the X-series locks its EEPROM while the torque is on is said so, naming the servo."""
        try:
            return super().configure(return_delay_raw, status_return_level)
        except DriverError as exc:
            holding = [int(s) for s in self.map.ids.ravel() if self._probe(int(s), "torque_enable")]
            if not holding:
                raise
            sid = holding[0]
            raise DriverError(
                f"{exc}: the X-series locks its EEPROM while the torque is on (servo {sid}, "
                f"{self.map.where(sid)}, and {len(holding) - 1} more hold); turn the torque off once "
                "(hexcpg robot --torque-off ends with it off) and start again"
            ) from None

    # -- every tick ------------------------------------------------------------------

    def traffic_plan(self, touch: str, positions: int) -> BusPlan:
        """A control tick's traffic on this bus: one SYNC_READ of every servo
        (:class:`~.plan2.SyncReadPlan`; ``touch`` and ``positions`` change nothing)."""
        n_legs, n_joints = self.map.ids.shape
        return SyncReadPlan(BusModel(self.baud), n_servos=n_legs * n_joints, n_legs=n_legs)

    def _feedback(
        self, pairs: list[tuple[int, int]], retries: int | None = None
    ) -> tuple[dict[tuple[int, int], tuple[float, float]], dict[tuple[int, int], CommError]]:
        """One SYNC_READ of the feedback block of ``pairs``: {(leg, joint): (rad, N m)}, failures."""
        m = self.map
        ids = [int(m.ids[i, j]) for i, j in pairs]
        start, size = self._block
        got, failed = self.sync_read(ids, start, size, retries)
        out: dict[tuple[int, int], tuple[float, float]] = {}
        for i, j in pairs:
            block = got.get(int(m.ids[i, j]))
            if block is None:
                continue
            pos_reg, load_reg = self._regs[j]["present_position"], self._regs[j]["present_load"]
            pos = int.from_bytes(
                block[pos_reg.address - start : pos_reg.address - start + pos_reg.size], "little", signed=True
            )
            load = int.from_bytes(
                block[load_reg.address - start : load_reg.address - start + load_reg.size], "little", signed=True
            )
            out[(i, j)] = (self.units.tick_to_rad(i, j, pos, checked=False), self.units.count_to_nm(i, j, load))
        return out, {self._joint[sid]: exc for sid, exc in failed.items()}

    def read_positions(self, legs_joints: list[tuple[int, int]] | None = None) -> dict[tuple[int, int], float]:
        pairs = (
            legs_joints
            if legs_joints is not None
            else [(i, j) for i in range(N_LEGS) for j in range(self.map.ids.shape[1])]
        )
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
        self,
        load_legs: list[int],
        positions: list[tuple[int, int]],
        retries: dict[tuple[int, int], int] | None = None,
        failures: dict[tuple[int, int], tuple[CommError, float]] | None = None,
    ) -> tuple[np.ndarray, dict[tuple[int, int], float]]:
        """One tick's feedback in one SYNC_READ: joint 1's position and load of ``load_legs``
        and the positions of ``positions`` (as :meth:`~.driver.DynamixelBus.read_state`; a
        servo that fails is asked again with the fewest tries any of ``retries`` gives)."""
        pairs = list(dict.fromkeys([(i, 0) for i in load_legs] + list(positions)))
        loads = np.full(N_LEGS, np.nan)
        if not pairs:
            return loads, {}
        tries = min(retries.values()) if retries else None
        t0 = time.perf_counter()
        out, failed = self._feedback(pairs, tries)
        if failed and failures is None:
            raise next(iter(failed.values()))
        for pair, exc in failed.items():
            assert failures is not None
            failures[pair] = (exc, t0)
        for i in load_legs:
            if (i, 0) in out:
                loads[i] = out[(i, 0)][1]
        return loads, {p: q for p, (q, _) in out.items()}

    # --- Bus Watchdog (issue 23; hexcpg.hardware.backend enables it) -------------------
    def set_bus_watchdog(self, raw: int) -> None:
        """Every servo's Bus Watchdog (X-series address 98, 1 byte, 20 ms a unit; e-manual): with
        the torque on, a servo that hears no instruction packet for ``raw`` x 20 ms stops and
        refuses new goals until it is cleared; 0 turns it off and clears a triggered one. By
        SYNC_WRITE (never answered, whatever the status return level)."""
        if not (isinstance(raw, int) and 0 <= raw <= 127):
            from ..errors import ParameterError

            raise ParameterError("bus_watchdog", raw, "0 (off) or 1..127 (x 20 ms)")
        self._sync("bus_watchdog", dict.fromkeys((int(s) for s in self.map.ids.ravel()), raw))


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


def bus_class(robot: Robot) -> type[DynamixelBus]:
    """The bus class that speaks the robot's protocol (all its servo models speak one)."""
    return Protocol2Bus if robot_protocol(robot) == PROTOCOL else DynamixelBus


def bus_for(port: str, robot: Robot, **kw) -> DynamixelBus:
    """The bus that speaks the robot's protocol, opened on ``port`` (``kw`` as the bus's)."""
    return bus_class(robot)(port, robot, **kw)


__all__ = ["ModelServoMap", "Protocol2Bus", "bus_class", "bus_for"]
