"""The main job, ``hexcpg demo``: the default gaits simulated, plotted and measured.

1. The CPG layer: every gait network of both presets from Table 5.1's initial state
   (``cpg_{gait}_{preset}.png``, like Figs. 5.1-5.3).
2. The kinematic walk of every gait and preset (``walk_{gait}_{preset}_footfall.png``),
   with the mapping of one tripod cycle (``walk_tripod_mapping.png``, Figs. 5.4-5.6) and
   its stability margin (``walk_tripod_stability.png``).
3. Section 5.3's one-leg tracking with the thesis's law and the pseudo-inverse
   (``track_{law}.png``, Figs. 5.8-5.11).
4. The default tripod walking in MuJoCo physics on flat ground (``sim_tripod.mp4``, a
   video that follows the robot, and ``sim_tripod.png``), measured from ground truth.

Everything measured goes to ``metrics.json``, rewritten after every step so that an
interrupted run keeps what it measured. A step that fails (the video, where there is no
offscreen OpenGL) is listed under ``failed``, and ``hexcpg demo`` then exits non-zero.

The progress bar weighs the steps by their measured cost and moves inside the long one
(the simulated walk tick by tick, then its video frame by frame), so it shows real
progress from the first second.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..cpg.gaits import GAIT_NAMES, gait_network, gait_spec
from ..cpg.network import simulate
from ..cpg.report import analyse_run, single_amplitude
from ..cpg.theory import run_length_s
from ..errors import HexcpgError
from ..plotting import (
    plot_footfall,
    plot_mapping_cycle,
    plot_network_output,
    plot_sim_log,
    plot_stability,
    plot_tracking_log,
)
from ..sim.video import DEFAULT_FPS, DEFAULT_HEIGHT, DEFAULT_WIDTH
from .kinematic_walk import kinematic_walk
from .progress import StepBar
from .tracking_scenario import track_section_5_3

DEMO_GAIT = "tripod"
DEMO_CYCLES = 30
WALK_CYCLES = 5
TRACK_LAWS = ("thesis", "pinv")
SIM_DURATION_S = 20.0
VIDEO_FPS = DEFAULT_FPS  # every 4th 100 Hz tick
VIDEO_SIZE = (DEFAULT_WIDTH, DEFAULT_HEIGHT)


# The bar's weight of the sim step against 1 for each other step, and the share of it
# spent walking (the rest renders the video). Measured with `hexcpg demo` on 2 shared
# cores with software EGL: the sim step ~77 s (walk ~1.5 s), the 14 others ~1.3 s each.
SIM_STEP_WEIGHT = 50.0
SIM_WALK_SHARE = 0.02


class _TickProgress:
    """Observer of the one loop: reports ticks done out of the walk's ticks."""

    def __init__(self, ticks: int, update: Callable[[float, float], None]) -> None:
        self.ticks, self.update = ticks, update

    def on_tick(self, k: int, obs: object, action: object) -> None:
        if k % 20 == 0:
            self.update(k + 1, self.ticks)

    def close(self) -> None:
        pass


def demo_summary(out: Mapping[str, Any], folder: str) -> str:
    """What ``hexcpg demo`` prints of :func:`run_demo`'s result, written into ``folder``: its files,
    and each output that failed."""
    failed = "".join(f"\n  FAILED: {f}" for f in out["failed"])
    return f"wrote {len(out['files'])} files to {folder}: " + ", ".join(out["files"]) + failed


def run_demo(
    out: Path,
    progress: bool = True,
    video_size: tuple[int, int] = VIDEO_SIZE,
    video_fps: float = VIDEO_FPS,
) -> dict[str, Any]:
    """Simulate, plot and measure; returns what ``metrics.json`` holds."""
    out.mkdir(parents=True, exist_ok=True)
    metrics_path = out / "metrics.json"
    started = time.time()
    jobs = (
        [(DEMO_GAIT, "default")]
        + [(g, "default") for g in GAIT_NAMES if g != DEMO_GAIT]
        + [(g, "thesis") for g in GAIT_NAMES]
    )
    reports: dict[str, Mapping[str, object]] = {}
    walks: dict[str, Mapping[str, object]] = {}
    tracks: dict[str, Mapping[str, object]] = {}
    files: list[str] = []
    failed: list[str] = []
    result: dict[str, object] = {  # what metrics.json holds
        "main": f"sim/default/{DEMO_GAIT}",
        "gaits": reports,
        "walks": walks,
        "track": tracks,
        "files": files,
        "failed": failed,
        "complete": False,
    }
    steps = (  # (kind, gait or law, preset)
        [("sim", "", "")]
        + [("cpg", gait, preset) for gait, preset in jobs]
        + [("walk", gait, preset) for gait, preset in jobs]
        + [("track", law, "") for law in TRACK_LAWS]
    )
    bar = StepBar([SIM_STEP_WEIGHT if kind == "sim" else 1.0 for kind, _, _ in steps], progress, "demo")
    for kind, job, preset in steps:
        bar.start(f"MuJoCo {DEMO_GAIT} walk and video" if kind == "sim" else f"{kind} {job} {preset}".strip())
        if kind == "sim":
            files.extend(_sim(out, result, failed, bar, video_size, video_fps))
        elif kind == "cpg":
            files.append(_cpg(out, job, preset, reports))
        elif kind == "walk":
            files.extend(_walk(out, job, preset, walks))
        else:
            res = track_section_5_3(job)
            tracks[job] = res.to_dict()
            name = f"track_{job}.png"
            lg = res.log
            plot_tracking_log(lg, out / name, leg=res.leg, title=f"Section 5.3, leg L1, {job} law (dt {res.dt_s:g} s)")
            files.append(name)
        bar.finish_step()
        _write(metrics_path, result)  # after every step: an interrupted run keeps what it measured
    bar.close()
    result.update(files=files + ["metrics.json"], complete=True, elapsed_s=round(time.time() - started, 2))
    _write(metrics_path, result)
    return result


def _sim(
    out: Path,
    result: dict[str, object],
    failed: list[str],
    bar: StepBar,
    video_size: tuple[int, int],
    video_fps: float,
) -> list[str]:
    from ..robot import load_robot
    from ..sim.model import build_model, parse_terrain
    from ..sim.run import SimConfig, simulate_walk
    from ..sim.video import every_n_ticks, render_video

    cfg = SimConfig.of(gait=DEMO_GAIT, duration_s=SIM_DURATION_S, video_fps=video_fps)
    ticks = int(round(SIM_DURATION_S * cfg.walk.control_hz))
    res = simulate_walk(cfg, observers=[_TickProgress(ticks, bar.part(0.0, SIM_WALK_SHARE))])
    result["sim"] = sim = res.to_dict()
    lg = res.log
    names = ["sim_tripod.png"]
    plot_sim_log(lg, out / names[0], title=f"Default tripod in MuJoCo, flat ground: {res.speed_mps:.3f} m/s")
    try:
        model = build_model(load_robot(), parse_terrain(cfg.terrain), cfg.seed)
        render_video(
            model,
            lg.frames,
            out / "sim_tripod.mp4",
            fps=cfg.walk.control_hz / every_n_ticks(cfg.walk.control_hz, video_fps),
            width=video_size[0],
            height=video_size[1],
            progress=bar.part(SIM_WALK_SHARE, 1.0 - SIM_WALK_SHARE),
        )
        names.append("sim_tripod.mp4")
    except HexcpgError as exc:  # no offscreen GL here: the walk is still measured, the demo fails
        sim["video_error"] = str(exc)
        failed.append(f"sim_tripod.mp4: {exc}")
    return names


def _cpg(out: Path, gait: str, preset: str, reports: dict[str, Mapping[str, object]]) -> str:
    net = gait_network(gait, preset)
    tr = simulate(net, run_length_s(net.params, DEMO_CYCLES), record_dt=2e-3)
    rep = analyse_run(tr, gait_spec(gait, preset), single_amplitude(net), gait, preset)
    reports[f"{preset}/{gait}"] = rep.to_dict()
    name = f"cpg_{gait}_{preset}.png"
    plot_network_output(
        tr.t,
        tr.y,
        out / name,
        f"Output of CPG network for {gait} gait ({preset})",
        last_s=min(tr.t[-1], 4 * rep.period_s) if rep.healthy else None,
    )
    return name


def _walk(out: Path, gait: str, preset: str, walks: dict[str, Mapping[str, object]]) -> list[str]:
    key = f"{preset}/{gait}"
    try:
        res = kinematic_walk(gait, preset, cycles=WALK_CYCLES)
    except HexcpgError as exc:  # the thesis tripod: its CPG runs away, nothing can walk
        walks[key] = {"gait": gait, "preset": preset, "walks": False, "reason": str(exc)}
        return []
    walks[key] = {**res.to_dict(), "walks": True}
    lg = res.log
    names = [f"walk_{gait}_{preset}_footfall.png"]
    title = f"{gait} gait ({preset}): feet on the ground"
    plot_footfall(lg.t, lg.swing, out / names[0], title=title, period_s=res.period_s)
    if (gait, preset) == (DEMO_GAIT, "default"):
        n = int(round(res.period_s / (lg.t[1] - lg.t[0])))
        start = n  # after the first cycle, like the measurements
        onsets = np.flatnonzero(lg.swing[1:, 0] & ~lg.swing[:-1, 0]) + 1
        first = int(onsets[onsets >= start][0])  # one cycle from an L1 swing onset, like Fig. 5.4
        cyc = slice(first, first + n)
        names.append("walk_tripod_mapping.png")
        plot_mapping_cycle(
            lg.t[cyc],
            lg.y[cyc],
            lg.target[cyc],
            lg.target[0],
            lg.swing[cyc],
            out / names[-1],
            leg=0,
            title="One tripod cycle of leg L1: CPG output and mapped targets",
        )
        names.append("walk_tripod_stability.png")
        m = res.stability.longitudinal_m
        plot_stability(
            lg.t[start : start + len(m)], m, out / names[-1], title="Tripod gait: longitudinal stability margin"
        )
    return names


def _write(path: Path, data: Mapping[str, object]) -> None:
    tmp = path.with_suffix(".tmp")
    with open(tmp, "w") as fh:
        json.dump(data, fh, indent=2)
        fh.flush()
    tmp.replace(path)
