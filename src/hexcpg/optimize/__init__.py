"""Gait optimisation: CMA-ES over headless MuJoCo rollouts, on local processes or Ray.

``hexcpg optimize`` (:mod:`hexcpg.cli.optimize`) declares a :class:`~.space.SearchSpace`, a
:class:`~.objective.Problem` (objective, constraints, terrain and noise seeds) and
:class:`~.search.Settings`, and runs :func:`~.search.optimize` on a :class:`~.pool.LocalPool`
or a :class:`~.pool.RayPool`. The names below are imported on first use, so that the CLI's
parser does not load MuJoCo.
"""

from __future__ import annotations

import importlib
from typing import Any

_WHERE = {
    "OBJECTIVES": "options",
    "Evaluation": "objective",
    "Problem": "objective",
    "evaluate": "objective",
    "LocalPool": "pool",
    "RayPool": "pool",
    "OptimizeResult": "search",
    "Settings": "search",
    "optimize": "search",
    "remeasure": "search",
    "write_results": "search",
    "Bound": "space",
    "SearchSpace": "space",
    "check_space": "space",
    "parse_bound": "space",
}


def __getattr__(name: str) -> Any:
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)


__all__ = sorted(_WHERE)
