"""The demo's video: the wall time of rendering a walk at the defaults (640 x 480, 25 fps, the
robot recoloured, its path drawn, no shadows) against the old defaults (320 x 240, 12.5 fps,
the MJCF's colours, shadows and reflections), on the same recorded walk in the same run."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

NAME = "video"


def run(quick: bool) -> dict:
    from hexcpg.robot import load_robot
    from hexcpg.sim.model import build_model, parse_terrain
    from hexcpg.sim.run import SimConfig, simulate_walk
    from hexcpg.sim.video import DEFAULT_FPS, DEFAULT_HEIGHT, DEFAULT_WIDTH, render_video

    walk_s = 8.0 if quick else 20.0  # the demo walks 20 s
    res = simulate_walk(SimConfig.of(gait="tripod", duration_s=walk_s, video_fps=DEFAULT_FPS))
    model = build_model(load_robot(), parse_terrain("flat"), 0)
    q = res.log.frames
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        render_video(model, q, Path(tmp) / "new.mp4", fps=DEFAULT_FPS)
        new_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        render_video(
            model,
            q[::2],
            Path(tmp) / "old.mp4",
            fps=DEFAULT_FPS / 2,
            width=320,
            height=240,
            distance=0.9,
            elevation=-25.0,
            trail=False,
            contrast=False,
            shadows=True,
        )
        old_s = time.perf_counter() - t0
    return {
        "walk_s": walk_s,
        "frames": len(q),
        "size": f"{DEFAULT_WIDTH}x{DEFAULT_HEIGHT}",
        "fps": DEFAULT_FPS,
        "render_s": new_s,
        "old_defaults_render_s": old_s,
        "old_frames": len(q[::2]),
        "goal_ratio": 1.2,
    }


def rows(r: dict) -> list[tuple[str, str, str, str, str]]:
    return [
        (
            f"video of a {r['walk_s']:g} s walk, {r['size']} at {r['fps']:g} fps ({r['frames']} frames)",
            f"{r['render_s']:.1f} s",
            f"{r['old_defaults_render_s']:.1f} s (old: 320x240 at 12.5 fps, shadows, {r['old_frames']} frames)",
            f"{r['render_s'] / r['old_defaults_render_s']:.2f}x",
            f"<= {r['goal_ratio']:g}x"
            + (" (met)" if r["render_s"] / r["old_defaults_render_s"] <= r["goal_ratio"] else " (not met)"),
        )
    ]


def notes(r: dict) -> str:
    return (
        "Video: offscreen MuJoCo rendering (EGL; software GL on a machine without a GPU) and H.264 "
        "encoding of the same recorded walk; shadows and reflections are what the old defaults paid for."
    )
