"""The servo bus of a robot, on either Dynamixel protocol: ROBOTIS's dynamixel-sdk port over pyserial.

:class:`DynamixelBus` is the only place that knows servo IDs and ticks: it takes and
returns joint angles in radians (6, n), converting with each joint's ID, direction and
zero from the robot description and each joint's servo model from the catalogue
(:class:`hexcpg.servo_units.ServoMap`: ticks per radian, centre tick, speed and load units;
the registers' addresses and sizes from the model's control table). It speaks the protocol
its servo models speak through that protocol's :class:`~.codec.Codec` (:data:`~.codec.PROTOCOL_1`:
AX-12A, AX-18A, MX-28; :data:`~.codec.PROTOCOL_2`: X-series), one class for both. Each tick it
sends the goal positions as one SYNC_WRITE (no reply to wait for), then reads the feedback as
the protocol allows (:mod:`.tick_reads`): Protocol 1.0 has no sync read, so a READ a servo, as
the tick's :class:`~.plan.TrafficPlan` asks; Protocol 2.0 reads every servo's feedback block in
one SYNC_READ (:class:`~.plan2.SyncReadPlan`).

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
* an error status is raised as the servo that sent it (the codec's ``servo_error``; on
  Protocol 2.0 an alert is read out of Hardware Error Status and raised as the matching
  :class:`~.bus_errors.ServoError`: overload, overheating, input voltage).

Protocol 2.0's PING answers with the model number, so :meth:`ping_all` needs no READ there.
Note: dynamixel-sdk 4.1.0's ``txPacket`` sends a packet that needs byte stuffing (its data holds
``FF FF FD``) unstuffed; packets here are built by the codec (:mod:`.protocol2` stuffs).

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
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ParameterError
from ..robot import Robot
from ..servo_units import ServoMap
from ..servos import GOAL_SPEED_REGISTERS, ServoModel, ServoRegister, servo_model
from .bus_errors import CommError, DriverError, ServoError
from .codec import Codec, codec_for
from .frames import BadFrame, Status
from .plan import check_tick_reads
from .tick_reads import FailureLog, Feedback, Pair, Retries, TickReads, tick_reads_for

if TYPE_CHECKING:
    from .plan import BusPlan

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
BUS_WATCHDOG_MAX_RAW = 127  # X-series Bus Watchdog (98): 1..127 x 20 ms, 0 off (e-manual)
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
    """The servos of a robot on one serial port (a USB-TTL adapter, or a Bluetooth RFCOMM bridge),
    each in its catalogue model's units and control table, in the protocol they speak.

    Parameters
    ----------
    port : the serial device.  robot : the description (IDs, directions, zeros, servo models).
    baud : bps, one the SDK and the servos support (:attr:`bauds`).  retries : further tries of a
    failed transaction.  latency_ms : ms, the adapter's latency allowed for in every reply timeout.
    codec : the protocol (default: the one the robot's servo models speak, :func:`~.codec.codec_for`).
    """

    # s, the clock a status's timeout runs on: the wall's. (The tests on an emulator in their own
    # process give it one that stops while the emulator answers: tests/quiet_clock.py.)
    reply_clock: Callable[[], float] = time.perf_counter

    def __init__(
        self,
        port: str,
        robot: Robot,
        baud: int = 1_000_000,
        retries: int = DEFAULT_RETRIES,
        latency_ms: float = ADAPTER_LATENCY_MS,
        codec: Codec | None = None,
    ):
        import dynamixel_sdk as sdk

        self.codec: Codec = codec if codec is not None else codec_for(robot)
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
        self.units = ServoMap.of(robot)
        self.map: ServoMap = self.units  # IDs, directions, zeros, limits: what the backend asks of a bus
        self.sdk, self.retries, self.baud = sdk, int(retries), int(baud)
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
        self._read_times_s: list[float] = []  # s, each READ request to checked reply (wall), for timing()
        self._tick_open = False
        self._tick_busy = 0.0  # s the bus worked for this tick: sends and transactions
        self._tick_reads = self._tick_bytes = 0
        self._traffic = [0, 0, 0]  # ticks, reads, bytes over all ticks
        self._reply_extra_s = 0.0  # the least time a status took beyond its wire time, lately
        self._extras: list[float] = []  # the last replies' time beyond the wire (REPLY_EXTRA_WINDOW)

    @property
    def protocol(self) -> float:
        """The protocol the bus speaks (1.0 or 2.0): its codec's."""
        return self.codec.version

    @property
    def bauds(self) -> tuple[int, ...]:
        """bps, the rates the SDK's port and the servos have in common (the codec's)."""
        return self.codec.bauds

    # -- registers and units -----------------------------------------------------------

    def _check_units(self) -> None:
        """Refuse (DriverError) a robot whose models leave a tick's transactions undefined: goals
        by one SYNC_WRITE, the tick's feedback as its protocol reads it (:mod:`.tick_reads`), loads."""
        self._goal = self._sync_reg("goal_position")
        # the speed a position goal is moved at (0 = the servo's maximum): moving_speed on
        # Protocol 1.0, profile_velocity on the X-series
        self.speed_register = next(
            (n for n in GOAL_SPEED_REGISTERS if all(any(r.name == n for r in m.registers) for m in self.models)),
            GOAL_SPEED_REGISTERS[0],
        )
        # how a tick reads the feedback on this protocol (a READ a servo, or one SYNC_READ)
        self.read_strategy: TickReads = tick_reads_for(self, can_sync_read=self.codec.sync_read_packet is not None)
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
        deadline = self.reply_clock() + timeout_s  # on the reply clock; due on perf_counter's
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
                            self._read_times_s.append(took)
                        self._learn_reply(took - wire_s)
                        return ev
                    self._skip_stale(ev)  # that late status came: it can match nothing now
                elif isinstance(ev, BadFrame) and ev.servo_id == servo_id:
                    return f"{what}: corrupt status ({codec.bad_frame_text(ev)})"

    def _wait_readable(self, deadline: float, due: float) -> bool:
        """Wait until the port has bytes (True) or :attr:`reply_clock` reaches ``deadline``
        (False): asleep in ``select`` until :data:`REPLY_SPIN_S` (at most
        :data:`REPLY_SPIN_SHARE` of the wait) before ``due`` (``time.perf_counter()``), when the
        status is expected, then polling for at most :data:`REPLY_SPIN_WINDOW_S`, then asleep."""
        fd, sel, clock = self._fd, select.select, self.reply_clock
        spin_from = due - min(REPLY_SPIN_S, REPLY_SPIN_SHARE * max(0.0, due - time.perf_counter()))
        spin_to = spin_from + REPLY_SPIN_WINDOW_S
        while True:
            left = deadline - clock()
            if left <= 0.0:
                return False
            now = time.perf_counter()
            if spin_from <= now < spin_to:
                if sel([fd], [], [], 0.0)[0]:
                    return True
                continue
            if sel([fd], [], [], min(spin_from - now, left) if now < spin_from else left)[0]:
                return True

    def _learn_reply(self, extra_s: float) -> None:
        """Count a status's time beyond its wire time; every :data:`REPLY_EXTRA_WINDOW` of them,
        the least is when the next statuses are expected (see :meth:`_wait_readable`)."""
        extras = self._extras
        extras.append(extra_s)
        if len(extras) >= REPLY_EXTRA_WINDOW:
            self._reply_extra_s = max(0.0, min(extras))
            extras.clear()

    def read_bytes(self, servo_id: int, address: int, length: int, what: str, retries: int | None = None) -> bytes:
        """``length`` bytes of the control table from ``address``, checked (an error status is
        raised as the servo's :class:`~.bus_errors.ServoError`), after ``retries`` further tries
        (default the bus's)."""
        return self._read_checked(servo_id, address, length, what, retries, check=True)

    def _read_checked(
        self, servo_id: int, address: int, length: int, what: str, retries: int | None, check: bool
    ) -> bytes:
        """:meth:`read_bytes`; ``check`` False: a status's error byte is not raised (the read of an
        alert's Hardware Error Status)."""
        servo_id = int(servo_id)
        result: Status | str = ""
        for _attempt in range((self.retries if retries is None else int(retries)) + 1):
            asked = self._unambiguous_length(servo_id, length)
            key = (servo_id, address, asked)
            packet = self._read_packets.get(key) or self._read_packets.setdefault(key, self.codec.read_packet(*key))
            result = self._transact(servo_id, packet, asked, what)
            if isinstance(result, Status):
                if result.error and check:
                    self._raise_error(servo_id, result.error)
                self._tick_reads += 1
                return result.params[:length]
            self.errors += 1
        raise CommError(servo_id, self.map.where(servo_id), str(result), silent=_silent(result))

    def _raise_error(self, servo_id: int, error: int) -> None:
        """Raise a status's non-zero error byte as the servo's :class:`~.bus_errors.ServoError`
        (after an alert, with what its Hardware Error Status says, read with no retry)."""
        hardware_error = 0
        if self.codec.alert(error):
            try:
                hardware_error = self.read_register(servo_id, "hardware_error_status", retries=0, check=False)
            except CommError:
                pass
        raise self.codec.servo_error(servo_id, error, hardware_error)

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

    def read_register(self, servo_id: int, name: str, retries: int | None = None, check: bool = True) -> int:
        """Register ``name`` of ``servo_id``'s model, read and checked (``check``: see :meth:`_read_checked`)."""
        reg = self._reg(servo_id, name)
        data = self._read_checked(servo_id, reg.address, reg.size, f"reading {name}", retries, check)
        return int.from_bytes(data, "little")

    def _write(self, servo_id: int, name: str, value: int) -> None:
        """A WRITE that waits for its status (checked: ID, no parameters, error bits)."""
        reg = self._reg(servo_id, name)
        servo_id = int(servo_id)
        packet = self.codec.write_packet(servo_id, reg.address, int(value).to_bytes(reg.size, "little"))
        result: Status | str = ""
        for _attempt in range(self.retries + 1):
            result = self._transact(servo_id, packet, 0, f"writing {name}")
            if isinstance(result, Status):
                if result.error:
                    self._raise_error(servo_id, result.error)
                return
            self.errors += 1
        raise CommError(servo_id, self.map.where(servo_id), str(result), silent=_silent(result))

    def _write_tx_only(self, servo_id: int, name: str, value: int) -> None:
        reg = self._reg(servo_id, name)
        self._drain()
        self._send(self.codec.write_packet(int(servo_id), reg.address, int(value).to_bytes(reg.size, "little")))

    def _sync(self, name: str, values: dict[int, int]) -> None:
        reg = self._sync_reg(name)
        data = {int(sid): int(v).to_bytes(reg.size, "little") for sid, v in values.items()}
        t0 = time.perf_counter()
        self._send(self.codec.sync_write_packet(reg.address, reg.size, data))
        self._tick_busy += time.perf_counter() - t0

    def sync_read(
        self, ids: list[int], address: int, length: int, retries: int | None = None
    ) -> tuple[dict[int, bytes], dict[int, CommError]]:
        """``length`` bytes at ``address`` of every servo of ``ids`` by SYNC_READ (Protocol 2.0; a
        DriverError on a protocol without one): (data by ID, the CommError of each servo that did
        not answer after ``retries`` further tries (default the bus's), asked again in a SYNC_READ
        of the missing). A status with an error byte is raised."""
        build = self.codec.sync_read_packet
        if build is None:
            raise DriverError(f"Protocol {self.protocol:.1f} has no SYNC_READ: read the servos one by one")
        t0 = time.perf_counter()
        try:
            return self._sync_read(build, ids, address, length, self.retries if retries is None else int(retries))
        finally:
            self._tick_busy += time.perf_counter() - t0

    def _sync_read(
        self, build: Callable[[int, int, Sequence[int]], bytes], ids: list[int], address: int, length: int, retries: int
    ) -> tuple[dict[int, bytes], dict[int, CommError]]:
        got: dict[int, bytes] = {}
        why: dict[int, str] = {}
        todo = [int(s) for s in dict.fromkeys(ids)]
        codec = self.codec
        for _attempt in range(retries + 1):
            if not todo:
                break
            t0 = time.perf_counter()
            self._drain()
            packet = build(address, length, todo)
            self._send(packet)
            n = len(todo)
            timeout_s = self._byte_s * (len(packet) + n * codec.status_length(length)) + self.reply_timeout_ms * 1e-3
            deadline = self.reply_clock() + timeout_s
            parser = codec.parser(statuses=True)
            waiting = set(todo)
            while waiting:
                left = deadline - self.reply_clock()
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
                        why[ev.servo_id] = f"corrupt status ({codec.bad_frame_text(ev)})"
            self._read_times_s.append(time.perf_counter() - t0)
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
        """Model number of every servo of the description (what its PING's status says, or a READ
        of it where the status says nothing: Protocol 1.0), None for those that do not answer."""
        found: dict[int, int | None] = {}
        n_params = self.codec.ping_status_params
        for sid in (int(s) for s in self.map.ids.ravel()):
            model = None
            for _ in range(self.retries + 1):
                result = self._transact(sid, self.codec.ping_packet(sid), n_params, "ping")
                if isinstance(result, Status):
                    model = self.codec.ping_model(result)
                    if model is not None:
                        break
                    try:
                        model = self.read_register(sid, "model_number")
                    except (CommError, ServoError):
                        self.errors += 1
                        continue
                    break
                self.errors += 1
            found[sid] = model
        return found

    def answers_ping(self, servo_id: int) -> bool:
        """A bare PING, which a servo answers at every status return level (:meth:`ping_all`
        also READs the model number on Protocol 1.0, which a servo at level 0 does not answer)."""
        sid = int(servo_id)
        for _ in range(self.retries + 1):
            packet = self.codec.ping_packet(sid)
            if isinstance(self._transact(sid, packet, self.codec.ping_status_params, "ping"), Status):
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

        Where the servos lock their EEPROM while the torque is on (the X-series: the codec's
        ``torque_locks_eeprom``), a return delay or level that does not change is said so,
        naming a servo that holds.
        """
        try:
            return self._configure(return_delay_raw, status_return_level)
        except DriverError as exc:
            if not self.codec.torque_locks_eeprom:
                raise
            holding = [int(s) for s in self.map.ids.ravel() if self._probe(int(s), "torque_enable")]
            if not holding:
                raise
            sid = holding[0]
            raise DriverError(
                f"{exc}: the X-series locks its EEPROM while the torque is on (servo {sid}, "
                f"{self.map.where(sid)}, and {len(holding) - 1} more hold); turn the torque off once "
                "(hexcpg robot --torque-off ends with it off) and start again"
            ) from None

    def _configure(self, return_delay_raw: int, status_return_level: int) -> dict[str, dict[int, int]]:
        ids = [int(s) for s in self.map.ids.ravel()]
        levels = {sid: self._probe(sid, "status_return_level") for sid in ids}
        srl = {sid: (0 if v is None else v) for sid, v in levels.items() if v != status_return_level}
        if srl:
            self._sync("status_return_level", dict.fromkeys(srl, status_return_level))
        for sid in ids:
            if self.read_register(sid, "status_return_level") != status_return_level:
                raise DriverError(
                    f"servo {sid} ({self.map.where(sid)}): its status return level did not change to "
                    f"{status_return_level} (is its EEPROM locked by register 47? power-cycle it)"
                )
        delays = {sid: self.read_register(sid, "return_delay_time") for sid in ids}
        delay = {sid: v for sid, v in delays.items() if v != return_delay_raw}
        if delay:
            self._sync("return_delay_time", dict.fromkeys(delay, return_delay_raw))
            for sid in delay:
                if self.read_register(sid, "return_delay_time") != return_delay_raw:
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
                return self.read_register(servo_id, name)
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
        """Send the goal angles (6, n) rad in one SYNC_WRITE; returns the ticks sent.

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
        goal = self._goal
        self._send(self.codec.sync_write_values(goal.address, goal.size, self._flat_ids, ticks.ravel().tolist()))
        self._tick_busy += time.perf_counter() - t0

    def _end_tick(self) -> None:
        if not self._tick_reads:
            return  # a move without feedback (to the stand, and back): not a control tick
        self._ticks.append(self._tick_busy)
        if len(self._ticks) > TIMING_TICKS:
            del self._ticks[:-TIMING_TICKS]
        if len(self._read_times_s) > TIMING_TICKS * 4:
            del self._read_times_s[: -TIMING_TICKS * 4]
        t = self._traffic
        t[0], t[1], t[2] = t[0] + 1, t[1] + self._tick_reads, t[2] + self._tick_bytes

    def timing(self, last: int | None = None, reads: int | None = None) -> BusTiming:
        """The bus's measured budget per tick (see :class:`BusTiming`), over the ``last`` ticks
        and the ``reads`` last READs (default: all those kept)."""
        ticks = np.array(self._ticks[-last:] if last else self._ticks)
        reads_s = np.array(self._read_times_s[-reads:] if reads else self._read_times_s)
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

    def set_speed(self, rad_s: float) -> None:
        """The goal speed of every servo, in its model's units (0 = no limit: the servo's maximum)."""
        if not np.isfinite(rad_s) or rad_s < 0:
            raise ParameterError("speed", rad_s, ">= 0 rad/s")
        n = self.map.ids.shape[1]
        counts = np.zeros(n, dtype=np.int64) if rad_s == 0 else self.units.speed_counts(rad_s)
        self._sync(self.speed_register, {int(sid): int(counts[j]) for (_i, j), sid in np.ndenumerate(self.map.ids)})

    # the tick's reads, as the protocol makes them (:mod:`.tick_reads`)

    def traffic_plan(self, touch: str, positions: int) -> BusPlan:
        """A control tick's traffic on this bus: ``touch`` reads and ``positions`` position reads a
        tick (:class:`~.plan.TrafficPlan`), or one SYNC_READ of every servo (:class:`~.plan2.SyncReadPlan`);
        either refuses (ParameterError) a ``touch`` or ``positions`` no tick can read
        (:func:`~.plan.check_tick_reads`)."""
        check_tick_reads(touch, positions)
        return self.read_strategy.traffic_plan(touch, positions)

    def read_positions(self, legs_joints: list[Pair] | None = None) -> dict[Pair, float]:
        """Present angles (rad) of the given (leg, joint) pairs (default: every servo's)."""
        return self.read_strategy.read_positions(legs_joints)

    def read_load(self, leg: int, joint: int = 0, retries: int | None = None) -> float:
        """N m, the present load of one servo (joint 0 = joint 1), with ``retries`` (default the bus's)."""
        return self.read_strategy.read_load(leg, joint, retries)

    def read_position(self, leg: int, joint: int, retries: int | None = None) -> float:
        """rad, the present angle of one servo, with ``retries`` (default the bus's)."""
        return self.read_strategy.read_position(leg, joint, retries)

    def read_loads(self, joint: int = 0) -> np.ndarray:
        """(6,) N m, the present load of one joint of every leg (joint 0 = joint 1)."""
        return self.read_strategy.read_loads(joint)

    def watch_clock(self) -> float:
        """s, the clock the watchdog times a servo's failed reads on (from the start of the first):
        :attr:`reply_clock`, the clock their replies time out on."""
        return self.reply_clock()

    def read_state(
        self, load_legs: list[int], positions: list[Pair], retries: Retries = None, failures: FailureLog = None
    ) -> Feedback:
        """One tick's reads: joint 1's position and load of ``load_legs`` (present position to
        present load: one READ each on Protocol 1.0, 36..41 on the AX and MX series), then the
        positions of ``positions``; on Protocol 2.0 all of them in one SYNC_READ, a servo that fails
        asked again with the fewest tries any of ``retries`` gives.

        ``retries``: further tries of the read of a (leg, joint), where not the bus's (the
        watchdog asks a servo already failing once). ``failures``: when given, a read that
        fails after its tries is recorded in it, ``{(leg, joint): (the CommError, the
        :meth:`watch_clock` time its read began)}``, and the tick's other reads go on (the caller
        judges each servo); without it the first :class:`CommError` is raised. A servo's
        alarm (:class:`~.bus_errors.ServoError`, the status error byte) is always raised.

        Returns ((6,) N m joint-1 loads, NaN for legs not read; {(leg, joint): rad}).
        """
        return self.read_strategy.read_state(load_legs, positions, retries, failures)

    # --- Bus Watchdog (issue 23; hexcpg.hardware.backend enables it) -------------------
    @property
    def has_bus_watchdog(self) -> bool:
        """Whether every servo has a Bus Watchdog register (the X-series; :meth:`set_bus_watchdog`)."""
        return all(any(r.name == "bus_watchdog" for r in m.registers) for m in self.models)

    def set_bus_watchdog(self, raw: int) -> None:
        """Every servo's Bus Watchdog (X-series address 98, 1 byte, 20 ms a unit; e-manual): with
        the torque on, a servo that hears no instruction packet for ``raw`` x 20 ms stops and
        refuses new goals until it is cleared; 0 turns it off and clears a triggered one. By
        SYNC_WRITE (never answered, whatever the status return level). A DriverError where a
        model has none (:attr:`has_bus_watchdog`: Protocol 1.0's)."""
        lacking = sorted({m.name for m in self.models if not any(r.name == "bus_watchdog" for r in m.registers)})
        if lacking:
            raise DriverError(
                f"{self._source}: servos.model: {', '.join(lacking)} lack a Bus Watchdog "
                "(the X-series' register 98): none to set"
            )
        if not (isinstance(raw, int) and 0 <= raw <= BUS_WATCHDOG_MAX_RAW):
            raise ParameterError("bus_watchdog", raw, f"0 (off) or 1..{BUS_WATCHDOG_MAX_RAW} (x 20 ms)")
        self._sync("bus_watchdog", dict.fromkeys((int(s) for s in self.map.ids.ravel()), raw))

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


def bus_for(port: str, robot: Robot, **kw) -> DynamixelBus:
    """The bus that speaks the robot's protocol, opened on ``port`` (``kw`` as :class:`DynamixelBus`'s)."""
    return DynamixelBus(port, robot, **kw)


__all__ = [
    "ADAPTER_LATENCY_MS",
    "DEFAULT_RETRIES",
    "BusTiming",
    "CommError",
    "DriverError",
    "DynamixelBus",
    "bus_for",
    "reply_timeout_ms_for",
]
