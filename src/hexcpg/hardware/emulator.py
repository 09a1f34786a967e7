"""A byte-level emulator of a bus of Dynamixel servos on either protocol, served on a pseudo-terminal.

The emulator lets the real driver stack (pyserial, ``dynamixel_sdk``) run with no
hardware: :class:`Emulator` opens a pty, and anything that opens ``emulator.device``
as a serial port talks to N virtual servos::

    client (SDK)  --instruction bytes-->  pty slave | pty master  --> emulator thread
                  <--status bytes-------                          <-- servos + Plant

One class for both protocols, parametrised by a codec (:mod:`.codec`: ``PROTOCOL_1`` for the AX
and MX series, ``PROTOCOL_2`` for the X-series; by default the one the models speak) and the
catalogue's models (``{servo ID: ServoModel}``). The codec builds and parses the packets and
carries its servos' dialect (:mod:`.dialect`: the status error byte's values, SYNC_READ, the
broadcast PING); each servo's control table is its catalogue model's (:mod:`.emulator_table`:
addresses, sizes, access, EEPROM/RAM, factory values, write ranges, the registers of each role)
and its units are its model's (:mod:`.emulator_plants`). Nothing here asks which protocol it is.

Instructions: PING (Protocol 2.0: its status carries the model number and firmware, and every
servo answers a broadcast PING in ID order), READ, WRITE, REG_WRITE/ACTION, SYNC_WRITE, RESET
(2.0: FACTORY_RESET, whose option resets all, all but the ID, or all but the ID and the baud
rate) and, where the codec has it, SYNC_READ (the statuses follow each other, each after its
own return delay). Writes are checked as the e-manuals say: whole registers
only, read-only registers refused, values outside a register's range refused, the EEPROM
refused while the lock register is set (AX, MX) or while the torque is on (X-series, the
codec's ``torque_locks_eeprom``), a goal outside the position limits refused. An alarm shows in
the error byte: its own bits (Protocol 1.0) or the alert bit with the Hardware Error Status
(2.0). ``record_goals`` keeps every goal position a servo is written, to check a driver's units.

Time. Nothing here depends on the CPU's speed: the emulator keeps a *virtual bus
clock*. Every byte that crosses the bus costs ``10 / baud`` seconds (8N1 framing), and a
status packet costs the servo's return delay on top (:mod:`.wire_time`). The clock, and the :class:`Plant`
that moves the servos, advance only by that bus time (and by :meth:`Emulator.idle`),
so a test that polls positions sees motion at the commanded speed in bus time. With
``realtime=True`` the bus clock follows the wall clock instead: silence on the line
counts as idle bus time (the plant moves on), and no status reaches the client before its
bytes could have crossed the wire (the pty's own hop, measured at start, is counted as wire
time: the bytes were on their way; see :data:`~.emulator_pty.PTY_HOP_CAP_S`).

Wall time still matters at one place: the SDK gives up on a status after
``2 * LATENCY_TIMER + 2`` ms of *wall* time (34 ms by default). A slow
``Plant.advance`` (it runs on the emulator thread, inside every packet) or a loaded
machine can push a good answer past that; tests that need every answer raise
``dynamixel_sdk.port_handler.LATENCY_TIMER``, the SDK's allowance for USB latency.

Motion. A :class:`Plant` owns the servos' physical state. It is keyed by each servo's
*original* ID (the one it had when the emulator was built), which stays its identity
when its bus ID changes. :class:`KinematicPlant` and :class:`ModelPlant` move each servo to
its goal at its goal speed; a physics-backed plant can replace them.

Faults. :class:`FaultSpec` (or its string form, :func:`parse_faults`) corrupts, drops or
delays status packets at random (a seeded generator), removes servos from the bus,
raises overload/overheating alarms, and resets a servo to factory settings (ID 1) after
some bus time, as a brown-out does. A servo with a Bus Watchdog (X-series) stops itself when
the host falls silent (issue 23).

Not modelled: wheel mode (both angle limits 0), velocity, PWM and current control modes,
compliance, punch, profiles (a servo moves at its goal speed), secondary IDs, BULK_READ/WRITE
and REBOOT, temperature and voltage dynamics, a SYNC_READ's wait for a missing servo's status
(the next servo answers after the gap), and the timing of byte collisions (two servos
answering one packet garble each other's bytes; the emulator ANDs them, as a wired-AND line would).
"""

from __future__ import annotations

import contextlib
import math
import os
import select
import threading
import time
import tty
from collections.abc import Iterable, Iterator, Mapping, Sequence
from functools import reduce
from types import MappingProxyType
from typing import Any

import numpy as np

from ..errors import HexcpgError, ParameterError, UnknownNameError
from ..servo_units import BAUD_TOLERANCE
from ..servos import PRESENT_SPEED_REGISTERS, ServoModel, ServoRegister
from .bauds import baud_register, model_rates
from .codec import Codec, Parser, codec_for, codec_of
from .dialect import ACTION, BROADCAST_ID, PING, READ, REG_WRITE, RESET, SYNC_WRITE, WRITE
from .emulator_faults import (
    FAULT_KEYS,
    LATE_DELAY_S,
    TIMING_SAMPLES,
    BusStats,
    EmulatorTiming,
    FaultSpec,
    parse_faults,
    zero_counts,
)
from .emulator_plants import DEFAULT_MODEL, KinematicPlant, ModelPlant, Plant, default_plant, resolve_model
from .emulator_pty import PTY_HOP_CAP_S, bytes_waiting, line_rate_bps, poll_read, precise_sleeps, pty_hops, wait_until
from .emulator_table import LOAD_REGISTERS, REFRESHED, ControlTable, EmulatedServo
from .frames import BadFrame, Discarded, Event, Instruction
from .protocol1 import ERROR_BIT
from .wire_time import MAX_LATENCY_S, packet_time_s, status_time_s

DEFAULT_BAUD_BPS = 1_000_000  # e-manual: AX-12A factory baud (register value 1)
# A partial frame is dropped after this much silence, so a corrupted LENGTH byte cannot
# swallow the next instruction (a real servo resets its receiver much sooner).
RX_IDLE_FLUSH_S = 0.010
# s of wall time idle() waits at most for the thread to take the bytes sent before it: a guard
# against a thread that no longer takes any, not a deadline (a starved host's thread took 200
# SYNC_WRITEs in more than 1 s, and the idle then came before some of them)
SETTLE_WAIT_S = 10.0
SETTLE_POLL_S = 0.0002
SETTLE_QUIET_S = 0.0005  # nothing waiting or being taken for this long: the bytes sent are all taken
STOP_JOIN_TIMEOUT_S = 2.0
WRITE_WAIT_S = 0.1  # how long to wait for room in the pty before dropping a status
MAX_POLL_S = 1.0  # the longest ``poll_s`` taken (a second of a core after each status)
BUS_WATCHDOG_UNIT_S = 0.020  # e-manual, X-series Bus Watchdog (98): 20 ms a unit (issue 23)
BUS_WATCHDOG_MAX = 127  # its largest window, units
BUS_WATCHDOG_ERROR = 0xFF  # the register reads -1 once it has fired
# The alarms a FaultSpec raises: the same bits in Protocol 1.0's error byte and in the X-series'
# Hardware Error Status (e-manual).
ALARM_BITS = (("overload", ERROR_BIT["overload"]), ("overheat", ERROR_BIT["overheating"]))
_VOLTAGE_BIT = ERROR_BIT["input_voltage"]
# An instruction's statuses, in order; each the servos answering at once: (servo, error, params)
Replies = list[tuple[EmulatedServo, int, bytes]]


def resolve_models(models: Mapping[int, str | ServoModel] | None, ids: Sequence[int] | None) -> dict[int, ServoModel]:
    """``{ID: ServoModel}`` of an emulator's ``models`` (names or models), or of ``ids`` each the
    :data:`~.emulator_plants.DEFAULT_MODEL`, or of the default robot's 24 IDs."""
    if models is not None:
        if not isinstance(models, Mapping) or not models:
            raise ParameterError("models", models, "a mapping {servo ID: servo model}, at least one")
        if ids is not None and tuple(int(i) for i in ids) != tuple(int(i) for i in models):
            raise ParameterError("ids", ids, "left out, or the IDs of models in their order")
        return {int(i): resolve_model(m) for i, m in models.items()}
    if ids is None:
        from ..robot import load_robot

        ids = load_robot().servo_id.ravel().tolist()
    return {int(i): resolve_model(DEFAULT_MODEL) for i in ids}


def _speaks(models: Mapping[int, ServoModel], codec: Codec | None) -> Codec:
    """The codec the models speak (``codec``, or theirs); ParameterError for a model that speaks another."""
    versions = sorted({m.protocol for m in models.values()})
    if codec is None:
        if len(versions) != 1:
            raise ParameterError("models", versions, "servo models of one protocol (one bus speaks one)")
        return codec_of(versions[0])
    wrong = sorted({m.name for m in models.values() if m.protocol != codec.version})
    if wrong:
        raise ParameterError("models", wrong, f"Protocol {codec.version:.1f} servo models (see hexcpg.servos)")
    return codec


class Emulator:
    """Virtual Dynamixel servos of either protocol behind a pseudo-terminal, served by a
    background thread.

    Parameters
    ----------
    models : ``{servo ID: catalogue model name or ServoModel}``: the servos and the model each is
        (AX-12A, AX-18A, MX-28, XL430-W250, ...); default ``ids``, each an AX-12A.
    ids : the servos' IDs, each the default model (the thesis's AX-12A), instead of ``models``;
        default the 24 IDs of :func:`hexcpg.robot.load_robot`.
    codec : the protocol the servos speak (:data:`~.codec.PROTOCOL_1` or :data:`~.codec.PROTOCOL_2`);
        default the one their models speak (ParameterError for a model that speaks another).
    plant : a :class:`Plant` keyed by these IDs; default :func:`~.emulator_plants.default_plant`,
        in the models' units.
    faults : a :class:`FaultSpec`, its string form, or None for none.
    baud : the bus bit rate; servos whose baud_rate register disagrees by more than
        3 % hear noise and never answer.
    realtime : let the bus clock follow the wall clock: idle wall time is added to it
        when the next bytes arrive, and a status waits until the wall clock reaches the
        bus time at which it is complete.
    answer_bad_checksum : answer an instruction with a wrong checksum or CRC with a status
        carrying that error (as a real servo does), or stay silent.
    latency_s : s, the USB adapter's latency: a status reaches the client this long
        after its last byte crossed the wire (:data:`~.wire_time.ADAPTER_LATENCY_S` has presets).
    poll_s : s, after each status, poll the pty this long for the next request instead of
        sleeping in ``select`` (0: never). The emulator's own wake-up then leaves its reply;
        it takes a core meanwhile, so only where one is free (``hexcpg emulate --poll-ms``,
        its own process; never beside a client in the same process, whose GIL it would hold).
    relayed : the line is a link to a relay (the thesis's DSP behind its Bluetooth
        SD202), not the servo bus itself: the servos hear it whatever their baud
        register says, and the timing model counts the link's bit rate.
    record_goals : keep every goal position written to a servo (:meth:`goals`).
    line_baud : the bus bit rate is the line's, as the client last set it on the pty (read with
        ``TCGETS2`` before each packet; ``baud`` until the client sets one): servos left at
        different baud rates each answer only at their own, as on a real bus (``hexcpg scan``).
    set_baud : the servos' baud-rate registers start at ``baud`` (a robot set up for its bus,
        as :func:`robot_emulator` serves it: the MX-28 and the X-series ship at 57600 bps;
        ParameterError for a model that cannot run it within 3 %, unless ``relayed``); without
        it (and after a brown-out) the factory value.
    deaf_ok : allow a bus on which no servo hears ``baud`` when it is built (a test of a wrong
        rate: ``hexcpg robot``'s "no servo answers"); otherwise that is a ParameterError (e.g.
        ``Emulator({1: "XL430-W250"})``: it ships at 57600 bps, the bus runs 1 Mbps; pass
        ``set_baud=True``). Never refused with ``relayed`` or ``line_baud`` (the client's rate
        decides; a scan finds servos left at other rates).

    Use as a context manager, or call :meth:`start` and :meth:`stop`::

        with Emulator() as emu:  # 24 AX-12As on Protocol 1.0
            port = dynamixel_sdk.PortHandler(emu.device)
            ...
            print(emu.stats().bus_time_s)

    >>> emu = Emulator({1: "XL430-W250"}, set_baud=True)  # one X-series servo on Protocol 2.0
    """

    _taking = False  # the thread has bytes it read and has not handled and answered yet (idle() waits: _settle)

    def __init__(
        self,
        models: Mapping[int, str | ServoModel] | None = None,
        *,
        ids: Sequence[int] | None = None,
        codec: Codec | None = None,
        plant: Plant | None = None,
        faults: FaultSpec | str | None = None,
        baud: float = DEFAULT_BAUD_BPS,
        realtime: bool = False,
        answer_bad_checksum: bool = True,
        relayed: bool = False,
        latency_s: float = 0.0,
        poll_s: float = 0.0,
        record_goals: bool = False,
        set_baud: bool = False,
        line_baud: bool = False,
        deaf_ok: bool = False,
    ):
        resolved = resolve_models(models, ids)
        self.codec: Codec = _speaks(resolved, codec)
        self._dialect = self.codec.servo
        ids = tuple(resolved)
        if not ids or len(set(ids)) != len(ids) or not all(0 <= i <= self.codec.max_id for i in ids):
            raise ParameterError("ids", ids, f"distinct integers in 0..{self.codec.max_id}, at least one")
        self.models: Mapping[int, ServoModel] = MappingProxyType(resolved)
        self._tables = {m.name: ControlTable.of(m) for m in resolved.values()}
        if not (isinstance(baud, (int, float)) and math.isfinite(baud) and baud > 0):
            raise ParameterError("baud", baud, "a finite bit rate > 0")
        if not (isinstance(latency_s, (int, float)) and 0.0 <= latency_s <= MAX_LATENCY_S):
            raise ParameterError("latency_s", latency_s, f"an adapter latency in 0..{MAX_LATENCY_S} s")
        if isinstance(faults, str):
            faults = parse_faults(faults)
        if not (faults is None or isinstance(faults, FaultSpec)):
            raise ParameterError("faults", faults, "a FaultSpec, its string form, or None")
        self.faults = faults if faults is not None else FaultSpec()
        unknown = sorted(self.faults.servos - set(ids))
        if unknown:
            raise ParameterError("faults", unknown, f"IDs among the emulated servos {ids}")
        self.plant: Plant = plant if plant is not None else default_plant(resolved)
        if not isinstance(self.plant, Plant):
            raise ParameterError(
                "plant", type(self.plant).__name__, "an object with set_torque, set_goal, advance and present"
            )
        self.ids = ids
        self.baud, self.line_baud = float(baud), bool(line_baud)
        self.realtime, self.answer_bad_checksum = bool(realtime), bool(answer_bad_checksum)
        self.relayed = bool(relayed)
        self._baud_raw = self._baud_registers(resolved) if set_baud and not self.relayed else {}
        self.latency_s = float(latency_s)
        if not (isinstance(poll_s, (int, float)) and 0.0 <= poll_s <= MAX_POLL_S):
            raise ParameterError("poll_s", poll_s, f"a polling time in 0..{MAX_POLL_S:g} s")
        self.poll_s = float(poll_s)
        self._hop_s = (0.0, 0.0)  # the pty's hop, s: (client to emulator, emulator to client)
        self._random_faults = bool(self.faults.corrupt or self.faults.drop or self.faults.late)
        self._timed_faults = bool(self.faults.overload or self.faults.overheat or self.faults.reset_id)
        self._watchdogs = any(t.watchdog_at is not None for t in self._tables.values())
        self._watchdog_due_s, self._watchdog_heard_s = math.inf, 0.0
        self._plant_dt = 0.0  # bus time not yet handed to the plant (see _sync_plant)
        self._processing: list[float] = []
        self._lateness: list[float] = []
        self._rng = np.random.default_rng(self.faults.seed)
        self._servos = {i: self._fresh_servo(i) for i in ids}
        if not (deaf_ok or self.relayed or self.line_baud or any(map(self._rate_heard, self._servos.values()))):
            raise ParameterError("baud", self.baud, self._deaf_hint())
        self._by_id: dict[int, list[EmulatedServo]] | None = None  # bus ID -> its servos, built when needed
        self._missing = frozenset(self.faults.missing)
        self._clock_s = 0.0
        self._counts = zero_counts()
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._stopping = threading.Event()
        self._error: BaseException | None = None
        self._fds: tuple[int, int, int, int] | None = None  # master, slave, wake_r, wake_w
        self._device: str | None = None
        self._parser = self._new_parser()
        self._late: list[tuple[float, bytes]] = []
        self._goal_log: list[tuple[float, int, int]] | None = [] if record_goals else None

    def _baud_registers(self, models: Mapping[int, ServoModel]) -> dict[str, int]:
        """Each model's baud-rate register value for the bus's rate (ParameterError where it has none)."""
        out = {}
        for m in models.values():
            raw = baud_register(m, self.baud)
            if raw is None:
                raise ParameterError("baud", self.baud, model_rates(m))
            out[m.name] = raw
        return out

    def _deaf_hint(self) -> str:
        """What a bus no servo hears should be, in words (the servos' rates now)."""
        rates = {s.control.model.name: s.control.rates_bps[s.table[s.control.baud_at]] for s in self._servos.values()}
        now = ", ".join(f"{name} {'no rate' if r is None else f'{round(r)} bps'}" for name, r in sorted(rates.items()))
        return f"a rate one of the servos hears ({now}), or set_baud=True (deaf_ok=True: a bus none hears)"

    def _log_goal(self, s: EmulatedServo, ticks: int) -> None:
        if self._goal_log is not None:
            self._goal_log.append((self._clock_s, s.key, int(ticks)))

    def _new_parser(self) -> Parser:
        """The bus's packet parser, a servo's side of it (the instructions), in the codec's protocol."""
        return self.codec.parser(statuses=False)

    # -- lifecycle --
    @property
    def device(self) -> str:
        """Path of the pty slave to open as a serial port, e.g. ``/dev/pts/3``."""
        if self._device is None:
            raise HexcpgError("the emulator has no device until start() (or `with`)")
        return self._device

    def start(self) -> Emulator:
        if self._thread is not None:
            raise HexcpgError("the emulator is already running")
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        wake_r, wake_w = os.pipe()
        self._fds = fds = (master, slave, wake_r, wake_w)
        self._device = os.ttyname(slave)
        self._stopping.clear()
        self._parser, self._late = self._new_parser(), []
        if self.realtime:
            hop_in, hop_out = pty_hops(master, slave)
            self._hop_s = (min(hop_in, PTY_HOP_CAP_S), min(hop_out, PTY_HOP_CAP_S))
        self._wall_origin = (time.monotonic(), self._clock_s)
        self._thread = threading.Thread(target=self._run, args=(fds,), name="Emulator", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the thread and close the pty; re-raises an error the thread died of."""
        fds = self._fds
        if self._thread is None or fds is None:
            return
        self._stopping.set()
        os.write(fds[3], b"x")
        self._thread.join(STOP_JOIN_TIMEOUT_S)
        alive = self._thread.is_alive()
        if not alive:
            for fd in fds:
                os.close(fd)
            self._thread, self._fds, self._device = None, None, None
        if alive:
            raise HexcpgError("the emulator thread did not stop")
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def __enter__(self) -> Emulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # -- inspection (thread-safe) --
    @property
    def time_s(self) -> float:
        """The virtual bus clock, s (never reset); the plant has seen all of it."""
        with self._lock:
            self._sync_plant()
            return self._clock_s

    def stats(self) -> BusStats:
        with self._lock:
            return BusStats(**self._counts)

    def reset_stats(self) -> None:
        with self._lock:
            self._counts = zero_counts()
            self._processing, self._lateness = [], []

    def timing(self) -> EmulatorTiming:
        """The emulator's own processing time and lateness per status (wall clock)."""
        with self._lock:
            proc, late = np.array(self._processing), np.array(self._lateness)

        def q(a: np.ndarray, f: float) -> float:
            return float(np.quantile(a, f)) if a.size else math.nan

        return EmulatorTiming(
            len(proc), q(proc, 0.5), q(proc, 0.9), q(late, 0.5), q(late, 0.9), self.latency_s, *self._hop_s
        )

    def goals(self) -> list[tuple[float, int, int]]:
        """Every goal position written to a servo, in order: (bus time s, original ID, ticks);
        ParameterError unless the emulator was built with ``record_goals``."""
        with self._lock:
            if self._goal_log is None:
                raise ParameterError("record_goals", False, "True to keep the goals written")
            return list(self._goal_log)

    def register(self, servo: int, name: str) -> int:
        """The value of register ``name`` of the servo with original ID ``servo``."""
        with self._lock:
            s = self._servo(servo)
            reg = s.control.reg.get(name)
            if reg is None:
                raise UnknownNameError(f"{s.control.model.name} register", name, tuple(s.control.reg))
            self._sync_plant()
            if name in REFRESHED:
                self._refresh(s)
            signed = self._dialect.magnitude_mask is None and name in PRESENT_SPEED_REGISTERS + LOAD_REGISTERS
            return s.get(reg, signed=signed)

    def bus_id(self, servo: int) -> int:
        """The ID the servo with original ID ``servo`` answers to now."""
        with self._lock:
            return self._servo(servo).bus_id

    def disconnect(self, servo: int) -> None:
        """From now on the servo with original ID ``servo`` never answers (a cable lost)."""
        with self._lock:
            if servo not in self._servos:
                raise ParameterError("servo", servo, f"one of the emulated IDs {self.ids}")
            self._missing = self._missing | {int(servo)}

    def connect(self, servo: int) -> None:
        """The servo with original ID ``servo`` is on the bus again (its cable plugged back in)."""
        with self._lock:
            self._servo(servo)
            self._missing = self._missing - {int(servo)}

    def preset(self, servo: int, **registers: int) -> None:
        """Set EEPROM or RAM registers of the servo with original ID ``servo`` directly, as a
        previous owner (or the factory) left them: e.g. ``preset(5, id=23, baud_rate=3)``."""
        with self._lock:
            s = self._servo(servo)
            for name, value in registers.items():
                self._preset(s, name, int(value))
            self._by_id = None

    def _preset(self, s: EmulatedServo, name: str, value: int) -> None:
        reg = s.control.reg.get(name)
        if reg is None:
            raise UnknownNameError(f"{s.control.model.name} register", name, tuple(s.control.reg))
        s.put(reg, value)

    @contextlib.contextmanager
    def held(self) -> Iterator[None]:
        """While held, the bus answers nothing; afterwards it answers every request heard, in
        order and late: a stalled host, or an adapter that held the bytes (scan's resync is
        tested so)."""
        with self._lock:
            yield

    def hand_move(self, servo: int, ticks: int) -> bool:
        """The owner's hand turns the servo with original ID ``servo`` to ``ticks`` (the test
        channel, docs/bring-up.md): a torque-off servo follows, and its goal is left
        as it was; a servo holding with its torque on resists (False, nothing moves)."""
        with self._lock:
            s = self._servo(servo)
            move = getattr(self.plant, "move_by_hand", None)
            if move is None:
                raise ParameterError("plant", type(self.plant).__name__, "a plant that hands can move (KinematicPlant)")
            self._sync_plant()
            if s.torque_on:
                return False
            move(s.key, int(ticks))
            self._refresh(s)
            return True

    def idle(self, dt_s: float) -> None:
        """Let ``dt_s`` seconds of silence pass on the bus (the plant moves on), after the bytes
        already sent to it: a client's packets are the bus's before the silence that follows them,
        as on a wire (:meth:`_settle`)."""
        if not (math.isfinite(dt_s) and dt_s >= 0.0):
            raise ParameterError("dt_s", dt_s, "a finite time >= 0 s")
        self._settle()
        with self._lock:
            self._advance(dt_s, busy=False)
            self._sync_plant()  # idle time moves the plant now (the twin's physics follows it)

    def answering(self) -> bool:
        """Whether bytes written to the bus wait for the emulator thread, or it is still taking
        or answering them: while it is, silence on the line is the host's stall, not the servos'
        (a client's reply timeout can be judged on a clock that stops meanwhile)."""
        fds, thread = self._fds, self._thread
        if fds is None or thread is None or not thread.is_alive():
            return False
        return self._taking or bool(bytes_waiting(fds[0]))  # None: the pty closed meanwhile (a stop)

    def _settle(self) -> None:
        """Wait, for at most :data:`SETTLE_WAIT_S` of wall time, until the emulator thread has
        taken every byte already written to the bus. Unanswered packets (a SYNC_WRITE of goals)
        do not wait for the thread; taken after a silence instead of before it, the 54 goal writes
        of a bring-up's move to the stand (56 ms of the wire) had landed in a walk's first tick in
        some runs and not in others, as the thread happened to lag."""
        fds, thread = self._fds, self._thread
        if fds is None or thread is None or threading.current_thread() is thread:
            return
        now = time.monotonic()
        end, quiet_since = now + SETTLE_WAIT_S, now
        while now < end and thread.is_alive() and not self._stopping.is_set():
            waiting = bytes_waiting(fds[0])
            if waiting is None:  # the pty closed meanwhile (a stop): nothing more will be taken
                return
            if waiting or self._taking:
                quiet_since = now
            elif now - quiet_since >= SETTLE_QUIET_S:  # the kernel hands a pty's bytes over a little later
                return
            time.sleep(SETTLE_POLL_S)
            now = time.monotonic()

    # -- the servo model --
    def _servo(self, servo: int) -> EmulatedServo:
        if servo not in self._servos:
            raise ParameterError("servo", servo, f"one of the emulated IDs {self.ids}")
        return self._servos[servo]

    def _fresh_servo(self, key: int, bus_id: int | None = None) -> EmulatedServo:
        tab = self._tables[self.models[key].name]
        s = EmulatedServo(key, bytearray(tab.factory), tab)
        s.put(tab.reg["id"], key if bus_id is None else bus_id)
        if bus_id is None and tab.model.name in self._baud_raw:
            s.put(tab.reg["baud_rate"], self._baud_raw[tab.model.name])
        # After power-on a servo holds where it is: goal = present position.
        pos, _, _ = self.plant.present(key)
        s.put(tab.goal, pos)
        s.put(tab.present_position, pos)
        return s

    def _factory_reset(self, s: EmulatedServo, keep: Sequence[str] = ()) -> None:
        """Factory settings but the registers ``keep`` (Protocol 2.0's option: the ID, and the baud
        rate); by default all of them: ID 1 and the factory baud rate (a brown-out's reset too)."""
        self._sync_plant()
        reg = s.control.reg
        kept = {name: s.get(reg[name]) for name in keep}
        fresh = self._fresh_servo(s.key, bus_id=kept.get("id", reg["id"].default))
        s.table[:] = fresh.table
        for name, value in kept.items():
            s.put(reg[name], value)
        s.registered = None
        self._by_id = None  # its ID may be 1 now
        self.plant.set_torque(s.key, False)
        self.plant.set_goal(s.key, s.get(s.control.goal), s.speed)
        self._enforce_alarms(s)

    def _advance(self, dt_s: float, busy: bool = True) -> None:
        """Advance the bus clock and the plant, and fire the faults and watchdogs that are due.

        ``busy`` time (bytes on the wire, return delays) also counts in the statistics.
        """
        self._clock_s += dt_s
        if busy:
            self._counts["bus_time_s"] += dt_s
        self._plant_dt += dt_s
        if self._clock_s > self._watchdog_due_s:
            self._bus_watchdog_fire()
        if not self._timed_faults:
            return
        for name, bit in ALARM_BITS:
            for key, onset in getattr(self.faults, name):
                s = self._servos[key]
                if self._clock_s >= onset and (name, onset) not in s.onsets_done:
                    s.onsets_done.add((name, onset))
                    s.alarm |= bit
                    self._enforce_alarms(s)
        for key, at in self.faults.reset_id:
            s = self._servos[key]
            if self._clock_s >= at and not s.reset_done:
                s.reset_done = True
                self._factory_reset(s)

    def _sync_plant(self) -> None:
        """Hand the plant the bus time it has not seen yet.

        Bus time is handed over lazily, just before the plant is read or commanded: a
        packet then costs one ``advance`` instead of three (catch-up, instruction,
        status), and the motion is the same (the plant is advanced by the same total).
        """
        if self._plant_dt:
            dt, self._plant_dt = self._plant_dt, 0.0
            self.plant.advance(dt)

    def _enforce_alarms(self, s: EmulatedServo) -> None:
        """What a held alarm does: it shows in the Hardware Error Status (X-series), drops the
        torque where the shutdown register asks, and lights the LED where the alarm LED asks."""
        tab = s.control
        alarm = self._alarm_bits(s)
        if tab.hardware_error is not None:
            s.put(tab.hardware_error, alarm)
        if alarm & s.get(tab.shutdown) and s.torque_on:
            self._sync_plant()
            s.table[tab.torque_at] = 0
            self.plant.set_torque(s.key, False)
        if tab.alarm_led is not None and tab.led is not None and alarm & s.get(tab.alarm_led):
            s.put(tab.led, 1)

    def _alarm_bits(self, s: EmulatedServo) -> int:
        volts = s.control.voltage_alarm  # the three voltages are one byte each
        if volts is None:
            return s.alarm
        t = s.table
        return s.alarm | (_VOLTAGE_BIT if not t[volts[0]] <= t[volts[2]] <= t[volts[1]] else 0)

    def _refresh(self, s: EmulatedServo) -> None:
        """The present registers from the plant (before every READ)."""
        self._sync_plant()
        pos, speed, load = self.plant.present(s.key)
        tab = s.control
        s.put(tab.present_position, pos)
        # signed counts only where the protocol has them (2.0): on Protocol 1.0 a plant's negative
        # value is a bug (a magnitude and its direction bit are due), raised, not stored as 0xFFxx
        signed = self._dialect.magnitude_mask is None
        for reg in tab.present_speeds:
            s.put(reg, speed, signed=signed)
        for reg in tab.present_loads:
            s.put(reg, load, signed=signed)
        if tab.moving is not None:
            s.table[tab.moving.address] = 1 if self._dialect.moving(speed) else 0
        if tab.registered is not None:
            s.table[tab.registered.address] = 1 if s.registered else 0

    def _hears(self, s: EmulatedServo) -> bool:
        if s.key in self._missing:
            return False
        return self.relayed or self._rate_heard(s)

    def _rate_heard(self, s: EmulatedServo) -> bool:
        """Whether the rate ``s``'s baud-rate register runs is the bus's, within 3 %."""
        rate = s.control.rates_bps[s.table[s.control.baud_at]]
        return rate is not None and abs(rate - self.baud) <= BAUD_TOLERANCE * self.baud

    def _listeners(self) -> list[EmulatedServo]:
        return [s for s in self._servos.values() if self._hears(s)]

    def _check_write(self, s: EmulatedServo, address: int, data: bytes) -> tuple[int, list[tuple[ServoRegister, int]]]:
        """Error of writing ``data`` at ``address`` (0: none), and the (register, value) writes."""
        d, tab = self._dialect, s.control
        end = address + len(data)
        if not data or end > len(s.table):
            return d.range_error, []
        locked = tab.lock is not None and s.get(tab.lock) == 1
        eeprom_locked = locked or (self.codec.torque_locks_eeprom and s.torque_on)
        writes: list[tuple[ServoRegister, int]] = []
        for reg in tab.registers_in(address, len(data)):
            if reg.address < address or reg.address + reg.size > end:
                return d.partial_error, []  # a register written only in part
            value = int.from_bytes(data[reg.address - address : reg.address - address + reg.size], "little")
            if not reg.writable or (reg.eeprom and eeprom_locked) or (locked and reg is tab.lock):
                return d.access_error, []
            if not reg.accepts(value):
                return d.value_error, []
            writes.append((reg, value))
        new = {r.name: v for r, v in writes}
        if "goal_position" in new:
            if self._bus_watchdog_triggered(s):  # issue 23: until it is cleared
                return d.range_error, []
            if tab.limits is not None:
                lo = new.get(tab.limits[0].name, s.get(tab.limits[0]))
                hi = new.get(tab.limits[1].name, s.get(tab.limits[1]))
                if not lo <= new["goal_position"] <= hi:
                    return d.limit_error, []
        return 0, writes

    def _apply(self, s: EmulatedServo, writes: list[tuple[ServoRegister, int]]) -> None:
        tab = s.control
        for reg, value in writes:
            s.put(reg, value)
        names = {r.name for r, _ in writes}
        speed = () if tab.speed is None else (tab.speed.name,)
        if "id" in names:
            self._by_id = None
        if names & {"torque_enable", "goal_position", *speed}:
            self._sync_plant()
        if "torque_enable" in names:
            self.plant.set_torque(s.key, s.torque_on)
        if "goal_position" in names:
            self._log_goal(s, s.get(tab.goal))
        if names & {"goal_position", *speed}:
            self.plant.set_goal(s.key, s.get(tab.goal), s.speed)
        self._enforce_alarms(s)

    def _write(self, s: EmulatedServo, address: int, data: bytes) -> int:
        goal = s.control.goal
        if address == goal.address and len(data) == goal.size:  # every tick's SYNC_WRITE: a fast path
            value = int.from_bytes(data, "little")
            if goal.accepts(value) and not self._bus_watchdog_triggered(s):
                limits = s.control.limits
                if limits is not None and not s.get(limits[0]) <= value <= s.get(limits[1]):
                    return self._dialect.limit_error
                # the same as _check_write + _apply for this one register (a goal changes no alarm)
                s.table[address : address + goal.size] = data
                if self._goal_log is not None:
                    self._log_goal(s, value)
                self._sync_plant()
                self.plant.set_goal(s.key, value, s.speed)
                return 0
        error, writes = self._check_write(s, address, data)
        if not error:
            self._apply(s, writes)
        return error

    def _read(self, s: EmulatedServo, address: int, length: int) -> tuple[int, bytes]:
        """(error, data) of a READ of ``length`` bytes at ``address``."""
        self._refresh(s)
        pad = self._dialect.read_pad_max
        if address + length > len(s.table) or not (length or pad):
            # Beyond the table (Protocol 1.0): zeros, so a client always gets the length it asked
            # for (as far as one status packet can hold).
            data = bytes(s.table[address : address + length]) if pad else b""
            return self._dialect.range_error, data.ljust(min(length, pad), b"\x00")
        return 0, bytes(s.table[address : address + length])

    def _execute(self, s: EmulatedServo, pkt: Instruction) -> tuple[int, bytes] | None:
        """Run one unicast or broadcast instruction on ``s``; (error byte, params) to answer."""
        code, params, d = pkt.instruction, pkt.params, self._dialect
        w = d.address_bytes
        if code == PING:
            if params:
                return d.params_error, b""
            return 0, self._ping_params(s)
        if code == READ:
            if len(params) != 2 * w:
                return d.params_error, b""
            return self._read(s, d.address(params), d.address(params, w))
        if code in (WRITE, REG_WRITE):
            if len(params) < w + 1:
                return d.params_error, b""
            address, data = d.address(params), bytes(params[w:])
            if code == WRITE:
                return self._write(s, address, data), b""
            error, _ = self._check_write(s, address, data)
            if not error:
                s.registered = (address, data)
            return error, b""
        if code == ACTION:
            if s.registered is None:
                return d.instruction_error, b""
            address, data = s.registered
            s.registered = None
            return self._write(s, address, data), b""
        if code == RESET:  # the reset itself happens after the answer (see _run_on)
            keeps = d.reset_keeps
            if keeps is not None and (len(params) != 1 or params[0] not in keeps):
                # an option the e-manual does not list: refused, nothing reset (it says no more)
                return d.params_error, b""
            return 0, b""
        return d.instruction_error, b""

    def _ping_params(self, s: EmulatedServo) -> bytes:
        """A PING's status parameters: as many of the model number (2 bytes) and the firmware
        (1 byte) as the protocol's PING status carries (Protocol 1.0: none)."""
        n = self.codec.ping_status_params
        if not n:
            return b""
        reg = s.control.reg
        return (s.get(reg["model_number"]).to_bytes(2, "little") + bytes((s.get(reg["firmware"]),)))[:n]

    def _answers(self, s: EmulatedServo, instruction: int) -> bool:
        level = s.table[s.control.level_at]  # e-manual: 0 PING only, 1 + READ (and SYNC_READ), 2 all
        sync_read = self._dialect.sync_read
        reads = instruction == READ or (sync_read is not None and instruction == sync_read)
        return instruction == PING or level == 2 or (level == 1 and reads)

    def _handle_packet(self, pkt: Instruction) -> list[Replies]:
        """The statuses one instruction draws, in order; each a list of the servos answering at once."""
        if pkt.servo_id != BROADCAST_ID:  # the common case: find the addressee first
            if self._by_id is None:  # rebuilt after an ID changed (a WRITE of the ID, a reset)
                self._by_id = {}
                for s in self._servos.values():
                    self._by_id.setdefault(s.bus_id, []).append(s)
            targets = [s for s in self._by_id.get(pkt.servo_id, ()) if self._hears(s)]
            replies = self._run_on(targets, pkt)
            return [replies] if replies else []
        d, params, w = self._dialect, pkt.params, self._dialect.address_bytes
        if pkt.instruction == SYNC_WRITE:
            if len(params) >= 2 * w:
                address, n = d.address(params), d.address(params, w)
                body = params[2 * w :]
                if n and len(body) % (n + 1) == 0:
                    chunks = {body[i]: bytes(body[i + 1 : i + 1 + n]) for i in range(0, len(body), n + 1)}
                    for s in self._listeners():
                        if s.bus_id in chunks:
                            self._write(s, address, chunks[s.bus_id])
            return []
        if d.sync_read is not None and pkt.instruction == d.sync_read:
            return self._sync_read(d.sync_read, params)
        if pkt.instruction == PING and d.broadcast_ping:  # every servo answers, in ID order
            listeners = sorted(self._listeners(), key=lambda s: s.bus_id)
            return [[(s, *r)] for s in listeners if (r := self._execute(s, pkt)) is not None]
        self._run_on(self._listeners(), pkt)  # broadcast WRITE, ACTION, ...: no answer
        return []

    def _sync_read(self, instruction: int, params: bytes) -> list[Replies]:
        """A SYNC_READ's statuses: each servo named, in the order named, that hears and answers it."""
        d = self._dialect
        w = d.address_bytes
        if len(params) < 2 * w + 1:
            return []
        address, n = d.address(params), d.address(params, w)
        by_id = {s.bus_id: s for s in self._listeners()}
        out: list[Replies] = []
        for sid in params[2 * w :]:
            servo = by_id.get(sid)
            if servo is not None and self._answers(servo, instruction):
                out.append([(servo, *self._read(servo, address, n))])
        return out

    def _run_on(self, targets: list[EmulatedServo], pkt: Instruction) -> Replies:
        replies = []
        for s in targets:
            result = self._execute(s, pkt)
            if result is not None and pkt.servo_id != BROADCAST_ID and self._answers(s, pkt.instruction):
                replies.append((s, *result))
            if pkt.instruction == RESET and result is not None and not result[0]:
                keeps = self._dialect.reset_keeps
                self._factory_reset(s, () if keeps is None else keeps[pkt.params[0]])
        return replies

    def _answer(self, pkt: Instruction) -> list[tuple[float, bytes, float]]:
        """The statuses an instruction calls for: one group a status (a SYNC_READ's or a broadcast
        PING's answer in turn), each timed and faulted; every servo that heard it restarts its
        Bus Watchdog (issue 23)."""
        groups = self._handle_packet(pkt)
        if self._watchdogs:
            self._bus_watchdog_heard()
        out: list[tuple[float, bytes, float]] = []
        for group in groups:
            addressed = pkt.servo_id if pkt.servo_id != BROADCAST_ID else group[0][0].bus_id
            out += self._status(group, addressed)
        return out

    def _answer_bad_frame(self, bad: BadFrame) -> list[tuple[float, bytes, float]]:
        """A bad checksum or CRC: its error status, where :attr:`answer_bad_checksum` and a servo was addressed."""
        if not self.answer_bad_checksum or bad.servo_id == BROADCAST_ID:
            return []
        hit: Replies = [
            (s, self._dialect.checksum_error, b"")
            for s in self._servos.values()
            if self._hears(s) and s.bus_id == bad.servo_id and self._answers(s, bad.code)
        ]
        return self._status(hit, bad.servo_id) if hit else []

    def _status(self, replies: Replies, addressed_id: int) -> list[tuple[float, bytes, float]]:
        """Build, time and fault one status (several servos at once collide): [(wall due or 0, bytes, bus time)]."""
        errors = [self._dialect.status_error(err, self._alarm_bits(s)) for s, err, _ in replies]
        packets = [self.codec.status_packet(addressed_id, e, params) for e, (_, _, params) in zip(errors, replies)]
        delay_raw = min(s.table[s.control.delay_at] for s, _, _ in replies)  # one byte
        data = packets[0]
        count = self._counts
        if len(packets) > 1:  # several servos answer at once: the bytes collide on the wired-AND line
            out = bytearray(b"\xff" * max(len(p) for p in packets))
            for p in packets:
                for i, b in enumerate(p):
                    out[i] &= b
            data = bytes(out)
            count["collisions"] += 1
        error = reduce(lambda a, b: a & b, errors)  # the error byte, as it collided
        # One draw of each kind per status, always in this order, so runs repeat.
        u_drop, u_late, u_corrupt = self._rng.random(3) if self._random_faults else (1.0, 1.0, 1.0)
        if u_drop < self.faults.drop:
            count["dropped"] += 1
            return []
        self._advance(status_time_s(len(data), self.baud, delay_raw))
        count["packets_out"] += 1
        count["bytes_out"] += len(data)
        count["error_statuses"] += 1 if error else 0
        if u_corrupt < self.faults.corrupt:
            i = int(self._rng.integers(len(data)))
            mask = int(self._rng.integers(1, 256))
            data = data[:i] + bytes((data[i] ^ mask,)) + data[i + 1 :]
            count["corrupted"] += 1
        due = 0.0
        if u_late < self.faults.late:
            due = time.monotonic() + self.faults.late_s
            count["late"] += 1
        return [(due, data, self._clock_s)]

    def _fast_read(self, data: bytes) -> list[tuple[float, bytes, float]] | None:
        """``data`` when it is one READ of one servo that hears and answers it, on a bus without
        random faults (every control tick's READs, where the codec has a fast path: Protocol 1.0):
        its status as :meth:`_handle` gives it, the same counts, bus time and alarms, without the
        parser and the general dispatch; None for anything else (then :meth:`_handle` takes it).
        ``tests/test_bus_fast_paths.py`` compares the two on every READ the control table allows."""
        if self._random_faults or self._by_id is None:
            return None
        read = self._dialect.exact_read(data)
        if read is None:
            return None
        servo_id, address, length = read
        targets = self._by_id.get(servo_id, ())
        if len(targets) != 1:
            return None
        s = targets[0]
        if not 0 < length <= len(s.table) - address:
            return None
        if not self._hears(s) or not s.table[s.control.level_at]:
            return None  # status return level 0: no status (the general path counts it)
        count = self._counts
        count["bytes_in"] += len(data)
        count["packets_in"] += 1
        self._advance(packet_time_s(len(data), self.baud))
        self._refresh(s)
        error = self._dialect.status_error(0, self._alarm_bits(s))
        frame = self.codec.status_packet(servo_id, error, s.table[address : address + length])
        self._advance(status_time_s(len(frame), self.baud, s.table[s.control.delay_at]))
        count["packets_out"] += 1
        count["bytes_out"] += len(frame)
        count["error_statuses"] += 1 if error else 0
        if self._watchdogs:
            self._bus_watchdog_heard()
        return [(0.0, frame, self._clock_s)]

    # --- Bus Watchdog (issue 23) ---------------------------------------------------------------
    # X-series Bus Watchdog (98, 1 byte, 20 ms a unit; e-manual): with the torque on, a servo
    # that hears no instruction packet for its value x 20 ms stops where it is (its goal becomes
    # its present position), the register reads -1, and a goal written is refused (data range
    # error) until 0 is written. Timed on the bus clock: idle time counts (``idle``; in realtime
    # mode the silence on the line, once the next bytes come). Only models with the register have one.
    def _bus_watchdog_heard(self) -> None:
        """An instruction packet was heard: the armed watchdogs' next deadline from now."""
        windows = [
            s.table[at] * BUS_WATCHDOG_UNIT_S
            for s in self._listeners()
            if (at := s.control.watchdog_at) is not None and s.torque_on
        ]
        armed = [w for w in windows if 0 < w <= BUS_WATCHDOG_MAX * BUS_WATCHDOG_UNIT_S]
        self._watchdog_due_s = self._clock_s + min(armed) if armed else math.inf
        self._watchdog_heard_s = self._clock_s

    def _bus_watchdog_triggered(self, s: EmulatedServo) -> bool:
        at = s.control.watchdog_at
        return at is not None and s.table[at] == BUS_WATCHDOG_ERROR

    def _bus_watchdog_fire(self) -> None:
        """Stop every armed servo whose window has passed since the last instruction heard."""
        silent_s = self._clock_s - self._watchdog_heard_s
        later = math.inf
        for s in self._servos.values():
            at = s.control.watchdog_at
            if at is None or not s.torque_on:
                continue
            raw = s.table[at]
            if not 0 < raw <= BUS_WATCHDOG_MAX:
                continue
            if silent_s <= raw * BUS_WATCHDOG_UNIT_S:
                later = min(later, self._watchdog_heard_s + raw * BUS_WATCHDOG_UNIT_S)
                continue
            self._refresh(s)
            s.table[at] = BUS_WATCHDOG_ERROR  # -1: Bus Watchdog Error
            pos = s.get(s.control.present_position)
            s.put(s.control.goal, pos)
            self.plant.set_goal(s.key, pos, s.speed)
        self._watchdog_due_s = later

    def _handle(self, events: Iterable[Event]) -> list[tuple[float, bytes, float]]:
        """The parser's events in stream order, on either protocol: each one's bus time, counted,
        and the statuses they call for, [(wall due or 0, bytes, bus time)]."""
        out: list[tuple[float, bytes, float]] = []
        count = self._counts
        for ev in events:
            if isinstance(ev, Discarded):
                count["bytes_in"] += len(ev.data)
                count["garbage_bytes"] += len(ev.data)
                self._advance(packet_time_s(len(ev.data), self.baud))
                continue
            n = len(ev.raw) if isinstance(ev, BadFrame) else ev.size
            count["bytes_in"] += n
            self._advance(packet_time_s(n, self.baud))
            if isinstance(ev, BadFrame):
                count["checksum_errors"] += 1
                out += self._answer_bad_frame(ev)
            elif isinstance(ev, Instruction):
                count["packets_in"] += 1
                out += self._answer(ev)
            # a Status is another device's (an echo, on Protocol 2.0): bus time only
        return out

    # -- the thread --
    def _run(self, fds: tuple[int, int, int, int]) -> None:
        master, _, wake_r, _ = fds
        if self.realtime:
            precise_sleeps()
        last_rx = got = seen = time.monotonic()  # bytes last seen, and read
        poll_until = 0.0  # after a status, with poll_s: the pty is polled until then
        try:
            while not self._stopping.is_set():
                now = time.monotonic()
                deadlines = [due for due, _ in self._late]
                if self._parser.pending:
                    deadlines.append(last_rx + RX_IDLE_FLUSH_S)
                timeout = max(0.0, min(deadlines) - now) if deadlines else None
                self._taking = now < poll_until  # bytes being taken: idle() waits for them (_settle)
                data = poll_read(master, min([poll_until, *deadlines])) if now < poll_until else b""
                if not data:
                    readable, _, _ = select.select([master, wake_r], [], [], 0.0 if now < poll_until else timeout)
                    if wake_r in readable:
                        os.read(wake_r, 64)
                    if master in readable:
                        self._taking = True
                        seen = time.monotonic()  # the bytes were there when select said so
                        try:
                            data = os.read(master, 4096)
                        except BlockingIOError:
                            pass
                else:
                    seen = time.monotonic()
                out: list[tuple[float, bytes, float]] = []
                if data:
                    last_rx, got = seen, time.monotonic()
                    with self._lock:
                        if self.line_baud:
                            self.baud = line_rate_bps(fds[1], self.baud)
                        self._catch_up(last_rx - self._hop_s[0])
                        fast = None if self._parser.pending else self._fast_read(data)
                        out = fast if fast is not None else self._handle(self._parser.feed(data))
                elif self._parser.pending and time.monotonic() - last_rx >= RX_IDLE_FLUSH_S:
                    with self._lock:
                        out = self._handle(self._parser.flush())
                built = time.monotonic()
                for due, data, bus_time in out:
                    if due:
                        self._late.append((due, data))
                    else:
                        due = self._due(bus_time, built) - self._hop_s[1]  # it reaches the client at its due time
                        wait_until(due)
                        left = time.monotonic()
                        if self.line_baud and line_rate_bps(fds[1], self.baud) != self.baud:
                            # the client changed its rate meanwhile (it gave up on this reply): at its
                            # new rate the servo's bytes are noise it cannot decode, as on a real wire,
                            # never a late answer to its next packet
                            continue
                        self._send(master, data)
                        self._record(built - got, left - due)
                self._taking = False  # what was read is the bus's now, and its answers are sent
                if out and self.poll_s:
                    poll_until = time.monotonic() + self.poll_s
                now = time.monotonic()
                for item in [x for x in self._late if x[0] <= now]:
                    self._late.remove(item)
                    self._send(master, item[1])
        except BaseException as exc:  # handed to stop(), which re-raises it
            self._error = exc
        finally:
            self._taking = False  # a thread that died takes nothing more: idle() need not wait for it

    def _catch_up(self, wall_s: float | None = None) -> None:
        """In realtime mode, count the wall time since the bus clock last moved as idle, up to
        ``wall_s`` (default now): the bytes read then were on the wire since then."""
        if self.realtime:
            wall0, clock0 = self._wall_origin
            lag = ((time.monotonic() if wall_s is None else wall_s) - wall0) - (self._clock_s - clock0)
            if lag > 0:
                self._advance(lag, busy=False)

    def _due(self, bus_time_s: float, built: float) -> float:
        """Wall time at which a status complete at ``bus_time_s`` reaches the client.

        In realtime mode: when the wall clock reaches the bus time at which its last
        byte has crossed the wire, plus the adapter's latency; otherwise as soon as it
        is built, plus the latency.
        """
        if not self.realtime:
            return built + self.latency_s
        wall0, clock0 = self._wall_origin
        return wall0 + (bus_time_s - clock0) + self.latency_s

    def _record(self, processing_s: float, lateness_s: float) -> None:
        with self._lock:
            for samples, x in ((self._processing, processing_s), (self._lateness, lateness_s)):
                samples.append(x)
                if len(samples) > TIMING_SAMPLES:
                    del samples[: len(samples) - TIMING_SAMPLES]

    def _send(self, master: int, data: bytes) -> None:
        while data:
            try:
                data = data[os.write(master, data) :]
            except BlockingIOError:
                _, writable, _ = select.select([], [master], [], WRITE_WAIT_S)
                if not writable:
                    return  # nobody reads the port: the status is lost, as on a real bus


class EmulatorClock:
    """The emulator's bus clock as the runner's clock: waiting lets bus time (and the
    twin's physics) pass, so a run's timing is the timing model's, not the CPU's."""

    def __init__(self, emulator: Emulator) -> None:
        self.emulator = emulator

    def now(self) -> float:
        return float(self.emulator.time_s)

    def sleep_until(self, t: float) -> None:
        dt = t - self.now()
        if dt > 0:
            self.emulator.idle(dt)


def robot_emulator(robot: Any, *, plant: Plant | None = None, **kw: Any) -> Emulator:
    """The emulator of a robot's servos: their IDs and models, the protocol those speak, each in
    its own units, their baud-rate registers set to the bus's (``set_baud``); ``kw`` as
    :class:`Emulator`'s."""
    models = {int(sid): robot.servo_models[j] for (_i, j), sid in np.ndenumerate(robot.servo_id)}
    return Emulator(models, codec=codec_for(robot), plant=plant, set_baud=True, **kw)


__all__ = [
    "DEFAULT_BAUD_BPS",
    "FAULT_KEYS",
    "LATE_DELAY_S",
    "MAX_POLL_S",
    "PTY_HOP_CAP_S",
    "TIMING_SAMPLES",
    "BusStats",
    "Emulator",
    "EmulatorClock",
    "EmulatorTiming",
    "FaultSpec",
    "KinematicPlant",
    "ModelPlant",
    "Plant",
    "line_rate_bps",
    "parse_faults",
    "robot_emulator",
]
