"""`hexcpg optimize --servo-profile F --randomize` (issue 28, robust gaits): a speed search on the
nominal robot with and without domain randomisation, and with it and the walk's sag compensation
(``sag_compensation = true``: the servos' stiffness from the same nominal profile), each best gait
then walked on the nominal robot and on 5 hidden robots drawn from the same spread with a seed no
search sees. The compensated gait walks each hidden robot three ways: its compensation told the
nominal servos, told the profile ``identify`` fits to a log of that robot's default walk (as an
owner would: ``hexcpg robot --log``, then ``hexcpg identify``), and told its true servos."""

from __future__ import annotations

import statistics
import tempfile
from dataclasses import replace

import numpy as np

NAME = "identify_robust"
# the nominal robot (the hidden twin of bench_identify, as identify recovers it) and a spread a
# person would set for a worn fleet: 15 % of each key (1 sd; the delay 10 ms), torque scale 10 %
NOMINAL = {
    "ramp_rad": 0.27,
    "damping_nm_s_per_rad": 0.42,
    "friction_nm": 0.03,
    "armature_kg_m2": 6e-3,
    "backlash_rad": 0.009,
    "delay_s": 0.03,
    "torque_scale": 1.0,
}
SPREAD = {k: 0.15 * v for k, v in NOMINAL.items() if k not in ("delay_s", "torque_scale")}
SPREAD.update({"delay_s": 0.01, "torque_scale": 0.1})
HIDDEN_SEED = 2028  # the hidden robots' draw: no search uses it
N_HIDDEN = 5
WALK_S = 10.0
IDENTIFY_LOG_S = 20.0  # the log identify fits each hidden robot from (bench_identify's length)


def _search(profile, randomize: bool, quick: bool, out: str, sag: bool = False):
    from hexcpg.locomotion.config import WalkConfig
    from hexcpg.optimize.objective import Problem
    from hexcpg.optimize.pool import LocalPool
    from hexcpg.optimize.search import Settings, optimize
    from hexcpg.optimize.space import space_from_bounds

    base = WalkConfig(sag_compensation=sag)
    problem = Problem(
        "speed",
        space_from_bounds([], base),
        base,
        seeds=(0, 1),
        rollout_s=6.0,
        servo_profile=profile,
        randomize=randomize,
    )
    pool = LocalPool(2)
    try:
        return optimize(problem, Settings(budget=16 if quick else 32, popsize=8, seed=0), pool, out)
    finally:
        pool.close()


def _speed(walk, profile, sag=None) -> float:
    """m/s of ``walk`` on the robot ``profile``, its sag compensation (where it has one) knowing the
    servos as ``sag`` (none: as they are, as ``identify`` fits them)."""
    from hexcpg.sim.run import SimConfig, simulate_walk

    cfg = SimConfig(walk=replace(walk, duration_s=WALK_S), servo_profile=profile, sag_profile=sag)
    res = simulate_walk(cfg)
    return 0.0 if res.fell else res.speed_mps


def run(quick: bool) -> dict:
    from hexcpg.sim.profile import parse_profile, sample_profile

    nominal = parse_profile({"models": {"AX-12A": NOMINAL}, "uncertainty": {"AX-12A": SPREAD}}, "nominal")
    rng = np.random.default_rng(HIDDEN_SEED)
    hidden = [replace(sample_profile(nominal, rng), uncertainty={}) for _ in range(N_HIDDEN)]
    out: dict = {"nominal": NOMINAL, "spread_sd": SPREAD, "hidden": [h.models["AX-12A"].to_dict() for h in hidden]}
    for name, randomize, sag in (("compensated", True, True), ("randomized", True, False), ("plain", False, False)):
        with tempfile.TemporaryDirectory() as tmp:
            res = _search(nominal, randomize, quick, tmp, sag)
        if res.best is None:
            out[name] = {"found": False}
            continue
        walk = res.problem.space.apply(res.problem.base, res.best.params)
        flat = replace(nominal, uncertainty={})
        v0 = _speed(walk, flat)
        vs = [_speed(walk, h, flat) for h in hidden]  # the controller knows the nominal servos only
        out[name] = {
            "found": True,
            "params": res.best.params,
            "nominal_speed_mps": v0,
            "hidden_speed_mps": vs,
            "worst_ratio": min(vs) / v0 if v0 > 0 else 0.0,
            "median_ratio": statistics.median(vs) / v0 if v0 > 0 else 0.0,
            "search_wall_s": res.wall_s,
            "candidates": len(res.evaluations),
        }
        if sag:  # each hidden robot's compensation told its true servos (a perfect identification)
            own = [_speed(walk, h) for h in hidden]
            out[name].update(own_profile_speed_mps=own, own_profile_worst_ratio=min(own) / v0 if v0 > 0 else 0.0)
            fits = [_identified(h, 8.0 if quick else IDENTIFY_LOG_S) for h in hidden]  # from a log of each
            via = [_speed(walk, h, fit.profile) for h, fit in zip(hidden, fits)]
            stiff = [_stiffness(fit.profile) / _stiffness(h) - 1 for h, fit in zip(hidden, fits)]
            out[name].update(
                identified_speed_mps=via,
                identified_worst_ratio=min(via) / v0 if v0 > 0 else 0.0,
                identified_median_ratio=statistics.median(via) / v0 if v0 > 0 else 0.0,
                identify_wall_s=[fit.wall_s for fit in fits],
                identified_stiffness_rel_error=stiff,
                identified=[fit.profile.models["AX-12A"].to_dict() for fit in fits],
            )
    if out["randomized"].get("found"):
        out["worst_robot"] = _why_worst(nominal, hidden, out["randomized"]["hidden_speed_mps"])
    return out


def _identified(profile, log_s: float):
    """identify's fit to a log of the default tripod walk on the robot ``profile`` (uncompensated,
    ``log_s`` s): what an owner records and fits before walking compensated."""
    from pathlib import Path

    from hexcpg.identify.fit import identify
    from hexcpg.identify.replay import read_log, replay_input
    from hexcpg.io.telemetry import TelemetryCSV
    from hexcpg.robot import load_robot
    from hexcpg.sim.run import SimConfig, simulate_walk

    robot = load_robot()
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "walk.csv"
        cfg = SimConfig.of(duration_s=log_s)
        simulate_walk(SimConfig(walk=cfg.walk, servo_profile=profile), robot, observers=[TelemetryCSV(log)])
        data = replay_input(read_log(log), robot, str(log))
    return identify(data, robot, workers=2)


def _stiffness(profile) -> float:
    """N m/rad over the stall torque: a servo's stiffness as the sag compensation takes it."""
    m = profile.models["AX-12A"]
    return m.torque_scale / m.ramp_rad


def _why_worst(nominal, hidden, speeds) -> dict:
    """What slows the randomised gait's worst robot: the default walk's speed on it against the
    nominal robot, then on it with one key at a time given back its nominal value. A servo's
    stiffness is its torque over its ramp (``sim.servo``), so the nominal stiffness at the worst
    robot's torque limit is a ramp scaled by its torque scale."""
    from hexcpg.locomotion.config import WalkConfig

    k = int(np.argmin(speeds))
    worst = hidden[k].models["AX-12A"]
    walk = WalkConfig()
    flat = replace(nominal, uncertainty={})
    v0 = _speed(walk, flat)

    def ratio(**keys) -> float:
        return _speed(walk, replace(hidden[k], models={"AX-12A": replace(worst, **keys)})) / v0

    return {
        "index": k,
        "stiffness_vs_nominal": (worst.torque_scale / worst.ramp_rad) / (NOMINAL["torque_scale"] / NOMINAL["ramp_rad"]),
        "default_walk_ratio": ratio(),
        "with_nominal_stiffness": ratio(ramp_rad=NOMINAL["ramp_rad"] * worst.torque_scale),
        "with_nominal_torque": ratio(torque_scale=NOMINAL["torque_scale"]),
        "with_nominal_delay": ratio(delay_s=NOMINAL["delay_s"]),
        # the same default walk, compensated from the nominal profile, against its own nominal speed
        "compensated_walk_ratio": _speed(replace(walk, sag_compensation=True), hidden[k], flat)
        / _speed(replace(walk, sag_compensation=True), flat),
    }


def rows(r: dict) -> list[tuple[str, str, str, str, str]]:
    rz, pl, cz = r["randomized"], r["plain"], r.get("compensated", {})
    if not (rz.get("found") and pl.get("found")):
        return [("robust gaits: a search found no feasible gait", "-", "-", "-", "not met")]
    out = []
    if cz.get("found"):
        out.append(
            (
                f"a speed gait found with --randomize and sag_compensation ({cz['candidates']} candidates, 2 "
                f"seeds, 6 s) on {N_HIDDEN} hidden robots ({WALK_S:g} s each), the compensation knowing only the "
                "nominal servos: worst speed / its nominal speed",
                f"{cz['worst_ratio']:.2f} (median {cz['median_ratio']:.2f}; nominal "
                f"{1e3 * cz['nominal_speed_mps']:.1f} mm/s)",
                f"each robot's compensation told its true servos (a perfect identification): "
                f"{cz['own_profile_worst_ratio']:.2f}; found with --randomize, uncompensated: {rz['worst_ratio']:.2f} "
                f"(median {rz['median_ratio']:.2f}; nominal {1e3 * rz['nominal_speed_mps']:.1f} mm/s)",
                "-",
                f">= 0.9: {'met' if cz['worst_ratio'] >= 0.9 else 'NOT met'} with the nominal servos; "
                f"{'met' if cz['own_profile_worst_ratio'] >= 0.9 else 'NOT met'} with each robot's own",
            )
        )
    if cz.get("identified_speed_mps"):
        errs = cz["identified_stiffness_rel_error"]
        walls = cz["identify_wall_s"]
        out.append(
            (
                f"the same gait on the same {N_HIDDEN} hidden robots, each robot's compensation told the profile "
                f"`identify` fits to a {IDENTIFY_LOG_S:g} s log of its default walk: worst speed / its nominal speed",
                f"{cz['identified_worst_ratio']:.2f} (median {cz['identified_median_ratio']:.2f})",
                f"the nominal servos: {cz['worst_ratio']:.2f}; the true servos: {cz['own_profile_worst_ratio']:.2f}; "
                f"identify's stiffness (torque scale / ramp) off by {100 * min(errs):+.1f} to "
                f"{100 * max(errs):+.1f} %, "
                f"its fits {min(walls):.0f}-{max(walls):.0f} s each",
                "-",
                f">= 0.9: {'met' if cz['identified_worst_ratio'] >= 0.9 else 'NOT met'} through identify",
            )
        )
    return (
        out
        + [
            (
                f"a speed gait found with --randomize ({rz['candidates']} candidates, 2 seeds, 6 s) on {N_HIDDEN} "
                f"hidden robots ({WALK_S:g} s each): worst speed / its nominal speed",
                f"{rz['worst_ratio']:.2f} (median {rz['median_ratio']:.2f}; nominal "
                f"{1e3 * rz['nominal_speed_mps']:.1f} mm/s)",
                f"found without it: {pl['worst_ratio']:.2f} (median {pl['median_ratio']:.2f}; nominal "
                f"{1e3 * pl['nominal_speed_mps']:.1f} mm/s)",
                "-",
                f">= 0.9: {'met' if rz['worst_ratio'] >= 0.9 else 'NOT met'}",
            )
        ]
        + _why_rows(r.get("worst_robot"))
    )


def _why_rows(w: dict | None) -> list[tuple[str, str, str, str, str]]:
    if w is None:
        return []
    return [
        (
            f"why: the default walk on that worst robot (hidden robot {w['index'] + 1}, servo stiffness "
            f"{w['stiffness_vs_nominal']:.2f} of nominal): speed / its nominal speed",
            f"{w['default_walk_ratio']:.2f}",
            f"the same robot with the nominal stiffness: {w['with_nominal_stiffness']:.2f}; with the nominal "
            f"torque scale: {w['with_nominal_torque']:.2f}; with the nominal delay: {w['with_nominal_delay']:.2f}"
            + (
                f"; the default walk with sag compensation: {w['compensated_walk_ratio']:.2f}"
                if "compensated_walk_ratio" in w
                else ""
            ),
            "-",
            "diagnosis",
        )
    ]
