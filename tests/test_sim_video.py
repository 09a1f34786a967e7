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
