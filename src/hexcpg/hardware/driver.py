"""The Protocol 1.0 servo bus (AX-12A, AX-18A, MX-28): ROBOTIS's dynamixel-sdk port over pyserial.

:class:`DynamixelBus` is the only place that knows servo IDs and ticks: it takes and
returns joint angles in radians (6, 4), converting with each joint's ID, direction and
zero from the robot description and each joint's servo model from the catalogue
(:class:`hexcpg.servos.ModelServoMap`: ticks per radian, centre tick, speed and load units;
the registers' addresses and sizes from the model's control table). Each tick it sends the
24 goal positions as one SYNC_WRITE (no reply to wait for); Protocol 1.0 has no sync
read, so feedback is read servo by servo (:meth:`read_state`, :meth:`read_loads`,
:meth:`read_positions`), as the tick's :class:`~.plan.TrafficPlan` asks.

Replies are checked against their request. The SDK's port (``PortHandler``) opens the
line and sets the baud; the transactions are hexcpg's own (:meth:`DynamixelBus._transact`),
because the SDK takes any status of the right ID as the answer: a status that comes
after its request timed out is then read as the value of the *next* register asked of
that servo (a position read as a load, a phantom touch). Here:

* bytes left on the line before a request are drained and counted (``stale``);
* a status must carry the ID asked and exactly the parameter count asked (the READ
  length; 0 for PING and WRITE), or it is skipped as stale and the wait goes on;
* after a request to a servo goes unanswered, its late status may still come: until
  :data:`STALE_HORIZON_S` has passed, or it has come, reads of that servo ask for one
  byte more than the timed-out request did, so that the late status cannot match them;
* an error status is raised as the servo that sent it (:func:`~hexcpg.ax12a.servo_error`).

The usual AX-12 pitfalls, handled here:

* **return delay time** (EEPROM 5) ships as 250 (0.5 ms per reply); :meth:`configure`
  sets it to 0, which on 24 servos x 7 reads per tick saves 3.5 ms;
* **status return level** (EEPROM 16): 1 makes only READs answer, so writes cost no
  reply time; :meth:`configure` finds each servo's level (0, 1 or 2) and return delay
  and changes only what differs, by SYNC_WRITE, so any earlier run's settings work;
* **USB adapter latency**: FTDI adapters buffer replies for 16 ms by default; set it to
  1 ms (``echo 1 > /sys/bus/usb-serial/devices/ttyUSB0/latency_timer``, or
  ``setserial /dev/ttyUSB0 low_latency``), or every read costs a 16 ms round trip;
* the SDK's reply timeout is ``bytes x byte time + 2 x 16 ms + 2 ms``; hexcpg's port
  uses its own latency (:data:`ADAPTER_LATENCY_MS`), so a servo that does not answer is
  found within ~55 ms (three tries) and the watchdog holds inside 100 ms.
"""

from __future__ import annotations

import os
import select
import time
from dataclasses import dataclass

import numpy as np

from ..ax12a import ServoError, ServoMap, servo_error
from ..errors import HexcpgError, ParameterError
from ..legs import N_LEGS
from ..robot import Robot
from ..servos import ModelServoMap, ServoModel, ServoRegister, servo_model
from . import protocol1 as p1
from .codec import Codec
from .frames import BadFrame, Status
from .plan import BusModel, BusPlan, TrafficPlan

PROTOCOL = 1.0
SDK_BAUDS = (9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 576000, 921600, 1000000)
DEFAULT_RETRIES = 2  # two retries: 1 % corrupt replies almost never fail a read
# The SDK assumes a 16 ms USB latency in every reply timeout (2 x 16 + 2 ms). With the
# adapter's latency timer at 1 ms (see above) 8 ms is ample, and a missing servo is
# found within 3 x ~18 ms instead of 3 x 34 ms.
ADAPTER_LATENCY_MS = 8.0


def reply_timeout_ms_for(latency_ms: float = ADAPTER_LATENCY_MS) -> float:
    """ms, a reply's timeout beyond its bytes' own time, allowing ``latency_ms`` of adapter
    latency each way: 18 ms at the default 8 ms (the robot's; the SDK's own is 2 x 16 + 2 ms)."""
    return 2.0 * latency_ms + 2.0


# How long a status that missed its timeout may still come (the SDK's own worst case is
# 2 x 16 ms + 2 ms; the emulator's "late" fault sends it 50 ms late): reads of that
# servo avoid its length until then.
STALE_HORIZON_S = 0.5
READ_CHUNK = 256  # bytes taken from the port per os.read
# Joint 1's feedback in one READ: present position, speed and load (36..41 on the AX and MX series).
POSITION_LOAD_REGISTERS = ("present_position", "present_load")
TIMING_TICKS = 2000  # ticks kept for the bus's own timing figures
# Waiting for a status: a process asleep in select wakes late after the bytes come (a virtual
# CPU that has halted is woken by the host), late enough to matter against a READ's 160 us on
# the wire at 1 Mbps. So the wait sleeps until REPLY_SPIN_S before the status is due
# (its bytes' time on the wire, plus the least time beyond the wire of the last
# REPLY_EXTRA_WINDOW replies: the adapter's latency and the host's), then polls the port for at
# most REPLY_SPIN_WINDOW_S, then sleeps again: a core is taken for ~0.3 ms a READ, not for the
# whole wait, and a servo that does not answer costs no more CPU than before.
REPLY_SPIN_S = 300e-6
# ... but never for more than this share of the wait: on a 2-core machine a process that polls
# straight after its write holds off the kernel's worker that carries the bytes to the servo
# side (at 1 Mbps a READ's whole wait is ~0.2 ms).
REPLY_SPIN_SHARE = 0.5
REPLY_SPIN_WINDOW_S = 600e-6
REPLY_EXTRA_WINDOW = 16


class DriverError(HexcpgError):
    """The bus cannot be used (port, baud, configuration)."""


class CommError(DriverError):
    """A servo did not answer, or its answer was corrupt, after the retries.

    Attributes: ``servo_id``, ``where`` (leg and joint), ``result`` (why, in words) and
    ``silent`` (the last try got no status back at all: the servo is off the bus, not garbled).
    """

    def __init__(self, servo_id: int, where: str, result: str, silent: bool = False):
        self.servo_id, self.where, self.result, self.silent = servo_id, where, result, silent
        super().__init__(f"servo {servo_id} ({where}): {result}")


@dataclass(frozen=True)
class BusTiming:
    """The bus's own measured budget (wall clock), from :meth:`DynamixelBus.timing`.

    ``tick_*_s``: the time a tick kept the bus busy, its SYNC_WRITE sent and its READs
    from request to checked reply (the ``ticks`` last ticks; a tick runs from one
    :meth:`DynamixelBus.write_goals` to the next); ``read_median_s``: one READ transaction, request to checked
    reply; ``reads_per_tick`` and ``bytes_per_tick``: the traffic, as counted (bytes
    sent and received). Ticks without a READ (the moves to and from the stand) are left out. ``stale``
    counts statuses skipped because they did not match their request, ``errors`` the
    failed transactions (a retry may have succeeded).
    """

    ticks: int
    tick_median_s: float
    tick_p90_s: float
    tick_max_s: float
    read_median_s: float
    reads_per_tick: float
    bytes_per_tick: float
    stale: int
    errors: int


class DynamixelBus:
    """The Protocol 1.0 servos of a robot on one serial port (a USB-TTL adapter, or a Bluetooth
    RFCOMM bridge), each in its catalogue model's units and control table.

    Parameters
    ----------
    port : the serial device.  robot : the description (IDs, directions, zeros, servo models).
    baud : bps, one the SDK supports.  retries : further tries of a failed transaction.
    latency_ms : ms, the adapter's latency allowed for in every reply timeout.
    """

    bauds: tuple[int, ...] = SDK_BAUDS  # the rates the SDK's port and the servos have in common
    protocol = PROTOCOL
    codec: Codec = p1.PROTOCOL_1
    speed_register = "moving_speed"  # the speed a position goal is moved at (0 = the servo's maximum)

    def __init__(
        self,
        port: str,
        robot: Robot,
        baud: int = 1_000_000,
        retries: int = DEFAULT_RETRIES,
        latency_ms: float = ADAPTER_LATENCY_MS,
    ):
        import dynamixel_sdk as sdk

        if baud not in self.bauds:
            raise ParameterError("baud", baud, f"one of {', '.join(map(str, self.bauds))} bps")
        self.models: list[ServoModel] = [servo_model(m) for m in robot.servo_models]  # per joint
        wrong = {m.name: m.protocol for m in self.models if m.protocol != self.protocol}
        if wrong:
            spoken = ", ".join(sorted({f"{p:.1f}" for p in wrong.values()}))
            raise DriverError(
                f"{robot.source}: servos.model: {', '.join(sorted(wrong))} speak Protocol {spoken}, "
                f"not {self.protocol:.1f}"
            )
        self._regs: list[dict[str, ServoRegister]] = [{r.name: r for r in m.registers} for m in self.models]
        self._joint = {int(sid): (i, j) for (i, j), sid in np.ndenumerate(robot.servo_id)}
        self._source = robot.source
        # every conversion between radians, rad/s, N m and the servos' counts: each joint's model's
        self.units = ModelServoMap.of(robot)
        self.map: ServoMap = self.units  # IDs, directions, zeros, limits: what the backend asks of a bus
        self.sdk, self.retries, self.baud = sdk, int(retries), int(baud)
        self._ids: list[list[int]] = self.map.ids.tolist()  # Python ints: indexed on every READ
        self._flat_ids: list[int] = self.map.ids.ravel().tolist()
        self._check_units()
        self._read_packets: dict[tuple[int, int, int], bytes] = {}  # (ID, address, length): built once
        if not np.isfinite(latency_ms) or latency_ms <= 0:
            raise ParameterError("latency_ms", latency_ms, "> 0 ms")
        self.port = _port_handler(sdk, port, latency_ms)
        self.reply_timeout_ms = reply_timeout_ms_for(latency_ms)  # plus the bytes' own time
        self._byte_s = 10.0 / baud  # 8N1
        try:
            ok = self.port.openPort()
        except Exception as exc:
            why = _first_line(exc)
            if "lock" in why.lower():
                raise DriverError(f"port {port}: busy, another program has it open ({why})") from None
            raise DriverError(f"port {port}: cannot open it ({why}); is it the right device?") from None
        if not ok or not self.port.setBaudRate(baud):
            raise DriverError(f"port {port}: cannot set {baud} bps")
        self._fd: int = self.port.ser.fileno()
        os.set_blocking(self._fd, False)
        self.errors = 0  # failed transactions (after which a retry succeeded or not)
        self.stale = 0  # statuses skipped: not the ID and length asked, or left on the line
        self._write_only = False  # True once configure() makes the servos answer READs only
        # servo -> [(parameter count of a status it may still send late, until when)]
        self._late: dict[int, list[tuple[int, float]]] = {}
        self._ticks: list[float] = []  # bus time of each tick (wall), the last TIMING_TICKS
        self._reads: list[float] = []
        self._tick_open = False
        self._tick_busy = 0.0  # s the bus worked for this tick: sends and transactions
        self._tick_reads = self._tick_bytes = 0
        self._traffic = [0, 0, 0]  # ticks, reads, bytes over all ticks
        self._reply_extra_s = 0.0  # the least time a status took beyond its wire time, lately
        self._extras: list[float] = []  # the last replies' time beyond the wire (REPLY_EXTRA_WINDOW)

    # -- registers and units -----------------------------------------------------------

    def _check_units(self) -> None:
        """Refuse (DriverError) a robot whose models leave a tick's transactions undefined:
        goals by one SYNC_WRITE of 2-byte words, joint 1's position to load in one READ."""
        goal = self._sync_reg("goal_position")
        if goal.size != 2:
            raise DriverError(f"goal_position is {goal.size} bytes in {self.models[0].name}: Protocol 1.0 goals are 2")
        self._goal_address = goal.address
        blocks = set()
        for regs in self._regs:
            pos, load = (regs.get(n) for n in POSITION_LOAD_REGISTERS)
            if pos is None or load is None or load.address < pos.address:
                raise DriverError("a servo model lacks present_position before present_load (hexcpg.servos)")
            blocks.add((pos.address, load.address + load.size - pos.address, load.address - pos.address))
        if len(blocks) != 1:
            raise DriverError("the robot's servo models keep their feedback at different addresses")
        self._pos_load = blocks.pop()  # (address, length, the load's offset in it)
        if not np.all(np.isfinite(self.units.load_nm_per_count)):
            names = sorted({m.name for m, s in zip(self.models, self.units.load_nm_per_count) if not np.isfinite(s)})
            raise DriverError(
                f"{self._source}: servos.model: {', '.join(names)} report no present_load in %: the touch "
                "detector needs loads (a current needs the motor's torque constant, not in hexcpg.servos)"
            )

    def _reg(self, servo_id: int, name: str) -> ServoRegister:
        """Register ``name`` of the model of ``servo_id``'s joint (UnknownNameError if it lacks one)."""
        regs = self._regs[self._joint[int(servo_id)][1]]
        reg = regs.get(name)
        return reg if reg is not None else self.models[self._joint[int(servo_id)][1]].register(name)

    def _sync_reg(self, name: str) -> ServoRegister:
        """Register ``name``, at one address and size in every model of the robot (a SYNC_WRITE's)."""
        regs = {(r.address, r.size) for r in (m.register(name) for m in self.models)}
        if len(regs) != 1:
            raise DriverError(f"register {name} is not at one address and size in every model: no SYNC_WRITE")
        return self.models[0].register(name)

    # -- transactions ------------------------------------------------------------------

    def _send(self, packet: bytes) -> None:
        view = memoryview(packet)
        while view:
            try:
                view = view[os.write(self._fd, view) :]
            except BlockingIOError:
                select.select([], [self._fd], [], 0.01)
        self._tick_bytes += len(packet)

    def _drain(self) -> None:
        """Drop bytes left on the line (a late or unasked-for status) before a request; a
        late status dropped here can match nothing now, so its length is free again."""
        parser = None  # made only when there are bytes to drop
        while True:
            try:
                data = os.read(self._fd, READ_CHUNK)
            except BlockingIOError:
                return
            if not data:
                return
            self.stale += 1  # a chunk of bytes nobody asked for
            parser = parser or self.codec.parser(statuses=True)
            for ev in parser.feed(data):
                if isinstance(ev, Status):
                    self._forget_late(ev)

    def _read_chunk(self) -> bytes:
        """What the port holds (b"" where a tty with VMIN 0 has nothing), counted in the tick's bytes."""
        data = os.read(self._fd, READ_CHUNK)
        self._tick_bytes += len(data)
        return data

    def _skip_stale(self, status: Status) -> None:
        """A status nobody waits for: counted, and its late length freed."""
        self.stale += 1
        self._forget_late(status)

    def _forget_late(self, status: Status) -> None:
        """A late status of ``status``'s ID and length has come: stop avoiding its length."""
        late = self._late.get(status.servo_id, [])
        for k, (n, _until) in enumerate(late):
            if n == len(status.params):
                del late[k]
                return

    def _transact(self, servo_id: int, packet: bytes, n_params: int, what: str) -> Status | str:
        """Send ``packet`` to ``servo_id`` and wait for its status with ``n_params`` parameters.

        Returns the status, or a one-line reason it did not come (a timeout, a corrupt
        status). Statuses of another ID or length are skipped (``stale``).
        """
        t0 = time.perf_counter()
        try:
            return self._transact_timed(servo_id, packet, n_params, what, t0)
        finally:
            self._tick_busy += time.perf_counter() - t0

    def _transact_timed(self, servo_id: int, packet: bytes, n_params: int, what: str, t0: float) -> Status | str:
        self._drain()
        self._send(packet)
        codec = self.codec
        wire_s = self._byte_s * (len(packet) + codec.status_length(n_params))
        timeout_s = wire_s + self.reply_timeout_ms * 1e-3
        deadline = t0 + timeout_s
        due = t0 + wire_s + self._reply_extra_s
        parser = codec.parser(statuses=True)
        exact = codec.exact_status
        while True:
            if not self._wait_readable(deadline, due):
                self._late.setdefault(servo_id, []).append((n_params, time.perf_counter() + STALE_HORIZON_S))
                return f"{what}: no status within {timeout_s * 1e3:.1f} ms"
            try:
                data = self._read_chunk()
            except BlockingIOError:
                continue
            if not data:  # a tty with VMIN 0 reads b"" where a socket raises (pyserial's timeout=0)
                continue
            one = None if parser.pending else exact(data, servo_id, n_params)
            for ev in (one,) if one is not None else parser.feed(data):
                if isinstance(ev, Status):
                    if ev.servo_id == servo_id and len(ev.params) == n_params:
                        took = time.perf_counter() - t0
                        if what.startswith("reading"):
                            self._reads.append(took)
                        self._learn_reply(took - wire_s)
                        return ev
                    self._skip_stale(ev)  # that late status came: it can match nothing now
                elif isinstance(ev, BadFrame) and ev.servo_id == servo_id:
                    return f"{what}: corrupt status ({codec.bad_frame_text(ev)})"

    def _wait_readable(self, deadline: float, due: float) -> bool:
        """Wait until the port has bytes (True) or ``time.perf_counter()`` reaches ``deadline``
        (False): asleep in ``select`` until :data:`REPLY_SPIN_S` (at most
        :data:`REPLY_SPIN_SHARE` of the wait) before ``due``, when the status is expected, then
        polling for at most :data:`REPLY_SPIN_WINDOW_S`, then asleep."""
        fd, sel = self._fd, select.select
        spin_from = due - min(REPLY_SPIN_S, REPLY_SPIN_SHARE * max(0.0, due - time.perf_counter()))
        spin_to = min(spin_from + REPLY_SPIN_WINDOW_S, deadline)
        while True:
            now = time.perf_counter()
            if now >= deadline:
                return False
            if spin_from <= now < spin_to:
                if sel([fd], [], [], 0.0)[0]:
                    return True
                continue
            until = spin_from if now < spin_from else deadline
            if sel([fd], [], [], until - now)[0]:
                return True

    def _learn_reply(self, extra_s: float) -> None:
        """Count a status's time beyond its wire time; every :data:`REPLY_EXTRA_WINDOW` of them,
        the least is when the next statuses are expected (see :meth:`_wait_readable`)."""
        extras = self._extras
        extras.append(extra_s)
        if len(extras) >= REPLY_EXTRA_WINDOW:
            self._reply_extra_s = max(0.0, min(extras))
            extras.clear()

    def _read_bytes(self, servo_id: int, address: int, length: int, what: str, retries: int | None = None) -> bytes:
        """``length`` bytes of the control table from ``address``, checked, after ``retries``
        further tries (default the bus's)."""
        servo_id = int(servo_id)
        result: Status | str = ""
        for _attempt in range((self.retries if retries is None else int(retries)) + 1):
            asked = self._unambiguous_length(servo_id, length)
            key = (servo_id, address, asked)
            packet = self._read_packets.get(key) or self._read_packets.setdefault(key, p1.read_packet(*key))
            result = self._transact(servo_id, packet, asked, what)
            if isinstance(result, Status):
                if result.error:
                    raise servo_error(servo_id, result.error)
                self._tick_reads += 1
                return result.params[:length]
            self.errors += 1
        raise CommError(servo_id, self.map.where(servo_id), str(result), silent=_silent(result))

    def _unambiguous_length(self, servo_id: int, length: int) -> int:
        """The READ length to ask of ``servo_id``: ``length``, or more where a late status
        of that length may still come (the extra bytes are dropped)."""
        late = self._late.get(servo_id)
        if not late:
            return length
        now = time.perf_counter()
        late[:] = [(n, until) for n, until in late if until > now]
        taken = {n for n, _ in late}
        while length in taken:
            length += 1
        return length

    def _read(self, servo_id: int, name: str, retries: int | None = None) -> int:
        reg = self._reg(servo_id, name)
        return int.from_bytes(self._read_bytes(servo_id, reg.address, reg.size, f"reading {name}", retries), "little")

    def _write(self, servo_id: int, name: str, value: int) -> None:
        """A WRITE that waits for its status (checked: ID, no parameters, error bits)."""
        reg = self._reg(servo_id, name)
        servo_id = int(servo_id)
        packet = p1.write_packet(servo_id, reg.address, int(value).to_bytes(reg.size, "little"))
        result: Status | str = ""
        for _attempt in range(self.retries + 1):
            result = self._transact(servo_id, packet, 0, f"writing {name}")
            if isinstance(result, Status):
                if result.error:
                    raise servo_error(servo_id, result.error)
                return
            self.errors += 1
        raise CommError(servo_id, self.map.where(servo_id), str(result), silent=_silent(result))

    def _write_tx_only(self, servo_id: int, name: str, value: int) -> None:
        reg = self._reg(servo_id, name)
        self._drain()
        self._send(p1.write_packet(int(servo_id), reg.address, int(value).to_bytes(reg.size, "little")))

    def _sync(self, name: str, values: dict[int, int]) -> None:
        reg = self._sync_reg(name)
        data = {int(sid): int(v).to_bytes(reg.size, "little") for sid, v in values.items()}
        t0 = time.perf_counter()
        self._send(p1.sync_write_packet(reg.address, reg.size, data))
        self._tick_busy += time.perf_counter() - t0

    # -- bring-up --------------------------------------------------------------------

    def ping_all(self) -> dict[int, int | None]:
        """Model number of every servo of the description, None for those that do not answer."""
        found: dict[int, int | None] = {}
        for sid in (int(s) for s in self.map.ids.ravel()):
            model = None
            for _ in range(self.retries + 1):
                if isinstance(self._transact(sid, p1.ping_packet(sid), 0, "ping"), Status):
                    try:
                        model = self._read(sid, "model_number")
                    except (CommError, ServoError):
                        self.errors += 1
                        continue
                    break
                self.errors += 1
            found[sid] = model
        return found

    def answers_ping(self, servo_id: int) -> bool:
        """A bare PING, which a servo answers at every status return level (:meth:`ping_all`
        also READs the model number, which a servo at level 0 does not answer)."""
        sid = int(servo_id)
        for _ in range(self.retries + 1):
            if isinstance(self._transact(sid, p1.ping_packet(sid), 0, "ping"), Status):
                return True
        return False

    def answer_reads(self, ids: list[int]) -> None:
        """Status return level 1 on ``ids`` by SYNC_WRITE (servos at level 0 answer no READ)."""
        self._sync("status_return_level", dict.fromkeys(ids, 1))

    def configure(self, return_delay_raw: int = 0, status_return_level: int = 1) -> dict[str, dict[int, int]]:
        """Return delay ``return_delay_raw`` and status on READ only, whatever the servos had.

        A servo at status return level 0 answers no READ and one at level 2 answers every
        WRITE, so neither can be written to and waited for: the two EEPROM registers go out
        by SYNC_WRITE (never answered, at any level) to the servos that differ, and are read
        back. A second run on the same servos writes nothing (EEPROM wears). The torque is
        left as it is: a robot a previous run left holding keeps standing. Returns what was
        changed, ``{register: {servo ID: the value it had}}`` (level 0 for a servo that
        answered no READ).
        """
        ids = [int(s) for s in self.map.ids.ravel()]
        levels = {sid: self._probe(sid, "status_return_level") for sid in ids}
        srl = {sid: (0 if v is None else v) for sid, v in levels.items() if v != status_return_level}
        if srl:
            self._sync("status_return_level", dict.fromkeys(srl, status_return_level))
        for sid in ids:
            if self._read(sid, "status_return_level") != status_return_level:
                raise DriverError(
                    f"servo {sid} ({self.map.where(sid)}): its status return level did not change to "
                    f"{status_return_level} (is its EEPROM locked by register 47? power-cycle it)"
                )
        delays = {sid: self._read(sid, "return_delay_time") for sid in ids}
        delay = {sid: v for sid, v in delays.items() if v != return_delay_raw}
        if delay:
            self._sync("return_delay_time", dict.fromkeys(delay, return_delay_raw))
            for sid in delay:
                if self._read(sid, "return_delay_time") != return_delay_raw:
                    raise DriverError(f"servo {sid} ({self.map.where(sid)}): its return delay did not change")
        self._write_only = status_return_level < 2
        return {"status_return_level": srl, "return_delay_time": delay}

    def _probe(self, servo_id: int, name: str) -> int | None:
        """A READ that a servo at level 0 leaves unanswered: None then, and no error counted.
        A failed READ is asked once more (its tries again), so that a stall of the host or a
        garbled reply is not taken for level 0."""
        errors = self.errors
        for _ in range(2):
            try:
                return self._read(servo_id, name)
            except CommError:
                pass
        self.errors = errors
        return None

    def reset_port(self) -> None:
        """Forget a transaction cut short (a signal, an error): the SDK's busy flag off, stale bytes dropped."""
        import termios

        self.port.is_using = False
        try:
            self.port.clearPort()
            self._drain()
        except (OSError, termios.error) as exc:
            raise DriverError(f"the port cannot be used: {exc}") from None

    def torque(self, on: bool) -> None:
        for sid in self.map.ids.ravel():
            self._write_fast(sid, "torque_enable", 1 if on else 0)

    def _write_fast(self, servo_id: int, name: str, value: int) -> None:
        """A write that expects no status when the servos answer READs only."""
        if self._write_only:
            self._write_tx_only(servo_id, name, value)
        else:
            self._write(servo_id, name, value)

    # -- every tick ------------------------------------------------------------------

    def write_goals(self, q: np.ndarray) -> np.ndarray:
        """Send 24 goal angles (6, 4) rad in one SYNC_WRITE; returns the ticks sent.

        It starts a tick of :meth:`timing`: the reads that follow, until the next
        :meth:`write_goals`, are counted in it.
        """
        ticks = self._goal_ticks(q)
        if self._tick_open:
            self._end_tick()
        self._tick_open, self._tick_busy, self._tick_reads, self._tick_bytes = True, 0.0, 0, 0
        self._send_goals(ticks)
        return ticks

    def _goal_ticks(self, q: np.ndarray) -> np.ndarray:
        """The goal ticks of ``q`` rad (raises ParameterError on a non-finite angle)."""
        return self.units.to_ticks(q)

    def _send_goals(self, ticks: np.ndarray) -> None:
        """One SYNC_WRITE of the goal ticks, in the order of the robot's servo IDs."""
        t0 = time.perf_counter()
        self._send(p1.sync_write_words(self._goal_address, self._flat_ids, ticks.ravel().tolist()))
        self._tick_busy += time.perf_counter() - t0

    def _end_tick(self) -> None:
        if not self._tick_reads:
            return  # a move without feedback (to the stand, and back): not a control tick
        self._ticks.append(self._tick_busy)
        if len(self._ticks) > TIMING_TICKS:
            del self._ticks[:-TIMING_TICKS]
        if len(self._reads) > TIMING_TICKS * 4:
            del self._reads[: -TIMING_TICKS * 4]
        t = self._traffic
        t[0], t[1], t[2] = t[0] + 1, t[1] + self._tick_reads, t[2] + self._tick_bytes

    def timing(self, last: int | None = None, reads: int | None = None) -> BusTiming:
        """The bus's measured budget per tick (see :class:`BusTiming`), over the ``last`` ticks
        and the ``reads`` last READs (default: all those kept)."""
        ticks = np.array(self._ticks[-last:] if last else self._ticks)
        reads_s = np.array(self._reads[-reads:] if reads else self._reads)
        n = max(self._traffic[0], 1)

        def q(a: np.ndarray, f: float) -> float:
            return float(np.quantile(a, f)) if a.size else float("nan")

        return BusTiming(
            ticks=len(ticks),
            tick_median_s=q(ticks, 0.5),
            tick_p90_s=q(ticks, 0.9),
            tick_max_s=float(ticks.max()) if ticks.size else float("nan"),
            read_median_s=q(reads_s, 0.5),
            reads_per_tick=self._traffic[1] / n,
            bytes_per_tick=self._traffic[2] / n,
            stale=self.stale,
            errors=self.errors,
        )

    def traffic_plan(self, touch: str, positions: int) -> BusPlan:
        """A control tick's traffic on this bus (:class:`~.plan.TrafficPlan`: Protocol 1.0 has no
        sync read, so a READ a servo): ``touch`` reads and ``positions`` position reads a tick."""
        return TrafficPlan(BusModel(self.baud), touch, positions)

    def set_speed(self, rad_s: float) -> None:
        """The goal speed of every servo, in its model's units (0 = no limit: the servo's maximum)."""
        if not np.isfinite(rad_s) or rad_s < 0:
            raise ParameterError("speed", rad_s, ">= 0 rad/s")
        n = self.map.ids.shape[1]
        counts = np.zeros(n, dtype=np.int64) if rad_s == 0 else self.units.speed_counts(rad_s)
        self._sync(self.speed_register, {int(sid): int(counts[j]) for (_i, j), sid in np.ndenumerate(self.map.ids)})

    def read_positions(self, legs_joints: list[tuple[int, int]] | None = None) -> dict[tuple[int, int], float]:
        """Present angles (rad) of the given (leg, joint) pairs (default: every servo's)."""
        n_joints = self.map.ids.shape[1]
        pairs = legs_joints if legs_joints is not None else [(i, j) for i in range(N_LEGS) for j in range(n_joints)]
        ids = self._ids
        raw = [self._read(ids[i][j], "present_position") for i, j in pairs]
        return self._angles(pairs, raw)

    def _angles(self, pairs: list[tuple[int, int]], raw: list[int]) -> dict[tuple[int, int], float]:
        """{(leg, joint): rad} for the position ticks ``raw`` of ``pairs`` (Python floats: a
        numpy call a READ would cost ~20 us)."""
        rad = self.units.tick_to_rad
        return {(i, j): rad(i, j, r) for (i, j), r in zip(pairs, raw)}

    def _load(self, leg: int, joint: int, raw: int) -> float:
        """N m in the joint frame for one servo's present_load register value."""
        return self.units.count_to_nm(leg, joint, p1.signed_magnitude(raw))

    def read_load(self, leg: int, joint: int = 0, retries: int | None = None) -> float:
        """N m, the present load of one servo (joint 0 = joint 1), with ``retries`` (default the bus's)."""
        return self._load(leg, joint, self._read(self._ids[leg][joint], "present_load", retries))

    def read_position(self, leg: int, joint: int, retries: int | None = None) -> float:
        """rad, the present angle of one servo, with ``retries`` (default the bus's)."""
        raw = self._read(self._ids[leg][joint], "present_position", retries)
        return self.units.tick_to_rad(leg, joint, raw)

    def read_loads(self, joint: int = 0) -> np.ndarray:
        """(6,) N m, the present load of one joint of every leg (joint 0 = joint 1)."""
        raw = [self._read(self._ids[i][joint], "present_load") for i in range(N_LEGS)]
        return np.array([self._load(i, joint, r) for i, r in enumerate(raw)])

    def read_state(
        self,
        load_legs: list[int],
        positions: list[tuple[int, int]],
        retries: dict[tuple[int, int], int] | None = None,
        failures: dict[tuple[int, int], tuple[CommError, float]] | None = None,
    ) -> tuple[np.ndarray, dict[tuple[int, int], float]]:
        """One tick's reads: joint 1's position and load of ``load_legs`` in one READ each
        (present position to present load: 36..41 on the AX and MX series), then the positions
        of ``positions``.

        ``retries``: further tries of the read of a (leg, joint), where not the bus's (the
        watchdog asks a servo already failing once). ``failures``: when given, a read that
        fails after its tries is recorded in it, ``{(leg, joint): (the CommError, the
        perf_counter time its read began)}``, and the tick's other reads go on (the caller
        judges each servo); without it the first :class:`CommError` is raised. A servo's
        alarm (:class:`~hexcpg.ax12a.ServoError`, the Protocol 1.0 status error byte) is always raised.

        Returns ((6,) N m joint-1 loads, NaN for legs not read; {(leg, joint): rad}).
        """
        loads = np.full(N_LEGS, np.nan)
        ids, tries = self._ids, retries or {}
        start, length, at = self._pos_load
        read_legs, raw_loads, pairs, raw = [], [], [], []
        for i in load_legs:
            t0 = time.perf_counter()
            try:
                block = self._read_bytes(ids[i][0], start, length, "reading position+load", tries.get((i, 0)))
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
            t0 = time.perf_counter()
            try:
                raw.append(self._read(ids[i][j], "present_position", tries.get((i, j))))
            except CommError as exc:
                if failures is None:
                    raise
                failures[(i, j)] = (exc, t0)
                continue
            pairs.append((i, j))
        for i, r in zip(read_legs, raw_loads):
            loads[i] = self._load(i, 0, r)
        return loads, self._angles(pairs, raw)

    def close(self) -> None:
        try:
            self.port.closePort()
        except Exception:
            pass


def _port_handler(sdk, port: str, latency_ms: float):
    """The SDK's PortHandler with the reply timeout computed from ``latency_ms``."""

    import serial

    class Port(sdk.PortHandler):
        tx_time_per_byte: float  # set by setupPort, as the SDK's own does
        is_open: bool

        def setPacketTimeout(self, packet_length: int) -> None:
            self.packet_start_time = self.getCurrentTime()
            self.packet_timeout = self.tx_time_per_byte * packet_length + 2.0 * latency_ms + 2.0

        def setupPort(self, cflag_baud: int) -> bool:
            if self.is_open:
                self.closePort()
            self.ser = serial.Serial(
                port=self.port_name, baudrate=self.baudrate, bytesize=serial.EIGHTBITS, timeout=0, exclusive=True
            )
            self.is_open = True
            self.ser.reset_input_buffer()
            self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
            return True

    return Port(port)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _silent(result: Status | str) -> bool:
    """Whether a failed transaction got no status at all (rather than a corrupt one)."""
    return isinstance(result, str) and "no status" in result
