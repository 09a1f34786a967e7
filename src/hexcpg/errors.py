"""The one exception hierarchy of hexcpg.

Every fault that a user can cause or meet is a :class:`HexcpgError`. Each subclass
carries the data that explains it, and its message names what was wrong and what is
allowed, so the CLI can print it as one line and exit with code 2.
"""

from __future__ import annotations


class HexcpgError(Exception):
    """Root of every error hexcpg raises on purpose."""


class ParameterError(HexcpgError, ValueError):
    """A parameter has a value outside what the model allows.

    Parameters
    ----------
    name : the parameter's name as the user wrote it.
    value : the offending value.
    allowed : a short phrase naming what is allowed, e.g. ``"> 0"``.
    """

    def __init__(self, name: str, value: object, allowed: str):
        self.name = name
        self.value = value
        self.allowed = allowed
        super().__init__(f"{name}={value!r} is not allowed: {name} must be {allowed}")


class ShapeError(HexcpgError, ValueError):
    """An array has the wrong shape or holds non-finite numbers."""

    def __init__(self, name: str, shape: tuple[int, ...], expected: str):
        self.name = name
        self.shape = shape
        self.expected = expected
        super().__init__(f"{name} has shape {shape}, expected {expected}")


class UnknownNameError(HexcpgError, KeyError):
    """A name (gait, leg, parameter, preset, ...) is not one hexcpg knows."""

    def __init__(self, kind: str, name: object, choices: tuple[str, ...]):
        self.kind = kind
        self.name = name
        self.choices = tuple(choices)
        super().__init__(f"unknown {kind} {name!r}; choose one of: {', '.join(self.choices)}")

    def __str__(self) -> str:  # KeyError would otherwise quote the message
        return str(self.args[0])


class NotOscillatingError(HexcpgError):
    """The oscillator or network does not oscillate, so it has no period.

    Parameters
    ----------
    reason : what was observed (decay to a fixed point, runaway, irregular, ...).
    """

    def __init__(self, reason: str):
        self.reason = reason
        super().__init__(f"no oscillation: {reason}")


class ConfigError(HexcpgError, ValueError):
    """A configuration file is malformed or holds a bad value."""

    def __init__(self, path: str, key: str, allowed: str):
        self.path = path
        self.key = key
        self.allowed = allowed
        super().__init__(f"{path}: {key}: {allowed}")
