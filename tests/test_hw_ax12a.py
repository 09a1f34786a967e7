"""AX-12A units, control table and error bits; Protocol 1.0 packets and parser."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexcpg.ax12a import (
    AX12A_RAD_PER_TICK,
    AX12A_SPEED_UNIT_RAD_S,
    CONTROL_TABLE,
    CONTROL_TABLE_SIZE,
    REG,
    REG_AT,
    OverheatingError,
    OverloadError,
    RangeError,
    ServoError,
    baud_rate_bps,
    baud_rate_register,
    decode_error,
    factory_table,
    load_to_nm,
    moving_speed_to_rad_s,
    present_speed_to_rad_s,
    rad_s_to_moving_speed,
    rad_to_ticks,
    registers_in,
    return_delay_s,
    servo_error,
    ticks_to_rad,
)
from hexcpg.errors import HexcpgError, ParameterError
from hexcpg.hardware import protocol1 as p1
from hexcpg.hardware.frames import BadFrame, Discarded, Instruction, Status
from hexcpg.robot import load_robot

# --- control table ------------------------------------------------------------------------
# Golden rows from the e-manual (Protocol 1.0, AX-12A): name -> (address, size, default).
GOLDEN_TABLE = {
    "model_number": (0, 2, 12),
    "id": (3, 1, 1),
    "baud_rate": (4, 1, 1),
    "return_delay_time": (5, 1, 250),
    "cw_angle_limit": (6, 2, 0),
    "ccw_angle_limit": (8, 2, 1023),
    "temperature_limit": (11, 1, 70),
    "min_voltage": (12, 1, 60),
    "max_voltage": (13, 1, 140),
    "max_torque": (14, 2, 1023),
    "status_return_level": (16, 1, 2),
    "alarm_led": (17, 1, 36),
    "shutdown": (18, 1, 36),
    "torque_enable": (24, 1, 0),
    "led": (25, 1, 0),
    "cw_compliance_margin": (26, 1, 1),
    "ccw_compliance_margin": (27, 1, 1),
    "cw_compliance_slope": (28, 1, 32),
    "ccw_compliance_slope": (29, 1, 32),
    "goal_position": (30, 2, 512),
    "moving_speed": (32, 2, 0),
    "torque_limit": (34, 2, 1023),
    "present_position": (36, 2, 512),
    "present_speed": (38, 2, 0),
    "present_load": (40, 2, 0),
    "present_voltage": (42, 1, None),
    "present_temperature": (43, 1, None),
    "registered": (44, 1, 0),
    "moving": (46, 1, 0),
    "lock": (47, 1, 0),
    "punch": (48, 2, 32),
    "firmware": (2, 1, None),
}


def test_control_table_matches_the_e_manual():
    for name, (address, size, default) in GOLDEN_TABLE.items():
        r = REG[name]
        assert (r.address, r.size) == (address, size), name
        if default is not None:
            assert r.default == default, name
    assert REG_AT[30] is REG["goal_position"]


def test_control_table_is_consistent():
    used = set()
    for r in CONTROL_TABLE:
        span = set(range(r.address, r.address + r.size))
        assert not span & used, f"{r.name} overlaps"
        used |= span
        assert r.address + r.size <= CONTROL_TABLE_SIZE
        assert r.lo <= r.default <= r.hi, r.name
        assert r.eeprom == (r.address < 24), r.name  # e-manual: EEPROM area is 0..23
    table = factory_table()
    assert len(table) == CONTROL_TABLE_SIZE
    assert table[0:2] == bytes((12, 0)) and table[3] == 1 and table[5] == 250
    assert REG["goal_position"].decode(table[30:32]) == 512
    assert [r.name for r in registers_in(30, 4)] == ["goal_position", "moving_speed"]
    with pytest.raises(ParameterError, match="0..1023"):
        REG["goal_position"].encode(1024)


def test_baud_and_return_delay():
    assert baud_rate_bps(1) == 1_000_000 and baud_rate_bps(34) == pytest.approx(57142.86, abs=0.01)
    assert baud_rate_register(1_000_000) == 1 and baud_rate_register(57600) == 34  # 0.8 % off
    with pytest.raises(ParameterError, match="3 %"):
        baud_rate_register(3_000_000)
    assert return_delay_s(250) == pytest.approx(500e-6)


# --- error bits ----------------------------------------------------------------------------
def test_decode_error_bits():
    assert decode_error(0) == ()
    assert decode_error(0x01) == ("input_voltage",)
    assert decode_error(0x24) == ("overheating", "overload")
    assert decode_error(0x7F) == (
        "input_voltage",
        "angle_limit",
        "overheating",
        "range",
        "checksum",
        "overload",
        "instruction",
    )
    for bad in (0x80, -1, 1.0):
        with pytest.raises(ParameterError):
            decode_error(bad)


def test_servo_error_is_typed_and_carries_data():
    e = servo_error(12, 0x20)
    assert isinstance(e, OverloadError) and isinstance(e, ServoError) and isinstance(e, HexcpgError)
    assert (e.servo_id, e.flags, e.error_byte) == (12, ("overload",), 0x20)
    assert str(e) == "servo 12: overload (status error 0x20)"
    both = servo_error(3, 0x24)  # overheating outranks overload
    assert isinstance(both, OverheatingError) and both.flags == ("overheating", "overload")
    assert isinstance(servo_error(1, 0x08), RangeError)
    assert "\n" not in str(servo_error(1, 0x7F))
    with pytest.raises(ParameterError):
        servo_error(1, 0)


# --- units ---------------------------------------------------------------------------------
ROBOT = load_robot()


def test_centre_tick_and_direction():
    zero, lo, hi = ROBOT.servo_zero[0], ROBOT.lower, ROBOT.upper
    assert rad_to_ticks(zero, zero, 1, lo, hi).tolist() == [512] * 4
    q = zero + 0.1
    up = rad_to_ticks(q, zero, 1, lo, hi)
    down = rad_to_ticks(q, zero, -1, lo, hi)
    assert np.all(up - 512 == 512 - down)
    assert up[0] == 512 + round(0.1 / AX12A_RAD_PER_TICK)  # 0.1 rad = 19.56 ticks
    assert ticks_to_rad(up, zero, 1) == pytest.approx(zero + (up - 512) * AX12A_RAD_PER_TICK)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4))
def test_round_trip_within_half_a_tick(fraction):
    # Angles inside the joint limits come back within half a tick (rounding), which
    # is 0.146 deg; the servo cannot resolve them any finer.
    lo, hi, zero = ROBOT.lower, ROBOT.upper, ROBOT.servo_zero[2]
    q = np.where(
        np.array(fraction) < 0, zero + np.array(fraction) * (zero - lo), zero + np.array(fraction) * (hi - zero)
    )
    direction = ROBOT.servo_direction[2]
    ticks = rad_to_ticks(q, zero, direction, lo, hi)
    assert np.all(np.abs(ticks_to_rad(ticks, zero, direction) - q) <= AX12A_RAD_PER_TICK / 2 + 1e-12)


def test_clamped_to_joint_limits_then_to_servo_range():
    lo, hi, zero = ROBOT.lower, ROBOT.upper, ROBOT.servo_zero[0]
    beyond = rad_to_ticks(hi + 0.5, zero, 1, lo, hi)
    assert np.array_equal(beyond, rad_to_ticks(hi, zero, 1, lo, hi))
    assert np.array_equal(rad_to_ticks(lo - 0.5, zero, 1, lo, hi), rad_to_ticks(lo, zero, 1, lo, hi))
    wide = rad_to_ticks(np.array([-10.0, 10.0]), 0.0, 1, -20.0, 20.0)
    assert wide.tolist() == [0, 1023]
    batch = rad_to_ticks(np.tile(zero, (6, 1)), ROBOT.servo_zero, ROBOT.servo_direction, lo, hi)
    assert batch.shape == (6, 4) and np.all(batch == 512) and batch.dtype.kind == "i"


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_angles_refused(bad):
    q = np.array([0.0, bad, 0.0, 0.0])
    with pytest.raises(ParameterError, match="finite"):
        rad_to_ticks(q, ROBOT.servo_zero[0], 1, ROBOT.lower, ROBOT.upper)


def test_bad_ticks_and_direction_refused():
    with pytest.raises(ParameterError):
        ticks_to_rad(1024, 0.0, 1)
    with pytest.raises(ParameterError):
        ticks_to_rad(100.5, 0.0, 1)
    with pytest.raises(ParameterError, match=r"\+1 or -1"):
        rad_to_ticks(0.0, 0.0, 2, -1.0, 1.0)


def test_speed_and_load_conversions():
    max_rad_s = 1023 * 0.111 * 2 * math.pi / 60  # e-manual: 114 rpm
    assert moving_speed_to_rad_s(0) == pytest.approx(max_rad_s)  # 0 means maximum
    assert moving_speed_to_rad_s(1023) == pytest.approx(max_rad_s)
    assert moving_speed_to_rad_s(100) == pytest.approx(100 * AX12A_SPEED_UNIT_RAD_S)
    assert rad_s_to_moving_speed(0.0) == 1  # never 0, which would mean "full speed"
    assert rad_s_to_moving_speed(100.0) == 1023
    assert rad_s_to_moving_speed(-moving_speed_to_rad_s(300)) == 300
    assert present_speed_to_rad_s(100) == pytest.approx(100 * AX12A_SPEED_UNIT_RAD_S)
    assert present_speed_to_rad_s(1024 + 100) == pytest.approx(-100 * AX12A_SPEED_UNIT_RAD_S)
    assert load_to_nm(1023) == pytest.approx(1.5)
    assert load_to_nm(1024 | 1023) == pytest.approx(-1.5)  # bit 10 = CW = negative
    assert load_to_nm(512, stall_nm=1.0) == pytest.approx(512 / 1023)
    assert load_to_nm(np.array([0, 1024])).tolist() == [0.0, -0.0]
    with pytest.raises(ParameterError):
        load_to_nm(2048)


# --- packets -------------------------------------------------------------------------------
# Golden frames: the e-manual's Protocol 1.0 examples.
GOLDEN_PACKETS = [
    (p1.ping_packet(1), "FF FF 01 02 01 FB"),
    (p1.read_packet(1, 0x2B, 1), "FF FF 01 04 02 2B 01 CC"),  # read internal temperature
    (p1.status_packet(1, 0, [0x20]), "FF FF 01 03 00 20 DB"),  # ... its answer, 32 deg C
    (p1.write_packet(p1.BROADCAST_ID, 3, [1]), "FF FF FE 04 03 03 01 F6"),  # set ID 1
    (p1.action_packet(), "FF FF FE 02 05 FA"),
    (p1.reset_packet(0), "FF FF 00 02 06 F7"),
    (
        p1.sync_write_packet(
            0x1E,
            4,
            {
                0: bytes((0x10, 0x00, 0x50, 0x01)),
                1: bytes((0x20, 0x02, 0x60, 0x03)),
                2: bytes((0x30, 0x00, 0x70, 0x01)),
                3: bytes((0x20, 0x02, 0x80, 0x03)),
            },
        ),
        "FF FF FE 18 83 1E 04 00 10 00 50 01 01 20 02 60 03 02 30 00 70 01 03 20 02 80 03 12",
    ),
]


@pytest.mark.parametrize("packet, expected", GOLDEN_PACKETS)
def test_golden_packets(packet, expected):
    assert packet == bytes.fromhex(expected)
    (event,) = p1.PacketParser(statuses=False).feed(packet)
    assert isinstance(event, Instruction) and event.size == len(packet)  # both directions share the frame
    assert p1.instruction_packet(event.servo_id, event.instruction, event.params) == packet
    (status,) = p1.PacketParser(statuses=True).feed(packet)
    assert isinstance(status, Status) and (status.servo_id, status.error, status.params) == (
        event.servo_id,
        event.instruction,
        event.params,
    )


def test_builders_refuse_bad_fields():
    with pytest.raises(ParameterError):
        p1.ping_packet(255)
    with pytest.raises(ParameterError):
        p1.status_packet(p1.BROADCAST_ID, 0)
    with pytest.raises(ParameterError):
        p1.write_packet(1, 30, [256])
    with pytest.raises(ParameterError):
        p1.sync_write_packet(30, 2, {1: b"\x00"})


def test_parser_byte_by_byte_and_resync():
    parser = p1.PacketParser(statuses=False)
    ping = p1.ping_packet(7)
    events = [e for b in ping for e in parser.feed(bytes((b,)))]
    assert events == [Instruction(7, p1.PING, b"")]
    # noise, an extra 0xFF before the ID, and a header with LENGTH < 2 are skipped
    events = parser.feed(b"\x00\x13\x37" + b"\xff" + ping + b"\xff\xff\x01\x01" + ping)
    packets = [e for e in events if isinstance(e, Instruction)]
    skipped = sum(len(e.data) for e in events if isinstance(e, Discarded))
    assert packets == [Instruction(7, p1.PING, b"")] * 2 and skipped == 3 + 1 + 4
    assert parser.pending == 0


def test_parser_reports_bad_checksum_and_recovers():
    bad = bytearray(p1.read_packet(3, 36, 2))
    bad[-1] ^= 0x01
    events = p1.PacketParser(statuses=False).feed(bytes(bad) + p1.ping_packet(3))
    assert isinstance(events[0], BadFrame)
    assert (events[0].servo_id, events[0].code, events[0].received) == (3, p1.READ, bad[-1])
    assert events[0].expected == bad[-1] ^ 0x01
    assert events[1] == Instruction(3, p1.PING, b"")
