"""The bus's fast paths give what the general code gives (issue 16).

Every control tick goes through a few shortcuts, each taken to cut the host's time per
transaction: the emulator answers a plain READ without its parser and dispatch, the driver
checks a whole status without its parser, converts ticks and loads without numpy, and builds
the SYNC_WRITE of the goals in one pass. Each is compared here with the general code it
stands for, on every case where the shortcut applies, and on the cases where it must not.
"""

import math
import os
import threading
import time
import tty

import numpy as np
import pytest

from hexcpg import servo_units as su
from hexcpg.errors import ParameterError
from hexcpg.hardware import protocol1 as p1
from hexcpg.hardware.driver import REPLY_SPIN_WINDOW_S, DynamixelBus
from hexcpg.hardware.emulator import Emulator, KinematicPlant
from hexcpg.hardware.frames import Instruction
from hexcpg.hardware.protocol1 import ERROR_BIT
from hexcpg.robot import load_robot
from hexcpg.servo_units import FeedbackUnits, ServoMap
from hexcpg.servos import servo_model

ROBOT = load_robot()
AX12A = servo_model("AX-12A")  # every joint of the thesis robot
IDS = ROBOT.servo_id.ravel().tolist()
TABLE = 50  # the AX-12A control table's bytes (addresses 0..49)


def _emulator(faults=None) -> Emulator:
    emu = Emulator(ids=IDS, faults=faults, plant=KinematicPlant(IDS))
    emu._handle(emu._parser.feed(p1.ping_packet(IDS[0])))  # the general path builds the ID index
    return emu


def _general(emu: Emulator, packet: bytes):
    return emu._handle(emu._parser.feed(packet))


def _state(emu: Emulator):
    return dict(emu._counts), emu._clock_s, {k: bytes(s.table) for k, s in emu._servos.items()}


def _same_moves(a: Emulator, b: Emulator, packets) -> None:
    for packet in packets:
        _general(a, packet)
        _general(b, packet)


@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
def test_the_emulators_read_fast_path_answers_as_the_general_path_does():
    fast, slow = _emulator(), _emulator()
    # some state a READ can see: a servo moving, one with an overload alarm, one whose
    # voltage is out of its limits, one with a return delay, one answering PINGs only
    moves = [
        p1.sync_write_packet(30, 2, {IDS[0]: (700).to_bytes(2, "little"), IDS[1]: (300).to_bytes(2, "little")}),
        p1.write_packet(IDS[3], 5, [7]),  # return delay 14 us
        p1.write_packet(IDS[4], 12, [150]),  # min voltage 15 V, above the present 12 V
        p1.write_packet(IDS[5], 16, [0]),  # status return level 0
    ]
    _same_moves(fast, slow, moves)
    for emu in (fast, slow):
        emu._servos[IDS[2]].alarm |= ERROR_BIT["overload"]
    taken = 0
    for servo_id in IDS[:6] + [99]:  # 99: no servo has it
        for address in range(TABLE):
            for length in range(1, TABLE - address + 1):
                packet = p1.read_packet(servo_id, address, length)
                out = fast._fast_read(packet)
                if out is None:
                    out = _general(fast, packet)
                else:
                    taken += 1
                assert out == _general(slow, packet), (servo_id, address, length)
                assert _state(fast) == _state(slow)
    # every READ of a servo that answers took the fast path (five servos; the sixth
    # answers PINGs only, and 99 is nobody)
    assert taken == 5 * TABLE * (TABLE + 1) // 2


@pytest.mark.parametrize(
    "packet",
    [
        p1.read_packet(1, 36, 2)[:-1] + b"\x00",  # a bad checksum
        p1.read_packet(p1.BROADCAST_ID, 36, 2),  # broadcast: nobody answers
        p1.read_packet(1, 36, 0),  # a zero length
        p1.read_packet(1, 45, 10),  # past the table's end: the range error bit
        p1.read_packet(1, 36, 2) + p1.read_packet(2, 36, 2),  # two packets in one read
        p1.ping_packet(1),
        p1.write_packet(1, 25, [1]),
    ],
)
def test_the_fast_path_leaves_everything_else_to_the_general_path(packet):
    assert _emulator()._fast_read(packet) is None


def test_the_fast_path_is_off_where_random_faults_draw_per_status():
    emu = _emulator(faults="corrupt=0.5")
    assert emu._fast_read(p1.read_packet(IDS[0], 36, 2)) is None


def test_exact_status_takes_only_the_status_asked_for():
    status = p1.status_packet(7, 0, b"\x12\x02")
    got = p1.exact_status(status, 7, 2)
    assert got == p1.PacketParser(statuses=True).feed(status)[0] and got.size == len(status)
    assert p1.exact_status(status, 8, 2) is None  # another servo's
    assert p1.exact_status(status, 7, 3) is None  # another length
    assert p1.exact_status(status[:-1] + bytes([status[-1] ^ 1]), 7, 2) is None  # its checksum
    assert p1.exact_status(status + status, 7, 2) is None  # more than one status
    assert p1.exact_status(p1.status_packet(7, 32, b"\x12\x02"), 7, 2).error == 32  # an error byte


def test_sync_write_words_builds_the_sync_write_packet():
    rng = np.random.default_rng(0)
    for _ in range(50):
        words = rng.integers(0, 1024, len(IDS)).tolist()
        want = p1.sync_write_packet(30, 2, {i: w.to_bytes(2, "little") for i, w in zip(IDS, words)})
        assert p1.sync_write_words(30, IDS, words) == want
    with pytest.raises(ParameterError, match="servo_id"):
        p1.sync_write_words(30, [254], [0])
    with pytest.raises(ParameterError, match="word"):
        p1.sync_write_words(30, [1], [65536])
    with pytest.raises(ParameterError, match="one value for each"):
        p1.sync_write_words(30, [1, 2], [0])


def test_the_scalar_conversions_are_the_array_ones():
    """The bus's per-read conversions (ServoMap's scalars) and the twin's READ answers
    (FeedbackUnits: one joint's speed and load encoded in plain floats) equal the units module's
    array functions of the joint's model, at the clamps and at ties (k + 0.5 steps, which both
    round to even) too."""
    m = ServoMap.of(ROBOT)
    rng = np.random.default_rng(1)
    for _ in range(200):
        q = rng.uniform(-3.5, 3.5, m.zero.shape)  # beyond the limits too: both clamp
        pure = su.rad_to_ticks(AX12A, q, m.zero, m.direction, m.lower, m.upper)
        assert np.array_equal(pure, m.to_ticks(q))
    with pytest.raises(ParameterError, match="q"):
        m.to_ticks(np.full(m.zero.shape, np.nan))
    for tick in (0, 1, 511, 512, 513, 1023):
        for i, j in ((0, 0), (3, 2), (5, 3)):
            want = float(su.ticks_to_rad(AX12A, tick, m.zero[i, j], int(m.direction[i, j])))
            assert m.tick_to_rad(i, j, tick) == want
    for raw in range(2048):  # every count, either sign
        want = float(m.direction[0, 0] * su.load_to_nm(AX12A, raw))
        assert m.count_to_nm(0, 0, p1.signed_magnitude(raw)) == want
    with pytest.raises(ParameterError):
        m.tick_to_rad(0, 0, 1024)
    with pytest.raises(ParameterError):
        p1.signed_magnitude(2048)
    units = FeedbackUnits.of(AX12A)
    unit, load_unit = su.speed_rad_s_per_count(AX12A), su.load_nm_per_count(AX12A)
    ties = [k * u for k in (0.5, 1.5, 2.5, 1022.5, 1023.5) for u in (unit, -unit)]
    for q in [*rng.uniform(-4.0, 4.0, 300), -3.0, 3.0, 0.0, *ties]:
        for i, j, lo, hi in ((0, 0, -2.6, 2.6), (3, 1, -1.5, 2.0), (5, 3, -3.0, 1.0)):
            want = int(su.rad_to_ticks(AX12A, q, m.zero[i, j], m.direction[i, j], lo, hi))
            assert m.rad_to_tick(i, j, float(q), lo, hi) == want
        assert units.speed_count(float(q)) == int(su.rad_s_to_present_speed(AX12A, q))
        torque = float(q) * load_unit / unit  # the same ties, in N m
        assert units.load_count(torque) == int(su.nm_to_load(AX12A, torque))
    for bad in (math.nan, math.inf):
        with pytest.raises(ParameterError):
            m.rad_to_tick(0, 0, bad, -2.6, 2.6)
        with pytest.raises(ParameterError):
            units.load_count(bad)


class _SlowServo:
    """A pty that answers each READ with a status ``delay_s`` later (a thread, on the wall clock)."""

    def __init__(self, delay_s: float):
        self.master, slave = os.openpty()
        tty.setraw(slave)
        self.device, self.delay_s = os.ttyname(slave), delay_s
        self._slave = slave
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        parser = p1.PacketParser(statuses=False)
        while True:
            try:
                data = os.read(self.master, 256)
            except OSError:
                return
            for ev in parser.feed(data):
                if isinstance(ev, Instruction) and ev.instruction == p1.READ:
                    time.sleep(self.delay_s)
                    os.write(self.master, p1.status_packet(ev.servo_id, 0, bytes(ev.params[1])))


def test_a_status_later_than_the_spin_window_is_still_read():
    """The driver polls only around when it expects the status; one that comes well after
    (a slower adapter than the bus has seen) is still taken, from the sleep that follows."""
    delay = 5 * REPLY_SPIN_WINDOW_S
    servo = _SlowServo(delay)
    bus = DynamixelBus(servo.device, ROBOT, latency_ms=150.0)  # 302 ms: no retry for a stall of this process
    m = ServoMap.of(ROBOT)
    at_tick_0 = float(su.ticks_to_rad(AX12A, 0, m.zero[0, 0], m.direction[0, 0]))  # the status's zero bytes
    try:
        for _ in range(3):
            assert bus.read_position(0, 0) == at_tick_0
        assert bus.errors == 0  # not one read timed out and was tried again
    finally:
        bus.close()
