"""identify from an excitation (``--excite``) against identify from a walk of the same length, on the
twin with the hidden profile of bench_identify (HIDDEN: every key well away from the default): each
key's error, the keys named not identifiable, and each fitted profile's prediction of the hidden
robot's joints on another walk (wave gait, heading 0.5 rad, its commands replayed).

``python benchmarks/run.py --only identify_excite`` (or this file alone: prints the JSON)."""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

NAME = "identify_excite"


def _log(profile, path: Path, excite: bool, gait: str = "tripod", heading: float = 0.0, duration_s: float = 0.0):
    from hexcpg.io.telemetry import TelemetryCSV
    from hexcpg.locomotion.excite import excite_config
    from hexcpg.robot import load_robot
    from hexcpg.sim.run import SimConfig, simulate_walk

    walk = SimConfig.of(gait=gait, heading_rad=heading, duration_s=duration_s or 20.0).walk
    if excite:
        walk = excite_config({}, walk, load_robot())
    simulate_walk(SimConfig(walk=walk, servo_profile=profile, excite=excite), observers=[TelemetryCSV(path)])
    return path


def run(quick: bool) -> dict:
    from bench_identify import HIDDEN

    from hexcpg.identify.fit import identify
    from hexcpg.identify.replay import Replayer, read_log, replay_input
    from hexcpg.locomotion.excite import excite_length_s
    from hexcpg.robot import load_robot
    from hexcpg.sim.profile import default_profile, parse_profile

    robot = load_robot()
    hidden = parse_profile({"models": {"AX-12A": HIDDEN}}, "hidden")
    length = excite_length_s(robot.n_joints)
    out: dict = {"hidden": HIDDEN, "log_s": length}
    with tempfile.TemporaryDirectory() as tmp:
        logs = {
            "excite": _log(hidden, Path(tmp) / "excite.csv", True),
            "walk": _log(hidden, Path(tmp) / "walk.csv", False, duration_s=length),
        }
        wave = replay_input(read_log(_log(hidden, Path(tmp) / "wave.csv", False, "wave", 0.5, 8.0)), robot, "wave")
        rep = Replayer(robot, wave)

        def wave_rms(profile) -> float:
            return float(((rep.run(profile).q - wave.q_meas) ** 2).mean() ** 0.5)

        out["wave_joint_rms_rad"] = {"default": wave_rms(default_profile())}
        for name, path in logs.items():
            data = replay_input(read_log(path), robot, name)
            t0 = time.perf_counter()
            res = identify(data, robot, workers=2)
            wall = time.perf_counter() - t0
            got = res.profile.models["AX-12A"].to_dict()
            out[name] = {
                "identify_wall_s": wall,
                "replays": res.replays,
                "identified": got,
                "rel_error": {k: (got[k] / v - 1) if v else got[k] for k, v in HIDDEN.items()},
                "not_identifiable": {e.key: e.reason for e in res.estimates if not e.identifiable},
                "fit_joint_rms_rad": res.joint_rms_rad,
            }
            out["wave_joint_rms_rad"][name] = wave_rms(res.profile)
    return out


def rows(r: dict) -> list[tuple[str, str, str, str, str]]:
    e, w = r["excite"], r["walk"]
    out = []
    for k in r["hidden"]:
        a, b = e["rel_error"][k], w["rel_error"][k]
        out.append(
            (
                f"{k} (hidden {r['hidden'][k]:g}), relative error from a {r['log_s']:g} s log",
                f"excite {100 * a:+.1f} %" + (" (n.i.)" if k in e["not_identifiable"] else ""),
                f"walk {100 * b:+.1f} %" + (" (n.i.)" if k in w["not_identifiable"] else ""),
                "-",
                "excite as good or better" if abs(a) <= abs(b) + 0.02 else "walk better",
            )
        )
    rms = r["wave_joint_rms_rad"]
    out.append(
        (
            "wave walk's joints (8 s, heading 0.5 rad) replayed: RMS error",
            f"excite {1e3 * rms['excite']:.2f} mrad",
            f"walk {1e3 * rms['walk']:.2f} mrad",
            f"default {1e3 * rms['default']:.1f} mrad",
            "-",
        )
    )
    out.append(
        (
            "keys not identifiable",
            f"excite {len(e['not_identifiable'])}",
            f"walk {len(w['not_identifiable'])}",
            "-",
            "fewer" if len(e["not_identifiable"]) < len(w["not_identifiable"]) else "NOT fewer",
        )
    )
    return out


if __name__ == "__main__":
    import sys

    sys.path.insert(0, str(Path(__file__).parent))
    print(json.dumps(run(quick=False), indent=1, default=str))
