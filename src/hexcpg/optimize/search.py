"""CMA-ES over MuJoCo rollouts (the ``cma`` package), with checkpoints and a results folder.

:func:`optimize` asks CMA-ES for a generation, has a :class:`~.pool.Pool` score it
(:func:`~.objective.evaluate`), tells CMA-ES the scores in the order asked, and after every
generation writes a checkpoint (the CMA-ES state, numpy's global random state that ``cma``
samples from, and every evaluation so far) atomically. ``resume=True`` goes on from it, so a
killed run ends where an uninterrupted one with the same seed ends.

The results folder holds ``checkpoint.pkl``, ``evaluations.jsonl`` (every candidate, failed
ones with their parameters and why), ``candidates.csv`` (the best feasible ones),
``best.toml`` (the best walk, for ``hexcpg sim --config`` and ``hexcpg robot --config``),
``convergence.png`` and ``result.json``.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import pickle
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError, ParameterError
from ..outputs import json_safe, write_bytes_atomic
from .objective import Evaluation, Problem, evaluate
from .options import OptimizeOptions, check_seeds, holdout_seeds
from .pool import EvaluateFn, Pool

CHECKPOINT_VERSION = 1
DEFAULT_SIGMA0 = 0.25  # initial step, in units of the unit cube (a quarter of each range)
TOP_CANDIDATES = 10  # rows of candidates.csv


@dataclass(frozen=True)
class Settings:
    """The optimiser: evaluation ``budget``, CMA-ES population, seed, initial step (unit cube)."""

    budget: int = 120
    popsize: int = 8
    seed: int = 0
    sigma0: float = DEFAULT_SIGMA0

    def __post_init__(self) -> None:
        if int(self.popsize) != self.popsize or self.popsize < 2:
            raise ParameterError("--popsize", self.popsize, "a whole number >= 2")
        if int(self.budget) != self.budget or self.budget < self.popsize:
            raise ParameterError("--budget", self.budget, f"a whole number >= the population ({self.popsize})")
        if int(self.seed) != self.seed or self.seed < 0:
            raise ParameterError("--seed", self.seed, "a whole number >= 0")
        if not 0 < self.sigma0 <= 1:
            raise ParameterError("--sigma0", self.sigma0, "in (0, 1], a share of each range")


@dataclass(frozen=True)
class OptimizeResult:
    """How a search went: the base walk's evaluation, every candidate's, the best feasible one."""

    problem: Problem
    settings: Settings
    baseline: Evaluation
    evaluations: tuple[Evaluation, ...]
    best: Evaluation | None
    generations: int
    wall_s: float
    rollouts: int
    reruns: int
    workers: int
    stop: str
    holdout: dict[str, Any] = field(default_factory=dict)

    @property
    def rollouts_per_s(self) -> float:
        return self.rollouts / self.wall_s if self.wall_s > 0 else math.nan

    def best_config_toml(self) -> str | None:
        if self.best is None:
            return None
        return self.problem.space.apply(self.problem.base, self.best.params).to_toml()

    def to_dict(self) -> dict[str, Any]:
        p = self.problem
        return {
            "objective": p.objective,
            "terrain": p.terrain,
            "seeds": list(p.seeds),
            "rollout_s": p.rollout_s,
            "space": {b.name: [b.low, b.high] for b in p.space.bounds},
            "torque_limit_nm": p.torque_limit_nm,
            "clamp_share_max": p.clamp_share_max,
            "min_speed_mps": p.min_speed_mps,
            "min_stability_m": p.min_stability_m,
            "budget": self.settings.budget,
            "popsize": self.settings.popsize,
            "seed": self.settings.seed,
            "evaluations": len(self.evaluations),
            "generations": self.generations,
            "failed": sum(e.failed is not None for e in self.evaluations),
            "infeasible": sum(e.failed is None and not e.feasible for e in self.evaluations),
            "baseline": self.baseline.to_dict(),
            "best": self.best.to_dict() if self.best else None,
            "rollouts": self.rollouts,
            "wall_s": self.wall_s,
            "rollouts_per_s": self.rollouts_per_s,
            "workers": self.workers,
            "reruns": self.reruns,
            "stop": self.stop,
            "holdout": self.holdout,
        }


def _new_es(problem: Problem, settings: Settings) -> Any:
    import cma

    from .objective import problem_robot
    from .space import base_value

    # CMA-ES's mean starts at the base walk (the middle of a range that does not hold it)
    robot = problem_robot(problem.robot_path)
    base = [base_value(problem.base, b.name, robot) for b in problem.space.bounds]
    x0 = np.array(
        [(v - b.low) / (b.high - b.low) if b.low <= v <= b.high else 0.5 for b, v in zip(problem.space.bounds, base)]
    )
    opts = {
        "popsize": settings.popsize,
        "bounds": [0.0, 1.0],
        "maxfevals": settings.budget,
        "verbose": -9,
        "randn": _Randn(np.random.default_rng(settings.seed)),  # pickled with the state: no global RNG
    }
    return cma.CMAEvolutionStrategy(x0, settings.sigma0, opts)


class _Randn:
    """CMA-ES's normal sampler, ``randn(*shape)``, from a Generator it owns (so it checkpoints)."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng

    def __call__(self, *shape: int) -> np.ndarray:
        return self.rng.standard_normal(shape)


def _best(evals: list[Evaluation]) -> Evaluation | None:
    ok = [e for e in evals if e.feasible]
    return min(ok, key=lambda e: (e.score, e.index)) if ok else None


def optimize(
    problem: Problem,
    settings: Settings,
    pool: Pool,
    out: str | os.PathLike[str],
    resume: bool = False,
    on_generation: Callable[[int, int, Evaluation | None], None] | None = None,
    fn: EvaluateFn = evaluate,
) -> OptimizeResult:
    """Run CMA-ES for ``settings.budget`` evaluations (or until CMA-ES stops) into folder ``out``.

    ``on_generation(done, budget, best)`` is called after each generation (a progress bar).
    ``fn`` scores one candidate (default :func:`evaluate`; a test may wrap it).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ckpt = out / "checkpoint.pkl"
    asked = problem
    if resume:
        if not ckpt.exists():
            raise ConfigError(str(ckpt), "file", "not found (nothing to resume; run without --resume)")
        with open(ckpt, "rb") as f:
            state = pickle.load(f)
        if state.get("version") != CHECKPOINT_VERSION:
            raise ConfigError(str(ckpt), "version", f"must be {CHECKPOINT_VERSION}")
        if state["asked"] != problem or state["settings"] != settings:
            raise ConfigError(str(ckpt), "problem", "was written by a different optimisation (options differ)")
        es, evals, baseline = state["es"], state["evaluations"], state["baseline"]
        generation, rollouts, wall0, reruns0 = state["generation"], state["rollouts"], state["wall_s"], state["reruns"]
        problem = state["problem"]
    else:
        (baseline,) = pool.map(fn, problem, [(-1, None)])
        if problem.objective == "cot" and problem.min_speed_mps is None and baseline.failed is None:
            problem = replace(problem, min_speed_mps=baseline.speed_mps)
        es = _new_es(problem, settings)
        evals, generation, rollouts, wall0, reruns0 = [], 0, baseline.rollouts, 0.0, 0
        (out / "evaluations.jsonl").write_text("")
    log = out / "evaluations.jsonl"
    reruns_start = pool.reruns
    t_start = time.perf_counter()
    stop = "budget"
    while len(evals) < settings.budget:
        if es.stop():
            stop = "cma-es: " + ", ".join(es.stop())
            break
        n = min(settings.popsize, settings.budget - len(evals))
        xs = es.ask()
        jobs = [(len(evals) + i, np.asarray(x)) for i, x in enumerate(xs)]
        results = pool.map(fn, problem, jobs[:n])
        if n == len(xs):  # a generation cut short by the budget is not told to CMA-ES
            es.tell(xs, [e.score for e in results])
        evals += results
        rollouts += sum(e.rollouts for e in results)
        generation += 1
        with open(log, "a", encoding="utf-8") as f:
            for e in results:
                f.write(json.dumps(json_safe({"generation": generation, **e.to_dict()})) + "\n")  # NaN -> null
        wall = wall0 + time.perf_counter() - t_start
        state = {
            "version": CHECKPOINT_VERSION,
            "asked": asked,
            "problem": problem,
            "settings": settings,
            "es": es,
            "evaluations": evals,
            "baseline": baseline,
            "generation": generation,
            "rollouts": rollouts,
            "wall_s": wall,
            "reruns": reruns0 + pool.reruns - reruns_start,
        }
        write_bytes_atomic(ckpt, pickle.dumps(state))
        if on_generation:
            on_generation(len(evals), settings.budget, _best(evals))
    wall = wall0 + time.perf_counter() - t_start
    return OptimizeResult(
        problem=problem,
        settings=settings,
        baseline=baseline,
        evaluations=tuple(evals),
        best=_best(evals),
        generations=generation,
        wall_s=wall,
        rollouts=rollouts,
        reruns=reruns0 + pool.reruns - reruns_start,
        workers=pool.workers,
        stop=stop,
    )


def remeasure(
    result: OptimizeResult,
    pool: Pool,
    seeds: tuple[int, ...],
    fn: EvaluateFn = evaluate,
    problem: Problem | None = None,
) -> dict[str, Any]:
    """The best candidate and the base walk re-scored on ``seeds`` (ones the search never saw),
    under ``problem``'s constraints (default: the search's)."""
    if result.best is None:
        return {}
    held = replace(problem or result.problem, seeds=tuple(seeds))
    x = held.space.encode(result.best.params)
    base, best = pool.map(fn, held, [(-1, None), (result.best.index, x)])
    return {"seeds": list(seeds), "baseline": base.to_dict(), "best": best.to_dict()}


def write_results(result: OptimizeResult, out: str | os.PathLike[str]) -> dict[str, str]:
    """The results folder's files (besides the checkpoint and the log), each written atomically."""
    out = Path(out)
    files = {}
    toml = result.best_config_toml()
    if toml is not None:
        write_bytes_atomic(out / "best.toml", toml.encode())
        files["best"] = str(out / "best.toml")
    names = list(result.problem.space.names)
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(
        ["rank", "index", "score", "speed_mps", "cost_of_transport", "torque_max_nm", "torque_clamp_share"] + names
    )
    ok = sorted((e for e in result.evaluations if e.feasible), key=lambda e: (e.score, e.index))
    for rank, e in enumerate(ok[:TOP_CANDIDATES], 1):
        w.writerow(
            [rank, e.index, f"{e.score:.6g}", f"{e.speed_mps:.6g}", f"{e.cost_of_transport:.6g}"]
            + [f"{e.torque_max_nm:.4g}", f"{e.torque_clamp_share:.4g}"]
            + [f"{e.params[n]:.6g}" for n in names]
        )
    write_bytes_atomic(out / "candidates.csv", buf.getvalue().encode())
    files["candidates"] = str(out / "candidates.csv")
    write_bytes_atomic(out / "convergence.png", _convergence_png(result))
    files["convergence"] = str(out / "convergence.png")
    write_bytes_atomic(out / "result.json", json.dumps(json_safe(result.to_dict()), indent=1).encode())
    files["result"] = str(out / "result.json")
    return files


def _convergence_png(result: OptimizeResult) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    obj = result.problem.objective
    sign, label = (1.0, "cost of transport") if obj == "cot" else (-1.0, "forward speed, m/s")
    fig, ax = plt.subplots(figsize=(7, 4))
    ok = [e for e in result.evaluations if e.feasible]
    ax.plot([e.index for e in ok], [sign * e.score for e in ok], ".", color="0.6", label="feasible candidates")
    best, line = math.inf, []
    for e in result.evaluations:
        if e.feasible:
            best = min(best, e.score)
        line.append(sign * best if math.isfinite(best) else math.nan)
    ax.plot(range(len(line)), line, "-", color="C0", label="best so far")
    if result.baseline.feasible:
        ax.axhline(sign * result.baseline.score, color="C3", ls="--", label="base walk")
    ax.set_xlabel("candidate")
    ax.set_ylabel(label)
    ax.set_title(f"hexcpg optimize --objective {obj} ({len(result.evaluations)} candidates, {result.problem.terrain})")
    ax.legend(loc="best")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return buf.getvalue()


def run_files(result: OptimizeResult, out: Path) -> dict[str, str]:
    """Every file a run wrote in ``out``: optimize's checkpoint and log, then the results (written here)."""
    kept = (("checkpoint", "checkpoint.pkl"), ("evaluations", "evaluations.jsonl"))
    files = {k: str(out / name) for k, name in kept if (out / name).exists()}
    files.update(write_results(result, out))
    return files


def check_run(out_arg: str, resume: bool, ray: str | None, workers: int, batch: int) -> None:
    """Refuse a results folder that cannot be written (or resumed), and workers or batches with Ray,
    before any rollout starts; and a missing ``cma`` (the ``optimize`` extra)."""
    out = Path(out_arg)
    if out.exists() and not out.is_dir():
        raise ParameterError("--out", out_arg, "a folder (this is a file)")
    parent = out.resolve().parent
    if not parent.is_dir() or not os.access(parent, os.W_OK):
        raise ParameterError("--out", out_arg, "a folder in an existing, writable folder")
    if resume and not (out / "checkpoint.pkl").exists():
        raise ParameterError("--resume", str(out / "checkpoint.pkl"), "an existing checkpoint (run without --resume)")
    if ray is not None and workers != 1:
        raise ParameterError("--workers", workers, "1 (the default) with --ray: the cluster's CPUs run the tasks")
    if ray is not None and batch != 1:
        raise ParameterError("--batch", batch, "1 (the default) with --ray: each task walks one candidate")
    import importlib.util

    if importlib.util.find_spec("cma") is None:  # found, not imported: the search imports it (~2 s)
        raise ParameterError("optimize", "cma missing", "installed: pip install 'hexcpg[optimize]'")


def generation_bar(total: int, enabled: bool, objective: str) -> Callable[[int, int, object], None]:
    """An ``on_generation`` callback for :func:`optimize`: a bar on stderr of the candidates done,
    with the best score so far (CoT, or m/s); called with ``done < 0`` it closes."""
    import sys

    from tqdm import tqdm

    bar = tqdm(total=total, desc="optimize", unit="cand", disable=not enabled, leave=False, file=sys.stderr)

    def update(done: int, budget: int, best: object) -> None:
        if done < 0:
            bar.close()
            return
        bar.n = done
        score = getattr(best, "score", None)
        shown = "no feasible candidate yet"
        if score is not None:
            shown = f"best CoT {score:.4g}" if objective == "cot" else f"best {-score:.4g} m/s"
        bar.set_postfix_str(shown)
        bar.refresh()

    return update


def result_summary(d: dict[str, Any]) -> str:
    """What ``hexcpg optimize`` prints of a result's JSON (``to_dict`` with its ``files``)."""
    obj, base, best = d["objective"], d["baseline"], d["best"]
    unit = "" if obj == "cot" else " m/s"

    def fig(e: dict[str, Any]) -> str:
        v = e["cost_of_transport"] if obj == "cot" else e["speed_mps"]
        return f"{v:.4g}{unit} (speed {e['speed_mps']:.3f} m/s, CoT {e['cost_of_transport']:.3f})"

    lines = [
        f"optimize {obj} on {d['terrain']}: {d['evaluations']} candidates in {d['generations']} generations, "
        f"{d['rollouts']} rollouts in {d['wall_s']:.1f} s ({d['rollouts_per_s']:.2f} rollouts/s, "
        f"{d['workers']} workers); {d['failed']} failed, {d['infeasible']} infeasible, {d['reruns']} re-run",
        "base walk: " + (fig(base) if base["failed"] is None else f"failed ({base['failed']})"),
        "best: "
        + (
            fig(best) + " at " + ", ".join(f"{k} {v:.4g}" for k, v in best["params"].items())
            if best
            else "none feasible"
        ),
    ]
    if d["holdout"]:
        h = d["holdout"]
        lines.append(f"held-out seeds {h['seeds']}: base {fig(h['baseline'])}; best {fig(h['best'])}")
    out = Path(d["files"]["result"]).parent
    lines.append(f"wrote {out}: " + ", ".join(Path(f).name for f in d["files"].values()))
    return "\n".join(lines)


def search_request(opts: OptimizeOptions) -> tuple[Problem, Settings]:
    """The problem and the optimiser's settings of ``opts``, every option checked (the space
    against the robot and its servos, the results folder, the workers) before any rollout."""
    from ..locomotion.config import WalkConfig, load_config
    from ..shipped_robots import resolve_robot
    from ..sim.profile import load_profile
    from .space import check_space, parse_bound, space_from_bounds

    base = load_config(opts.config) if opts.config else WalkConfig()
    if opts.gait:
        base = replace(base, gait=opts.gait)
    robot = resolve_robot(opts.robot)
    space = space_from_bounds([parse_bound(b) for b in opts.bound], base)
    check_seeds(opts.seed, opts.seeds, opts.holdout)
    problem = Problem(
        objective=opts.objective,
        space=space,
        base=base,
        terrain=opts.terrain,
        seeds=tuple(opts.seed + i for i in range(opts.seeds)),
        rollout_s=opts.rollout,
        robot_path=opts.robot,
        torque_margin=opts.torque_margin,
        clamp_share_max=opts.clamp_share,
        min_speed_mps=opts.min_speed,
        min_stability_m=opts.static_stability,
        servo_profile=load_profile(opts.servo_profile) if opts.servo_profile else None,
        randomize=opts.randomize,
    )
    settings = Settings(budget=opts.budget, popsize=opts.popsize, seed=opts.seed)
    check_space(space, base, robot)
    check_run(opts.out, opts.resume, opts.ray, opts.workers, opts.batch)
    return problem, settings


def run_optimize(opts: OptimizeOptions, progress: bool = False) -> dict[str, Any]:
    """``hexcpg optimize``: the search of ``opts`` (:func:`search_request`) on local processes or
    Ray, re-measured on ``opts.holdout`` unseen seeds; its result's JSON with every file written
    (``files``; :func:`result_summary` says it). ``progress``: a bar of the candidates on stderr."""
    from .pool import LocalPool, RayPool

    problem, settings = search_request(opts)
    pool: Pool = RayPool(opts.ray) if opts.ray is not None else LocalPool(opts.workers, opts.batch)
    bar = generation_bar(settings.budget, progress, problem.objective)
    try:
        result = optimize(problem, settings, pool, opts.out, resume=opts.resume, on_generation=bar)
        if opts.holdout:
            result = replace(result, holdout=remeasure(result, pool, holdout_seeds(opts.seed, opts.holdout)))
    finally:
        pool.close()
        bar(-1, settings.budget, None)
    return {**result.to_dict(), "files": run_files(result, Path(opts.out))}


__all__ = [
    "Settings",
    "OptimizeResult",
    "optimize",
    "remeasure",
    "write_results",
    "check_run",
    "search_request",
    "run_optimize",
    "generation_bar",
    "result_summary",
    "run_files",
]
