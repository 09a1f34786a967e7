"""Small argument checks shared by the sensor models and detectors (one-line errors), and the
numbers a user types as text (an option's value): each parsed, or a ValueError whose message
names the option, what it allows and the text (the CLI shows it as argparse's one-line error)."""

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


def parse_finite(text: str, name: str) -> float:
    """``text`` as a finite number."""
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{name} must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {text!r}")
    return value


def parse_positive(text: str, name: str) -> float:
    """``text`` as a finite number > 0."""
    value = parse_finite(text, name)
    if value <= 0:
        raise ValueError(f"{name} must be > 0, got {text!r}")
    return value


def parse_int(text: str, name: str) -> int:
    """``text`` as a whole number of any size or sign (its range is checked where it is used)."""
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"{name} must be a whole number (digits, e.g. 120), got {text!r}") from None


def parse_whole(text: str, name: str, lo: int, hi: int | None = None, why: str = "") -> int:
    """``text`` as a whole number in [lo, hi] (``why``: what the range is for, said when it is left)."""
    allowed = f"a whole number >= {lo}" if hi is None else f"a whole number in {lo}..{hi}"
    try:
        value = int(text)
    except ValueError:
        raise ValueError(f"{name} must be {allowed}, got {text!r}") from None
    if value < lo or (hi is not None and value > hi):
        raise ValueError(f"{name} must be {allowed}{why}, got {text!r}")
    return value


def parse_measure(text: str, name: str, unit: str) -> float:
    """``text`` as a finite number of ``unit``s (one message for either fault)."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number ({unit}), got {text!r}")
    return value


def parse_in_range(text: str, name: str, lo: float, hi: float) -> float:
    """``text`` as a number in [lo, hi]."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and lo <= value <= hi):
        raise ValueError(f"{name} must be a number in {lo:g}..{hi:g}, got {text!r}")
    return value


def parse_size(text: str, name: str, lo: int, hi: int) -> tuple[int, int]:
    """``text`` as WIDTHxHEIGHT (or widthXheight), each in [lo, hi] pixels."""
    w, x, h = str(text).lower().partition("x")
    try:
        size = (int(w), int(h))
    except ValueError:
        size = (0, 0)
    if not x or min(size) < lo or max(size) > hi:
        raise ValueError(f"{name} must be WIDTHxHEIGHT, {lo}..{hi} pixels each, got {text!r}")
    return size
