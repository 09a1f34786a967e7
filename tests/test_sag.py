"""Sag compensation (``--sag-compensation``, hexcpg.locomotion.sag): the stance joints commanded
ahead by their servos' deflection under the body and their lag under the motor's damping."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hexcpg.cli import main
from hexcpg.errors import ParameterError
from hexcpg.kinematics.body import foot_jacobians, foot_positions
from hexcpg.legs import N_LEGS
from hexcpg.locomotion.config import WalkConfig
from hexcpg.locomotion.controller import Controller
from hexcpg.robot import GRAVITY_MPS2, load_robot
from hexcpg.sim.batch import simulate_batch
from hexcpg.sim.profile import parse_profile, servo_sag
from hexcpg.sim.run import SimConfig, scene, simulate_walk

ROBOT = load_robot()
# the nominal robot of benchmarks/bench_identify_robust.py, and its worst hidden robot's servos:
# 0.6 of its stiffness (torque scale 0.72 over a ramp of 0.32 rad)
NOMINAL = {
    "ramp_rad": 0.27,
    "damping_nm_s_per_rad": 0.42,
    "friction_nm": 0.03,
    "armature_kg_m2": 6e-3,
    "backlash_rad": 0.009,
    "delay_s": 0.03,
    "torque_scale": 1.0,
}
SOFT = {**NOMINAL, "ramp_rad": 0.32, "torque_scale": 0.72}


def _profile(keys: dict) -> object:
    return parse_profile({"models": {"AX-12A": keys}}, "test")


# the thesis robot untraced: its lines are traced by other tests (tests/README.md)
@pytest.mark.parametrize("name", [pytest.param("thesis-hexapod", marks=pytest.mark.no_cover), "phantomx-ax12a"])
def test_the_weight_is_shared_so_that_the_stance_feet_balance_it_without_sliding(name):
    """The offsets are -C J^T F: recovered from them, the stance feet's forces sum to the robot's
    weight, straight up, with no moment about the body's origin, every foot pushing; the feet's
    deflections ``J C J^T F`` are one rigid motion of the body (the feet do not slide); a swing
    leg is left alone. On three feet (a tripod) and on all six, of a 4-joint and a 3-joint robot."""
    from hexcpg.shipped_robots import resolve_robot

    robot = resolve_robot(name)
    sag = servo_sag(robot, None, 0.01)
    q = np.tile(robot.standing_q, (N_LEGS, 1))
    feet, jac = foot_positions(robot, q), foot_jacobians(robot, q)
    weight = robot.total_mass_kg * GRAVITY_MPS2
    for stance in (np.array([1, 0, 1, 0, 1, 0], bool), np.ones(N_LEGS, bool)):
        off = sag.offsets(q, stance)
        assert np.all(off[~stance] == 0.0) and np.abs(off[stance]).max() > 1e-3
        tau = -off * sag.stiffness
        force = np.array([np.linalg.lstsq(jac[i].T, tau[i], rcond=None)[0] for i in range(N_LEGS)])
        assert np.allclose(np.einsum("ijk,ij->ik", jac, force), tau, atol=1e-12)  # tau = J^T F exactly
        assert np.allclose(force[stance].sum(axis=0), [0.0, 0.0, weight], atol=1e-9 * weight)
        assert np.allclose(np.cross(feet[stance], force[stance]).sum(axis=0), 0.0, atol=1e-9 * weight)
        assert (force[stance, 2] > 0).all()
        moved = np.einsum("ijk,ik->ij", jac, -off)[stance]  # each foot's deflection, body frame
        rigid = np.concatenate(
            [
                np.tile(np.eye(3), (stance.sum(), 1)),
                -np.stack([np.cross(p, np.eye(3)) for p in feet[stance]]).reshape(-1, 3),
            ],
            axis=1,
        )
        fit = np.linalg.lstsq(rigid, moved.ravel(), rcond=None)
        assert np.abs(rigid @ fit[0] - moved.ravel()).max() < 1e-6 * np.abs(moved).max()


def _stand_error_mm(profile, compensated: bool) -> float:
    """The worst foot's distance (mm, body frame) from the description's stand after 1 s held at
    the stand on the twin with ``profile``'s servos, commanded as is or compensated."""
    cfg = SimConfig(servo_profile=profile)
    backend, _ = scene(ROBOT, cfg)
    q = np.tile(ROBOT.standing_q, (N_LEGS, 1))
    cmd = servo_sag(ROBOT, profile, backend.dt_s).stand(q) if compensated else q
    backend.start(cmd)
    for _ in range(100):
        backend.command(cmd)
        backend.advance()
    got = foot_positions(ROBOT, backend.joint_state()[0])
    return float(1e3 * np.linalg.norm(got - foot_positions(ROBOT, q), axis=1).max())


def test_the_compensated_stand_stands_closer_to_where_the_description_puts_it():
    """The worst foot from the description's stand, held 1 s on the twin: on its own servos 1.8 mm
    uncompensated, 1.1 compensated; on the bench's nominal servos 2.8 and 1.6; on soft servos (0.6
    of the stiffness) 4.1 and 2.2. The goal of issue 25, within 2 mm, is met on the first two."""
    for profile, goal in ((None, 2.0), (_profile(NOMINAL), 2.0), (_profile(SOFT), 2.6)):
        plain, held = _stand_error_mm(profile, False), _stand_error_mm(profile, True)
        assert held <= 0.65 * plain and held <= goal, (plain, held)


def _speed(walk: WalkConfig, profile, sag_profile=None) -> float:
    res = simulate_walk(SimConfig(walk=replace(walk, duration_s=6.0), servo_profile=profile, sag_profile=sag_profile))
    assert not res.fell
    return res.speed_mps


def test_a_compensated_walk_keeps_its_speed_on_soft_servos():
    """The default tripod on servos at 0.6 of the nominal stiffness: 0.62 of its nominal speed as it
    is, 1.01 compensated from the robot's own profile (as identify fits it), and 0.89 from the
    nominal profile (a controller told the wrong servos still gains most of it)."""
    nominal, soft = _profile(NOMINAL), _profile(SOFT)
    plain = _speed(WalkConfig(), soft) / _speed(WalkConfig(), nominal)
    walk = WalkConfig(sag_compensation=True)
    v0 = _speed(walk, nominal)
    own, blind = _speed(walk, soft) / v0, _speed(walk, soft, nominal) / v0
    assert plain < 0.7, plain
    assert own >= 0.93, (plain, own, blind)
    assert blind >= 0.8, (plain, own, blind)


class _Commands:
    def __init__(self) -> None:
        self.q: list[np.ndarray] = []

    def on_tick(self, k, obs, action) -> None:
        self.q.append(action.q)

    def close(self) -> None:
        pass


def test_every_compensated_command_is_finite_and_within_the_joint_and_velocity_limits():
    """On servos so soft (a ramp of 1 rad at 0.2 of the stall torque) that the compensation asks
    past the joint limits and the velocity limit, every command stays within both, from the stand."""
    cfg = SimConfig(walk=WalkConfig(sag_compensation=True, duration_s=3.0))
    mushy = _profile({**NOMINAL, "ramp_rad": 1.0, "torque_scale": 0.2})
    seen = _Commands()
    controller_stand = Controller(cfg.walk, ROBOT, sag=servo_sag(ROBOT, mushy, 0.01)).q_stand
    try:
        simulate_walk(replace(cfg, servo_profile=mushy), observers=[seen])
    except ParameterError:
        pass  # the walk may fall or be unmeasurable on servos that soft: its commands are what count
    q = np.array([controller_stand, *seen.q])
    assert len(q) > 100 and np.isfinite(q).all()
    assert (q >= ROBOT.lower - 1e-12).all() and (q <= ROBOT.upper + 1e-12).all()
    step = np.abs(np.diff(q, axis=0)).max(axis=(0, 1))
    assert (step <= ROBOT.velocity_limit * 0.01 + 1e-9).all(), step / 0.01
    raw = servo_sag(ROBOT, mushy, 0.01).offsets(np.tile(ROBOT.standing_q, (N_LEGS, 1)), np.ones(N_LEGS, bool))
    assert np.abs(raw).max() > 0.3  # the limits were put to the test: the stand alone asks 0.3 rad ahead


def test_a_batch_walks_compensated_and_plain_walks_each_as_a_single_walk_does():
    """A batch of plain walks (ticked together) with a compensated one among them (walked alone):
    each walk bit for bit its single walk's, and the compensated commands not the plain ones."""
    sag = SimConfig(walk=WalkConfig(sag_compensation=True, duration_s=2.0))
    plain = [SimConfig(walk=WalkConfig(duration_s=2.0), seed=s) for s in (0, 1)]
    batched = simulate_batch([plain[0], sag, plain[1]])
    for cfg, got in zip([plain[0], sag, plain[1]], batched):
        assert np.array_equal(got.log.q_cmd, simulate_walk(cfg).log.q_cmd)
    assert np.abs(batched[1].log.q_cmd - batched[0].log.q_cmd).max() > 1e-3


def test_a_joint_without_a_pose_keeps_its_offset_and_the_rest_stay_compensated():
    """A non-finite joint (a leg the kernel could not place) carries no share and changes no
    offset; the command keeps it non-finite, for the backend to refuse, and the rest finite."""
    sag = servo_sag(ROBOT, None, 0.01)
    q = np.tile(ROBOT.standing_q, (N_LEGS, 1))
    offset = sag.stand(q) - q
    bad = q.copy()
    bad[2, 1] = np.nan
    out, kept = sag.command(bad, np.zeros_like(q), np.ones(N_LEGS, bool), q + offset, offset)
    assert np.isfinite(kept).all()
    assert np.isnan(out[2, 1]) and np.isfinite(np.delete(out, 2, axis=0)).all()


def test_serve_and_the_env_walk_a_compensated_walk_from_the_stand_they_command():
    """``serve`` starts its backend at the compensated stand (a config asking for it was refused
    there, and the stand its walks return to would have been the uncompensated one); the
    Gymnasium env compensates from the profile it was given."""
    from hexcpg.envs.hexapod import HexapodEnv
    from hexcpg.serve.session import open_session

    cfg = WalkConfig(sag_compensation=True, duration_s=1.0)
    session, backend = open_session(ROBOT, cfg, dry_run=True)
    try:
        q = np.tile(ROBOT.standing_q, (N_LEGS, 1))
        held = backend.inner._stand
        assert np.abs(held - servo_sag(ROBOT, None, 0.01).stand(q)).max() < 1e-12
        assert np.abs(held - q).max() > 1e-2
    finally:
        backend.close()
    env = HexapodEnv(walk=cfg)
    try:
        env.reset(seed=0)
        assert env._controller.sag is not None
    finally:
        env.close()


def test_optimize_randomize_compensates_each_drawn_robot_with_the_profile_it_was_given():
    """A robust search must not tell each drawn robot's controller its servos: its rollouts walk
    on the drawn robot, compensated from the profile given (as a robot's controller would be)."""
    from hexcpg.optimize.objective import Problem, rollout_config
    from hexcpg.optimize.space import space_from_bounds

    given = parse_profile({"models": {"AX-12A": NOMINAL}, "uncertainty": {"AX-12A": {"ramp_rad": 0.05}}}, "t")
    base = WalkConfig(sag_compensation=True)
    problem = Problem("speed", space_from_bounds([], base), base, seeds=(0, 1), servo_profile=given, randomize=True)
    for seed in (0, 1):
        cfg = rollout_config(problem, base, seed)
        assert cfg.sag_profile is given
        assert cfg.servo_profile.models["AX-12A"].ramp_rad != NOMINAL["ramp_rad"]  # a drawn robot


def test_a_walk_that_asks_for_it_without_the_servos_is_refused_before_anything_moves():
    with pytest.raises(ParameterError, match="sag-compensation"):
        Controller(WalkConfig(sag_compensation=True), ROBOT)


@pytest.mark.parametrize(
    "argv, says",
    [
        (["walk", "--sag-compensation", "--duration", "1"], "given to a walk on servos"),
        (["robot", "--dry-run", "--servo-profile", "x.toml", "--duration", "1"], "given with --sag-compensation"),
        (["robot", "--dry-run", "--sag-compensation", "--excite"], "without walking options"),
    ],
)
def test_the_cli_refuses_it_where_it_cannot_apply_in_one_line(argv, says, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0], err
