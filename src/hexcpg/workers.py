"""How the package's process pools start their workers (optimize's :class:`~hexcpg.optimize.pool.LocalPool`,
identify's fit).

Forked from a server process that imported :data:`WORKER_PRELOAD` once (multiprocessing's
``forkserver``): as with ``spawn``, nothing of the parent's state is shared (the server is a fresh
interpreter, and each worker its fork), but a worker starts in milliseconds, where a spawned one
spent about 1 s on its imports (numba, MuJoCo, the simulation). Where the platform has no
forkserver, and on macOS (where a fork without exec after numpy's and numba's imports is not
safe; CPython spawns there by default), workers are spawned. The server starts with the first pool
of the process and lives as long as it: its environment (``NUMBA_*``, ``OMP_*``, ``MUJOCO_GL``, ...)
is the process's at that moment, and a variable set later does not reach the workers. The preload
list is multiprocessing's, for the whole process (a server another library started first keeps its own).
"""

from __future__ import annotations

import multiprocessing as mp
import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # no forkserver on Windows
    from multiprocessing.context import ForkServerContext, SpawnContext

# What the server imports before it forks: every module a worker of either pool runs.
WORKER_PRELOAD = ["hexcpg.optimize.objective", "hexcpg.identify.fit"]


def worker_context() -> ForkServerContext | SpawnContext:
    """The start method of the package's worker processes (see the module's docstring)."""
    if sys.platform != "linux" or "forkserver" not in mp.get_all_start_methods():
        return mp.get_context("spawn")  # macOS: a fork without exec after numpy's Accelerate is unsafe
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(WORKER_PRELOAD)
    return ctx


__all__ = ["WORKER_PRELOAD", "worker_context"]
