"""Small argument checks shared by the sensor models and detectors (one-line errors)."""

from __future__ import annotations

import math

import numpy as np

from .errors import ParameterError


def as_float_or_none(value: object) -> np.ndarray | None:
    """``value`` as a float array, or None if it is ragged or not numeric."""
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return None


def check_scalar(name: str, value, allowed: str, lo: float = 0.0, strict: bool = False) -> float:
    """``value`` as a finite float ``> lo`` (strict) or ``>= lo``, or :class:`ParameterError`."""
    try:
        x = float(value) if np.ndim(value) == 0 and not isinstance(value, (bool, np.bool_)) else math.nan
    except (TypeError, ValueError):
        x = math.nan
    if not math.isfinite(x) or (x <= lo if strict else x < lo):
        raise ParameterError(name, value, allowed)
    return x
