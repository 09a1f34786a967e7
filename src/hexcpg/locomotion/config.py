"""The one validated walking configuration, and the commands that change a running walk.

Every backend (kinematic, MuJoCo, hardware) walks from a :class:`WalkConfig`. It is
built from defaults, a TOML file (:func:`load_config`) and CLI options
(:func:`hexcpg.cli.common.add_walk_options`, :func:`~hexcpg.cli.common.config_from_args`), in that order of precedence.
A walk can be changed while it runs by :class:`Command` s: scheduled ones (the
``schedule`` of a config, ``--transitions``, a JSON-lines ``--script``) and live ones read
without blocking from stdin (:class:`CommandStream`). SI units, radians throughout.

A command line / script line / ``[[schedule]]`` table uses the keys ``t`` (s from the
start), ``gait``, ``heading`` (rad), ``yaw_rate`` (rad/s), ``period`` (s),
``step_length`` (m), ``speed`` (m/s), ``leg_scale`` (6 numbers: each leg's stroke, times the
step length, in leg order L1 L2 L3 R3 R2 R1) and ``stop`` (bool).
"""

from __future__ import annotations

import difflib
import json
import math
import numbers
import os
import reprlib
import select
import sys
from collections import deque
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from ..cpg.gaits import GAIT_NAMES, PRESET_NAMES, Coupling, gait_spec
from ..errors import ConfigError, HexcpgError, ParameterError, UnknownNameError
from ..inputs import load_toml, parse_json, read_text
from ..legs import N_LEGS

try:
    from .tracking import LAWS
except ImportError:
    from .tracking import LAWS

MAX_STEP_LENGTH_M = 0.2
MAX_LIFT_M = 0.08
MAX_CONTROL_HZ = 1000.0
# The tracking laws step the feet by one tick's motion and the touch detector samples the load
# once a tick: both assume ticks of at most 0.1 s (20 ticks in the default 2 s CPG cycle). Far
# below it a tick lasts days (--rate 1e-6: 11.6 days), and the audit of issue 11 saw
# `twin-check --rate 0.001` and `walk --rate 1e-6` hang, deaf to signals.
MIN_CONTROL_HZ = 10.0
# hexcpg walk and sim (and each optimize rollout) keep every tick: ~2-4 KB a tick -> <= 2 GB
# (measured with `/usr/bin/time -f "%e s %M KB" hexcpg sim ...`, 2 cores, 2026-12-15)
MAX_RECORDED_TICKS = 500_000
MAX_LEG_SCALE = 2.0  # a leg's stroke at most twice the step length (and never beyond MAX_STEP_LENGTH_M)
MAX_DUTY_FACTOR = 0.95  # a swing of 5 % of the cycle; the servos' speed bounds it further (optimize.space)
MAX_STAND_OFFSET_RAD = math.pi / 2  # the robot's joint limits bound it further (locomotion.stand)
# A proportional attitude gain above 1 rad/rad corrects more than the tilt measured (it overshoots).
MAX_ATTITUDE_KP = 1.0
# The CPG cycle: the walker calibrates over whole cycles, ~2.5 MB and ~30 ms of warm-up a
# period-second (`hexcpg walk --period`, 2 cores, 2026-12-15); below 0.1 s the CPG, stepped at
# 1 ms, stops oscillating for some gaits (0.02 s: every one; measured 2026-12-23). Above 20 s
# (10x the thesis's 2 s cycle) a live change's build slices outgrow a tick's spare time: ~7 ms
# a slice for a 20 s cycle, 63 ms for a 100 s one (issue 23: no tick over 2 x dt).
MIN_PERIOD_S = 0.1
MAX_PERIOD_S = 20.0
# A heading is an angle (one turn either way); a yaw rate of a turn a second is far beyond a
# 0.07 m/s hexapod, and values like 1e300 overflow the controller's arithmetic.
MAX_HEADING_RAD = 2 * math.pi
MAX_YAW_RATE_RAD_S = 2 * math.pi
INF = math.inf


@dataclass(frozen=True)
class Limit:
    """The range one number of a walk must lie in, wherever it comes from: a CLI option, a
    ``--config`` key, a ``--script``, ``--commands -`` or WebSocket line, or the Python API.

    ``low`` and ``high`` bound it (``low_open``, ``high_open``: that bound itself is not
    allowed); ``allowed`` is the phrase a refusal names it with (``"in [0, 0.2] m"``).
    """

    low: float
    high: float
    allowed: str
    low_open: bool = False
    high_open: bool = False

    def holds(self, x: float) -> bool:
        above = x > self.low if self.low_open else x >= self.low
        return above and (x < self.high if self.high_open else x <= self.high)

    def check(self, name: str, v: object) -> float:
        """``float(v)`` if it is a finite real number in range, else ParameterError naming ``name``."""
        return _check_number(name, v, self.allowed, self.holds)


# The one table of limits (WalkConfig and Command field -> Limit). WalkConfig, Command (and so
# the CLI, --config, --script, --commands - and the dashboard) check every number with it.
LIMITS: dict[str, Limit] = {
    "t_s": Limit(0.0, INF, ">= 0 s"),
    "period_s": Limit(
        MIN_PERIOD_S,
        MAX_PERIOD_S,
        f"<= {MAX_PERIOD_S:g} s and > 0 s: {MIN_PERIOD_S:g} s at least (the CPG steps at 1 ms; the walker "
        "calibrates over whole cycles)",
    ),
    "step_length_m": Limit(0.0, MAX_STEP_LENGTH_M, f"in [0, {MAX_STEP_LENGTH_M}] m"),
    "lift_m": Limit(0.0, MAX_LIFT_M, f"in [0, {MAX_LIFT_M}] m"),
    "heading_rad": Limit(-MAX_HEADING_RAD, MAX_HEADING_RAD, "a finite angle in [-2 pi, 2 pi] rad"),
    "yaw_rate_rad_s": Limit(
        -MAX_YAW_RATE_RAD_S, MAX_YAW_RATE_RAD_S, "a finite rate in [-2 pi, 2 pi] rad/s (a turn a second)"
    ),
    # a speed is a stroke per stance: the controller refuses one whose stroke exceeds MAX_STEP_LENGTH_M
    "speed_mps": Limit(0.0, INF, ">= 0 m/s"),
    "leg_scale": Limit(0.0, MAX_LEG_SCALE, f"6 numbers in [0, {MAX_LEG_SCALE:g}], one per leg (L1 L2 L3 R3 R2 R1)"),
    "control_hz": Limit(
        MIN_CONTROL_HZ,
        MAX_CONTROL_HZ,
        f"in [{MIN_CONTROL_HZ:g}, {MAX_CONTROL_HZ:g}] Hz (ticks of at most {1 / MIN_CONTROL_HZ:g} s)",
    ),
    "duration_s": Limit(0.0, INF, "> 0 s", low_open=True),
    "duty_factor": Limit(0.0, MAX_DUTY_FACTOR, f"in (0, {MAX_DUTY_FACTOR}]", low_open=True),
    "stand_femur_rad": Limit(-MAX_STAND_OFFSET_RAD, MAX_STAND_OFFSET_RAD, f"within +-{MAX_STAND_OFFSET_RAD:.4g} rad"),
    "stand_tibia_rad": Limit(-MAX_STAND_OFFSET_RAD, MAX_STAND_OFFSET_RAD, f"within +-{MAX_STAND_OFFSET_RAD:.4g} rad"),
    "coupling_scale": Limit(0.0, INF, "> 0", low_open=True),
    "coupling_lag": Limit(0.0, 1.0, "in [0, 1) cycles", high_open=True),
    "coupling_sharpness": Limit(0.0, INF, ">= 0"),
    "attitude_kp": Limit(0.0, MAX_ATTITUDE_KP, f"in [0, {MAX_ATTITUDE_KP:g}] rad/rad"),
    "attitude_ki_per_s": Limit(0.0, INF, ">= 0 /s"),
    "heading_gain_per_s": Limit(0.0, INF, ">= 0 /s"),
}
# A live command is one short JSON object: ``--commands -`` refuses a longer line (the dashboard
# refuses a longer message likewise).
MAX_COMMAND_LINE_BYTES = 4096
# JSON / TOML key of a command -> Command field.
COMMAND_KEYS = {
    "t": "t_s",
    "gait": "gait",
    "heading": "heading_rad",
    "yaw_rate": "yaw_rate_rad_s",
    "period": "period_s",
    "step_length": "step_length_m",
    "speed": "speed_mps",
    "leg_scale": "leg_scale",
    "stop": "stop",
}
# TOML key -> (WalkConfig field, CLI option, type).
CONFIG_KEYS = {
    "gait": ("gait", "--gait", str),
    "preset": ("preset", "--preset", str),
    "law": ("law", "--law", str),
    "period": ("period_s", "--period", float),
    "step_length": ("step_length_m", "--step-length", float),
    "lift": ("lift_m", "--lift", float),
    "heading": ("heading_rad", "--heading", float),
    "yaw_rate": ("yaw_rate_rad_s", "--yaw-rate", float),
    "control_hz": ("control_hz", "--rate", float),
    "attitude_control": ("attitude_control", "--attitude-control", bool),
    "heading_hold": ("heading_hold", "--no-heading-hold", bool),
    "touch_feedback": ("touch_feedback", "--touch-feedback", bool),
    "sag_compensation": ("sag_compensation", "--sag-compensation", bool),
    "duration": ("duration_s", "--duration", float),
    # Settable in the TOML only (hexcpg optimize searches them): the option named is the key.
    "duty_factor": ("duty_factor", "duty_factor", float),
    "stand_femur": ("stand_femur_rad", "stand_femur", float),
    "stand_tibia": ("stand_tibia_rad", "stand_tibia", float),
    "coupling_scale": ("coupling_scale", "coupling_scale", float),
    "coupling_lag": ("coupling_lag", "coupling_lag", float),
    "coupling_sharpness": ("coupling_sharpness", "coupling_sharpness", float),
    "attitude_kp": ("attitude_kp", "attitude_kp", float),
    "attitude_ki": ("attitude_ki_per_s", "attitude_ki", float),
    "heading_gain": ("heading_gain_per_s", "heading_gain", float),
}
_TYPE_NAMES = {str: "a string", float: "a number", bool: "true or false", list: "a list of 6 numbers"}


def _is_number(v: object) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


class _Shown(str):
    """A value as a refusal shows it: short, on one line (its repr is itself)."""

    def __repr__(self) -> str:
        return str(self)


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxstring, _REPR.maxother = 2, 40, 40
MAX_SHOWN_CHARS = 60


def shown(v: object) -> object:
    """``v`` for a one-line message: a small number or bool as it is, anything else a short repr
    (a 5000-digit integer by its size, a deep list cut short), never more than 60 characters."""
    if isinstance(v, bool) or v is None or (isinstance(v, float) and len(repr(v)) <= MAX_SHOWN_CHARS):
        return v
    if isinstance(v, int) and v.bit_length() <= 64:
        return v
    if isinstance(v, int):
        return _Shown(f"<an integer of {v.bit_length()} bits>")
    try:
        text = _REPR.repr(v)
    except (ValueError, RecursionError, TypeError):  # a huge integer inside, a broken __repr__
        text = f"<a {type(v).__name__}>"
    text = " ".join(text.split())  # one line
    return _Shown(text if len(text) <= MAX_SHOWN_CHARS else text[: MAX_SHOWN_CHARS - 3] + "...")


def _check_number(name: str, v: Any, allowed: str, ok: Callable[[float], bool] = lambda x: True) -> float:
    """Return float(v) if v is a finite real number (not a bool, not a string) satisfying ok, else
    raise ParameterError."""
    try:
        good = _is_number(v) and math.isfinite(float(v)) and ok(float(v))
    except (TypeError, ValueError, OverflowError):
        good = False
    if not good:
        raise ParameterError(name, shown(v), allowed)
    return float(v)


def _unknown_key(where: str, key: object, allowed: Collection[str]) -> ConfigError:
    name = str(shown(key)) if not isinstance(key, str) or len(key) > MAX_SHOWN_CHARS or not key.isprintable() else key
    near = difflib.get_close_matches(name, list(allowed), n=1)
    hint = f" (did you mean {near[0]!r}?)" if near else ""
    return ConfigError(where, name, f"unknown key; allowed: {', '.join(allowed)}{hint}")


def _check_type(where: str, key: str, v: object, kind: type) -> None:
    ok = _is_number(v) if kind is float else isinstance(v, kind)
    if not ok:
        raise ConfigError(where, key, f"must be {_TYPE_NAMES[kind]}, got {shown(v)!r}")


@dataclass(frozen=True)
class Command:
    """One change to a running walk.

    Attributes
    ----------
    t_s : when, s from the start of the walk; None = as soon as it arrives.
    gait : a gait of ``GAIT_NAMES`` to change to.
    heading_rad, yaw_rate_rad_s : new walking direction (rad) and turning rate (rad/s).
    period_s : new CPG cycle, s (> 0).
    step_length_m : new stroke, m, in [0, 0.2].
    speed_mps : new forward speed, m/s (>= 0).
    leg_scale : (6,) each leg's stroke as a multiple of the step length, in [0, 2], leg order
        L1 L2 L3 R3 R2 R1 (a policy's per-leg amplitude); the controller refuses a stroke over 0.2 m.
    stop : stop the walk.
    """

    t_s: float | None = None
    gait: str | None = None
    heading_rad: float | None = None
    yaw_rate_rad_s: float | None = None
    period_s: float | None = None
    step_length_m: float | None = None
    speed_mps: float | None = None
    stop: bool = False
    leg_scale: tuple[float, ...] | None = None  # after stop: positional construction keeps its order

    def __post_init__(self) -> None:
        key_of = {f: k for k, f in COMMAND_KEYS.items()}
        for name in ("t_s", "heading_rad", "yaw_rate_rad_s", "period_s", "step_length_m", "speed_mps"):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, LIMITS[name].check(key_of[name], v))
        if self.gait is not None and (not isinstance(self.gait, str) or self.gait not in GAIT_NAMES):
            raise UnknownNameError("gait", shown(self.gait), GAIT_NAMES)
        if self.leg_scale is not None:
            object.__setattr__(self, "leg_scale", _leg_scale(self.leg_scale))
        if not isinstance(self.stop, bool):
            raise ParameterError("stop", self.stop, "true or false")
        if not self.changes():
            raise ParameterError(
                "command", "no change", "at least one change (" + ", ".join(k for k in COMMAND_KEYS if k != "t") + ")"
            )

    def changes(self) -> dict[str, str | float | bool | tuple[float, ...]]:
        """The fields this command changes (not t_s; stop only if True)."""
        out = {
            f.name: getattr(self, f.name)
            for f in fields(self)
            if f.name not in ("t_s", "stop") and getattr(self, f.name) is not None
        }
        if self.stop:
            out["stop"] = True
        return out

    def to_json_obj(self) -> dict[str, str | float | bool | list[float]]:
        """This command with the JSON key names (inverse of :meth:`from_json_obj`)."""
        return {
            k: list(v) if isinstance(v, tuple) else v
            for k, f in COMMAND_KEYS.items()
            if (v := getattr(self, f)) is not None and (k != "stop" or self.stop)
        }

    @classmethod
    def from_json_obj(cls, obj: object, where: str) -> Command:
        """A command from a JSON object (as ``json.loads`` gives it), checked against
        :data:`LIMITS`: the one check of every command source (``--script``, ``--commands -``,
        ``[[schedule]]``, the dashboard). Every fault, whatever ``obj`` holds (a 5000-digit
        integer, NaN, a deep list, a wrong type, an unknown key), is one
        ``ConfigError(where, key, what is allowed)`` with a one-line message."""
        if not isinstance(obj, dict):
            raise ConfigError(where, "json", f"expected a JSON object, got {shown(obj)!r}")
        kwargs = {}
        for key, v in obj.items():
            if key not in COMMAND_KEYS:
                raise _unknown_key(where, key, COMMAND_KEYS)
            kind = str if key == "gait" else bool if key == "stop" else list if key == "leg_scale" else float
            _check_type(where, key, v, kind)
            kwargs[COMMAND_KEYS[key]] = v
        try:
            return cls(**kwargs)
        except UnknownNameError as e:
            raise ConfigError(where, "gait", str(e)) from None
        except ParameterError as e:
            got = "" if e.name == "command" else f", got {e.value!r}"
            raise ConfigError(where, e.name, f"must be {e.allowed}{got}") from None


def _leg_scale(v: Any) -> tuple[float, ...]:
    """Six finite numbers in [0, MAX_LEG_SCALE], as a tuple; else ParameterError."""
    limit = LIMITS["leg_scale"]
    if isinstance(v, (str, bytes, dict)) or not hasattr(v, "__len__") or len(v) != N_LEGS:
        raise ParameterError("leg_scale", shown(v), limit.allowed)
    try:
        out = tuple(float(x) if _is_number(x) and limit.holds(float(x)) else math.nan for x in v)
    except (TypeError, ValueError, OverflowError):
        out = (math.nan,)
    if len(out) != N_LEGS or not all(math.isfinite(x) for x in out):
        raise ParameterError("leg_scale", shown(v), limit.allowed)
    return out


def set_only(**values: float | None) -> dict[str, float]:
    """The keyword arguments given a value (None: leave the callee's default)."""
    return {k: v for k, v in values.items() if v is not None}


def _time_key(cmd: Command) -> float:
    """Sort key of a timed Command: its ``t_s``, which must be given."""
    if cmd.t_s is None:
        raise ParameterError("t", cmd.t_s, "given (seconds from the start) for a timed command")
    return cmd.t_s


def parse_transitions(text: str) -> tuple[Command, ...]:
    """``GAIT@SECONDS,GAIT@SECONDS`` (e.g. ``quadruped@4,wave@8``) as timed gait Commands."""
    out = []
    for part in str(text).split(","):
        gait, at, sec = part.strip().partition("@")
        try:
            t = float(sec)
        except ValueError:
            t = math.nan
        if not at or not gait or not math.isfinite(t) or t < 0:
            raise ParameterError("--transitions", text, "GAIT@SECONDS,... e.g. quadruped@10,wave@20")
        if gait not in GAIT_NAMES:
            raise UnknownNameError("gait", gait, GAIT_NAMES)
        out.append(Command(t_s=t, gait=gait))
    return tuple(sorted(out, key=_time_key))


def _parse_line(line: str, where: str, need_t: bool) -> Command | None:
    """A Command from one JSON line; None for a blank or ``#`` line."""
    line = line.strip()
    if not line or line.startswith("#"):
        return None
    obj = parse_json(line, where)  # huge integers and deep nesting refused with one line (hexcpg.inputs)
    if need_t and isinstance(obj, dict) and "t" not in obj:
        raise ConfigError(where, "t", "required in a script line (seconds from the start)")
    return Command.from_json_obj(obj, where)


def load_script(path: str | os.PathLike[str]) -> tuple[Command, ...]:
    """Timed Commands from a JSON-lines file (one object per line, each with ``t``)."""
    cmds = []
    for lineno, line in enumerate(read_text(path, "a script").splitlines(), 1):  # at most 1 MB
        where = f"{path}:{lineno}"
        if line.strip() and not line.lstrip().startswith("#"):
            parse_json(line, where)  # huge integers and deep nesting refused with one line (hexcpg.inputs)
        cmd = _parse_line(line, where, need_t=True)
        if cmd is not None:
            cmds.append(cmd)
    return tuple(sorted(cmds, key=_time_key))


@dataclass(frozen=True)
class WalkConfig:
    """How to walk: gait, CPG preset, tracking law, stroke, feedback, schedule, duration.

    Attributes
    ----------
    gait, preset, law : names from GAIT_NAMES, PRESET_NAMES, LAWS.
    period_s : CPG cycle, s; None = the preset's.
    step_length_m : stroke of a straight walk, m, in [0, 0.2]; None = the robot's default (0.07 for
        the thesis robot, hexcpg.locomotion.scaling).
    lift_m : foot lift, m, in [0, 0.08]; None = the robot's default (likewise scaled).
    heading_rad, yaw_rate_rad_s : walking direction (rad) and turning rate (rad/s).
    control_hz : control rate, Hz, in [10, 1000] (MIN_CONTROL_HZ, MAX_CONTROL_HZ).
    attitude_control, heading_hold, touch_feedback : feedback loops on or off.
    sag_compensation : each stance joint commanded ahead by its servo's deflection under the
        body's weight (:mod:`~.sag`; the stiffness from the walk's servo profile). Off by default.
    schedule : timed Commands, sorted by time.
    duration_s : length of the walk, s (> 0).
    duty_factor : share of the cycle a foot is on the ground, in [the gait's design, 0.95];
        None = the design (1 - 1/groups: tripod 0.5). Every gait the schedule walks must allow it.
    stand_femur_rad, stand_tibia_rad : rad added to joints 2 and 3 of the robot's stand pose
        (:mod:`~.stand`, which checks them against the robot); None = 0.
    coupling_scale, coupling_lag, coupling_sharpness : the CPG's coupling kernel
        (:class:`~hexcpg.cpg.gaits.Coupling`: x the designed inhibition, cycles, exponent);
        None = the design's. The ``thesis`` preset has printed weights and takes none.
    attitude_kp (rad/rad, in [0, 1]), attitude_ki_per_s (1/s), heading_gain_per_s (1/s): the
        feedback gains (:class:`~.feedback.FeedbackGains`); None = its defaults. An integral or
        heading gain may correct at most the whole error in one tick (gain x dt <= 1).
    """

    gait: str = "tripod"
    preset: str = "default"
    law: str = "pinv"
    period_s: float | None = None
    step_length_m: float | None = None
    lift_m: float | None = None
    heading_rad: float = 0.0
    yaw_rate_rad_s: float = 0.0
    control_hz: float = 100.0
    attitude_control: bool = False
    heading_hold: bool = True
    touch_feedback: bool = False
    sag_compensation: bool = False
    schedule: tuple[Command, ...] = ()
    duration_s: float = 20.0
    duty_factor: float | None = None
    stand_femur_rad: float | None = None
    stand_tibia_rad: float | None = None
    coupling_scale: float | None = None
    coupling_lag: float | None = None
    coupling_sharpness: float | None = None
    attitude_kp: float | None = None
    attitude_ki_per_s: float | None = None
    heading_gain_per_s: float | None = None

    def __post_init__(self) -> None:
        for name, choices, kind in (
            ("gait", GAIT_NAMES, "gait"),
            ("preset", PRESET_NAMES, "preset"),
            ("law", LAWS, "tracking law"),
        ):
            if getattr(self, name) not in choices:
                raise UnknownNameError(kind, getattr(self, name), choices)
        option = {f: opt for f, opt, _ in CONFIG_KEYS.values()}
        for name in option:
            if name not in LIMITS:
                continue
            v = getattr(self, name)
            if v is not None or name in ("heading_rad", "yaw_rate_rad_s", "control_hz", "duration_s"):
                object.__setattr__(self, name, LIMITS[name].check(option[name], v))
        for name in ("attitude_control", "heading_hold", "touch_feedback", "sag_compensation"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(option[name], getattr(self, name), "true or false")
        sched = tuple(self.schedule) if isinstance(self.schedule, (tuple, list)) else None
        if sched is None or any(not isinstance(c, Command) or c.t_s is None for c in sched):
            raise ParameterError("schedule", self.schedule, "a sequence of Commands with t given")
        object.__setattr__(self, "schedule", tuple(sorted(sched, key=_time_key)))
        for name in ("attitude_ki_per_s", "heading_gain_per_s"):
            v = getattr(self, name)
            if v is not None and v / self.control_hz > 1.0:
                raise ParameterError(option[name], v, f"<= the control rate, {self.control_hz:g} /s (gain x dt <= 1)")
        if self.duty_factor is not None:
            for gait in {self.gait, *(c.gait for c in self.schedule if c.gait)}:
                designed = gait_spec(gait, self.preset).duty_factor
                if self.duty_factor < designed - 1e-12:
                    raise ParameterError(
                        "duty_factor",
                        self.duty_factor,
                        f"in [{designed:.4g}, {MAX_DUTY_FACTOR}] for the {gait} gait (below, more legs swing than "
                        "it lifts at once)",
                    )
        if self.preset == "thesis" and self.coupling is not None:
            raise ParameterError("coupling_scale", "set", "unset with the thesis preset (its weights are printed)")

    @property
    def coupling(self) -> Coupling | None:
        """The coupling kernel asked for (None: the design's)."""
        given = set_only(scale=self.coupling_scale, peak_lag=self.coupling_lag, sharpness=self.coupling_sharpness)
        return Coupling(**given) if given else None

    @property
    def feedback_gains(self) -> dict[str, float]:
        """The feedback gains set (``FeedbackGains`` keyword arguments; unset ones keep its defaults)."""
        return set_only(
            attitude_kp=self.attitude_kp, attitude_ki=self.attitude_ki_per_s, heading_gain=self.heading_gain_per_s
        )

    def open_loop(self) -> WalkConfig:
        """A copy with every feedback loop off."""
        return replace(self, attitude_control=False, heading_hold=False, touch_feedback=False)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict with the TOML key names (None = the default of the backend)."""
        out = {key: getattr(self, f) for key, (f, _, _) in CONFIG_KEYS.items()}
        out["schedule"] = [c.to_json_obj() for c in self.schedule]
        return out

    def to_toml(self) -> str:
        """TOML text that :func:`load_config` reads back to an equal WalkConfig."""

        def val(v: str | float | tuple[float, ...]) -> str:
            if isinstance(v, (tuple, list)):
                return "[" + ", ".join(repr(float(x)) for x in v) + "]"
            return (
                ("true" if v else "false")
                if isinstance(v, bool)
                else json.dumps(v)
                if isinstance(v, str)
                else repr(float(v))
            )

        d = self.to_dict()
        sched = d.pop("schedule")
        lines = [f"{k} = {val(v)}" for k, v in d.items() if v is not None]
        for c in sched:
            lines += ["", "[[schedule]]"] + [f"{k} = {val(v)}" for k, v in c.items()]
        return "\n".join(lines) + "\n"


def load_config(path: str | os.PathLike[str]) -> WalkConfig:
    """A WalkConfig from a TOML file; every fault is a ConfigError naming file and key."""
    data, where = load_toml(path, "a walk configuration"), str(path)  # size, nesting, integers: hexcpg.inputs
    kwargs = {}
    for key, v in data.items():
        if key == "schedule":
            continue
        if key not in CONFIG_KEYS:
            raise _unknown_key(where, key, list(CONFIG_KEYS) + ["schedule"])
        field, _, kind = CONFIG_KEYS[key]
        _check_type(where, key, v, kind)
        try:
            WalkConfig(**{field: v})
        except (UnknownNameError, ParameterError) as e:
            msg = str(e) if isinstance(e, UnknownNameError) else f"must be {e.allowed}, got {v!r}"
            raise ConfigError(where, key, msg) from None
        kwargs[field] = v
    sched = data.get("schedule", [])
    if not isinstance(sched, list) or not all(isinstance(s, dict) for s in sched):
        raise ConfigError(where, "schedule", "must be [[schedule]] tables")
    cmds = []
    for i, obj in enumerate(sched):
        if "t" not in obj:
            raise ConfigError(where, f"schedule[{i}].t", "required (seconds from the start)")
        try:
            cmds.append(Command.from_json_obj(obj, where))
        except ConfigError as e:
            raise ConfigError(where, f"schedule[{i}].{e.key}", e.allowed) from None
    return WalkConfig(**kwargs, schedule=tuple(cmds))


def option_fields(given: Mapping[str, Any]) -> dict[str, Any]:
    """The WalkConfig fields that the walking options of :data:`CONFIG_KEYS` set, from ``given``:
    each option's value by its argparse name (``--step-length`` -> ``step_length``), None where it
    was not given; a switch sets its field only when on (``--no-heading-hold``: heading_hold False)."""
    out: dict[str, Any] = {}
    for name, option, kind in CONFIG_KEYS.values():
        value = given.get(option[2:].replace("-", "_")) if option.startswith("--") else None
        if kind is bool and value:
            out[name] = not option.startswith("--no-")
        elif kind is not bool and value is not None:
            out[name] = value
    return out


def config_with(
    base: WalkConfig | None = None,
    values: dict[str, Any] | None = None,
    config: str | None = None,
    transitions: str | None = None,
    script: str | None = None,
    open_loop: bool = False,
) -> WalkConfig:
    """A walk from, in order of precedence: the ``config`` file (or ``base``, or the defaults), then
    ``values`` (WalkConfig's fields), the ``transitions`` (GAIT@S,...) and the ``script`` (JSON
    lines) added to its schedule, and ``open_loop`` (all feedback off) last."""
    cfg = load_config(config) if config else (base or WalkConfig())
    over: dict[str, Any] = dict(values or {})
    extra: tuple[Command, ...] = ()
    if transitions:
        extra += parse_transitions(transitions)
    if script:
        extra += load_script(script)
    if extra:
        over["schedule"] = cfg.schedule + extra
    cfg = replace(cfg, **over)
    return cfg.open_loop() if open_loop else cfg


def _warn(msg: str) -> None:
    sys.stderr.write(f"hexcpg: ignored command: {msg}\n")


# Lines a poll takes (each ~20-50 us to parse and check); more wait, in the pipe or here, for
# the next ticks, so a flood on stdin cannot hold a tick up.
MAX_LINES_PER_POLL = 64
READ_BYTES = 4096
MAX_READ_PER_POLL = 16 * READ_BYTES  # and at most this much read (a line with no end is skipped bit by bit)


class CommandStream:
    """Live JSON-lines Commands from a file descriptor, read without blocking or threads.

    Each line is checked as every command source's is (:meth:`Command.from_json_obj`, after
    :func:`hexcpg.inputs.parse_json`); a bad one (not JSON, not UTF-8, over
    :data:`MAX_COMMAND_LINE_BYTES`, a refused value) is told to ``on_error``, counted in
    ``rejected``, and skipped. Blank and ``#`` lines are skipped silently. A poll takes at most
    :data:`MAX_LINES_PER_POLL` lines and reads at most :data:`MAX_READ_PER_POLL` bytes.

    Parameters
    ----------
    fd : the descriptor to read (0 for stdin).
    name : how error messages name the source (``name:lineno``).
    on_error : called with a one-line message for each bad line, which is skipped.
    """

    def __init__(self, fd: int, name: str = "stdin", on_error: Callable[[str], None] = _warn) -> None:
        self.fd, self.name, self.on_error = fd, name, on_error
        self.eof = False
        self.rejected = 0  # lines refused here (the loop adds them to the run's rejected_commands)
        self._buf = bytearray()  # the line being read
        self._lines: deque[bytes | None] = deque()  # complete lines (None: one over the limit)
        self._skipping = False  # inside a line over the limit: dropped up to its newline
        self._lineno = 0

    def _split(self, data: bytes) -> None:
        parts = data.split(b"\n")
        for i, part in enumerate(parts):
            ended = i < len(parts) - 1
            if self._skipping:
                self._skipping = not ended
                continue
            self._buf += part
            if len(self._buf) > MAX_COMMAND_LINE_BYTES:
                self._lines.append(None)
                self._buf = bytearray()
                self._skipping = not ended
            elif ended:
                self._lines.append(bytes(self._buf))
                self._buf = bytearray()

    def _read(self) -> None:
        read = 0
        while (
            not self.eof
            and len(self._lines) < MAX_LINES_PER_POLL
            and read < MAX_READ_PER_POLL
            and select.select([self.fd], [], [], 0)[0]
        ):
            data = os.read(self.fd, READ_BYTES)
            read += len(data)
            if not data:
                self.eof = True
                if self._buf and not self._skipping:
                    self._lines.append(bytes(self._buf))
                self._buf = bytearray()
                break
            self._split(data)

    def _refuse(self, message: str) -> None:
        self.rejected += 1
        self.on_error(message)

    def poll(self) -> list[Command]:
        """The Commands of the complete lines available now, at most :data:`MAX_LINES_PER_POLL`
        lines (never blocks)."""
        self._read()
        out = []
        for _ in range(min(len(self._lines), MAX_LINES_PER_POLL)):
            raw = self._lines.popleft()
            self._lineno += 1
            where = f"{self.name}:{self._lineno}"
            if raw is None:
                self._refuse(
                    f"{where}: line: over {MAX_COMMAND_LINE_BYTES} bytes; a command is one JSON object of at most "
                    f"{MAX_COMMAND_LINE_BYTES} bytes"
                )
                continue
            try:
                cmd = _parse_line(raw.decode("utf-8"), where, need_t=False)
            except UnicodeDecodeError:
                self._refuse(f"{where}: text: not UTF-8")
                continue
            except HexcpgError as e:
                self._refuse(str(e))
                continue
            if cmd is not None:
                out.append(cmd)
        return out
