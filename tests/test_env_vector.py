"""hexcpg/Hexapod-v0 as a Gymnasium vector env (issue 29): N robots stepped together on a
thread pool walk exactly as N single envs with the same seeds and actions, autoreset included."""

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import hexcpg.envs  # noqa: E402,F401 - registers hexcpg/Hexapod-v0
from hexcpg.envs import ENV_ID, OBS_SIZE, HexapodEnv, HexapodVectorEnv  # noqa: E402
from hexcpg.envs.hexapod import ACT_SIZE  # noqa: E402
from hexcpg.errors import ParameterError  # noqa: E402

N, SEED, EPISODE_S = 3, 7, 0.5  # 5 decisions an episode: 7 steps cross one autoreset
STEPS = 7


def _actions(steps=STEPS, n=N):
    return np.random.default_rng(1).uniform(-1, 1, (steps, n, ACT_SIZE)).astype(np.float32)


def _singles(actions):
    """What N single envs give for the same seeds and actions, with the vector env's rule of
    Gymnasium's default autoreset (next step): the step after an episode's end is a reset."""
    obs, rew, term, trunc = [], [], [], []
    for i in range(N):
        env = HexapodEnv(episode_s=EPISODE_S)
        o, _ = env.reset(seed=SEED + i)
        rows, done = [o], False
        r_i, te_i, tr_i = [], [], []
        for a in actions[:, i]:
            if done:
                o, _ = env.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, _ = env.step(a)
            done = te or tr
            rows.append(o)
            r_i.append(r)
            te_i.append(te)
            tr_i.append(tr)
        env.close()
        obs.append(rows)
        rew.append(r_i)
        term.append(te_i)
        trunc.append(tr_i)
    return (np.array(obs).transpose(1, 0, 2), np.array(rew).T, np.array(term).T, np.array(trunc).T)


def _vector(actions, threads):
    envs = gym.make_vec(
        ENV_ID, num_envs=N, vectorization_mode="vector_entry_point", threads=threads, episode_s=EPISODE_S
    )
    try:
        assert isinstance(envs, HexapodVectorEnv) and envs.threads == threads
        o, _ = envs.reset(seed=SEED)
        obs, rew, term, trunc = [o], [], [], []
        for a in actions:
            o, r, te, tr, _ = envs.step(a)
            obs.append(o)
            rew.append(r)
            term.append(te)
            trunc.append(tr)
    finally:
        envs.close()
    return np.array(obs), np.array(rew), np.array(term), np.array(trunc)


@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
def test_the_vector_env_walks_as_single_envs_with_the_same_seeds_to_1e_9():
    actions = _actions()
    want = _singles(actions)
    got = _vector(actions, threads=2)
    assert got[0].shape == (STEPS + 1, N, OBS_SIZE)
    np.testing.assert_allclose(got[0], want[0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(got[1], want[1], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(got[2], want[2])
    np.testing.assert_array_equal(got[3], want[3])
    assert want[3][4].all() and not want[3][5:].any()  # the episodes ended at step 5, then reset
    assert len({tuple(np.round(o[:3], 6)) for o in got[0][-1]}) == N  # each robot its own seed


def test_one_thread_and_two_give_the_same_walks():
    actions = _actions(steps=3)
    one, two = _vector(actions, threads=1), _vector(actions, threads=2)
    for a, b in zip(one, two):
        np.testing.assert_array_equal(a, b)


def test_bad_sizes_are_refused_by_name():
    with pytest.raises(ParameterError, match="num_envs"):
        HexapodVectorEnv(num_envs=0)
    with pytest.raises(ParameterError, match="threads"):
        HexapodVectorEnv(num_envs=2, threads=0)
    with pytest.raises(ParameterError, match="decision_s"):
        HexapodVectorEnv(num_envs=2, decision_s=0.0)


def test_the_default_is_one_thread_and_gymnasiums_sync_env_agrees():
    """threads=1 by default (the module's docstring says why); Gymnasium's own SyncVectorEnv
    over the same registered env gives the same first steps."""
    actions = _actions(steps=2)
    envs = gym.make_vec(ENV_ID, num_envs=N, episode_s=EPISODE_S)
    assert isinstance(envs, HexapodVectorEnv) and envs.threads == 1
    envs.close()
    sync = gym.make_vec(ENV_ID, num_envs=N, vectorization_mode="sync", episode_s=EPISODE_S)
    try:
        o0, _ = sync.reset(seed=SEED)
        got = [o0] + [sync.step(a)[0] for a in actions]
    finally:
        sync.close()
    np.testing.assert_array_equal(np.array(got), _vector(actions, threads=2)[0])
