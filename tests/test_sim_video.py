"""Offscreen replay of recorded qpos to MP4 and GIF (hexcpg.sim.video)."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported

import imageio.v3 as iio
import mujoco
import numpy as np
import pytest

from hexcpg.errors import ParameterError, ShapeError, UnknownNameError
from hexcpg.sim.video import VideoError, ensure_offscreen_gl, every_n_ticks, frame_times, render_video

MJCF = """
<mujoco>
  <option timestep="0.005"/>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="2 2 0.1" rgba="0.8 0.8 0.8 1"/>
    <body name="base" pos="0 0 0.6" euler="20 30 0">
      <freejoint/>
      <geom type="box" size="0.08 0.05 0.03" rgba="0.9 0.3 0.1 1"/>
    </body>
  </worldbody>
</mujoco>
"""

N_FRAMES, FPS = 15, 30.0


@pytest.fixture(scope="module")
def falling_box():
    model = mujoco.MjModel.from_xml_string(MJCF)
    data = mujoco.MjData(model)
    n = every_n_ticks(1.0 / model.opt.timestep, FPS)
    frames = []
    for tick in range(N_FRAMES * n):
        if tick % n == 0:
            frames.append(data.qpos.copy())
        mujoco.mj_step(model, data)
    qpos = np.array(frames)
    assert qpos.shape == (N_FRAMES, model.nq)
    assert qpos[-1, 2] < qpos[0, 2] - 0.1  # it fell
    return model, qpos


def test_mp4_has_ftyp_box(falling_box, tmp_path):
    model, qpos = falling_box
    out = render_video(model, qpos, tmp_path / "sub" / "fall.mp4", fps=FPS, width=160, height=120)
    assert out == tmp_path / "sub" / "fall.mp4" and out.is_file()
    assert out.read_bytes()[4:8] == b"ftyp"


def test_gif_frames_and_size(falling_box, tmp_path):
    model, qpos = falling_box
    out = render_video(model, qpos, tmp_path / "fall.gif", fps=FPS, width=160, height=120)
    assert out.read_bytes()[:4] == b"GIF8"
    frames = iio.imread(out, index=None)
    assert frames.shape[:3] == (N_FRAMES, 120, 160)
    assert frames[0].std() > 5  # a lit scene, not a flat colour
    assert not np.array_equal(frames[0], frames[-1])  # the box moved


def test_odd_size_is_made_even(falling_box, tmp_path):
    model, qpos = falling_box
    out = render_video(model, qpos[:2], tmp_path / "odd.gif", fps=FPS, width=161, height=121)
    assert iio.imread(out, index=None).shape[1:3] == (120, 160)


def test_bad_suffix_names_allowed(falling_box, tmp_path):
    model, qpos = falling_box
    with pytest.raises(ParameterError, match=r"\.mp4.*\.gif"):
        render_video(model, qpos, tmp_path / "fall.avi", fps=FPS)
    assert not (tmp_path / "fall.avi").exists()


def test_wrong_qpos_width_is_shape_error(falling_box, tmp_path):
    model, qpos = falling_box
    with pytest.raises(ShapeError, match="qpos"):
        render_video(model, qpos[:, :-1], tmp_path / "fall.gif", fps=FPS)
    with pytest.raises(ShapeError):
        render_video(model, qpos[0], tmp_path / "fall.gif", fps=FPS)


def test_bad_numbers_and_body(falling_box, tmp_path):
    model, qpos = falling_box
    with pytest.raises(ParameterError, match="fps"):
        render_video(model, qpos, tmp_path / "a.gif", fps=0)
    with pytest.raises(ParameterError, match="width"):
        render_video(model, qpos, tmp_path / "a.gif", fps=FPS, width=1)
    with pytest.raises(UnknownNameError, match="base"):
        render_video(model, qpos, tmp_path / "a.gif", fps=FPS, track_body="torso")


def test_frame_helpers():
    assert np.allclose(frame_times(1.0, 4), [0, 0.25, 0.5, 0.75])
    assert len(frame_times(0.01, 30)) == 1
    assert every_n_ticks(100, 30) == 3
    assert every_n_ticks(200, 50) == 4
    assert every_n_ticks(10, 30) == 1
    with pytest.raises(ParameterError):
        every_n_ticks(100, 0)
    with pytest.raises(ParameterError):
        frame_times(-1, 30)


def test_ensure_offscreen_gl(monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.setenv("DISPLAY", ":0")
    assert ensure_offscreen_gl() is None and "MUJOCO_GL" not in os.environ
    monkeypatch.delenv("DISPLAY")
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.warns(RuntimeWarning):  # mujoco is already imported in this process
        assert ensure_offscreen_gl() == "egl"
    assert os.environ["MUJOCO_GL"] == "egl"
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    assert ensure_offscreen_gl() == "osmesa"


def test_renderer_failure_is_one_line_video_error(falling_box, tmp_path, monkeypatch):
    model, qpos = falling_box

    def no_gl(*args, **kwargs):
        raise mujoco.FatalError("an OpenGL platform library has not been loaded")

    monkeypatch.setattr(mujoco, "Renderer", no_gl)
    with pytest.raises(VideoError, match="MUJOCO_GL=egl or MUJOCO_GL=osmesa") as info:
        render_video(model, qpos, tmp_path / "fall.mp4", fps=FPS)
    assert "\n" not in str(info.value)
    assert not (tmp_path / "fall.mp4").exists()


def test_gif_frame_delay_is_rounded_to_centiseconds(falling_box, tmp_path):
    from PIL import Image, ImageSequence

    model, qpos = falling_box
    out = render_video(model, qpos[:3], tmp_path / "d.gif", fps=1 / 0.03, width=32, height=24)
    with Image.open(out) as im:
        assert [f.info["duration"] for f in ImageSequence.Iterator(im)] == [30, 30, 30]


def test_failure_mid_video_closes_and_removes_file(falling_box, tmp_path, monkeypatch):
    model, qpos = falling_box
    calls = []
    real_forward = mujoco.mj_forward

    def flaky_forward(m, d):
        calls.append(1)
        if len(calls) == 5:
            raise RuntimeError("simulated failure")
        real_forward(m, d)

    monkeypatch.setattr(mujoco, "mj_forward", flaky_forward)
    for name in ("fail.mp4", "fail.gif"):
        calls.clear()
        with pytest.raises(VideoError, match="simulated failure"):
            render_video(model, qpos, tmp_path / name, fps=FPS, width=32, height=24)
        assert not (tmp_path / name).exists()


# -- the robot's video (issue 13): size and rate, contrast, all six feet in view, the trail --


@pytest.fixture(scope="module")
def robot_walk():
    from hexcpg.robot import load_robot
    from hexcpg.sim.model import build_model, parse_terrain
    from hexcpg.sim.run import SimConfig, simulate_walk
    from hexcpg.sim.video import DEFAULT_FPS

    res = simulate_walk(SimConfig.of(gait="tripod", duration_s=4.0, video_fps=DEFAULT_FPS))
    model = build_model(load_robot(), parse_terrain("flat"), 0)
    return model, res.log.frames


def _feet_and_base(model):
    from hexcpg.sim.video import subtree_geoms

    base = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "base")
    feet = [g for g in subtree_geoms(model, base) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE]
    assert len(feet) == 6
    return base, feet


def test_robot_video_defaults_are_640x480_at_25_fps(robot_walk, tmp_path):
    from hexcpg.sim.video import DEFAULT_FPS

    model, q = robot_walk
    assert len(q) == 100  # 4 s at 25 fps: every 4th 100 Hz tick
    out = render_video(model, q[:4], tmp_path / "walk.mp4", fps=DEFAULT_FPS)
    frames = iio.imread(out, index=None)
    assert frames.shape == (4, 480, 640, 3)
    assert iio.immeta(out)["fps"] == pytest.approx(25.0)


def test_the_camera_keeps_all_six_feet_in_view(robot_walk):
    from hexcpg.sim.video import iter_frames, project

    model, q = robot_walk
    base, feet = _feet_and_base(model)
    data = mujoco.MjData(model)
    rows = q[::10]

    def feet_px(**kw):
        out = []
        for row, frame in zip(rows, iter_frames(model, rows, width=320, height=240, **kw)):
            data.qpos[:] = row
            mujoco.mj_kinematics(model, data)
            centre = project(frame.camera, data.xpos[[base]], 320, 240)[0]
            assert np.allclose(centre, (160, 120), atol=0.5)  # the camera looks at the body
            out.append(project(frame.camera, data.geom_xpos[feet], 320, 240))
        return np.array(out)  # (frames, 6, 2)

    px = feet_px()
    margin = 8  # pixels, about a foot's radius at this size
    assert np.all((px[..., 0] > margin) & (px[..., 0] < 320 - margin))
    assert np.all((px[..., 1] > margin) & (px[..., 1] < 240 - margin))
    # a camera too close loses feet: the check can fail
    close = feet_px(distance=0.25)
    assert not np.all((close[..., 0] > margin) & (close[..., 0] < 320 - margin) & (close[..., 1] > margin))


@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
def test_the_robot_contrasts_with_the_floor_and_its_trail_shows_progress(robot_walk):
    from hexcpg.sim.video import iter_frames, project

    model, q = robot_walk
    base, _ = _feet_and_base(model)
    data = mujoco.MjData(model)
    data.qpos[:] = q[0]
    mujoco.mj_kinematics(model, data)

    def body_vs_floor(contrast):
        frame = next(iter_frames(model, q[:1], width=320, height=240, contrast=contrast))
        x, y = np.round(project(frame.camera, data.xpos[[base]], 320, 240)[0]).astype(int)
        body = frame.rgb[y - 2 : y + 3, x - 2 : x + 3].reshape(-1, 3).mean(0)
        corners = np.concatenate([frame.rgb[:20, :20].reshape(-1, 3), frame.rgb[:20, -20:].reshape(-1, 3)])
        return float(np.linalg.norm(body - corners.mean(0)))

    # RGB distance of the body's centre from the floor: the MJCF's own dark blue-grey is close to
    # the floor's (about 30 of 441), the video's orange far (about 250)
    assert body_vs_floor(True) > 150
    assert body_vs_floor(False) < 80

    def blue_pixels(trail):
        # every 5th frame (5 a second): the last frame's trail runs through the same whole 4 s path,
        # from the first pose to the last, in 20 renders instead of 100
        rgb = list(iter_frames(model, q[::5], width=320, height=240, trail=trail))[-1].rgb.astype(int)
        return int(np.sum((rgb[..., 2] > 150) & (rgb[..., 0] < 90) & (rgb[..., 1] < 140)))

    assert blue_pixels(False) == 0 and blue_pixels(True) > 20  # 0.2 m walked, drawn on the floor
