"""Servo profiles (issue 28): validated on load, the default is the twin's constants, and the
MuJoCo model implements every key (gain, force limit, damping, friction, armature, delay, backlash)."""

from __future__ import annotations

import numpy as np
import pytest

from hexcpg.errors import ConfigError
from hexcpg.legs import N_LEGS
from hexcpg.robot import load_robot
from hexcpg.servos import servo_model
from hexcpg.sim.backend import MujocoBackend
from hexcpg.sim.model import build_model, parse_terrain
from hexcpg.sim.profile import (
    PROFILE_KEYS,
    ServoParams,
    apply_profile,
    default_profile,
    load_profile,
    parse_profile,
    profile_toml,
)
from hexcpg.sim.servo import CommandShaper

ROW = default_profile().models["AX-12A"].to_dict()


def test_default_profile_is_the_models_constants() -> None:
    """Every catalogue model's default damping is its stall torque over its no-load speed (to the
    4 figures the file keeps), and a model built with it matches the model as built."""
    prof = default_profile()
    for name, p in prof.models.items():
        s = servo_model(name)
        assert p.damping_nm_s_per_rad == pytest.approx(s.stall_torque_nm / s.no_load_speed_rad_s, rel=5e-4)
    robot = load_robot()
    built, profiled = build_model(robot, parse_terrain("flat")), build_model(robot, parse_terrain("flat"))
    apply_profile(profiled, robot, prof)
    for field in ("dof_damping", "dof_frictionloss", "dof_armature", "actuator_gainprm", "actuator_forcerange"):
        np.testing.assert_allclose(getattr(profiled, field), getattr(built, field), rtol=5e-4, err_msg=field)


def test_profile_round_trips_through_toml(tmp_path) -> None:
    prof = parse_profile(
        {"models": {"AX-12A": {**ROW, "ramp_rad": 0.2}}, "joints": {"j2": {"delay_s": 0.02}}, "uncertainty": {}},
        "x",
    )
    path = tmp_path / "p.toml"
    path.write_text(profile_toml(prof, "a test"))
    back = load_profile(path)
    assert back.models == prof.models and back.joints == prof.joints
    assert back.params("AX-12A", "L1", 2).delay_s == 0.02 and back.params("AX-12A", "L1", 1).delay_s == 0.0


@pytest.mark.parametrize(
    ("table", "needle"),
    [
        ({"models": {"AX-12A": {**ROW, "stiffness": 1.0}}}, "unknown key"),
        ({"models": {"AX-12A": {**ROW, "ramp_rad": 5.0}}}, "out of range"),
        ({"models": {"AX-12A": {**ROW, "delay_s": -0.01}}}, "out of range"),
        ({"models": {"AX-12A": {k: v for k, v in ROW.items() if k != "delay_s"}}}, "missing delay_s"),
        ({"models": {"AX-99": ROW}}, "not a catalogue model"),
        ({"models": {"AX-12A": ROW}, "joints": {"L7_j2": {"delay_s": 0.0}}}, "a joint row"),
        ({"models": {"AX-12A": ROW}, "servo": {}}, "unknown table"),
        ({"models": {"AX-12A": {**ROW, "friction_nm": "a lot"}}}, "a finite number"),
    ],
)
def test_bad_profiles_are_one_line(table: dict, needle: str) -> None:
    with pytest.raises(ConfigError) as e:
        parse_profile(table, "bad.toml")
    assert needle in str(e.value) and "\n" not in str(e.value)


def test_cli_refuses_a_bad_profile_with_exit_2(tmp_path, capsys) -> None:
    """sim, emulate --sim and twin-check read the profile before anything moves (in process, as
    the command runs)."""
    from hexcpg.cli import main

    bad = tmp_path / "bad.toml"
    bad.write_text('[models."AX-12A"]\nramp_rad = 0.15\nspring = 2\n')
    for argv in (["sim", "--duration", "4.01"], ["emulate", "--sim", "--duration", "1"], ["twin-check"]):
        assert main([*argv, "--servo-profile", str(bad)]) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and "spring" in err and "Traceback" not in err, err
    assert main(["emulate", "--servo-profile", str(bad)]) == 2
    assert "used with --sim" in capsys.readouterr().err


def test_shaper_delays_by_a_fraction_of_a_tick_and_plays_on_reversal() -> None:
    """A 2.5-tick delay: a step shows half at tick 2 after it and whole at tick 3. A play of 0.1 rad:
    a reversal moves the target only after the command came back 0.1 rad."""
    sh = CommandShaper(np.full((1, 1), 2.5), np.zeros((1, 1)))
    sh.reset(np.zeros((1, 1)))
    got = [float(sh.shape(np.ones((1, 1)))[0, 0]) for _ in range(5)]
    assert got == pytest.approx([0.0, 0.0, 0.5, 1.0, 1.0])
    play = CommandShaper(np.zeros((1, 1)), np.full((1, 1), 0.1))
    play.reset(np.zeros((1, 1)))
    path = [0.2, 0.15, 0.1, 0.05, 0.2]
    got = [float(play.shape(np.full((1, 1), v))[0, 0]) for v in path]
    assert got == pytest.approx([0.15, 0.15, 0.15, 0.1, 0.15])


def _held_error(profile_row: dict) -> tuple[float, float]:
    """Joint 2's sag (rad) and its load (N m) after standing 1 s under a profile."""
    robot = load_robot()
    prof = parse_profile({"models": {"AX-12A": profile_row}}, "t")
    b = MujocoBackend(build_model(robot, parse_terrain("flat")), robot, 0.01, profile=prof)
    b.start(np.tile(robot.standing_q, (N_LEGS, 1)))
    q, _, tau = b.joint_state()
    return float(np.mean(np.abs(q[:, 1] - robot.standing_q[1]))), float(np.mean(np.abs(tau[:, 1])))


def test_the_ramp_sets_the_gain_the_legs_sag_under() -> None:
    """Standing, joint 2 carries the body: its sag is load / kp, kp = stall / ramp. A ramp twice as
    long sags twice as far (10 %: the load shifts a little as the body sinks)."""
    sag1, load1 = _held_error(ROW)
    sag2, load2 = _held_error({**ROW, "ramp_rad": 2 * ROW["ramp_rad"]})
    assert sag1 == pytest.approx(load1 * ROW["ramp_rad"] / 1.5, rel=0.1)
    assert sag2 / sag1 == pytest.approx(2.0 * load2 / load1, rel=0.1)


def test_every_key_is_in_the_dataclass() -> None:
    assert set(PROFILE_KEYS) == {f for f in ServoParams.__dataclass_fields__}


def test_sample_profile_draws_within_the_uncertainty_and_the_ranges() -> None:
    """500 draws of ramp_rad 0.2 +- 0.02: mean within 3 sd/sqrt(n), sd within 10 %; a key at its
    range's edge is clipped into it; keys without uncertainty stay."""
    from hexcpg.sim.profile import sample_profile

    prof = parse_profile(
        {
            "models": {"AX-12A": {**ROW, "ramp_rad": 0.2, "delay_s": 0.0}},
            "uncertainty": {"AX-12A": {"ramp_rad": 0.02, "delay_s": 0.01}},
        },
        "u",
    )
    rng = np.random.default_rng(1)
    draws = [sample_profile(prof, rng).models["AX-12A"] for _ in range(500)]
    ramps = np.array([d.ramp_rad for d in draws])
    assert abs(ramps.mean() - 0.2) < 3 * 0.02 / np.sqrt(500)
    assert ramps.std() == pytest.approx(0.02, rel=0.1)
    assert min(d.delay_s for d in draws) == 0.0 and max(d.delay_s for d in draws) > 0.01
    assert {d.damping_nm_s_per_rad for d in draws} == {ROW["damping_nm_s_per_rad"]}


def test_the_env_takes_a_servo_profile_and_randomizes_per_episode(tmp_path) -> None:
    from hexcpg.envs.hexapod import HexapodEnv

    path = tmp_path / "p.toml"
    text = profile_toml(
        parse_profile({"models": {"AX-12A": ROW}, "uncertainty": {"AX-12A": {"damping_nm_s_per_rad": 0.05}}}, "u")
    )
    path.write_text(text)
    env = HexapodEnv(servo_profile=str(path), randomize=True, episode_s=0.2)
    seen = set()
    for seed in (0, 1):
        env.reset(seed=seed)
        seen.add(float(env._backend.model.dof_damping[env._backend.model.joint("L1_j2").dofadr[0]]))
    assert len(seen) == 2
    with pytest.raises(Exception, match="uncertainty"):
        HexapodEnv(randomize=True)


def test_optimize_randomize_draws_one_robot_a_seed() -> None:
    """--randomize: each seed's rollouts run on a robot drawn from the profile's uncertainty, the
    same robot for every candidate on that seed; without [uncertainty] it is refused."""
    from hexcpg.errors import ParameterError
    from hexcpg.locomotion.config import WalkConfig
    from hexcpg.optimize.objective import Problem, rollout_config
    from hexcpg.optimize.space import space_from_bounds

    row = {**ROW, "delay_s": 0.05}  # 5 sd inside the range: no draw is clipped to the same edge
    prof = parse_profile({"models": {"AX-12A": row}, "uncertainty": {"AX-12A": {"delay_s": 0.01}}}, "u")
    base = WalkConfig()
    problem = Problem("speed", space_from_bounds([], base), base, servo_profile=prof, randomize=True)
    delay = [rollout_config(problem, base, s).servo_profile.models["AX-12A"].delay_s for s in (0, 1, 0)]
    assert delay[0] == delay[2] != delay[1]
    assert rollout_config(Problem("speed", space_from_bounds([], base), base), base, 0).servo_profile is None
    with pytest.raises(ParameterError, match="uncertainty"):
        Problem("speed", space_from_bounds([], base), base, servo_profile=default_profile(), randomize=True)
