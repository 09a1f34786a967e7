"""The AX-12A: its catalogue control table and units, its status error bits; Protocol 1.0 packets and parser."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexcpg import servo_units as su
from hexcpg.errors import HexcpgError, ParameterError
from hexcpg.hardware import protocol1 as p1
from hexcpg.hardware.bauds import baud_register, model_rates, register_baud, register_rate_bps
from hexcpg.hardware.bus_errors import OverheatingError, OverloadError, RangeError, ServoError
from hexcpg.hardware.emulator import Emulator
from hexcpg.hardware.frames import BadFrame, Discarded, Instruction, Status
from hexcpg.hardware.protocol1 import decode_error, servo_error
from hexcpg.robot import load_robot
from hexcpg.servos import servo_model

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
    "firmware": (2, 1, None),  # the e-manual gives none: it varies with the unit (see data/servos.toml)
}
# No initial value in the e-manual ("-"): what a servo just powered on holds, as the emulator serves
# it (its plant's centre, at rest), not a catalogue fact.
POWER_ON = ("goal_position", "present_position", "moving_speed", "present_speed", "present_load")


AX12A = servo_model("AX-12A")  # the thesis robot's servo, as the catalogue has it
REG = {r.name: r for r in AX12A.registers}
RAD_PER_TICK = AX12A.rad_per_tick
SPEED_UNIT_RAD_S = su.speed_rad_s_per_count(AX12A)


def test_control_table_matches_the_e_manual():
    emu = Emulator(ids=[1])  # a servo just powered on (torque_limit: its Max Torque, 1023)
    for name, (address, size, default) in GOLDEN_TABLE.items():
        r = REG[name]
        assert (r.address, r.size) == (address, size), name
        if default is None:
            continue
        assert r.initial == (None if name in POWER_ON else default), name
        assert emu.register(1, name) == default, name
    assert set(REG) == set(GOLDEN_TABLE)


def test_control_table_is_consistent():
    used = set()
    for r in AX12A.registers:
        span = set(range(r.address, r.address + r.size))
        assert not span & used, f"{r.name} overlaps"
        used |= span
        assert r.address + r.size <= 50  # e-manual: addresses 0..49
        assert r.lo <= r.default <= r.hi, r.name
        assert r.eeprom == (r.address < 24), r.name  # e-manual: EEPROM area is 0..23
    assert not REG["goal_position"].accepts(1024) and REG["goal_position"].accepts(1023)


def test_baud_and_return_delay():
    assert su.baud_rate_bps(AX12A, 1) == 1_000_000 and su.baud_rate_bps(AX12A, 34) == pytest.approx(57142.86, abs=0.01)
    assert baud_register(AX12A, 1_000_000) == 1 and baud_register(AX12A, 57600) == 34  # 0.8 % off
    assert register_baud(AX12A, 34) == 57600
    assert baud_register(AX12A, 3_000_000) is None  # 2e6/(n+1) is never within 3 % of it
    # e-manual: the register holds 0..254; 255 is no rate (it was 7812.5 bps by the formula alone)
    assert su.baud_rate_bps(AX12A, 254) == pytest.approx(7843.14, abs=0.01)
    with pytest.raises(ParameterError, match=r"0\.\.254"):
        su.baud_rate_bps(AX12A, 255)
    assert register_rate_bps(AX12A, 255) is None
    assert "2000000 bps / (n + 1)" in model_rates(AX12A) and "0..254" in model_rates(AX12A)
    assert su.return_delay_s(AX12A, 250) == pytest.approx(500e-6)
    with pytest.raises(ParameterError, match="divides a clock"):
        su.baud_rate_bps(servo_model("XL430-W250"), 1)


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
    assert su.rad_to_ticks(AX12A, zero, zero, 1, lo, hi).tolist() == [512] * 4
    q = zero + 0.1
    up = su.rad_to_ticks(AX12A, q, zero, 1, lo, hi)
    down = su.rad_to_ticks(AX12A, q, zero, -1, lo, hi)
    assert np.all(up - 512 == 512 - down)
    assert up[0] == 512 + round(0.1 / RAD_PER_TICK)  # 0.1 rad = 19.56 ticks
    assert su.ticks_to_rad(AX12A, up, zero, 1) == pytest.approx(zero + (up - 512) * RAD_PER_TICK)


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
    ticks = su.rad_to_ticks(AX12A, q, zero, direction, lo, hi)
    assert np.all(np.abs(su.ticks_to_rad(AX12A, ticks, zero, direction) - q) <= RAD_PER_TICK / 2 + 1e-12)


def test_clamped_to_joint_limits_then_to_servo_range():
    lo, hi, zero = ROBOT.lower, ROBOT.upper, ROBOT.servo_zero[0]
    beyond = su.rad_to_ticks(AX12A, hi + 0.5, zero, 1, lo, hi)
    assert np.array_equal(beyond, su.rad_to_ticks(AX12A, hi, zero, 1, lo, hi))
    assert np.array_equal(
        su.rad_to_ticks(AX12A, lo - 0.5, zero, 1, lo, hi), su.rad_to_ticks(AX12A, lo, zero, 1, lo, hi)
    )
    wide = su.rad_to_ticks(AX12A, np.array([-10.0, 10.0]), 0.0, 1, -20.0, 20.0)
    assert wide.tolist() == [0, 1023]
    batch = su.rad_to_ticks(AX12A, np.tile(zero, (6, 1)), ROBOT.servo_zero, ROBOT.servo_direction, lo, hi)
    assert batch.shape == (6, 4) and np.all(batch == 512) and batch.dtype.kind == "i"


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_angles_refused(bad):
    q = np.array([0.0, bad, 0.0, 0.0])
    with pytest.raises(ParameterError, match="finite"):
        su.rad_to_ticks(AX12A, q, ROBOT.servo_zero[0], 1, ROBOT.lower, ROBOT.upper)


def test_bad_ticks_and_direction_refused():
    with pytest.raises(ParameterError):
        su.ticks_to_rad(AX12A, 1024, 0.0, 1)
    with pytest.raises(ParameterError):
        su.ticks_to_rad(AX12A, 100.5, 0.0, 1)
    with pytest.raises(ParameterError, match=r"\+1 or -1"):
        su.rad_to_ticks(AX12A, 0.0, 0.0, 2, -1.0, 1.0)


def test_speed_and_load_conversions():
    max_rad_s = 1023 * 0.111 * 2 * math.pi / 60  # e-manual: 114 rpm
    assert su.goal_speed_to_rad_s(AX12A, 0) == pytest.approx(max_rad_s)  # 0 means maximum
    assert su.goal_speed_to_rad_s(AX12A, 1023) == pytest.approx(max_rad_s)
    assert su.goal_speed_to_rad_s(AX12A, 100) == pytest.approx(100 * SPEED_UNIT_RAD_S)
    assert su.rad_s_to_goal_speed(AX12A, 0.0) == 1  # never 0, which would mean "full speed"
    assert su.rad_s_to_goal_speed(AX12A, 100.0) == 1023
    assert su.rad_s_to_goal_speed(AX12A, -su.goal_speed_to_rad_s(AX12A, 300)) == 300
    assert su.present_speed_to_rad_s(AX12A, 100) == pytest.approx(100 * SPEED_UNIT_RAD_S)
    assert su.present_speed_to_rad_s(AX12A, 1024 + 100) == pytest.approx(-100 * SPEED_UNIT_RAD_S)
    assert su.load_to_nm(AX12A, 1023) == pytest.approx(1.5)
    assert su.load_to_nm(AX12A, 1024 | 1023) == pytest.approx(-1.5)  # bit 10 = CW = negative
    assert su.load_to_nm(AX12A, 512, stall_nm=1.0) == pytest.approx(512 / 1023)
    assert su.load_to_nm(AX12A, np.array([0, 1024])).tolist() == [0.0, -0.0]
    with pytest.raises(ParameterError):
        su.load_to_nm(AX12A, 2048)
    # the inverses: a magnitude and bit 10 (CW, negative), the magnitude clipped to 1023
    assert su.rad_s_to_present_speed(AX12A, [100 * SPEED_UNIT_RAD_S, -100 * SPEED_UNIT_RAD_S]).tolist() == [100, 1124]
    assert su.nm_to_load(AX12A, [1.5, -1.5, -9.0, 0.75]).tolist() == [1023, 2047, 2047, 512]


def test_a_protocol_2_model_s_present_values_are_signed_counts():
    xl = servo_model("XL430-W250")  # present velocity: 4 bytes, 0.229 rev/min a count; load 2 bytes, 0.1 %
    unit = su.speed_rad_s_per_count(xl)
    assert unit == 0.229 * 2 * math.pi / 60 and su.direction_mask(xl) == 0
    assert su.rad_s_to_present_speed(xl, [3 * unit, -3 * unit]).tolist() == [3, 2**32 - 3]
    assert su.present_speed_to_rad_s(xl, [3, 2**32 - 3]) == pytest.approx([3 * unit, -3 * unit])
    assert su.nm_to_load(xl, [-xl.stall_torque_nm]).tolist() == [2**16 - 1000]  # -100.0 %
    assert su.load_to_nm(xl, 2**16 - 500) == pytest.approx(-0.5 * xl.stall_torque_nm)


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
