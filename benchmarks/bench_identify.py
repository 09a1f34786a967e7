"""`hexcpg identify` on the twin with a hidden profile (issue 28): a 20 s tripod walk of a robot
whose servos no code of `identify` sees (HIDDEN, well away from the default), then the fitted
profile against that robot on another walk (wave gait, heading 0.5 rad): its joints, replayed from
the hidden walk's commands, and its speed, each beside the default profile's (the baseline)."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

NAME = "identify"
# The hidden robot: soft (ramp 0.24 rad, not 0.15), slow (damping 0.40, not 0.243), late (30 ms),
# with play (0.012 rad), more friction and rotor inertia, on a sagging supply (0.9 of the stall torque).
HIDDEN = {
    "ramp_rad": 0.24,
    "damping_nm_s_per_rad": 0.40,
    "friction_nm": 0.035,
    "armature_kg_m2": 8e-3,
    "backlash_rad": 0.012,
    "delay_s": 0.03,
    "torque_scale": 0.9,
}


def _walk(profile, gait: str, heading: float, duration_s: float, log: Path | None):
    from hexcpg.io.telemetry import TelemetryCSV
    from hexcpg.sim.run import SimConfig, simulate_walk

    obs = [TelemetryCSV(log)] if log else []
    cfg = SimConfig.of(gait=gait, heading_rad=heading, duration_s=duration_s)
    cfg = SimConfig(walk=cfg.walk, servo_profile=profile)
    return simulate_walk(cfg, observers=obs)


def run(quick: bool) -> dict:
    from hexcpg.identify.compare import odometry_speed
    from hexcpg.identify.fit import identify
    from hexcpg.identify.replay import Replayer, read_log, replay_input
    from hexcpg.robot import load_robot
    from hexcpg.sim.profile import default_profile, parse_profile

    robot = load_robot()
    hidden = parse_profile({"models": {"AX-12A": HIDDEN}}, "hidden")
    fit_s, test_s = (8.0, 8.0) if quick else (20.0, 20.0)
    with tempfile.TemporaryDirectory() as tmp:
        tripod, wave = Path(tmp) / "tripod.csv", Path(tmp) / "wave.csv"
        fit_walk = _walk(hidden, "tripod", 0.0, fit_s, tripod)
        data = replay_input(read_log(tripod), robot, str(tripod))
        t0 = time.perf_counter()
        res = identify(data, robot, workers=2)
        wall = time.perf_counter() - t0
        truth = _walk(hidden, "wave", 0.5, test_s, wave)
        test = replay_input(read_log(wave), robot, str(wave))
        odometry = {  # compare's speed (the legs' odometry of the log) against the twin's truth
            name: (odometry_speed(read_log(path), robot), _truth_speed(res, read_log(path), heading))
            for name, path, res, heading in (("tripod", tripod, fit_walk, 0.0), ("wave", wave, truth, 0.5))
        }
    rep = Replayer(robot, test)
    rms = {
        name: float(np.sqrt(np.mean((rep.run(p).q - test.q_meas) ** 2)))
        for name, p in (("default", default_profile()), ("identified", res.profile))
    }
    speed = {
        name: _walk(p, "wave", 0.5, test_s, None).speed_mps
        for name, p in (("default", default_profile()), ("identified", res.profile))
    }
    est = {e.key: e for e in res.estimates}
    got = res.profile.models["AX-12A"]
    gain_ramp = HIDDEN["ramp_rad"] / HIDDEN["torque_scale"]
    return {
        "fit_log_s": fit_s,
        "test_log_s": test_s,
        "hidden": HIDDEN,
        "identified": got.to_dict(),
        "sd": {k: e.sd for k, e in est.items()},
        "not_identifiable": {k: e.reason for k, e in est.items() if not e.identifiable},
        "ramp_rel_error": got.ramp_rad / HIDDEN["ramp_rad"] - 1,
        "gain_ramp_rel_error": got.ramp_rad / got.torque_scale / gain_ramp - 1,
        "damping_rel_error": got.damping_nm_s_per_rad / HIDDEN["damping_nm_s_per_rad"] - 1,
        "delay_rel_error": got.delay_s / HIDDEN["delay_s"] - 1,
        "fit_joint_rms_rad": res.joint_rms_rad,
        "fit_joint_rms_default_rad": res.joint_rms_default_rad,
        "identify_wall_s": wall,
        "replays": res.replays,
        "wave_joint_rms_rad": rms,
        "wave_joint_rms_ratio": rms["default"] / rms["identified"],
        "wave_speed_hidden_mps": truth.speed_mps,
        "wave_speed_mps": speed,
        "wave_speed_rel_error": {k: v / truth.speed_mps - 1 for k, v in speed.items()},
        "odometry_speed_mps": {k: v[0] for k, v in odometry.items()},
        "odometry_truth_speed_mps": {k: v[1] for k, v in odometry.items()},
        "odometry_rel_error": {k: v[0] / v[1] - 1 for k, v in odometry.items()},
    }


def _truth_speed(res, log, heading: float) -> float:
    """m/s of the true base along the heading (from the first tick's yaw) over the ticks the
    odometry's speed is taken over: from the end of the log's first CPG cycle to its end."""
    import math

    start = int(np.searchsorted(log.t, log.t[0] + log.period_s()))
    u = heading + float(res.log.rpy[0, 2])
    d = res.log.base_pos[-1, :2] - res.log.base_pos[start, :2]
    return float(d @ np.array([math.cos(u), math.sin(u)])) / float(log.t[-1] - log.t[start])


def rows(r: dict) -> list[tuple[str, str, str, str, str]]:
    pct = r["wave_speed_rel_error"]
    return (
        [
            (
                f"identify from a {r['fit_log_s']:g} s tripod log of the hidden twin (2 workers, 2 starts, "
                f"{r['replays']} replays)",
                f"{r['identify_wall_s']:.0f} s",
                "-",
                "-",
                f"<= 120 s: {'met' if r['identify_wall_s'] <= 120 else 'NOT met'}",
            ),
            (
                "recovered: ramp_rad / torque_scale (the gain), damping, delay (relative error)",
                f"{100 * r['gain_ramp_rel_error']:+.1f} %, {100 * r['damping_rel_error']:+.1f} %, "
                f"{100 * r['delay_rel_error']:+.1f} %",
                f"ramp_rad itself {100 * r['ramp_rel_error']:+.1f} % (torque_scale not identifiable)",
                "-",
                "15 %, 15 %, 50 %: "
                + (
                    "met"
                    if abs(r["gain_ramp_rel_error"]) <= 0.15
                    and abs(r["damping_rel_error"]) <= 0.15
                    and abs(r["delay_rel_error"]) <= 0.5
                    else "NOT met"
                ),
            ),
            (
                f"predicting the hidden robot's joints on a {r['test_log_s']:g} s wave walk at heading 0.5 rad "
                "(its commands replayed): RMS error, identified profile",
                f"{1e3 * r['wave_joint_rms_rad']['identified']:.1f} mrad",
                f"default profile {1e3 * r['wave_joint_rms_rad']['default']:.1f} mrad",
                f"{r['wave_joint_rms_ratio']:.1f}x lower",
                f">= 3x: {'met' if r['wave_joint_rms_ratio'] >= 3 else 'NOT met'}",
            ),
            (
                f"predicting its speed on the wave walk (hidden robot {1e3 * r['wave_speed_hidden_mps']:.1f} mm/s)",
                f"{100 * pct['identified']:+.1f} %",
                f"default profile {100 * pct['default']:+.1f} %",
                "-",
                f"within 3 %: {'met' if abs(pct['identified']) <= 0.03 else 'NOT met'}",
            ),
        ]
        + _sd_rows(r)
        + _odometry_rows(r)
    )


def _sd_rows(r: dict) -> list[tuple[str, str, str, str, str]]:
    """Each fitted key's error over the sd identify reported (the gain's ramp against the hidden
    gain's: the torque scale is not identified from a walk)."""
    h, got, sd = r["hidden"], r["identified"], r["sd"]
    truth = {**h, "ramp_rad": h["ramp_rad"] / h["torque_scale"]}  # the gain's ramp (ramp over torque scale)
    got = {**got, "ramp_rad": got["ramp_rad"] / got["torque_scale"]}  # the written gain's, whatever its scale
    sd = {**sd, "ramp_rad": sd["ramp_rad"] / got["torque_scale"]}
    keys = [k for k in ("ramp_rad", "damping_nm_s_per_rad", "delay_s", "backlash_rad", "friction_nm", "armature_kg_m2")]
    fixed = [k for k in keys if k not in r.get("not_identifiable", {})]  # the others are written at the prior
    ratio = {k: abs(got[k] - truth[k]) / sd[k] for k in fixed if sd.get(k) is not None and sd[k] == sd[k] and sd[k] > 0}
    short = {"ramp_rad": "gain ramp", "damping_nm_s_per_rad": "damping", "delay_s": "delay", "backlash_rad": "backlash",
             "friction_nm": "friction", "armature_kg_m2": "armature"}  # fmt: skip
    return [
        (
            "each identified key's error over the sd identify reports (two starts: the sd widened to their spread)",
            ", ".join(f"{short[k]} {v:.1f}" for k, v in ratio.items()),
            "one start's Gauss-Newton sds were about 100x smaller than the errors (stop 34's run)",
            "-",
            f"within 2 sd: {sum(v <= 2 for v in ratio.values())} of {len(ratio)}",
        )
    ]


def _odometry_rows(r: dict) -> list[tuple[str, str, str, str, str]]:
    if "odometry_rel_error" not in r:
        return []
    e, v, t = r["odometry_rel_error"], r["odometry_speed_mps"], r["odometry_truth_speed_mps"]
    return [
        (
            "`compare`'s walking speed, the legs' odometry of the hidden robot's logs, against the twin's truth "
            "(the same ticks: from the first CPG cycle's end)",
            f"tripod {100 * e['tripod']:+.1f} %, wave at heading 0.5 rad {100 * e['wave']:+.1f} %",
            f"truth {1e3 * t['tripod']:.1f} and {1e3 * t['wave']:.1f} mm/s; odometry {1e3 * v['tripod']:.1f} and "
            f"{1e3 * v['wave']:.1f} mm/s",
            "-",
            f"within 3 % (tests/test_odometry.py's bound): {'met' if max(map(abs, e.values())) <= 0.03 else 'NOT met'}",
        )
    ]
