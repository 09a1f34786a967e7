"""The servo catalogue: loads, holds the AX-12A's old constants, and refuses broken entries."""

import copy
import dataclasses
import math
import tomllib
from importlib import resources

import numpy as np
import pytest

from hexcpg import servo_units as su
from hexcpg.errors import ConfigError, UnknownNameError
from hexcpg.servos import parse_catalogue, servo_catalogue, servo_model


def _raw():
    return tomllib.loads((resources.files("hexcpg.data") / "servos.toml").read_text())


def test_catalogue_has_the_issue_s_five_models_with_their_protocols():
    cat = servo_catalogue()
    protocols = {name: m.protocol for name, m in cat.items()}
    assert protocols == {"AX-12A": 1.0, "AX-18A": 1.0, "MX-28": 1.0, "XL430-W250": 2.0, "XM430-W350": 2.0}
    numbers = {name: m.model_number for name, m in cat.items()}
    # ROBOTIS e-manual model numbers
    assert numbers == {"AX-12A": 12, "AX-18A": 18, "MX-28": 29, "XL430-W250": 1060, "XM430-W350": 1020}
    for m in cat.values():
        assert m.sources and all(s.startswith("https://emanual.robotis.com/") for s in m.sources)


# The AX-12A's facts as hexcpg.ax12a held them before they became catalogue data (issue 24): its
# control table (name, address, size, eeprom, writable, lo, hi, factory value) from the e-manual ...
OLD_AX12A_TABLE = (
    ("model_number", 0, 2, True, False, 0, 65535, 12),
    ("firmware", 2, 1, True, False, 0, 255, 24),
    ("id", 3, 1, True, True, 0, 253, 1),
    ("baud_rate", 4, 1, True, True, 0, 254, 1),
    ("return_delay_time", 5, 1, True, True, 0, 254, 250),
    ("cw_angle_limit", 6, 2, True, True, 0, 1023, 0),
    ("ccw_angle_limit", 8, 2, True, True, 0, 1023, 1023),
    ("temperature_limit", 11, 1, True, True, 0, 99, 70),
    ("min_voltage", 12, 1, True, True, 50, 250, 60),
    ("max_voltage", 13, 1, True, True, 50, 250, 140),
    ("max_torque", 14, 2, True, True, 0, 1023, 1023),
    ("status_return_level", 16, 1, True, True, 0, 2, 2),
    ("alarm_led", 17, 1, True, True, 0, 127, 36),
    ("shutdown", 18, 1, True, True, 0, 127, 36),
    ("torque_enable", 24, 1, False, True, 0, 1, 0),
    ("led", 25, 1, False, True, 0, 1, 0),
    ("cw_compliance_margin", 26, 1, False, True, 0, 255, 1),
    ("ccw_compliance_margin", 27, 1, False, True, 0, 255, 1),
    ("cw_compliance_slope", 28, 1, False, True, 0, 254, 32),
    ("ccw_compliance_slope", 29, 1, False, True, 0, 254, 32),
    ("goal_position", 30, 2, False, True, 0, 1023, 512),
    ("moving_speed", 32, 2, False, True, 0, 1023, 0),
    ("torque_limit", 34, 2, False, True, 0, 1023, 1023),
    ("present_position", 36, 2, False, False, 0, 65535, 512),
    ("present_speed", 38, 2, False, False, 0, 65535, 0),
    ("present_load", 40, 2, False, False, 0, 65535, 0),
    ("present_voltage", 42, 1, False, False, 0, 255, 120),
    ("present_temperature", 43, 1, False, False, 0, 255, 25),
    ("registered", 44, 1, False, False, 0, 255, 0),
    ("moving", 46, 1, False, False, 0, 255, 0),
    ("lock", 47, 1, False, True, 0, 1, 0),
    ("punch", 48, 2, False, True, 32, 1023, 32),
)


def test_the_catalogue_s_ax12a_is_the_old_ax12a_module_s():
    """Every AX-12A number hexcpg.ax12a held (e-manual, thesis Table 2.1), now the catalogue's and
    the units module's, equal to the last bit where the old module computed it the same way."""
    m = servo_model("AX-12A")
    assert (m.model_number, m.protocol) == (12, 1.0)
    assert m.stall_torque_nm == 1.5  # thesis Table 2.1
    assert m.no_load_speed_rad_s == 59.0 * 2.0 * math.pi / 60.0 == 6.178465552059927  # Table 2.1: 59 rpm
    assert m.mass_kg == 0.0546  # Table 2.1
    assert (m.position_ticks, m.max_tick, m.centre_tick) == (1024, 1023, 512)
    assert m.rad_per_tick == math.radians(300.0 / 1024) == 0.0051132692929521375  # 0.29 deg
    assert m.position_range_rad == math.radians(300.0)
    assert su.speed_rad_s_per_count(m) == 0.111 * 2.0 * math.pi / 60.0 == 0.011623892818282236  # 0.111 rpm
    assert su.rpm_to_rad_s(su.goal_speed_register(m).scale) == su.speed_rad_s_per_count(m)
    assert (su.direction_mask(m), su.load_full_scale(m)) == (0x400, 1023)
    assert su.load_nm_per_count(m) == 1.5 / 1023
    assert 1.0 / su.load_full_scale(m) == 0.0009775171065493646  # the old AX12A_LOAD_RESOLUTION
    assert su.return_delay_s(m, 1) == 2e-6 == su.RETURN_DELAY_UNIT_S
    assert su.baud_rate_bps(m, 1) == 1_000_000 and m.baud_clock_bps == su.P1_BAUD_CLOCK_BPS == 2_000_000
    assert (su.P1_DIRECTION_BIT, su.P1_MAGNITUDE_MAX, su.BAUD_TOLERANCE) == (0x400, 0x3FF, 0.03)
    rows = {(r.name, r.address, r.size, r.eeprom, r.writable) for r in m.registers}
    assert rows == {row[:5] for row in OLD_AX12A_TABLE}
    old = {row[0]: row for row in OLD_AX12A_TABLE}
    for r in m.registers:
        if r.initial is not None:
            assert r.initial == old[r.name][7], r.name
        if r.writable:  # the write ranges the emulator enforces: the e-manual's
            assert (r.lo, r.hi) == old[r.name][5:7], r.name


def test_a_protocol_1_model_needs_its_sign_and_baud_and_a_protocol_2_model_refuses_them():
    data = copy.deepcopy(_raw())
    del data["models"]["AX-18A"]["direction_bit"]
    with pytest.raises(ConfigError, match="required on a Protocol 1.0 model") as info:
        parse_catalogue(data, "servos.toml")
    assert info.value.key == 'models."AX-18A".direction_bit'
    data = copy.deepcopy(_raw())
    data["models"]["XL430-W250"]["baud_clock_bps"] = 2_000_000
    with pytest.raises(ConfigError, match="signed counts") as info:
        parse_catalogue(data, "servos.toml")
    assert info.value.key == 'models."XL430-W250".baud_clock_bps'
    for model, table in (("XL430-W250", {"1": 57600}), ("AX-12A", {"255": 7812.5}), ("AX-12A", {"x": 1e6})):
        data = copy.deepcopy(_raw())
        data["models"][model]["baud_table_bps"] = table
        with pytest.raises(ConfigError) as info:
            parse_catalogue(data, "servos.toml")
        assert info.value.key == f'models."{model}".baud_table_bps'


def test_each_protocol_1_models_position_registers_span_its_own_ticks():
    for name, last in (("AX-12A", 1023), ("AX-18A", 1023), ("MX-28", 4095)):  # e-manual: 0~1,023 and 0~4,095
        m = servo_model(name)
        assert m.max_tick == last
        for reg in ("goal_position", "cw_angle_limit", "ccw_angle_limit"):
            assert (m.register(reg).lo, m.register(reg).hi) == (0, last), (name, reg)
        assert m.register("ccw_angle_limit").initial == last  # factory: the whole travel
        assert not m.register("goal_position").accepts(last + 1)
    xl = servo_model("XL430-W250").register("goal_position")  # no range given: its 4 bytes
    assert (xl.lo, xl.hi, xl.range) == (0, 2**32 - 1, None)


def _register_row(data, model, name):
    return next(r for r in data["models"][model]["registers"] if r["name"] == name)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: _register_row(d, "MX-28", "goal_position").update(range=[0, 70000]), "got 70000"),
        (lambda d: _register_row(d, "MX-28", "goal_position").update(range=[10, 5]), "an integer in 10..65535"),
        (lambda d: _register_row(d, "AX-12A", "punch").update(range=[40, 1023]), "must lie in its range 40..1023"),
        (lambda d: _register_row(d, "AX-18A", "led").update(range=[0, 1, 2]), "[lo, hi]"),
    ],
)
def test_a_broken_register_range_is_refused_naming_the_register(edit, message):
    data = copy.deepcopy(_raw())
    edit(data)
    with pytest.raises(ConfigError) as info:
        parse_catalogue(data, "servos.toml")
    assert "registers[" in info.value.key and message in str(info.value), str(info.value)


@pytest.mark.parametrize("name", ["AX-12A", "AX-18A", "MX-28", "XL430-W250"])
def test_model_servo_map_scalar_conversions_are_its_array_ones(name, rng):
    """The bus's per-read paths (tick_to_rad, count_to_nm) give what the array conversions give,
    for each model, and they are the units module's pure functions of the joint's model."""
    from hexcpg.robot import load_robot
    from hexcpg.servo_units import ServoMap

    base = load_robot()
    robot = dataclasses.replace(base, servo_models=(name,) * base.n_joints)
    m = ServoMap.of(robot)
    model = servo_model(name)
    for _ in range(50):
        ticks = rng.integers(0, model.position_ticks, m.ids.shape)
        q = m.to_rad(ticks)
        inside = (q >= m.lower) & (q <= m.upper)  # beyond the joint limits a goal is clamped
        assert np.array_equal(m.to_ticks(q)[inside], ticks[inside]) and inside.any()
        i, j = int(rng.integers(6)), int(rng.integers(base.n_joints))
        assert m.tick_to_rad(i, j, int(ticks[i, j])) == pytest.approx(q[i, j], abs=1e-12)
    with pytest.raises(Exception, match=f"0..{model.max_tick}"):
        m.tick_to_rad(0, 0, model.position_ticks)
    q = rng.uniform(-2.0, 2.0, m.ids.shape)
    pure = su.rad_to_ticks(model, q, robot.servo_zero, robot.servo_direction, robot.lower, robot.upper)
    assert np.array_equal(m.to_ticks(q), pure)
    np.testing.assert_allclose(m.to_rad(pure), su.ticks_to_rad(model, pure, robot.servo_zero, robot.servo_direction))
    for raw in (0, 700, 1023, 1724, 2047):
        signed = -(raw & 0x3FF) if su.direction_mask(model) and raw & 0x400 else raw
        assert m.count_to_nm(0, 0, signed) == pytest.approx(
            float(base.servo_direction[0, 0] * su.load_to_nm(model, raw)), rel=1e-12
        )


def test_si_properties_follow_from_the_e_manual_units():
    xl = servo_model("XL430-W250")
    assert math.isclose(xl.rad_per_tick, 2 * math.pi / 4096, rel_tol=1e-12)
    assert math.isclose(xl.no_load_speed_rad_s, 61.0 * 2 * math.pi / 60, rel_tol=1e-12)
    # 0..4095 about centre 2048: -pi .. pi - one tick
    assert math.isclose(xl.lowest_angle_rad, -math.pi, rel_tol=1e-12)
    assert math.isclose(xl.highest_angle_rad, math.pi - xl.rad_per_tick, rel_tol=1e-12)
    assert xl.register("goal_position").address == 116 and xl.register("goal_position").size == 4
    with pytest.raises(UnknownNameError, match="goal_postion"):
        xl.register("goal_postion")
    with pytest.raises(UnknownNameError, match="AX-12A"):
        servo_model("AX-12")


def test_no_control_table_overlaps_and_protocol_1_stays_below_256():
    for m in servo_catalogue().values():
        spans = sorted((r.address, r.address + r.size) for r in m.registers)
        assert all(a_end <= b_start for (_, a_end), (b_start, _) in zip(spans, spans[1:])), m.name
        if m.protocol == 1.0:
            assert spans[-1][1] <= 256


@pytest.mark.parametrize(
    ("model", "edit", "message"),
    [
        (
            "AX-12A",
            {"size": 1, "range": [0, 255]},
            "AX-12A's goal_position is 1 byte(s): on Protocol 1.0 it is 2 bytes",
        ),
        ("XL430-W250", {"size": 2}, "XL430-W250's goal_position is 2 byte(s): on Protocol 2.0 it is 4 bytes"),
        ("MX-28", {"range": [0, 1023]}, "MX-28's goal_position range 0..1023 must hold every tick, 0..4095"),
    ],
)
def test_a_goal_position_register_a_sync_write_would_write_wrongly_is_refused(model, edit, message):
    # a 1-byte goal on Protocol 1.0 would move a real servo to the low byte of its goal
    data = copy.deepcopy(_raw())
    parse_catalogue(data, "servos.toml")  # the shipped entries pass
    _register_row(data, model, "goal_position").update(edit)
    with pytest.raises(ConfigError) as info:
        parse_catalogue(data, "servos.toml")
    assert info.value.key == f'models."{model}".registers' and message in str(info.value), str(info.value)


@pytest.mark.parametrize(
    ("edit", "key", "message"),
    [
        (
            lambda d: d["models"]["AX-12A"].update(stal_torque_nm=1.0),
            'models."AX-12A".stal_torque_nm',
            "did you mean 'stall_torque_nm'",
        ),
        (
            lambda d: d["models"]["AX-12A"]["registers"][0].update(adress=1),
            "registers[0].adress",
            "did you mean 'address'",
        ),
        (lambda d: d["models"]["XL430-W250"].update(protocol=3.0), "protocol", "one of 1.0, 2.0"),
        (lambda d: d["models"]["AX-18A"].update(model_number=12), "registers", "must equal model_number"),
        (lambda d: d["models"]["MX-28"]["registers"][1].update(size=2), "registers", "overlaps"),
        (
            lambda d: d["models"]["AX-12A"]["registers"].append(
                {"name": "far", "address": 300, "size": 1, "access": "R", "area": "ram"}
            ),
            "registers",
            "0..255",
        ),
        (lambda d: d["models"]["XM430-W350"].update(stall_torque_nm=-4.1), "stall_torque_nm", "> 0"),
        (lambda d: d["models"]["XM430-W350"]["registers"].pop(0), "registers", "'model_number' is required"),
    ],
)
def test_a_broken_entry_is_refused_naming_the_key(edit, key, message):
    data = copy.deepcopy(_raw())
    parse_catalogue(data, "servos.toml")  # the unedited file is fine
    edit(data)
    with pytest.raises(ConfigError, match="did you mean|one of|must equal|overlaps|0..255|> 0|is required") as info:
        parse_catalogue(data, "servos.toml")
    assert key in info.value.key and message in str(info.value)


def _robot_data():
    from importlib import resources as res

    return tomllib.loads((res.files("hexcpg.data") / "default_robot.toml").read_text())


def test_a_robot_names_its_servos_from_the_catalogue():
    from hexcpg.robot import parse_robot

    assert parse_robot(_robot_data(), "r.toml").servo_models == ("AX-12A",) * 4  # the thesis's, by default
    data = _robot_data()
    data["servos"]["model"] = ["AX-12A", "AX-18A", "MX-28", "AX-12A"]
    assert parse_robot(data, "r.toml").servo_models == ("AX-12A", "AX-18A", "MX-28", "AX-12A")
    data["servos"]["model"] = "AX-12"
    with pytest.raises(ConfigError, match="did you mean 'AX-12A'") as info:
        parse_robot(data, "r.toml")
    assert info.value.key == "servos.model"


def test_joint_limits_must_fit_the_named_servo_s_range():
    from hexcpg.robot import parse_robot

    data = _robot_data()
    data["leg"]["upper_deg"][3] = 200.0  # joint 4: 200 - 45 = 155 deg from its zero
    with pytest.raises(ConfigError, match=r"R?L1 joint 4.*AX-12A range 0-300 deg"):
        parse_robot(data, "r.toml")
    data["servos"]["model"] = "XL430-W250"  # 0-360 deg: +-180 about the zero
    assert parse_robot(data, "r.toml").upper[3] == pytest.approx(np.radians(200.0))


def test_the_simulation_s_servo_model_comes_from_each_joint_s_catalogue_entry():
    from hexcpg.robot import parse_robot
    from hexcpg.sim.model import Terrain, build_model

    data = _robot_data()
    data["servos"]["model"] = ["AX-12A", "MX-28", "AX-18A", "AX-12A"]
    model = build_model(parse_robot(data, "r.toml"), Terrain())
    for j, name in enumerate(["AX-12A", "MX-28", "AX-18A", "AX-12A"]):
        servo = servo_model(name)
        act = model.actuator(f"R2_j{j + 1}")
        np.testing.assert_allclose(act.forcerange, [-servo.stall_torque_nm, servo.stall_torque_nm])
        assert act.gainprm[0] == pytest.approx(10.0 * servo.stall_torque_nm / 1.5)  # kp 10 N m/rad for 1.5 N m
        damping = model.dof_damping[model.joint(f"R2_j{j + 1}").dofadr[0]]
        assert damping == pytest.approx(servo.stall_torque_nm / servo.no_load_speed_rad_s, rel=1e-8)
    assert model.actuator("R2_j2").forcerange[1] != model.actuator("R2_j1").forcerange[1]
