"""Replay recorded joint configurations of a MuJoCo model as an MP4 or GIF.

A simulation records ``qpos`` at the video rate (see :func:`every_n_ticks`); this
module replays those frames offscreen with a camera that follows one body and
streams them to a file. Nothing here touches global state at import time: mujoco is
imported only when a video is rendered, and the OpenGL backend is chosen by the
caller through :func:`ensure_offscreen_gl` (the CLI calls it first thing).
"""

from __future__ import annotations

import contextlib
import copy
import math
import os
import sys
import warnings
from collections.abc import Callable, Generator
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import HexcpgError, ParameterError, ShapeError, UnknownNameError
from ..outputs import atomic_output

if TYPE_CHECKING:  # mujoco is imported lazily so that MUJOCO_GL can still be chosen
    import mujoco

SUFFIXES = (".mp4", ".gif")
"""File suffixes :func:`render_video` can write, chosen by the path's suffix."""

DEFAULT_WIDTH, DEFAULT_HEIGHT = 640, 480  # pixels (issue 13: at least 640 x 480)
DEFAULT_FPS = 25.0  # frames per second (issue 13: at least 25; every 4th tick at 100 Hz)
# The robot drawn in colours that stand out from the grey checker floor (the MJCF's own are
# dark blue-grey, close to the floor's): an orange body, cream legs, red feet.
BODY_RGBA = (0.95, 0.5, 0.08, 1.0)
LEG_RGBA = (0.96, 0.93, 0.82, 1.0)
FOOT_RGBA = (0.85, 0.08, 0.08, 1.0)
TRAIL_RGBA = (0.1, 0.3, 0.95, 1.0)  # the tracked body's path on the floor: the progress made
TRAIL_WIDTH_PX = 4.0  # GL lines: a capsule per segment costs software GL far more
TRAIL_SEGMENTS = 150  # the path drawn with at most this many segments
TRAIL_LIFT_M = 0.002  # above the ground under the feet, so that it is not hidden in it
FIT_MARGIN = 1.6  # the camera's distance: the robot's reach x this, over tan(fovy / 2)
FIT_SAMPLES = 40  # frames sampled for the robot's reach


class VideoError(HexcpgError):
    """Offscreen rendering or video encoding failed (no OpenGL, no encoder, ...)."""


def ensure_offscreen_gl() -> str | None:
    """Choose MuJoCo's headless EGL backend when nothing else is chosen or possible.

    Sets ``MUJOCO_GL=egl`` only if ``MUJOCO_GL`` is unset and there is no
    ``DISPLAY`` (nor ``WAYLAND_DISPLAY``); otherwise leaves the environment alone.
    Returns the ``MUJOCO_GL`` now in effect, or None when it stays unset (MuJoCo
    then uses GLFW on the display).

    MuJoCo reads ``MUJOCO_GL`` once, when ``mujoco`` is first imported, so call this
    before anything imports mujoco (in particular before its first GL context is
    made); called later it still sets the variable but warns that it has no effect.
    """
    current = os.environ.get("MUJOCO_GL")
    if current or os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return current or None
    os.environ["MUJOCO_GL"] = "egl"
    if "mujoco" in sys.modules:
        warnings.warn(
            "ensure_offscreen_gl() was called after mujoco was imported; "
            "MUJOCO_GL=egl takes effect only in a new process",
            RuntimeWarning,
            stacklevel=2,
        )
    return "egl"


def _positive(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "a finite number > 0") from None
    if not (math.isfinite(v) and v > 0):
        raise ParameterError(name, value, "a finite number > 0")
    return v


def _finite(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "a finite number") from None
    if not math.isfinite(v):
        raise ParameterError(name, value, "a finite number")
    return v


def frame_times(duration_s: float, fps: float) -> np.ndarray:
    """Times (s) of the frames of a clip of ``duration_s`` at ``fps``: ``k / fps``.

    A clip of N frames at ``fps`` lasts N / fps, so there are ``floor(duration_s *
    fps)`` frames (at least one), the first at t = 0.
    """
    duration_s = _positive("duration_s", duration_s)
    fps = _positive("fps", fps)
    n = max(1, int(math.floor(duration_s * fps + 1e-9)))
    return np.arange(n) / fps


def every_n_ticks(control_hz: float, fps: float) -> int:
    """Control ticks between recorded frames (>= 1) to record at about ``fps``.

    Record ``qpos`` on ticks 0, n, 2n, ...; the recorded rate is ``control_hz / n``,
    which is what to pass as ``fps`` to :func:`render_video` for real-time playback.
    """
    control_hz = _positive("control_hz", control_hz)
    fps = _positive("fps", fps)
    return max(1, int(round(control_hz / fps)))


def _even(name: str, value: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 2:
        raise ParameterError(name, value, "an integer >= 2 (pixels)")
    return int(value) - int(value) % 2


def _check_qpos(model: mujoco.MjModel, qpos: np.ndarray) -> np.ndarray:
    q = np.asarray(qpos, dtype=float)
    if q.ndim != 2 or q.shape[0] < 1 or q.shape[1] != model.nq:
        raise ShapeError("qpos", q.shape, f"(F >= 1, nq = {model.nq})")
    if not np.all(np.isfinite(q)):
        raise ShapeError("qpos", q.shape, "finite numbers only")
    return q


def _open_renderer(mujoco_mod: ModuleType, model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """A mujoco.Renderer, or one clear VideoError when no GL context can be made."""
    if not (os.environ.get("MUJOCO_GL") or os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        # GLFW without a display would crash the process rather than raise
        raise VideoError(
            "cannot render: no display and MUJOCO_GL is unset; set MUJOCO_GL=egl (or osmesa) "
            "before mujoco is imported, or call hexcpg.sim.video.ensure_offscreen_gl() first"
        )
    vis = model.vis.global_
    if width > vis.offwidth or height > vis.offheight:
        model = copy.copy(model)  # grow the offscreen buffer on a copy, not the caller's
        model.vis.global_.offwidth = max(width, vis.offwidth)
        model.vis.global_.offheight = max(height, vis.offheight)
    try:
        with warnings.catch_warnings():  # GLFW warns on stderr before failing
            warnings.simplefilter("ignore")
            return mujoco_mod.Renderer(model, height=height, width=width)
    except Exception as exc:
        backend = os.environ.get("MUJOCO_GL", "<unset>")
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise VideoError(
            f"cannot create an offscreen MuJoCo renderer (MUJOCO_GL={backend}): {reason}; "
            "headless rendering needs MUJOCO_GL=egl or MUJOCO_GL=osmesa set before "
            "mujoco is imported"
        ) from exc


def _open_writer(path: Path, fps: float) -> tuple[Any, Callable[[np.ndarray], None]]:
    import imageio.v2 as iio2
    import imageio.v3 as iio3

    if path.suffix.lower() == ".mp4":
        try:
            writer = iio2.get_writer(
                path,
                format="FFMPEG",
                mode="I",
                fps=fps,
                codec="libx264",
                pixelformat="yuv420p",
                macro_block_size=2,
                ffmpeg_log_level="error",
            )
        except Exception as exc:
            raise VideoError(f"cannot open an MP4 writer for {path}: {exc} (needs imageio and imageio-ffmpeg)") from exc
        return writer, writer.append_data

    # GIF: Pillow assembles an animated GIF only on close, so it holds the frames
    # until then; quantizing each to 256 colours (bits=8) keeps 1 byte per pixel.
    # GIF stores delays in whole centiseconds (Pillow truncates, so round here) and
    # viewers replace delays under 20 ms by 100 ms: GIFs play at 50 fps at most.
    duration_ms = max(20, 10 * round(100.0 / fps))
    gif = iio3.imopen(path, "w", plugin="pillow")

    def append(frame: np.ndarray) -> None:
        gif.write(frame, duration=duration_ms, loop=0, bits=8)

    return gif, append


def subtree_geoms(model: mujoco.MjModel, body_id: int) -> np.ndarray:
    """Indices of the geoms of body ``body_id`` and every body below it."""
    inside = np.zeros(model.nbody, dtype=bool)
    inside[body_id] = True
    for b in range(body_id + 1, model.nbody):  # MuJoCo numbers a parent before its children
        inside[b] = inside[model.body_parentid[b]]
    return np.flatnonzero(inside[model.geom_bodyid])


def contrasting_copy(model: mujoco.MjModel, body_id: int) -> mujoco.MjModel:
    """A copy of ``model`` whose robot (the subtree of ``body_id``) is drawn in :data:`BODY_RGBA`
    (the body's own geoms), :data:`FOOT_RGBA` (spheres) and :data:`LEG_RGBA` (the rest)."""
    import mujoco as mj

    out = copy.copy(model)
    for g in subtree_geoms(model, body_id):
        if model.geom_bodyid[g] == body_id:
            out.geom_rgba[g] = BODY_RGBA
        elif model.geom_type[g] == mj.mjtGeom.mjGEOM_SPHERE:
            out.geom_rgba[g] = FOOT_RGBA
        else:
            out.geom_rgba[g] = LEG_RGBA
    return out


def robot_reach_m(model: mujoco.MjModel, qpos: np.ndarray, body_id: int) -> float:
    """m, the farthest any geom of the robot gets from ``body_id`` over (a sample of) the frames."""
    import mujoco as mj

    data = mj.MjData(model)
    geoms = subtree_geoms(model, body_id)
    reach = 0.0
    for row in qpos[:: max(1, len(qpos) // FIT_SAMPLES)]:
        data.qpos[:] = row
        mj.mj_kinematics(model, data)
        d = np.linalg.norm(data.geom_xpos[geoms] - data.xpos[body_id], axis=1) + model.geom_rbound[geoms]
        reach = max(reach, float(d.max()) if d.size else 0.0)
    return reach


def fit_distance_m(model: mujoco.MjModel, qpos: np.ndarray, body_id: int) -> float:
    """m, a camera distance that keeps the whole robot (all six feet) in the picture."""
    half_fov = math.radians(model.vis.global_.fovy) / 2
    return FIT_MARGIN * max(robot_reach_m(model, qpos, body_id), 0.05) / math.tan(half_fov)


def project(cam: mujoco.MjvGLCamera, points: np.ndarray, width: int, height: int) -> np.ndarray:
    """(n, 2) pixels (x right, y down) where the camera ``cam`` of a rendered scene (the
    average of ``renderer.scene.camera``'s two eyes, :attr:`Frame.camera`) draws the world
    points (n, 3); NaN behind the camera."""
    pos, fwd, up = np.array(cam.pos), np.array(cam.forward), np.array(cam.up)
    right = np.cross(fwd, up)
    v = np.asarray(points, dtype=float) - pos
    z = v @ fwd
    with np.errstate(divide="ignore", invalid="ignore"):
        sx = (v @ right) * cam.frustum_near / z
        sy = (v @ up) * cam.frustum_near / z
    half_h = (cam.frustum_top - cam.frustum_bottom) / 2
    half_w = half_h * width / height
    u = (sx - cam.frustum_center) / half_w
    w = (sy - (cam.frustum_top + cam.frustum_bottom) / 2) / half_h
    px = np.stack([(u + 1) / 2 * width, (1 - w) / 2 * height], axis=1)
    px[z <= 0] = np.nan
    return px


def _add_trail(mj: ModuleType, scene: mujoco.MjvScene, path_xyz: np.ndarray) -> None:
    """The path so far as line segments on the floor (as many as the scene has room for)."""
    step = max(1, len(path_xyz) // TRAIL_SEGMENTS)
    pts = path_xyz[::step]
    a, b = pts[:-1], pts[1:]
    moved = ~np.all(np.abs(a - b) <= 1e-8 + 1e-5 * np.abs(b), axis=1)  # np.allclose's test, per segment
    room = max(0, scene.maxgeom - scene.ngeom)
    zero, eye, rgba = np.zeros(3), np.eye(3).ravel(), np.array(TRAIL_RGBA, dtype=float)
    for k in np.flatnonzero(moved)[:room]:
        g = scene.geoms[scene.ngeom]
        mj.mjv_initGeom(g, mj.mjtGeom.mjGEOM_LINE, zero, zero, eye, rgba)
        mj.mjv_connector(g, mj.mjtGeom.mjGEOM_LINE, TRAIL_WIDTH_PX, a[k], b[k])
        scene.ngeom += 1


@dataclass(frozen=True)
class Frame:
    """One rendered frame: ``rgb`` (H, W, 3) uint8 and the camera that drew it (for :func:`project`)."""

    rgb: np.ndarray
    camera: mujoco.MjvGLCamera


def iter_frames(
    model: mujoco.MjModel,
    qpos: np.ndarray,
    width: int = DEFAULT_WIDTH,
    height: int = DEFAULT_HEIGHT,
    track_body: str = "base",
    distance: float | None = None,
    elevation: float = -30.0,
    azimuth: float = 135.0,
    trail: bool = True,
    contrast: bool = True,
    shadows: bool = False,
) -> Generator[Frame, None, None]:
    """The frames of :func:`render_video` (same arguments), one at a time."""
    width, height = _even("width", width), _even("height", height)
    if distance is not None:
        distance = _positive("distance", distance)
    elevation, azimuth = _finite("elevation", elevation), _finite("azimuth", azimuth)
    q = _check_qpos(model, qpos)

    import mujoco as mj

    body_id = mj.mj_name2id(model, mj.mjtObj.mjOBJ_BODY, track_body)
    if body_id < 0:
        names = tuple(model.body(i).name for i in range(model.nbody) if model.body(i).name)
        raise UnknownNameError("body", track_body, names)
    if contrast:
        model = contrasting_copy(model, body_id)
    if distance is None:
        distance = fit_distance_m(model, q, body_id)

    data = mj.MjData(model)
    camera = mj.MjvCamera()
    camera.type = mj.mjtCamera.mjCAMERA_FREE
    camera.distance, camera.elevation, camera.azimuth = distance, elevation, azimuth
    path_xyz = np.zeros((len(q), 3))
    feet = [g for g in subtree_geoms(model, body_id) if model.geom_type[g] == mj.mjtGeom.mjGEOM_SPHERE]
    with contextlib.closing(_open_renderer(mj, model, width, height)) as renderer:
        for k, row in enumerate(q):
            data.qpos[:] = row
            mj.mj_forward(model, data)
            camera.lookat[:] = data.xpos[body_id]
            renderer.update_scene(data, camera=camera)
            renderer.scene.flags[mj.mjtRndFlag.mjRND_SHADOW] = shadows
            renderer.scene.flags[mj.mjtRndFlag.mjRND_REFLECTION] = shadows
            if trail:  # on the ground under the robot: its lowest foot's bottom
                path_xyz[k] = data.xpos[body_id]
                if feet:
                    path_xyz[k, 2] = float(np.min(data.geom_xpos[feet, 2] - model.geom_rbound[feet]))
                path_xyz[k, 2] += TRAIL_LIFT_M
                _add_trail(mj, renderer.scene, path_xyz[: k + 1])
            eyes = renderer.scene.camera  # a mono picture is drawn from the average of the two eyes
            yield Frame(renderer.render(), mj.mjv_averageCamera(eyes[0], eyes[1]))


def render_video(
    model: mujoco.MjModel,
    qpos: np.ndarray,
    path: str | Path,
    fps: float = DEFAULT_FPS,
    width: int = DEFAULT_WIDTH,
    height: int = DEFAULT_HEIGHT,
    track_body: str = "base",
    distance: float | None = None,
    elevation: float = -30.0,
    azimuth: float = 135.0,
    trail: bool = True,
    contrast: bool = True,
    shadows: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> Path:
    """Replay recorded joint configurations and write them as an MP4 or a GIF.

    model : the MjModel the frames were recorded on (not modified).
    qpos : (F, nq) joint configurations, one row per video frame.
    path : output file; its suffix picks the format: ``.mp4`` (H.264, yuv420p, via
        imageio-ffmpeg) or ``.gif`` (via Pillow, looping, 1/fps per frame rounded
        to centiseconds, at least 20 ms; Pillow merges identical consecutive frames
        into one longer frame).
    fps : frames per second of the recording (see :func:`every_n_ticks`).
    width, height : pixels; an odd value is rounded down to even (H.264 needs it).
    track_body : name of the body the camera follows: each frame the free camera
        looks at that body's position from ``distance`` (m; None = :func:`fit_distance_m`,
        far enough for the whole robot, all six feet), ``elevation`` and ``azimuth``
        (degrees), so the view keeps a fixed heading while following.
    trail : draw the tracked body's path so far on the floor (the progress made; the
        checker floor moves under the camera too).
    contrast : draw the tracked body's subtree in colours that stand out from the floor
        (:func:`contrasting_copy`).
    progress : called as ``progress(frames_done, frames)`` after every frame.
    shadows : shadows and floor reflections; off by default, as offscreen software
        OpenGL (EGL on llvmpipe, a machine without a GPU) takes several times as long a
        frame with them.

    Frames are rendered and written one at a time, so MP4 memory stays flat however
    long the video (Pillow buffers GIF frames, paletted, until the file is closed:
    prefer MP4 for long clips). The file is written under a temporary name and renamed
    when complete; on any error the writer is closed and the partial file removed.
    Returns the path written.

    Raises ParameterError (bad suffix or number), ShapeError (qpos not (F, nq) or not
    finite), UnknownNameError (no such body), VideoError (no GL context, encoder).
    Rendering needs an offscreen OpenGL backend; call :func:`ensure_offscreen_gl`
    before importing mujoco on a machine without a display.
    """
    path = Path(path)
    if path.suffix.lower() not in SUFFIXES:
        raise ParameterError("path", str(path), f"a file ending in one of {', '.join(SUFFIXES)}")
    fps = _positive("fps", fps)
    frames = iter_frames(model, qpos, width, height, track_body, distance, elevation, azimuth, trail, contrast, shadows)
    first = next(frames)  # every argument checked (and the renderer made) before a file is opened
    try:
        with atomic_output(path) as tmp:  # written whole, then renamed (hexcpg.outputs)
            writer, append = _open_writer(tmp, fps)
            try:
                with writer:
                    append(first.rgb)
                    n = len(qpos)
                    if progress is not None:
                        progress(1, n)
                    for i, frame in enumerate(frames, start=2):
                        append(frame.rgb)
                        if progress is not None:
                            progress(i, n)
            except BaseException:
                with contextlib.suppress(Exception):  # imageio closes a writer on __exit__ only after success
                    writer.close()
                raise
    except BaseException as exc:
        frames.close()
        if isinstance(exc, (HexcpgError, KeyboardInterrupt, SystemExit)):
            raise
        raise VideoError(f"writing {path} failed: {type(exc).__name__}: {exc}") from exc
    return path


def view_frames(model: mujoco.MjModel, frames: np.ndarray, fps: float) -> None:
    """Replay recorded frames in MuJoCo's interactive viewer (needs a desktop)."""
    import time as _time

    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise HexcpgError("--viewer needs a desktop (no DISPLAY); use --video FILE.mp4 instead")
    import mujoco
    import mujoco.viewer

    data = mujoco.MjData(model)
    with mujoco.viewer.launch_passive(model, data) as viewer:
        for q in frames:
            if not viewer.is_running():
                break
            data.qpos[:] = q
            mujoco.mj_forward(model, data)
            viewer.sync()
            _time.sleep(1.0 / fps)
