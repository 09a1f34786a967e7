"""Identify the servo profile from a log: least squares over replays of its commands.

The unknowns are the seven keys of :data:`hexcpg.sim.profile.PROFILE_KEYS`, one set per
servo model (or, ``per_joint``, per joint row ``j1..jn``, shared by the six legs). The
residual is the log's measured joints minus the twin's replayed joints, in units of
:data:`Q_SIGMA_RAD`, and, where the log has loads, its loads minus the replayed ones in
units of :data:`LOAD_SIGMA_NM`. SciPy's bounded trust-region least squares minimises it;
its Jacobian is forward differences, one replay per unknown, run on ``workers`` processes.

The gain is fitted as ``ramp_rad / torque_scale`` (the catalogue's stall torque over kp),
so that a log whose servos never reach their torque limit still fixes the gain and leaves
only ``torque_scale`` unknown. The fit runs from two starts and keeps the one with the smaller
residual; each estimate's standard deviation is the larger of the Gauss-Newton one,
``s^2 (J^T J)^-1`` widened for the residual's correlation from tick to tick, and the two fits'
difference over sqrt(2). A key whose deviation is over :data:`IDENTIFIABLE_REL_SD` of its
scale, or that the log does not move, is reported as not identifiable, with the reason, and
written at the default; the fit's RMS errors are the written profile's, replayed.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from importlib import resources

import mujoco
import numpy as np
from scipy.optimize import least_squares

from ..errors import ParameterError
from ..inputs import parse_toml, read_text
from ..robot import Robot, parse_robot
from ..servos import servo_model
from ..sim.model import build_model, parse_terrain
from ..sim.profile import PROFILE_KEYS, ServoParams, ServoProfile, default_profile
from ..workers import worker_context
from .loads import delayed, gain_and_delay, shows_torque_limit
from .replay import Replayed, Replayer, ReplayInput

# The unknowns, each moved in units of a typical size (the default's order), so one trust
# region fits them all.
KEY_SCALE = {
    "ramp_rad": 0.1,
    "damping_nm_s_per_rad": 0.2,
    "friction_nm": 0.02,
    "armature_kg_m2": 5e-3,
    "backlash_rad": 0.01,
    "delay_s": 0.02,
    "torque_scale": 0.2,
}
# forward-difference step, in units of KEY_SCALE (delay: 2 ms): contacts make the replay rough at small
# scales; 0.02 (0.4 ms) left damping 19 % short after 6 iterations on a 4 s log, 0.1 recovers it to 0.2 %
FD_STEP = 0.1
Q_SIGMA_RAD = 0.00511  # one AX-12A tick (0.293 deg): the joints' resolution
LOAD_SIGMA_NM = 0.05  # a servo's present load to ~3 % of the AX-12A's stall torque (its 10-bit, uncalibrated reading)
IDENTIFIABLE_REL_SD = 0.25  # an estimate whose sd is over a quarter of its key's scale is not identified
DEFAULT_MAX_EVALUATIONS = 15  # least-squares iterations on the log's first COARSE_S; each is 1 + unknowns replays
COARSE_S = 6.0  # s: three 2 s cycles, fitted first (3x cheaper than 20 s), then FINE_ITERATIONS on the whole log
FINE_ITERATIONS = 3
# The second start (``starts=2``): every fitted key half as much again as the first start (at least
# half its scale), the torque scale as it was. In a trial on the benchmark's hidden twin from three
# priors (the default, and it scaled by 0.7 and 1.5), the fits landed at damping 0.402-0.422 and
# delay 30.3-32.9 ms against 0.40 and 30: about as far apart as each was off. The fit stops in its
# budget where its start leaves it, which s^2 (J^T J)^-1 does not see.
SECOND_START_SCALE = 1.5


@dataclass(frozen=True)
class Estimate:
    """One key of one group: the estimate, its standard deviation, and whether the log fixed it."""

    group: str
    key: str
    value: float
    sd: float
    default: float
    identifiable: bool
    reason: str = ""


@dataclass(frozen=True)
class IdentifyResult:
    """The identified profile and how well it explains the log."""

    profile: ServoProfile
    estimates: tuple[Estimate, ...]
    joint_rms_default_rad: float  # measured vs replayed, the default profile
    joint_rms_rad: float  # ... the identified profile
    load_rms_default_nm: float | None
    load_rms_nm: float | None
    replays: int
    iterations: int
    wall_s: float
    log_s: float
    per_joint: bool

    def summary(self, source: str, wrote: str) -> str:
        """The human report: each estimate with its sd, or why the log could not fix it."""
        lines = [self.header(source)]
        for e in self.estimates:
            mark = f"+- {e.sd:.3g}" if e.identifiable and math.isfinite(e.sd) else f"not identifiable: {e.reason}"
            if e.identifiable and not math.isfinite(e.sd):
                mark = e.reason
            lines.append(f"  {e.group} {e.key} = {e.value:.4g} ({mark}; default {e.default:.4g})")
        lines.append(f"  {self.replays} replays, {self.wall_s:.1f} s; wrote {wrote}")
        return "\n".join(lines)

    def header(self, source: str) -> str:
        return (
            f"hexcpg identify {source} ({self.log_s:.1f} s); joint RMS {self.joint_rms_rad:.4f} rad "
            f"(default profile {self.joint_rms_default_rad:.4f})"
        )

    def to_dict(self) -> dict[str, object]:
        return {
            "log_s": self.log_s,
            "per_joint": self.per_joint,
            "joint_rms_default_rad": self.joint_rms_default_rad,
            "joint_rms_rad": self.joint_rms_rad,
            "joint_rms_ratio": self.joint_rms_default_rad / max(self.joint_rms_rad, 1e-12),
            "load_rms_default_nm": self.load_rms_default_nm,
            "load_rms_nm": self.load_rms_nm,
            "replays": self.replays,
            "iterations": self.iterations,
            "wall_s": self.wall_s,
            "estimates": [e.__dict__ for e in self.estimates],
            "not_identifiable": [f"{e.group}.{e.key}: {e.reason}" for e in self.estimates if not e.identifiable],
        }


def _replay(task: tuple[tuple[str, str], ReplayInput, ServoProfile]) -> Replayed:
    """One replay, in a worker: the robot from its description's text (a Robot does not pickle)."""
    robot, data, profile = task
    return Replayer(_robot(*robot), data, model=_model(*robot)).run(profile)


@functools.lru_cache(maxsize=4)
def _robot(text: str, source: str) -> Robot:
    """A worker's robot, parsed once (as :mod:`hexcpg.optimize.objective` reads its own)."""
    return parse_robot(parse_toml(text, source), source)


@functools.lru_cache(maxsize=4)
def _model(text: str, source: str) -> mujoco.MjModel:
    """A worker's compiled model of the robot on flat ground, built once (each replay rewrites
    every key of its profile into it)."""
    return build_model(_robot(text, source), parse_terrain("flat"))


def robot_text(robot: Robot) -> tuple[str, str]:
    """The TOML text of ``robot``'s description and its source (a shipped one's ``<hexcpg>/FILE``)."""
    prefix = "<hexcpg>/"
    if robot.source.startswith(prefix):
        return (resources.files("hexcpg.data") / robot.source[len(prefix) :]).read_text(), robot.source
    return read_text(robot.source, "a robot description"), robot.source


@dataclass(frozen=True)
class _Problem:
    """The unknowns' layout: groups x fitted keys, the start and the bounds. A key not fitted
    (``torque_scale`` where no servo reached its limit) stays at the start's value."""

    robot: Robot
    robot_toml: tuple[str, str]
    prior: ServoProfile
    groups: tuple[str, ...]  # servo models, or joint rows j1..jn
    per_joint: bool
    keys: tuple[str, ...]  # the fitted keys, in KEY_SCALE's order
    start: dict[str, dict[str, float]]  # each group's every key at the start (ramp_rad: the gain's)

    @property
    def n(self) -> int:
        return len(self.groups) * len(self.keys)

    def group_params(self, g: str) -> ServoParams:
        if self.per_joint:
            j = int(g[1:])
            return self.prior.params(self.robot.servo_models[j - 1], "L1", j)
        return self.prior.models[g]

    def index(self, g: str, k: str) -> int:
        return self.groups.index(g) * len(self.keys) + self.keys.index(k)

    def x0(self) -> np.ndarray:
        return np.array([self.start[g][k] / KEY_SCALE[k] for g in self.groups for k in self.keys])

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = [PROFILE_KEYS[k][0] / KEY_SCALE[k] for _ in self.groups for k in self.keys]
        hi = [PROFILE_KEYS[k][1] / KEY_SCALE[k] for _ in self.groups for k in self.keys]
        return np.array(lo), np.array(hi)

    def values(self, x: np.ndarray) -> dict[str, dict[str, float]]:
        """Each group's keys (ramp_rad the servo's own: the fitted gain's ramp x torque_scale)."""
        out = {}
        for i, g in enumerate(self.groups):
            row = dict(self.start[g])
            row.update({k: float(x[i * len(self.keys) + c] * KEY_SCALE[k]) for c, k in enumerate(self.keys)})
            row["ramp_rad"] *= row["torque_scale"]
            out[g] = {k: _clip(k, v) for k, v in row.items()}
        return out

    def profile(self, x: np.ndarray) -> ServoProfile:
        vals = self.values(x)
        if self.per_joint:
            return replace(self.prior, joints={**self.prior.joints, **vals})
        models = {**self.prior.models, **{g: ServoParams(**v) for g, v in vals.items()}}
        return replace(self.prior, models=models)


def _start(
    robot: Robot, prior: ServoProfile, groups: tuple[str, ...], per_joint: bool, data: ReplayInput
) -> tuple[dict[str, dict[str, float]], bool]:
    """Each group's start: the prior, with the gain and delay the loads suggest
    (:func:`hexcpg.identify.loads.gain_and_delay`); and whether the loads show a torque limit."""
    start, limit = {}, False
    for g in groups:
        cols = _columns(robot, g)
        p = (prior.params(robot.servo_models[cols[0]], "L1", cols[0] + 1) if per_joint else prior.models[g]).to_dict()
        p["ramp_rad"] /= p["torque_scale"]
        cols = [c for c in cols if data.load_joints[c]]  # the group's joints whose loads the log has
        if data.load is not None and cols:
            stall = servo_model(robot.servo_models[cols[0]]).stall_torque_nm
            guess = gain_and_delay(data.q_cmd[:, :, cols], data.q_meas[:, :, cols], data.load[:, :, cols], data.dt_s)
            if math.isfinite(guess.kp_nm_per_rad):
                p["ramp_rad"] = _clip("ramp_rad", stall / guess.kp_nm_per_rad)
                p["delay_s"] = _clip("delay_s", guess.delay_s)
                wanted = guess.kp_nm_per_rad * (
                    delayed(data.q_cmd[:, :, cols], 1.0 + guess.delay_s / data.dt_s) - data.q_meas[:, :, cols]
                )
                limit = limit or shows_torque_limit(data.load[:, :, cols], wanted, stall)
        start[g] = p
    return start, limit


def _columns(robot: Robot, group: str) -> list[int]:
    """The joint indices (0-based) of a group: a joint row ``j{k}``, or every joint of a servo model."""
    return [j for j in range(robot.n_joints) if f"j{j + 1}" == group or robot.servo_models[j] == group]


def _clip(key: str, v: float) -> float:
    lo, hi, _ = PROFILE_KEYS[key]
    return min(hi, max(lo, v))


class _Residuals:
    """The residual vector of a parameter vector, replays run in a pool, the last ones kept."""

    def __init__(self, problem: _Problem, data: ReplayInput, pool: ProcessPoolExecutor | None):
        self.problem, self.data, self.pool = problem, data, pool
        self.loaded = data.load_joints
        self.replays = 0
        self.cache: dict[bytes, np.ndarray] = {}

    def of(self, replayed: Replayed) -> np.ndarray:
        d = self.data
        r = [((replayed.q - d.q_meas) / Q_SIGMA_RAD).ravel()]
        if d.load is not None:  # the joints whose loads the log has
            r.append(((replayed.load - d.load)[:, :, self.loaded] / LOAD_SIGMA_NM).ravel())
        return np.concatenate(r)

    def many(self, xs: Sequence[np.ndarray]) -> list[np.ndarray]:
        todo = [x for x in xs if x.tobytes() not in self.cache]
        tasks = [(self.problem.robot_toml, self.data, self.problem.profile(x)) for x in todo]
        done = self.pool.map(_replay, tasks) if self.pool is not None else map(_replay, tasks)
        for x, rep in zip(todo, done, strict=True):
            self.cache[x.tobytes()] = self.of(rep)
        self.replays += len(todo)
        out = [self.cache[x.tobytes()] for x in xs]
        if len(self.cache) > 64:
            self.cache = {x.tobytes(): r for x, r in zip(xs, out, strict=True)}
        return out

    def of_profile(self, profile: ServoProfile) -> np.ndarray:
        self.replays += 1
        return self.of(_replay((self.problem.robot_toml, self.data, profile)))

    def fun(self, x: np.ndarray) -> np.ndarray:
        return self.many([x])[0]

    def jac(self, x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        steps = [FD_STEP if x[i] + FD_STEP <= hi[i] else -FD_STEP for i in range(len(x))]
        points = [x] + [x + np.eye(len(x))[i] * steps[i] for i in range(len(x))]
        rs = self.many(points)
        return np.stack([(rs[i + 1] - rs[0]) / steps[i] for i in range(len(x))], axis=1)


def _groups(robot: Robot, per_joint: bool) -> tuple[str, ...]:
    if per_joint:
        return tuple(f"j{j + 1}" for j in range(robot.n_joints))
    return tuple(dict.fromkeys(robot.servo_models))


def identify(
    data: ReplayInput,
    robot: Robot,
    per_joint: bool = False,
    workers: int = 2,
    max_iterations: int = DEFAULT_MAX_EVALUATIONS,
    prior: ServoProfile | None = None,
    coarse_s: float = COARSE_S,
    keys: Sequence[str] | None = None,
    starts: int = 2,
) -> IdentifyResult:
    """Fit a servo profile to ``data`` (a log's commands and measurements) on ``robot``, from
    ``starts`` starts (2: the loads' guess, then :data:`SECOND_START_SCALE` times it): the fit
    with the smaller residual is the estimate, and half the two fits' difference times sqrt(2)
    widens each key's sd (:func:`_estimates`)."""
    if not 1 <= workers <= 64:
        raise ParameterError("--workers", workers, "1 to 64 processes")
    if starts not in (1, 2):
        raise ParameterError("starts", starts, "1 or 2")
    if not 1 <= max_iterations <= 200:
        raise ParameterError("--iterations", max_iterations, "1 to 200")
    t0 = time.perf_counter()
    prior = prior or default_profile()
    groups = _groups(robot, per_joint)
    start, limit = _start(robot, prior, groups, per_joint, data)
    asked = tuple(KEY_SCALE) if keys is None else tuple(keys)
    for k in asked:
        if k not in KEY_SCALE:
            raise ParameterError("keys", k, f"one of {', '.join(KEY_SCALE)}")
    fitted = tuple(k for k in KEY_SCALE if k in asked and (limit or k != "torque_scale"))
    problem = _Problem(robot, robot_text(robot), prior, groups, per_joint, fitted, start)
    lo, hi = problem.bounds()
    x0 = np.clip(problem.x0(), lo, hi)
    ctx = worker_context()  # forked from a server that imported this module once
    with ProcessPoolExecutor(workers, mp_context=ctx) if workers > 1 else _NoPool() as pool:
        res = _Residuals(problem, data, pool if workers > 1 else None)
        r_default = res.of_profile(prior)
        fits = [_fit_from(res, data, x0, lo, hi, max_iterations, coarse_s)]
        if starts == 2:
            fits.append(_fit_from(res, data, _second_start(problem, x0, lo, hi), lo, hi, max_iterations, coarse_s))
        best, *others = sorted(fits, key=lambda f: float(f.r @ f.r))
        jac = res.jac(best.x, lo, hi)
        spread = np.abs(best.x - others[0].x) / math.sqrt(2.0) if others else None
        estimates = _estimates(problem, best.x, best.r, jac, spread)
        profile = _written(problem, estimates)
        # what is written, replayed: a key not identified is written at the prior, not at the fit
        r_fit = res.of_profile(profile)
    n_q = data.q_meas.size
    return IdentifyResult(
        profile=profile,
        estimates=estimates,
        joint_rms_default_rad=_rms(r_default[:n_q]) * Q_SIGMA_RAD,
        joint_rms_rad=_rms(r_fit[:n_q]) * Q_SIGMA_RAD,
        load_rms_default_nm=_rms(r_default[n_q:]) * LOAD_SIGMA_NM if data.load is not None else None,
        load_rms_nm=_rms(r_fit[n_q:]) * LOAD_SIGMA_NM if data.load is not None else None,
        replays=res.replays,
        iterations=sum(f.iterations for f in fits),
        wall_s=time.perf_counter() - t0,
        log_s=data.duration_s,
        per_joint=per_joint,
    )


@dataclass(frozen=True)
class _Fit:
    x: np.ndarray
    iterations: int
    replays: int
    r: np.ndarray = field(default_factory=lambda: np.zeros(0))  # the residual at x, on the whole log


def _fit_from(
    res: _Residuals, data: ReplayInput, x0: np.ndarray, lo: np.ndarray, hi: np.ndarray, iterations: int, coarse_s: float
) -> _Fit:
    """A fit from ``x0``: on the log's first ``coarse_s`` s, then FINE_ITERATIONS on all of it."""
    fit = _least_squares(_Residuals(res.problem, data.window(coarse_s), res.pool), x0, lo, hi, iterations)
    res.replays += fit.replays
    whole = coarse_s < data.duration_s  # the coarse window was a part of the log: refine on all of it
    fine = _least_squares(res, fit.x, lo, hi, FINE_ITERATIONS) if whole else _Fit(fit.x, 0, 0)
    return _Fit(fine.x, fit.iterations + fine.iterations, res.replays, res.fun(fine.x))


def _second_start(problem: _Problem, x0: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The first start with every fitted key but the torque scale :data:`SECOND_START_SCALE` times
    as large (at least half its scale: a key that starts at 0), within the bounds."""
    x = x0.copy()
    for g in problem.groups:
        for k in problem.keys:
            if k != "torque_scale":
                i = problem.index(g, k)
                x[i] = max(x0[i] * SECOND_START_SCALE, 0.5)
    return np.clip(x, lo, hi)


def _least_squares(res: _Residuals, x0: np.ndarray, lo: np.ndarray, hi: np.ndarray, iterations: int) -> _Fit:
    """SciPy's bounded trust-region least squares on ``res``, its Jacobian forward differences."""
    fit = least_squares(
        res.fun,
        x0,
        jac=lambda x: res.jac(x, lo, hi),
        bounds=(lo, hi),
        method="trf",
        x_scale="jac",
        max_nfev=iterations,
        xtol=1e-4,
        ftol=1e-5,
    )
    return _Fit(fit.x, int(fit.nfev), res.replays)


class _NoPool:
    def __enter__(self) -> None:
        return None

    def __exit__(self, *exc: object) -> None:
        return None


def _rms(r: np.ndarray) -> float:
    return float(np.sqrt(np.mean(r**2))) if r.size else math.nan


def _correlation_inflation(r: np.ndarray) -> float:
    """How many ticks one independent sample spans: (1 + rho) / (1 - rho), rho the lag-1
    autocorrelation of the residual (an AR(1) model of it)."""
    if r.size < 3 or not np.any(r):
        return 1.0
    rho = float(np.clip(np.corrcoef(r[:-1], r[1:])[0, 1], 0.0, 0.99))
    return (1.0 + rho) / (1.0 - rho)


def _estimates(
    problem: _Problem, x: np.ndarray, r: np.ndarray, jac: np.ndarray, spread: np.ndarray | None = None
) -> tuple[Estimate, ...]:
    """Each key's estimate and sd (Gauss-Newton, widened for correlated residuals, and to the
    two starts' ``spread`` where it is larger) and whether the log fixed it; a key that was not
    fitted is reported with why."""
    m, n = jac.shape
    s2 = float(r @ r) / max(1, m - n) * _correlation_inflation(r)
    cov = np.linalg.pinv(jac.T @ jac) * s2
    sd_x = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    if spread is not None:
        sd_x = np.maximum(sd_x, spread)
    col = np.linalg.norm(jac, axis=0)

    moved = col >= 1e-6 * max(1.0, float(col.max()))

    def _fixed(idx: int) -> bool:  # the one rule: the log moves the key, and pins it to a quarter of its scale
        return bool(moved[idx] and sd_x[idx] <= IDENTIFIABLE_REL_SD)

    vals = problem.values(x)
    out = []
    for g in problem.groups:
        ts = vals[g]["torque_scale"]
        if "torque_scale" in problem.keys and not _fixed(problem.index(g, "torque_scale")):
            ts = problem.group_params(g).torque_scale  # not identified: the ramp is the gain's at the prior's scale
        vals[g]["ramp_rad"] *= ts / vals[g]["torque_scale"]
        prior = problem.group_params(g).to_dict()
        for k in KEY_SCALE:
            if k not in problem.keys:
                why = (
                    "no servo's load was ever held below what its gain asked, so the torque limit was never seen"
                    if k == "torque_scale"
                    else "not fitted (kept at the start)"
                )
                value = problem.start[g][k] * (problem.start[g]["torque_scale"] if k == "ramp_rad" else 1.0)
                out.append(Estimate(g, k, value, math.nan, prior[k], k != "torque_scale", why))
                continue
            idx = problem.index(g, k)
            sd = float(sd_x[idx] * KEY_SCALE[k]) * (ts if k == "ramp_rad" else 1.0)
            ok, why = _fixed(idx), ""
            if not moved[idx]:
                why = "the log does not move it (the replay is the same either way)"
            elif not ok:
                why = f"the log fixes it only to +-{sd:.3g} (over {IDENTIFIABLE_REL_SD:.0%} of {KEY_SCALE[k]:g})"
            out.append(Estimate(g, k, vals[g][k], sd, prior[k], ok, why))
    return tuple(out)


def _written(problem: _Problem, est: tuple[Estimate, ...]) -> ServoProfile:
    """The profile written: each identified key's estimate, each other key at the prior (the
    gain's ramp is always the fit's), and the identified keys' sds as its uncertainty."""
    vals: dict[str, dict[str, float]] = {g: {} for g in problem.groups}
    unc: dict[str, dict[str, float]] = {g: {} for g in problem.groups}
    for e in est:
        keep = e.identifiable or e.key == "ramp_rad"
        vals[e.group][e.key] = e.value if keep else e.default
        if e.identifiable:
            unc[e.group][e.key] = e.sd
    if problem.per_joint:
        return replace(problem.prior, joints={**problem.prior.joints, **vals}, uncertainty=unc)
    models = {**problem.prior.models, **{g: ServoParams(**v) for g, v in vals.items()}}
    return replace(problem.prior, models=models, uncertainty=unc)
