"""``hexcpg/Hexapod-v0`` as a Gymnasium vector env: many robots per process (issue 29).

``gymnasium.make_vec("hexcpg/Hexapod-v0", num_envs=N)`` builds a :class:`HexapodVectorEnv`:
N :class:`~.hexapod.HexapodEnv` robots, each with its own ``MjData`` and controller, whose
decisions may be stepped together on a pool of ``threads`` threads (default 1: in turn). MuJoCo's
``mj_step`` releases the GIL, so one robot's physics can run beside another's Python; the robots
share nothing, so the same seed gives the same walk as a single env, bit for bit, on any number
of threads (``tests/test_env_vector.py``). Batching, autoreset (Gymnasium's modes) and the spaces
are :class:`gymnasium.vector.SyncVectorEnv`'s; only where each robot's step runs differs.

Threads do not pay yet: an env's tick is about two thirds Python (the controller, the reads,
the reward's sums), which holds the GIL, so 2 threads on 2 cores measured 0.77-1.18x of the
robots in turn (``python benchmarks/run.py --only vector_env``). Hence the default of 1.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import iterate

from ..errors import ParameterError
from .hexapod import HexapodEnv


class _Prefetched(gym.Wrapper[np.ndarray, np.ndarray, np.ndarray, np.ndarray]):
    """A robot whose next step may have been taken already (on the pool): ``step`` hands over
    that result, else steps now."""

    def __init__(self, env: HexapodEnv):
        super().__init__(env)
        self.ready: tuple[np.ndarray, float, bool, bool, dict[str, Any]] | None = None

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        done, self.ready = self.ready, None
        if done is not None:
            return done
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, float(reward), terminated, truncated, info


class HexapodVectorEnv(gym.vector.SyncVectorEnv):
    """``num_envs`` robots of :class:`~.hexapod.HexapodEnv` (``env_kwargs`` as its keywords),
    stepped together on ``threads`` threads (default 1: in turn, as
    :class:`~gymnasium.vector.SyncVectorEnv` does; see the module's docstring)."""

    def __init__(
        self,
        num_envs: int = 1,
        threads: int = 1,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        **env_kwargs: Any,
    ):
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ParameterError("num_envs", num_envs, "a whole number of robots >= 1")
        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
            raise ParameterError("threads", threads, "a whole number of threads >= 1")
        HexapodEnv(**env_kwargs).close()  # bad keywords refused once, before N robots are built
        super().__init__(
            [lambda: _Prefetched(HexapodEnv(**env_kwargs)) for _ in range(num_envs)], autoreset_mode=autoreset_mode
        )
        self.threads = threads
        self._pool = ThreadPoolExecutor(threads, thread_name_prefix="hexapod") if threads > 1 else None

    def _stepping(self) -> Sequence[int]:
        """The robots that step (not reset) this call, by the autoreset mode's rule."""
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            return [i for i in range(self.num_envs) if not self._autoreset_envs[i]]
        return range(self.num_envs)

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if self._pool is not None:
            acts = list(iterate(self.action_space, actions))
            envs: list[_Prefetched] = self.envs  # type: ignore[assignment]
            futures: dict[int, Future[tuple[Any, ...]]] = {
                i: self._pool.submit(envs[i].env.step, acts[i]) for i in self._stepping()
            }
            results, errors = {}, []
            for i, f in futures.items():  # every robot's step ends before anything is handed over
                try:
                    results[i] = f.result()
                except BaseException as exc:
                    errors.append(exc)
            if errors:
                raise errors[0]
            for i, r in results.items():
                envs[i].ready = r
        return super().step(actions)

    def close_extras(self, **kwargs: Any) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        super().close_extras(**kwargs)


__all__ = ["HexapodVectorEnv"]
