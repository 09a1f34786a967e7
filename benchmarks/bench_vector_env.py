"""Many robots per process for RL (issue 29): ``gymnasium.make_vec("hexcpg/Hexapod-v0")``.

Decisions per second of 4 robots (0.1 s decisions, random actions but for the frequency, held,
100 decisions after a reset)
stepped by :class:`hexcpg.envs.HexapodVectorEnv` on a pool of one thread per core (``threads=``), against
Gymnasium's own two ways over the same robots in the same round: ``SyncVectorEnv`` (the robots
in turn, one core) and ``AsyncVectorEnv`` (a process per robot). Medians of 3 rounds with their
range; the cores and the load are the section's provenance (benchmarks/provenance.py).
"""

from __future__ import annotations

import os
import statistics
import time

import numpy as np

NAME = "vector_env"
ROUNDS = 3
N_ENVS = 4
STEPS = 100
MODES = ("threads", "sync", "async")


def _pool_threads() -> int:
    """A thread per core this process may use."""
    return len(os.sched_getaffinity(0))


def _decisions_per_s(mode: str, steps: int) -> float:
    import gymnasium as gym

    import hexcpg.envs  # noqa: F401 - registers hexcpg/Hexapod-v0
    from hexcpg.envs import ENV_ID

    if mode == "threads":
        kind, extra = "vector_entry_point", {"threads": _pool_threads()}
    else:
        kind, extra = mode, {}
    envs = gym.make_vec(ENV_ID, num_envs=N_ENVS, vectorization_mode=kind, episode_s=60.0, **extra)
    try:
        envs.reset(seed=0)
        envs.step(np.zeros((N_ENVS, envs.single_action_space.shape[0]), np.float32))  # every robot's walker built
        actions = np.random.default_rng(0).uniform(-0.3, 0.3, (steps, *envs.action_space.shape)).astype(np.float32)
        actions[:, :, 0] = 0.0  # the frequency held: a new period builds a network (0.1-0.7 s) once per robot
        t0 = time.perf_counter()
        for a in actions:
            envs.step(a)
        return N_ENVS * steps / (time.perf_counter() - t0)
    finally:
        envs.close()


def run(quick: bool) -> dict:
    steps = 10 if quick else STEPS
    rounds = [{m: _decisions_per_s(m, steps) for m in MODES} for _ in range(ROUNDS)]
    out: dict[str, object] = {}
    for m in MODES:
        vals = [r[m] for r in rounds]
        out[m] = statistics.median(vals)
        out[m + "_range"] = [min(vals), max(vals)]
    for base in ("sync", "async"):
        ratios = [r["threads"] / r[base] for r in rounds]
        out[f"ratio_{base}"] = statistics.median(ratios)
        out[f"ratio_{base}_range"] = [min(ratios), max(ratios)]
    out.update(
        n_envs=N_ENVS,
        steps=steps,
        pool_threads=_pool_threads(),
    )
    return out


def rows(r: dict) -> list[tuple[str, str, str, str, str]]:
    def fig(m: str) -> str:
        lo, hi = r[m + "_range"]
        return f"{r[m]:.0f} decisions/s ({lo:.0f}-{hi:.0f})"

    what = (
        f"{r['n_envs']} robots of `hexcpg/Hexapod-v0` (0.1 s decisions, {r['steps']} random actions, the "
        "frequency held), "
        f"{r['pool_threads']} threads, median of {ROUNDS} rounds"
    )
    return [
        (
            f"{what}: `gymnasium.make_vec(..., threads=cores)` (HexapodVectorEnv, a thread per core) against "
            "Gymnasium's SyncVectorEnv",
            fig("threads"),
            f"SyncVectorEnv, the robots in turn: {fig('sync')}",
            f"{r['ratio_sync']:.2f}x ({r['ratio_sync_range'][0]:.2f}-{r['ratio_sync_range'][1]:.2f})",
            "faster than the robots in turn (issue 29 sets no figure): "
            + ("met" if r["ratio_sync_range"][0] > 1.0 else "not met, so threads default to 1"),
        ),
        (
            f"{what}: the same against Gymnasium's AsyncVectorEnv",
            fig("threads"),
            f"AsyncVectorEnv, a process per robot: {fig('async')}",
            f"{r['ratio_async']:.2f}x ({r['ratio_async_range'][0]:.2f}-{r['ratio_async_range'][1]:.2f})",
            "(issue 29 sets no figure)",
        ),
    ]


def notes(r: dict) -> str:
    return (
        "HexapodVectorEnv's robots walk as single envs with the same seeds, bit for bit "
        "(`tests/test_env_vector.py`). A thread per core can overlap one robot's physics (MuJoCo releases "
        "the GIL) only with another's Python, which holds it: an env's tick is about two thirds Python, so "
        "the threads gain little or lose to their switching. The cores and the load are the section's "
        "provenance, above."
    )
