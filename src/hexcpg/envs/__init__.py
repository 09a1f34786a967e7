"""Gymnasium environments: ``import hexcpg.envs`` registers ``hexcpg/Hexapod-v0``.

``gymnasium.make("hexcpg/Hexapod-v0", robot=..., terrain=...)`` builds a
:class:`~.hexapod.HexapodEnv` (any keyword of it may be given);
``gymnasium.make_vec("hexcpg/Hexapod-v0", num_envs=N, ...)`` a :class:`~.vector.HexapodVectorEnv`
of N robots stepped together on a thread pool (``threads=``).
"""

import gymnasium as gym

from .hexapod import ACT_SIZE, OBS_SIZE, PERIOD_LEVELS, HexapodEnv, obs_size
from .vector import HexapodVectorEnv

ENV_ID = "hexcpg/Hexapod-v0"

if ENV_ID not in gym.registry:
    gym.register(
        id=ENV_ID,
        entry_point="hexcpg.envs.hexapod:HexapodEnv",
        vector_entry_point="hexcpg.envs.vector:HexapodVectorEnv",
    )

__all__ = ["ENV_ID", "HexapodEnv", "HexapodVectorEnv", "ACT_SIZE", "OBS_SIZE", "PERIOD_LEVELS", "obs_size"]
