"""The servo catalogue: loads, agrees with hexcpg.ax12a, and refuses broken entries."""

import copy
import dataclasses
import math
import tomllib
from importlib import resources

import numpy as np
import pytest

from hexcpg import ax12a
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


def test_ax12a_module_agrees_with_its_catalogue_entry():
    m = servo_model("AX-12A")
    assert m.model_number == ax12a.AX12A_MODEL_NUMBER
    assert m.stall_torque_nm == ax12a.AX12A_STALL_TORQUE_NM
    assert math.isclose(m.no_load_speed_rad_s, ax12a.AX12A_NO_LOAD_SPEED_RAD_S, rel_tol=1e-12)
    assert m.mass_kg == ax12a.AX12A_MASS_KG
    assert math.isclose(m.rad_per_tick, ax12a.AX12A_RAD_PER_TICK, rel_tol=1e-12)
    assert (m.position_ticks, m.centre_tick) == (ax12a.AX12A_TICKS, ax12a.AX12A_CENTRE_TICK)
    rows = {(r.name, r.address, r.size, r.writable, r.eeprom) for r in m.registers}
    table = {(r.name, r.address, r.size, r.writable, r.eeprom) for r in ax12a.CONTROL_TABLE}
    assert rows == table
    for r in m.registers:
        if r.initial is not None:
            assert r.initial == ax12a.REG[r.name].default, r.name
        if r.writable:  # the write ranges the emulator enforces: the e-manual's, as hexcpg.ax12a has them
            assert (r.lo, r.hi) == (ax12a.REG[r.name].lo, ax12a.REG[r.name].hi), r.name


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
    for each model; on the AX-12A both are hexcpg.ax12a's (the twin's and the touch detector's units)."""
    from hexcpg.robot import load_robot
    from hexcpg.servos import ModelServoMap

    base = load_robot()
    robot = dataclasses.replace(base, servo_models=(name,) * base.n_joints)
    m = ModelServoMap.of(robot)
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
    if name == "AX-12A":
        q = rng.uniform(-2.0, 2.0, m.ids.shape)
        assert np.array_equal(m.to_ticks(q), ax12a.ServoMap.of(robot).to_ticks(q))
        for raw in (0, 700, 1023, 1724, 2047):
            signed = -(raw & 0x3FF) if raw & 0x400 else raw
            assert m.count_to_nm(0, 0, signed) == pytest.approx(
                float(base.servo_direction[0, 0] * ax12a.load_to_nm(raw)), rel=1e-12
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
