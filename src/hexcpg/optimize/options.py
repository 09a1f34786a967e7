"""The names and defaults ``hexcpg optimize`` offers, light to import (the CLI's parser reads them),
and the checks of its seed options."""

from dataclasses import dataclass

from ..errors import ParameterError

OBJECTIVES = ("speed", "cot", "terrain")
DEFAULT_TORQUE_MARGIN = 0.3  # share of the stall torque the peak must leave unused (default walk: 0.30)
DEFAULT_CLAMP_SHARE_MAX = 0.002  # share of joint-ticks at the torque clamp (the default walk: 0)
MIN_MEASURED_S = 1.0  # a rollout measures at least this long after its first CPG cycle (sim.run.measure)
HOLDOUT_SEED_OFFSET = 10_000  # held-out seeds start here above --seed: the search never walks them

# The searched parameters (TOML keys of the walk; optimize.space.PARAMETERS holds their bounds).
PARAMETER_NAMES = (
    "period",
    "step_length",
    "lift",
    "duty_factor",
    "stand_femur",
    "stand_tibia",
    "coupling_scale",
    "coupling_lag",
    "coupling_sharpness",
    "attitude_kp",
    "attitude_ki",
    "heading_gain",
)


@dataclass(frozen=True)
class OptimizeOptions:
    """What ``hexcpg optimize`` was asked, by its options' names (``--bound`` as typed, NAME=LO:HI;
    ``config``, ``robot``, ``servo_profile``: paths or names as given; docs/optimize.md).
    :func:`~.search.run_optimize` checks them, before any rollout starts."""

    objective: str = "speed"
    config: str | None = None
    gait: str | None = None
    robot: str | None = None
    terrain: str = "flat"
    seed: int = 0
    seeds: int = 3
    rollout: float = 8.0
    budget: int = 120
    popsize: int = 8
    bound: tuple[str, ...] = ()
    torque_margin: float = DEFAULT_TORQUE_MARGIN
    clamp_share: float = DEFAULT_CLAMP_SHARE_MAX
    min_speed: float | None = None
    static_stability: float | None = None
    servo_profile: str | None = None
    randomize: bool = False
    holdout: int = 0
    workers: int = 1
    batch: int = 1
    ray: str | None = None
    out: str = "hexcpg-optimize"
    resume: bool = False


def check_seeds(seed: int, seeds: int, holdout: int) -> None:
    """Refuse fewer than one seed a candidate, a negative holdout, or a negative first seed."""
    for option, value, lo, allowed in (("--seeds", seeds, 1, ">= 1"), ("--holdout", holdout, 0, ">= 0")):
        if value < lo:
            raise ParameterError(option, value, allowed)
    if seed < 0:
        raise ParameterError("--seed", seed, "a whole number >= 0")


def holdout_seeds(seed: int, n: int) -> tuple[int, ...]:
    """The ``n`` held-out seeds of a search from ``seed``: :data:`HOLDOUT_SEED_OFFSET` above it."""
    first = seed + HOLDOUT_SEED_OFFSET
    return tuple(range(first, first + n))


__all__ = [
    "PARAMETER_NAMES",
    "OBJECTIVES",
    "DEFAULT_TORQUE_MARGIN",
    "DEFAULT_CLAMP_SHARE_MAX",
    "MIN_MEASURED_S",
    "HOLDOUT_SEED_OFFSET",
    "OptimizeOptions",
    "check_seeds",
    "holdout_seeds",
]
