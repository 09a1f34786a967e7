"""hexcpg/Hexapod-v0: the Gymnasium checker, a vectorised episode, falls, and the modulation."""

import math

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import hexcpg.envs  # noqa: E402,F401 - registers hexcpg/Hexapod-v0
from hexcpg.envs import ENV_ID, OBS_SIZE, PERIOD_LEVELS, HexapodEnv  # noqa: E402
from hexcpg.envs.hexapod import ACT_SIZE  # noqa: E402
from hexcpg.errors import ParameterError  # noqa: E402
from hexcpg.locomotion.config import WalkConfig  # noqa: E402

PUSH_NM = 20.0  # a roll torque on the base for 0.3 s: tips the 2.5 kg robot over (5 N m does not)


def test_check_env_passes():
    from gymnasium.utils.env_checker import check_env

    env = gym.make(ENV_ID, episode_s=1.0)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_one_vectorised_episode_of_four_environments_runs():
    n_actions = 5
    envs = gym.vector.AsyncVectorEnv([lambda: gym.make(ENV_ID, episode_s=0.5) for _ in range(4)])
    try:
        obs, _ = envs.reset(seed=[0, 1, 2, 3])
        assert obs.shape == (4, OBS_SIZE) and np.isfinite(obs).all()
        truncated = np.zeros(4, bool)
        for _ in range(n_actions):
            obs, reward, terminated, truncated, info = envs.step(np.zeros((4, ACT_SIZE), np.float32))
            assert np.isfinite(reward).all() and not terminated.any()
        assert truncated.all()  # 5 decisions of 0.1 s: the 0.5 s time limit
        # each env walked its own terrain-and-noise seed: their IMU readings differ
        assert len({tuple(np.round(o[:3], 6)) for o in obs}) == 4
    finally:
        envs.close()


def _episode(env, push_nm, seed=0):
    env.reset(seed=seed)
    u = env.unwrapped
    base = u._backend.model.body("base").id
    for n in range(u.max_actions):
        u._backend.data.xfrc_applied[base, 3] = push_nm if n < 3 else 0.0
        _, reward, terminated, truncated, info = env.step(np.zeros(ACT_SIZE, np.float32))
        if terminated or truncated:
            return n + 1, reward, terminated, truncated, info
    raise AssertionError("the time limit did not truncate")


def test_a_fall_terminates_and_a_walk_does_not():
    env = gym.make(ENV_ID, episode_s=2.0)
    n, _, terminated, truncated, info = _episode(env, 0.0)
    assert (n, terminated, truncated, info["fell"]) == (20, False, True, False)
    n, reward, terminated, truncated, info = _episode(env, PUSH_NM)
    assert terminated and not truncated and info["fell"] and n < 20
    assert reward < -0.5  # the fall's penalty (-1) outweighs any 0.1 s of walking
    env.close()


def test_actions_steer_the_cpg_through_the_controller():
    env = HexapodEnv(episode_s=3.0)
    periods = sorted({env.period_for(a) for a in np.linspace(-1, 1, 41)})
    assert len(periods) == PERIOD_LEVELS and periods[0] == pytest.approx(2 / math.sqrt(2))
    speeds = {}
    for name, a in (("base", [0, 0, 0, 0] + [0] * 6), ("faster", [1, 1, 0, 0] + [0] * 6)):
        env.reset(seed=4)
        got = [env.step(np.array(a, np.float32))[4]["speed_mps"] for _ in range(env.max_actions)]
        speeds[name] = float(np.mean(got[10:]))  # after the switch to the new cycle (~1 s)
    # a 1.41 s cycle with a 105 mm stroke against 2 s with 70 mm: ideally 2.1x as fast
    assert speeds["faster"] > 1.5 * speeds["base"] > 0


def test_per_leg_amplitude_steers_the_walk():
    env = HexapodEnv(walk=WalkConfig(heading_hold=False), episode_s=4.0)  # no heading hold to undo the turn
    turned = {}
    for name, legs in (("left longer", [1, 1, 1, -1, -1, -1]), ("right longer", [-1, -1, -1, 1, 1, 1])):
        obs, _ = env.reset(seed=4)
        yaw0 = float(obs[2])
        for _ in range(env.max_actions):
            obs, _, terminated, _, info = env.step(np.array([0, 0, 0, 0, *legs], np.float32))
            assert not terminated
        assert info["leg_scale"] == ((1.5,) * 3 + (0.5,) * 3 if name == "left longer" else (0.5,) * 3 + (1.5,) * 3)
        turned[name] = float(np.unwrap([yaw0, float(obs[2])])[1] - yaw0)
    # 105 mm strokes on one side, 35 mm on the other turn the body away from the longer side:
    # measured -0.29 and +0.30 rad over the 4 s (seed 4), against 0.002 rad with no per-leg action;
    # the bound is half the measured turn, and a walk that ignored the action would turn alike both times
    assert turned["left longer"] < -0.15 and turned["right longer"] > 0.15, turned
    env.close()


def test_custom_reward_and_bad_parameters():
    env = HexapodEnv(episode_s=0.3, reward=lambda info: 2.0 * info["speed_mps"])
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.zeros(ACT_SIZE, np.float32))
    assert reward == pytest.approx(2.0 * info["speed_mps"])
    with pytest.raises(ParameterError, match="decision_s"):
        HexapodEnv(decision_s=0.001)
    with pytest.raises(ParameterError, match="terrain"):
        HexapodEnv(terrain="mud")


def test_any_robot_description_and_terrain(tmp_path):
    from importlib import resources

    text = (resources.files("hexcpg.data") / "default_robot.toml").read_text()
    assert "mass_kg = 0.90" in text
    path = tmp_path / "robot.toml"
    path.write_text(text.replace("mass_kg = 0.90", "mass_kg = 1.40", 1))  # a body 0.5 kg heavier
    masses = {}
    for robot in (None, str(path)):
        env = gym.make(ENV_ID, robot=robot, terrain="rough:0.01", episode_s=0.5)
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs)
        masses[robot] = env.step(np.zeros(ACT_SIZE, np.float32))[4]["mass_kg"]
        env.close()
    assert masses[str(path)] - masses[None] == pytest.approx(0.5, abs=1e-9)


def test_an_action_of_the_wrong_size_or_a_nan_is_refused_by_name():
    env = HexapodEnv(episode_s=1.0)
    env.reset(seed=0)
    try:
        with pytest.raises(ParameterError, match=f"action=.*{ACT_SIZE} finite numbers"):
            env.command_for(np.zeros(4))  # the env's action before per-leg amplitudes
        with pytest.raises(ParameterError, match="action="):
            env.command_for(np.full(ACT_SIZE, np.nan))
        assert env.command_for(np.zeros(ACT_SIZE)).leg_scale == (1.0,) * 6
    finally:
        env.close()


def test_the_env_ticks_through_the_loop_so_observers_see_every_tick_and_can_cut_the_episode_off(tmp_path):
    """The env's control ticks are the loop's (io.loop.Loop.tick): a telemetry CSV given as an
    observer has a row a tick, flushed as it goes, and an observer's StopRun cuts the episode off
    (truncated: an outside stop, not the robot's failure)."""
    from hexcpg.io.backend import StopRun
    from hexcpg.io.telemetry import TelemetryCSV, load_log

    csv = tmp_path / "episode.csv"
    env = HexapodEnv(decision_s=0.1, episode_s=1.0, observers=[TelemetryCSV(csv)])
    env.reset(seed=1)
    steps = 4
    for _ in range(steps):
        env.step(np.zeros(ACT_SIZE))
    log = load_log(csv)  # before close: every row is on disk already
    assert len(log.t) == steps * env.ticks_per_action
    np.testing.assert_allclose(np.diff(log.t), 1.0 / env.walk.control_hz, atol=1e-6)
    assert np.all(np.isfinite(log.q_cmd)) and np.all(np.isfinite(log.q_meas))
    env.close()

    class StopAt:
        def __init__(self, k):
            self.k, self.seen = k, 0

        def on_tick(self, k, obs, action):
            self.seen += 1
            if k == self.k:
                raise StopRun("the test's observer stopped it")

        def close(self):
            pass

    stop = StopAt(15)  # in the second action's ticks (10 a decision)
    env = HexapodEnv(decision_s=0.1, episode_s=1.0, observers=[stop])
    env.reset(seed=1)
    _, _, terminated, truncated, info = env.step(np.zeros(ACT_SIZE))
    assert not terminated and info["stopped"] is None
    _, _, terminated, truncated, info = env.step(np.zeros(ACT_SIZE))
    assert truncated and not terminated and info["stopped"] == "the test's observer stopped it", info
    assert stop.seen == 16
