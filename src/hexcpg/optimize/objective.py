"""What one candidate of ``hexcpg optimize`` scores: MuJoCo rollouts on several seeds, constraints.

:func:`evaluate` is a pure function of a :class:`Problem` and a point of the search space: it
walks one rollout per terrain-and-noise seed, together (:func:`hexcpg.sim.batch.simulate_batch`:
the walks :func:`hexcpg.sim.run.simulate_walk` makes, headless), and returns an
:class:`Evaluation`; :func:`evaluate_many` walks several candidates' rollouts in one batch. It
runs in a worker process or a Ray task and depends on nothing else, so a generation scores the
same wherever and in whatever order it runs.

Scores are minimised (CMA-ES): ``speed`` and ``terrain`` score minus the mean forward speed
(m/s), ``cot`` the mean cost of transport (positive actuator work / (m g distance)). A candidate
that breaks a constraint scores :data:`INFEASIBLE_SCORE` plus its violation, one that falls or
makes the physics unstable :data:`FAILED_SCORE` plus the share of the walk it missed, so every
feasible candidate ranks above every infeasible one, and those above every failed one.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import cast

import numpy as np

from ..errors import HexcpgError, ParameterError, UnknownNameError
from ..locomotion.config import MAX_RECORDED_TICKS, WalkConfig
from ..robot import Robot
from ..shipped_robots import resolve_robot
from ..sim.batch import simulate_batch
from ..sim.model import parse_terrain
from ..sim.profile import ServoProfile, sample_profile
from ..sim.run import ActuatorWork, SimConfig, SimResult, stall_torque_nm
from .options import DEFAULT_CLAMP_SHARE_MAX, DEFAULT_TORQUE_MARGIN, MIN_MEASURED_S, OBJECTIVES
from .space import DEFAULT_PERIOD_S, SearchSpace

INFEASIBLE_SCORE = 100.0  # above any feasible score (|speed| < 1 m/s, CoT < 100)
FAILED_SCORE = 1000.0  # above any infeasible one (violations are shares, < 900)


@dataclass(frozen=True)
class Problem:
    """What is optimised, and under which constraints.

    Attributes
    ----------
    objective : one of :data:`OBJECTIVES`.  space : the parameters searched.
    base : the walk every candidate starts from (and the file written keeps its duration).
    terrain : the scene, e.g. ``flat``, ``slope:8`` or ``rough:0.01``.
    seeds : terrain and sensor-noise seeds; each candidate walks once on each.
    rollout_s : s, the length of each rollout.  robot_path : robot description (None: shipped).
    torque_margin : the peak joint torque must stay below (1 - margin) x the stall torque.
    clamp_share_max : the share of joint-ticks at the torque clamp must stay at or below this.
    min_speed_mps : for ``cot``: the forward speed a candidate must reach (the default's).
    min_stability_m : if given, the gait stability margin must stay at or above it, m
        (a statically stable wave: 0).
    """

    objective: str
    space: SearchSpace
    base: WalkConfig = field(default_factory=WalkConfig)
    terrain: str = "flat"
    seeds: tuple[int, ...] = (0, 1, 2)
    rollout_s: float = 8.0
    robot_path: str | None = None
    torque_margin: float = DEFAULT_TORQUE_MARGIN
    clamp_share_max: float = DEFAULT_CLAMP_SHARE_MAX
    min_speed_mps: float | None = None
    min_stability_m: float | None = None
    servo_profile: ServoProfile | None = None
    randomize: bool = False

    def __post_init__(self) -> None:
        if self.randomize and (self.servo_profile is None or not self.servo_profile.uncertainty):
            raise ParameterError(
                "--randomize", True, "a --servo-profile with [uncertainty] tables (identify writes them)"
            )
        if self.objective not in OBJECTIVES:
            raise UnknownNameError("objective", self.objective, OBJECTIVES)
        if self.objective == "terrain" and parse_terrain(self.terrain).kind == "flat":
            raise ParameterError("--terrain", self.terrain, "slope:DEG or rough:HEIGHT_M for --objective terrain")
        parse_terrain(self.terrain)
        if not self.seeds:
            raise ParameterError("--seeds", 0, ">= 1 terrain and noise seeds per candidate")
        bounds = {b.name: b for b in self.space.bounds}
        longest = max(bounds["period"].high if "period" in bounds else 0.0, self.base.period_s or DEFAULT_PERIOD_S)
        if not (math.isfinite(self.rollout_s) and self.rollout_s >= longest + MIN_MEASURED_S):
            raise ParameterError(
                "--rollout",
                self.rollout_s,
                f">= {longest + MIN_MEASURED_S:g} s: the longest CPG cycle searched ({longest:g} s, not measured) "
                f"and {MIN_MEASURED_S:g} s measured",
            )
        hz = self.base.control_hz
        if self.rollout_s * hz > MAX_RECORDED_TICKS:  # a rollout keeps every tick, as hexcpg sim does
            raise ParameterError(
                "--rollout",
                self.rollout_s,
                f"<= {MAX_RECORDED_TICKS / hz:g} s at the walk's {hz:g} Hz (a rollout keeps every tick in memory, "
                f"at most {MAX_RECORDED_TICKS:,} as hexcpg sim)",
            )
        if not 0 <= self.torque_margin < 1:
            raise ParameterError("--torque-margin", self.torque_margin, "in [0, 1), a share of the stall torque")
        if not 0 <= self.clamp_share_max <= 1:
            raise ParameterError("--clamp-share", self.clamp_share_max, "in [0, 1]")

    @property
    def stall_torque_nm(self) -> float:
        """N m, the weakest joint servo's stall torque (the AX-12A's 1.5 for the thesis robot)."""
        return min(stall_torque_nm(problem_robot(self.robot_path)))

    @property
    def torque_limit_nm(self) -> float:
        return (1.0 - self.torque_margin) * self.stall_torque_nm


RANDOMIZE_STREAM = 28  # the robots drawn for --randomize: their own random stream beside the seed's noise


@dataclass(frozen=True)
class Evaluation:
    """One candidate's score and what it was measured at (means over the seeds).

    ``index`` counts candidates from 0 in the order asked (-1: the base walk); ``failed`` says
    why a candidate could not be measured (a fall, unstable physics, a worker that died).
    """

    index: int
    params: dict[str, float]
    score: float
    feasible: bool
    failed: str | None
    speed_mps: float
    cost_of_transport: float
    torque_max_nm: float
    torque_clamp_share: float
    stability_margin_m: float
    violations: dict[str, float]
    rollouts: int
    wall_s: float

    def to_dict(self) -> dict[str, object]:
        return dict(self.__dict__)


@functools.lru_cache(maxsize=4)
def problem_robot(path: str | None) -> Robot:
    return resolve_robot(path)


def failed_evaluation(
    index: int, params: dict[str, float], why: str, missed: float = 1.0, rollouts: int = 0
) -> Evaluation:
    """A candidate that could not be measured: ``missed`` is the share of the walk it did not walk."""
    nan = math.nan
    return Evaluation(index, params, FAILED_SCORE + missed, False, why, nan, nan, nan, nan, nan, {}, rollouts, 0.0)


def evaluate(problem: Problem, index: int, x: np.ndarray | None) -> Evaluation:
    """Score the point ``x`` of the unit cube (None: the base walk itself) on every seed (its
    rollouts walked together: :func:`evaluate_many`)."""
    return evaluate_many(problem, [(index, x)])[0]


def rollout_config(problem: Problem, walk: WalkConfig, seed: int) -> SimConfig:
    """The simulated walk of one rollout of ``walk`` on ``seed``; with ``randomize``, on the robot
    drawn from the profile's uncertainty for that seed (the same for every candidate, so they
    compare on the same robots), whose sag compensation (where the walk asks for it) knows only
    the profile given, as a robot's controller would."""
    profile = problem.servo_profile
    if profile is not None and problem.randomize:
        drawn = sample_profile(profile, np.random.default_rng([RANDOMIZE_STREAM, seed]))
        return SimConfig(walk, problem.terrain, seed, servo_profile=drawn, sag_profile=profile)
    return SimConfig(walk, problem.terrain, seed, servo_profile=profile)


def evaluate_many(problem: Problem, jobs: Sequence[tuple[int, np.ndarray | None]]) -> list[Evaluation]:
    """Score several ``(index, x)`` points at once: every rollout of every candidate on every seed
    walked in one batch (:func:`hexcpg.sim.batch.simulate_batch`, the walks :func:`simulate_walk`
    makes); the evaluations :func:`evaluate` gives each, ``wall_s`` the batch's time shared out."""
    t0 = time.perf_counter()
    candidates: list[tuple[int, dict[str, float], WalkConfig | None, str]] = []
    cfgs = []
    for index, x in jobs:
        params = problem.space.decode(x) if x is not None else {}
        try:
            walk = problem.space.apply(problem.base, params)
        except HexcpgError as e:
            candidates.append((index, params, None, f"not a walk: {e}"))
            continue
        walk = replace(walk, duration_s=problem.rollout_s)
        candidates.append((index, params, walk, ""))
        cfgs += [rollout_config(problem, walk, seed) for seed in problem.seeds]
    walked = iter(simulate_batch(cfgs, problem_robot(problem.robot_path), actuator_work=True))
    wall_s = (time.perf_counter() - t0) / max(len(jobs), 1)
    out = []
    for index, params, candidate, why in candidates:
        if candidate is None:
            out.append(failed_evaluation(index, params, why))
            continue
        out.append(_score(problem, index, params, candidate, [next(walked) for _ in problem.seeds], wall_s))
    return out


def _score(
    problem: Problem,
    index: int,
    params: dict[str, float],
    walk: WalkConfig,
    results: list[SimResult | HexcpgError],
    wall_s: float,
) -> Evaluation:
    """A candidate's evaluation from its rollouts, one a seed (a result, or why it has none)."""
    rows = []
    n = len(problem.seeds)
    for k, (seed, res) in enumerate(zip(problem.seeds, results)):
        if isinstance(res, HexcpgError):  # unstable physics, a target the legs cannot reach, ...
            return failed_evaluation(index, params, f"seed {seed}: {res}", 1.0 - k / n, n)
        if res.fell:
            fell = res.fell_at_s or 0.0
            missed = (1.0 - fell / problem.rollout_s + n - 1 - k) / n
            return failed_evaluation(index, params, f"seed {seed}: fell at {fell:.2f} s", missed, n)
        work = cast(ActuatorWork, res.probes[0])  # the probe asked for
        cot = work.cost_of_transport(1.0 / walk.control_hz, walk.period_s or DEFAULT_PERIOD_S, res.speed_mps)
        rows.append((res.speed_mps, cot, res.torque_max_nm, res.torque_clamp_share, res.stability_margin_min_m))
    speed, cot, _, clamp, _ = (float(v) for v in np.mean(rows, axis=0))
    torque = float(np.max([r[2] for r in rows]))
    stability = float(np.min([r[4] for r in rows]))
    viol = {
        "torque": max(0.0, torque - problem.torque_limit_nm) / problem.stall_torque_nm,
        "clamp_share": max(0.0, clamp - problem.clamp_share_max),
    }
    if problem.objective == "cot" and problem.min_speed_mps is not None:
        viol["speed"] = max(0.0, problem.min_speed_mps - speed) / max(problem.min_speed_mps, 1e-6)
    if problem.min_stability_m is not None:
        viol["stability"] = max(0.0, problem.min_stability_m - stability) * 10.0  # per 0.1 m
    if problem.objective == "cot" and not math.isfinite(cot):
        viol["speed"] = max(viol.get("speed", 0.0), 1.0)
    value = cot if problem.objective == "cot" else -speed
    total = sum(viol.values())
    feasible = total == 0.0
    score = value if feasible else INFEASIBLE_SCORE + total
    return Evaluation(
        index,
        params,
        float(score),
        feasible,
        None,
        speed,
        cot,
        torque,
        clamp,
        stability,
        viol,
        n,
        wall_s,
    )


__all__ = ["OBJECTIVES", "Problem", "Evaluation", "evaluate", "evaluate_many", "failed_evaluation", "rollout_config"]
