"""The AX-12A bus emulator, driven through the real dynamixel_sdk over a pty.

Nothing of the SDK is mocked: PortHandler opens the emulator's pty with pyserial and
PacketHandler(1.0) speaks bytes to it.

The SDK's status timeout is wall-clock time, 2 x LATENCY_TIMER + 2 ms (34 ms by
default), and on a loaded machine the emulator thread is sometimes not scheduled within
34 ms. So the tests raise the SDK's LATENCY_TIMER setting (its allowance for the USB
adapter's latency; a module constant, no method is replaced) for calls that must
succeed, and put it back to the default for calls expected to get no answer, which
then cost 34 ms each.
"""

import math
import os
import threading
import time
from contextlib import contextmanager, nullcontext

import dynamixel_sdk as sdk
import pytest
from sdk_helpers import expect_silence

from hexcpg.errors import ParameterError
from hexcpg.hardware import protocol1 as p1
from hexcpg.hardware.bus_errors import OverloadError
from hexcpg.hardware.emulator import (
    FAULT_KEYS,
    Emulator,
    FaultSpec,
    KinematicPlant,
    Plant,
    parse_faults,
)
from hexcpg.hardware.wire_time import packet_time_s, status_time_s
from hexcpg.servo_units import goal_speed_to_rad_s, load_to_nm
from hexcpg.servos import servo_model

# the emulator runs on its own bus clock (the SDK patient, tests/sdk_helpers.py): these run in the parallel part,
# but for the few marked wallclock (a real-time emulator, a status late by wall time): those run alone, after it
pytestmark = pytest.mark.usefixtures("patient_sdk")

AX12A = servo_model("AX-12A")  # the catalogue's: its control table and units
REG = {r.name: r for r in AX12A.registers}

BAUD = 1_000_000
DELAY_RAW = REG["return_delay_time"].default  # 250 -> 500 us
ROBOT_IDS = list(range(1, 25))
A = {name: REG[name].address for name in REG}


@contextmanager
def sdk_bus(**kwargs):
    """(emulator, PortHandler, PacketHandler) with the port open; all closed after."""
    with Emulator(**kwargs) as emu:
        port = sdk.PortHandler(emu.device)
        assert port.openPort()
        try:
            yield emu, port, sdk.PacketHandler(1.0)
        finally:
            port.closePort()


def sync(port, ph):
    """A round trip, so that every packet sent before it has been served."""
    _, result, _ = ph.ping(port, 1)
    assert result == sdk.COMM_SUCCESS


# --- basics --------------------------------------------------------------------------------
def test_ping_all_24_robot_ids():
    with sdk_bus() as (emu, port, ph):
        assert emu.ids == tuple(ROBOT_IDS)
        for i in ROBOT_IDS:
            model, result, error = ph.ping(port, i)
            assert (model, result, error) == (12, sdk.COMM_SUCCESS, 0), i
        with expect_silence():
            _, result, _ = ph.ping(port, 25)
        assert result == sdk.COMM_RX_TIMEOUT


def test_read_and_write_1_and_2_byte_registers():
    with sdk_bus() as (emu, port, ph):
        assert ph.write1ByteTxRx(port, 5, A["led"], 1) == (sdk.COMM_SUCCESS, 0)
        assert ph.read1ByteTxRx(port, 5, A["led"]) == (1, sdk.COMM_SUCCESS, 0)
        assert ph.write2ByteTxRx(port, 5, A["moving_speed"], 700) == (sdk.COMM_SUCCESS, 0)
        assert ph.read2ByteTxRx(port, 5, A["moving_speed"]) == (700, sdk.COMM_SUCCESS, 0)
        assert ph.read2ByteTxRx(port, 6, A["moving_speed"]) == (0, sdk.COMM_SUCCESS, 0)
        assert ph.read1ByteTxRx(port, 5, A["return_delay_time"]) == (250, sdk.COMM_SUCCESS, 0)
        assert emu.register(5, "moving_speed") == 700


def test_refused_writes_set_error_bits_and_change_nothing():
    with sdk_bus(ids=[3]) as (emu, port, ph):
        # read-only register
        assert ph.write2ByteTxRx(port, 3, A["present_position"], 100) == (sdk.COMM_SUCCESS, 0x08)
        assert ph.read2ByteTxRx(port, 3, A["present_position"]) == (512, sdk.COMM_SUCCESS, 0)
        # value out of range
        assert ph.write1ByteTxRx(port, 3, A["status_return_level"], 3) == (sdk.COMM_SUCCESS, 0x08)
        # half of a 2-byte register
        assert ph.write1ByteTxRx(port, 3, A["goal_position"] + 1, 1) == (sdk.COMM_SUCCESS, 0x08)
        # goal outside the angle limits
        assert ph.write2ByteTxRx(port, 3, A["ccw_angle_limit"], 600) == (sdk.COMM_SUCCESS, 0)
        assert ph.write2ByteTxRx(port, 3, A["goal_position"], 700) == (sdk.COMM_SUCCESS, 0x02)
        assert ph.read2ByteTxRx(port, 3, A["goal_position"]) == (512, sdk.COMM_SUCCESS, 0)
        # locked EEPROM refuses writes; RAM still takes them
        assert ph.write1ByteTxRx(port, 3, A["lock"], 1) == (sdk.COMM_SUCCESS, 0)
        assert ph.write1ByteTxRx(port, 3, A["return_delay_time"], 0) == (sdk.COMM_SUCCESS, 0x08)
        assert ph.write1ByteTxRx(port, 3, A["lock"], 0) == (sdk.COMM_SUCCESS, 0x08)
        assert ph.write1ByteTxRx(port, 3, A["led"], 1) == (sdk.COMM_SUCCESS, 0)
        # an instruction the AX-12A does not know
        _, result, error = ph.txRxPacket(port, [0, 0, 3, 2, 0x42, 0])
        assert (result, error) == (sdk.COMM_SUCCESS, 0x40)
        assert emu.stats().error_statuses == 7


def test_id_change_takes_effect_at_once():
    with sdk_bus(ids=[3, 4]) as (emu, port, ph):
        assert ph.write1ByteTxRx(port, 3, A["id"], 9) == (sdk.COMM_SUCCESS, 0)
        assert ph.ping(port, 9)[1] == sdk.COMM_SUCCESS
        with expect_silence():
            assert ph.ping(port, 3)[1] == sdk.COMM_RX_TIMEOUT
        assert emu.bus_id(3) == 9


def test_sync_write_moves_all_24_at_the_moving_speed_in_bus_time():
    speed_raw, step = 500, 100
    ticks_per_s = float(goal_speed_to_rad_s(AX12A, speed_raw)) / AX12A.rad_per_tick  # 1137 ticks/s
    move_s = step / ticks_per_s  # 88 ms, about 6 sweeps of 24 reads
    read_s = packet_time_s(8, BAUD) + status_time_s(8, BAUD, DELAY_RAW)
    with sdk_bus() as (emu, port, ph):
        torque = sdk.GroupSyncWrite(port, ph, A["torque_enable"], 1)
        for i in ROBOT_IDS:
            assert torque.addParam(i, [1])
        assert torque.txPacket() == sdk.COMM_SUCCESS
        sync(port, ph)
        goals = {i: 512 + (step if i % 2 else -step) for i in ROBOT_IDS}
        move = sdk.GroupSyncWrite(port, ph, A["goal_position"], 4)
        for i, g in goals.items():
            assert move.addParam(i, [g & 0xFF, g >> 8, speed_raw & 0xFF, speed_raw >> 8])
        t_sent = emu.time_s + packet_time_s(8 + 5 * len(ROBOT_IDS), BAUD)  # motion starts here
        assert move.txPacket() == sdk.COMM_SUCCESS
        done: dict[int, float] = {}
        for _ in range(100):
            for i in ROBOT_IDS:
                pos, result, error = ph.read2ByteTxRx(port, i, A["present_position"])
                assert (result, error) == (sdk.COMM_SUCCESS, 0)
                t_sample = emu.time_s - status_time_s(8, BAUD, DELAY_RAW)  # read before answering
                travelled = min(step, ticks_per_s * (t_sample - t_sent))
                expected = 512 + math.copysign(travelled, goals[i] - 512)
                assert abs(pos - expected) <= 0.5 + 1e-6, (i, pos, expected)  # rounding only
                if pos == goals[i]:
                    done.setdefault(i, t_sample - t_sent)
            if len(done) == len(ROBOT_IDS):
                break
        assert len(done) == len(ROBOT_IDS)
        # Each servo is seen at its goal within one sweep of reads after it got there
        # (or half a tick earlier, when the rounded position already equals the goal).
        early = 0.5 / ticks_per_s
        for i, t in done.items():
            assert move_s - early - 1e-9 <= t <= move_s + len(ROBOT_IDS) * read_s, (i, t)
        assert ph.read1ByteTxRx(port, 1, A["moving"])[0] == 0


def test_idle_comes_after_the_packets_sent_before_it():
    """Unanswered packets (SYNC_WRITEs of goals) sent before an idle are the bus's before the
    silence, as on a wire: the bus clock after them and the idle is their time plus the idle's,
    exactly, however far the emulator thread lags behind the client. Before the emulator took
    the bytes already sent first, 200 writes sent at once were taken after the idle in every
    run here (the thread lags behind a burst), and a bring-up's 54 had landed in a walk's first
    tick in some runs and not in others."""
    n, size = 200, 8 + 5 * len(ROBOT_IDS)
    with sdk_bus() as (emu, port, ph):
        sync(port, ph)
        moves = []
        for k in range(n):
            move = sdk.GroupSyncWrite(port, ph, A["goal_position"], 4)
            for i in ROBOT_IDS:
                g = 512 + (k % 7)
                assert move.addParam(i, [g & 0xFF, g >> 8, 0, 0])
            moves.append(move)
        t0 = emu.time_s
        for move in moves:  # all sent before the emulator has taken the first few
            assert move.txPacket() == sdk.COMM_SUCCESS
        emu.idle(0.5)
        t_after_idle = emu.time_s  # read at once: no round trip that would wait for the writes
        assert t_after_idle - t0 == pytest.approx(n * packet_time_s(size, BAUD) + 0.5, abs=1e-9)
        pos, result, _ = ph.read2ByteTxRx(port, 1, A["present_position"])
        assert result == sdk.COMM_SUCCESS


def test_moving_flag_and_present_speed_during_motion():
    with sdk_bus(ids=[1]) as (emu, port, ph):
        ph.write1ByteTxRx(port, 1, A["torque_enable"], 1)
        ph.write2ByteTxRx(port, 1, A["moving_speed"], 200)
        ph.write2ByteTxRx(port, 1, A["goal_position"], 300)  # CW: towards lower ticks
        assert ph.read1ByteTxRx(port, 1, A["moving"])[0] == 1
        assert ph.read2ByteTxRx(port, 1, A["present_speed"])[0] == 1024 + 200
        emu.idle(1.0)
        assert ph.read2ByteTxRx(port, 1, A["present_position"])[0] == 300
        assert ph.read1ByteTxRx(port, 1, A["moving"])[0] == 0


def test_reg_write_waits_for_action():
    with sdk_bus(ids=[1, 2, 3]) as (emu, port, ph):
        for i in (1, 2):
            assert ph.regWriteTxRx(port, i, A["goal_position"], 2, [0x58, 0x02]) == (sdk.COMM_SUCCESS, 0)
        assert ph.read2ByteTxRx(port, 1, A["goal_position"])[0] == 512
        assert ph.read1ByteTxRx(port, 1, A["registered"])[0] == 1
        assert ph.action(port, p1.BROADCAST_ID) == sdk.COMM_SUCCESS  # no status to wait for
        for i in (1, 2):
            assert ph.read2ByteTxRx(port, i, A["goal_position"]) == (600, sdk.COMM_SUCCESS, 0)
            assert ph.read1ByteTxRx(port, i, A["registered"])[0] == 0
        assert ph.read2ByteTxRx(port, 3, A["goal_position"])[0] == 512
        # ACTION with nothing registered: instruction error
        _, result, error = ph.txRxPacket(port, [0, 0, 3, 2, p1.ACTION, 0])
        assert (result, error) == (sdk.COMM_SUCCESS, 0x40)


def test_status_return_level_1_answers_reads_only():
    with sdk_bus(ids=[1]) as (emu, port, ph):
        assert ph.write1ByteTxOnly(port, 1, A["status_return_level"], 1) == sdk.COMM_SUCCESS
        assert ph.read1ByteTxRx(port, 1, A["status_return_level"]) == (1, sdk.COMM_SUCCESS, 0)
        with expect_silence():
            assert ph.write1ByteTxRx(port, 1, A["led"], 1)[0] == sdk.COMM_RX_TIMEOUT
        assert ph.read1ByteTxRx(port, 1, A["led"]) == (1, sdk.COMM_SUCCESS, 0)  # it was applied
        assert ph.ping(port, 1)[1] == sdk.COMM_SUCCESS


def test_status_return_level_0_answers_ping_only():
    with sdk_bus(ids=[1]) as (emu, port, ph):
        assert ph.write1ByteTxOnly(port, 1, A["status_return_level"], 0) == sdk.COMM_SUCCESS
        with expect_silence():
            assert ph.read1ByteTxRx(port, 1, A["led"])[1] == sdk.COMM_RX_TIMEOUT
        _, result, error = ph.txRxPacket(port, [0, 0, 1, 2, p1.PING, 0])  # a bare PING
        assert (result, error) == (sdk.COMM_SUCCESS, 0)
        # The SDK's ping() follows PING with a READ of the model number, which level 0
        # leaves unanswered: a driver must not use ping() to probe such servos.
        with expect_silence():
            assert ph.ping(port, 1)[1] == sdk.COMM_RX_TIMEOUT


def test_bad_checksum_answered_with_bit_4_or_ignored():
    bad = bytearray(p1.read_packet(1, A["led"], 1))
    bad[-1] ^= 0xFF
    for answer, expected in ((True, (sdk.COMM_SUCCESS, 0x10)), (False, (sdk.COMM_RX_TIMEOUT, None))):
        with sdk_bus(ids=[1], answer_bad_checksum=answer) as (emu, port, ph):
            port.clearPort()
            assert port.writePort(bytes(bad)) == len(bad)
            with expect_silence() if not answer else nullcontext():
                port.setPacketTimeout(6)
                rx, result = ph.rxPacket(port)
            assert (result, rx[4] if result == sdk.COMM_SUCCESS else None) == expected
            assert emu.stats().checksum_errors == 1


def test_reset_instruction_restores_factory_settings():
    with sdk_bus(ids=[5]) as (emu, port, ph):
        ph.write1ByteTxRx(port, 5, A["return_delay_time"], 10)
        assert ph.factoryReset(port, 5) == (sdk.COMM_SUCCESS, 0)  # the answer is from ID 5
        with expect_silence():
            assert ph.ping(port, 5)[1] == sdk.COMM_RX_TIMEOUT
        assert ph.ping(port, 1)[1] == sdk.COMM_SUCCESS
        assert ph.read1ByteTxRx(port, 1, A["return_delay_time"])[0] == 250


def test_baud_register_mismatch_makes_the_servo_deaf():
    with sdk_bus(ids=[1, 2]) as (emu, port, ph):
        assert ph.write1ByteTxRx(port, 2, A["baud_rate"], 34)[0] == sdk.COMM_SUCCESS  # 57.6 kbps
        with expect_silence():
            assert ph.ping(port, 2)[1] == sdk.COMM_RX_TIMEOUT
        assert ph.ping(port, 1)[1] == sdk.COMM_SUCCESS


def test_set_baud_to_a_rate_the_ax12a_cannot_run_is_one_line_error():
    # e-manual: the AX-12A runs 2 Mbps / (n + 1) within 3 %; 230400 bps lies between n = 7
    # (250000, 8.5 % off) and n = 8 (222222, 3.5 % off): no register value runs it
    assert all(abs(2e6 / (n + 1) - 230400) > 0.03 * 230400 for n in range(255))
    with pytest.raises(ParameterError, match="baud") as raised:
        Emulator(ids=[1], baud=230400, set_baud=True)
    message = str(raised.value)
    assert "\n" not in message and "AX-12A" in message and "230400" in message


# --- timing --------------------------------------------------------------------------------
def test_analytic_byte_times():
    assert packet_time_s(6, 1_000_000) == pytest.approx(60e-6)
    assert status_time_s(6, 1_000_000, 250) == pytest.approx(500e-6 + 60e-6)
    assert status_time_s(8, 57600, 0) == pytest.approx(80 / 57600)


def test_bus_time_equals_the_byte_time_formula():
    with sdk_bus() as (emu, port, ph):
        sync(port, ph)
        emu.reset_stats()
        ph.ping(port, 1)  # PING (6 in, 6 out) then READ model number (8 in, 8 out)
        ph.write2ByteTxRx(port, 2, A["moving_speed"], 100)  # 9 in, 6 out
        goals = sdk.GroupSyncWrite(port, ph, A["goal_position"], 2)
        for i in ROBOT_IDS:
            goals.addParam(i, [0, 2])
        goals.txPacket()  # 8 + 3 * 24 in, no answer
        ph.read1ByteTxRx(port, 3, A["led"])  # 8 in, 7 out
        s = emu.stats()
        bytes_in, bytes_out = [6, 8, 9, 8 + 3 * 24, 8], [6, 8, 6, 7]
        assert (s.packets_in, s.packets_out) == (5, 4)
        assert (s.bytes_in, s.bytes_out) == (sum(bytes_in), sum(bytes_out))
        expected = sum(packet_time_s(n, BAUD) for n in bytes_in) + sum(
            status_time_s(n, BAUD, DELAY_RAW) for n in bytes_out
        )
        assert s.bus_time_s == pytest.approx(expected, rel=1e-12)  # float sums only
        # With no return delay, a 24-servo read sweep costs 24 x 16 bytes x 10 us.
        for i in ROBOT_IDS:
            ph.write1ByteTxRx(port, i, A["return_delay_time"], 0)
        emu.reset_stats()
        for i in ROBOT_IDS:
            ph.read2ByteTxRx(port, i, A["present_position"])
        assert emu.stats().bus_time_s == pytest.approx(24 * 16 * 10 / BAUD, rel=1e-12)


@pytest.mark.wallclock
def test_realtime_bus_clock_follows_the_wall_clock():
    per_read_s = packet_time_s(8, BAUD) + status_time_s(7, BAUD, 254)  # 0.65 ms
    t_start = time.monotonic()
    with sdk_bus(ids=[1], realtime=True) as (emu, port, ph):
        assert ph.write1ByteTxRx(port, 1, A["return_delay_time"], 254) == (sdk.COMM_SUCCESS, 0)
        t0 = time.monotonic()
        for _ in range(20):
            assert ph.read1ByteTxRx(port, 1, A["led"])[1] == sdk.COMM_SUCCESS
        t_reads = time.monotonic() - t0
        # The reads cannot outrun their bytes: the first catches the clock up with
        # the wall, each later one waits for its bus time.
        assert t_reads >= 19 * per_read_s
        # Idle wall time is bus time too, yet the bus clock is never ahead of the wall.
        before = emu.time_s
        time.sleep(0.05)
        assert ph.read1ByteTxRx(port, 1, A["led"])[1] == sdk.COMM_SUCCESS
        assert emu.time_s - before >= 0.05
        assert emu.time_s <= time.monotonic() - t_start
        assert emu.stats().bus_time_s < emu.time_s  # the statistics count busy time only


# --- faults --------------------------------------------------------------------------------
def test_parse_faults():
    spec = parse_faults("corrupt=0.01,drop=0.01,late=0.005,missing=5+7,overload=12,overheat=3,reset_id=1@2.0,seed=0")
    assert spec == FaultSpec(
        corrupt=0.01,
        drop=0.01,
        late=0.005,
        missing=(5, 7),
        overload=((12, 0.0),),
        overheat=((3, 0.0),),
        reset_id=((1, 2.0),),
        seed=0,
    )
    assert parse_faults("") == FaultSpec()
    with pytest.raises(ParameterError) as info:
        parse_faults("corupt=0.1")
    assert all(k in str(info.value) for k in FAULT_KEYS)
    for bad in ("drop=2", "missing=a", "late", "seed=1,seed=2", "reset_id=1@-1"):
        with pytest.raises(ParameterError):
            parse_faults(bad)
    with pytest.raises(ParameterError, match="emulated"):
        Emulator(ids=[1, 2], faults="missing=9")


def test_missing_ids_time_out():
    with sdk_bus(faults="missing=5+7") as (emu, port, ph):
        with expect_silence():
            assert ph.ping(port, 5)[1] == sdk.COMM_RX_TIMEOUT
            assert ph.read2ByteTxRx(port, 7, A["present_position"])[1] == sdk.COMM_RX_TIMEOUT
        assert ph.ping(port, 6)[1] == sdk.COMM_SUCCESS


# The rate tests run at the SDK's default timeout (each lost status costs 34 ms). A
# loaded machine may then stall a few good answers past it too, so the SDK's failures
# are the injected ones plus at most SPURIOUS_SHARE of the calls; the injected count
# itself is checked against the binomial distribution (4 sd either side).
SPURIOUS_SHARE = 0.04  # measured: 1.7 % with 3 CPU hogs on a 2-CPU VM


def binomial_ok(k, n, p):
    return abs(k - n * p) <= 4 * math.sqrt(n * p * (1 - p))


@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
def test_corrupted_statuses_fail_at_the_set_rate():
    # With position 512, a status with any one byte flipped never passes the SDK's
    # checks (a single flip breaks the checksum, or the header, or makes it wait for
    # bytes that never come), so every corruption is a failed read.
    # The reads take the patient timeout (302 ms): a corruption fails at once (the checksum or
    # header), while with 82 ms a CI run once timed out 13 clean reads (the process stalled).
    n, rate = 300, 0.1  # Binomial(300, 0.1): mean 30, sd 5.2
    with sdk_bus(ids=[1], faults=f"corrupt={rate},seed=1") as (emu, port, ph):
        results = [ph.read2ByteTxRx(port, 1, A["present_position"]) for _ in range(n)]
        failures = [r for _, r, _ in results if r != sdk.COMM_SUCCESS]
        corrupted = emu.stats().corrupted
        assert set(failures) <= {sdk.COMM_RX_CORRUPT, sdk.COMM_RX_TIMEOUT}
        assert sdk.COMM_RX_CORRUPT in failures
        assert all(v == 512 for v, r, _ in results if r == sdk.COMM_SUCCESS)
        assert corrupted <= len(failures) <= corrupted + SPURIOUS_SHARE * n
        assert binomial_ok(corrupted, n, rate)


def test_dropped_statuses_time_out_at_the_set_rate():
    # the patient timeout (302 ms) for every read, a dropped one's included (about 12 x 0.3 s):
    # a clean read that times out then needs a stall of the whole process longer than that
    n, rate = 60, 0.2  # Binomial(60, 0.2): mean 12, sd 3.1
    with sdk_bus(ids=[1], faults=f"drop={rate},seed=2") as (emu, port, ph):
        results = [ph.read1ByteTxRx(port, 1, A["led"])[1] for _ in range(n)]
        timeouts, dropped = results.count(sdk.COMM_RX_TIMEOUT), emu.stats().dropped
        assert timeouts + results.count(sdk.COMM_SUCCESS) == n
        assert dropped <= timeouts <= dropped + SPURIOUS_SHARE * n
        assert binomial_ok(dropped, n, rate)


@pytest.mark.wallclock
def test_late_status_misses_the_sdk_timeout_and_arrives_after():
    with sdk_bus(ids=[1], faults="late=1.0,late_s=0.15") as (emu, port, ph):
        with expect_silence():  # gives up after 82 ms
            assert ph.read1ByteTxRx(port, 1, A["led"])[1] == sdk.COMM_RX_TIMEOUT
        time.sleep(0.25)
        assert port.getBytesAvailable() == 7  # the stale status a driver must flush
        assert emu.stats().late == 1


def test_overload_and_overheat_alarms_drop_torque():
    with sdk_bus(faults="overload=12,overheat=3") as (emu, port, ph):
        value, result, error = ph.read1ByteTxRx(port, 12, A["torque_enable"])
        assert result == sdk.COMM_SUCCESS and error & 0x20
        assert isinstance(p1.servo_error(12, error), OverloadError)
        assert ph.write1ByteTxRx(port, 12, A["torque_enable"], 1) == (sdk.COMM_SUCCESS, 0x20)
        assert ph.read1ByteTxRx(port, 12, A["torque_enable"])[0] == 0  # shut down
        assert ph.read1ByteTxRx(port, 12, A["led"])[0] == 1  # alarm LED
        assert ph.read1ByteTxRx(port, 3, A["led"])[2] == 0x04
        assert ph.write1ByteTxRx(port, 4, A["torque_enable"], 1) == (sdk.COMM_SUCCESS, 0)
        assert ph.read1ByteTxRx(port, 4, A["torque_enable"])[0] == 1


def test_overload_from_an_onset_time():
    with sdk_bus(ids=[2], faults="overload=2@0.5") as (emu, port, ph):
        assert ph.write1ByteTxRx(port, 2, A["torque_enable"], 1) == (sdk.COMM_SUCCESS, 0)
        emu.idle(0.5)
        assert ph.read1ByteTxRx(port, 2, A["torque_enable"]) == (0, sdk.COMM_SUCCESS, 0x20)


def test_reset_id_brown_out():
    with sdk_bus(ids=[7], faults="reset_id=7@0.05") as (emu, port, ph):
        assert ph.write1ByteTxRx(port, 7, A["torque_enable"], 1) == (sdk.COMM_SUCCESS, 0)
        assert ph.ping(port, 7)[1] == sdk.COMM_SUCCESS
        emu.idle(0.05)
        with expect_silence():
            assert ph.ping(port, 7)[1] == sdk.COMM_RX_TIMEOUT
        assert ph.ping(port, 1)[1] == sdk.COMM_SUCCESS
        assert ph.read1ByteTxRx(port, 1, A["torque_enable"]) == (0, sdk.COMM_SUCCESS, 0)
        assert emu.bus_id(7) == 1


def test_two_servos_on_one_id_collide():
    with sdk_bus(ids=[1, 7], faults="reset_id=7@0") as (emu, port, ph):
        ph.read2ByteTxRx(port, 1, A["present_position"])
        assert emu.stats().collisions == 1


# --- plants and lifecycle ------------------------------------------------------------------
class LoadedPlant(KinematicPlant):
    """A plant that reports a constant CW load of half the maximum torque."""

    def __init__(self, servos):
        super().__init__(servos, initial_ticks={s: 100 for s in servos})
        self.elapsed_s = 0.0

    def advance(self, dt_s):
        super().advance(dt_s)
        self.elapsed_s += dt_s

    def present(self, servo):
        pos, speed, _ = super().present(servo)
        return pos, speed, 1024 | 512


def test_a_plant_can_be_passed_in():
    plant = LoadedPlant([1, 2])
    assert isinstance(plant, Plant)
    with sdk_bus(ids=[1, 2], plant=plant) as (emu, port, ph):
        assert ph.read2ByteTxRx(port, 1, A["present_position"])[0] == 100
        assert ph.read2ByteTxRx(port, 1, A["goal_position"])[0] == 100  # holds where it is
        raw = ph.read2ByteTxRx(port, 2, A["present_load"])[0]
        assert load_to_nm(AX12A, raw) == pytest.approx(-1.5 * 512 / 1023)
        bus_time = emu.time_s  # hands the plant any bus time it has not seen yet
        assert plant.elapsed_s == pytest.approx(bus_time, rel=1e-12)
    with pytest.raises(ParameterError, match="plant"):
        Emulator(ids=[1], plant=object())


class SignedPlant(KinematicPlant):
    """A plant with a bug on Protocol 1.0: a signed speed and load (the X-series' counts)."""

    def present(self, servo):
        pos, _, _ = super().present(servo)
        return pos, -5, -7


def test_a_negative_count_from_a_plant_is_raised_on_protocol_1_and_stored_signed_on_2():
    emu = Emulator(ids=[1], plant=SignedPlant([1]))  # AX-12A: a magnitude and bit 10, never 0xFFFB
    for name in ("present_speed", "present_load"):
        with pytest.raises(OverflowError):
            emu.register(1, name)
    x = Emulator({1: "XL430-W250"}, plant=SignedPlant([1], models={1: "XL430-W250"}), set_baud=True)
    assert (x.register(1, "present_velocity"), x.register(1, "present_load")) == (-5, -7)


def test_stop_ends_the_thread_and_closes_the_pty():
    emu = Emulator(ids=[1]).start()
    fds = emu._fds
    assert os.path.exists(emu.device)
    emu.stop()
    assert not any(t.name == "Emulator" for t in threading.enumerate())
    for fd in fds:
        with pytest.raises(OSError):
            os.fstat(fd)
    emu.stop()  # a second stop is harmless
    with Emulator(ids=[1]) as again:  # and a new one starts cleanly
        assert again.device


def test_kinematic_plant_is_independent_of_time_steps():
    a, b = KinematicPlant([1]), KinematicPlant([1])
    for plant in (a, b):
        plant.set_torque(1, True)
        plant.set_goal(1, 900, 50)
    a.advance(0.3)
    for _ in range(3000):
        b.advance(1e-4)
    assert a.present(1) == b.present(1)
    assert a.present(1)[1] == 50  # still moving CCW


def test_malformed_instructions_do_not_upset_the_emulator():
    with sdk_bus(ids=[1]) as (emu, port, ph):
        data, result, error = ph.readTxRx(port, 1, 48, 10)  # beyond the 50-byte table
        assert (result, error) == (sdk.COMM_SUCCESS, 0x08)
        assert data == [32, 0] + [0] * 8  # punch, then zeros
        port.clearPort()
        port.writePort(b"\x00\xff\x13\xff\xff\x01\x01" + bytes(range(40)))  # noise
        time.sleep(0.05)  # the emulator drops a half frame after 10 ms of silence
        assert ph.read1ByteTxRx(port, 1, A["id"]) == (1, sdk.COMM_SUCCESS, 0)
        assert emu.stats().garbage_bytes == 47
