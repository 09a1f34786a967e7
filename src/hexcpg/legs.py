"""Leg names and numbering, shared by every layer.

The thesis numbers the legs 1..6 as L1, L2, L3, R3, R2, R1 (Ch. 2.1): left front to
left rear, then right rear to right front. Index ``i`` (0-based) of every per-leg
array in hexcpg is thesis leg ``i + 1``.
"""

from __future__ import annotations

from collections.abc import Iterable

from .errors import UnknownNameError

LEG_NAMES = ("L1", "L2", "L3", "R3", "R2", "R1")  # thesis numbering 1..6 (Ch. 2.1)
N_LEGS = len(LEG_NAMES)


def leg_index(name: str) -> int:
    """0-based index of a leg name such as ``"R2"`` (case-insensitive)."""
    key = str(name).strip().upper()
    if key not in LEG_NAMES:
        raise UnknownNameError("leg", name, LEG_NAMES)
    return LEG_NAMES.index(key)


def leg_indices(names: Iterable[str]) -> tuple[int, ...]:
    """Indices of several leg names, in the given order."""
    return tuple(leg_index(n) for n in names)
