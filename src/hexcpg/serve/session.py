"""One ``hexcpg serve`` session: a backend (or a replayed log) and the walks run on it.

A walk is the one loop (:func:`hexcpg.io.loop.run`) in a thread of its own, with a
:class:`~.hub.Hub` as observer and command source. The robot stands until a browser
asks for a walk; the stop button, a lost browser connection and the server's shutdown
all stop it through the hub (a stop command, taken at the loop's next tick), and the loop
brings it to its stand (or holds it after a fault), as every stop does. A walk whose thread
fails ends there too (the loop's stop runs whatever ended it); the pages are told, and no
new walk starts until the server restarts.

One page controls at a time: the first page to open when none controls, or the page that
takes control (``{"control": true}``, the page's "take control" button). Every page is
told who controls (a ``control`` message); the page that loses control is told so. Walk,
stop and commands from another page are refused. Only the controlling page's connection
and heartbeat keep a walk going: when it closes or falls silent the walk stops, and no
page controls until one takes control.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..cpg.gaits import GAIT_NAMES
from ..errors import HexcpgError
from ..io.backend import Backend
from ..io.clock import Pacer
from ..io.foxglove_live import walk_streams
from ..io.loop import Observer, RunResult, run
from ..locomotion.config import COMMAND_KEYS, LIMITS, Command, WalkConfig
from ..locomotion.controller import Controller, Observation
from ..outputs import json_safe
from ..robot import Robot
from ..servos import servo_model
from .clients import Clients
from .hub import BEAT_INTERVAL_S, Hub, StopEvent
from .replay import Replay

# The ranges drive.js keeps the keyboard's and the gamepad's commands in: the one table every
# command source is checked against (hexcpg.locomotion.config.LIMITS), by command key.
DRIVE_LIMITS = {
    key: [LIMITS[COMMAND_KEYS[key]].low, LIMITS[COMMAND_KEYS[key]].high]
    for key in ("heading", "yaw_rate", "step_length")
}

STOP_JOIN_S = 30.0  # s, the longest the server waits for a walk to reach its stand at shutdown


class LiveBackend:
    """A backend started once for the whole session, and optionally paced to the wall clock.

    The server starts it (the robot to its stand, or the simulation settled) before it
    serves; each walk's loop then finds it started, at the stand where the last walk
    ended, so the bus is brought up once. ``paced`` makes a backend that runs as fast as it
    can (MuJoCo) keep to the wall clock for a live view.
    """

    def __init__(self, inner: Backend, paced: bool = False) -> None:
        self.inner = inner
        self.dt_s, self.name, self.realtime = inner.dt_s, inner.name, True
        self._pacer = Pacer(inner.dt_s) if paced else None
        self.started = False

    def start(self, q_stand: np.ndarray) -> None:
        if not self.started:
            self.inner.start(q_stand)
            self.started = True
        if self._pacer is not None:
            self._pacer.reset()

    def read(self) -> Observation:
        return self.inner.read()

    def command(self, q: np.ndarray) -> None:
        self.inner.command(q)

    def advance(self) -> None:
        self.inner.advance()
        if self._pacer is not None:
            self._pacer.wait()

    def now(self) -> float:
        return self.inner.now()

    def stop(self, hold: bool) -> str:
        return self.inner.stop(hold)

    def close(self) -> None:
        self.inner.close()


@dataclass
class WalkRecord:
    """One walk's end: the loop's result, the figures, and the stop the server asked for."""

    run: RunResult
    figures: dict[str, Any]
    stop: StopEvent | None
    sim: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "run": self.run.to_dict(),
            "figures": self.figures,
            "stop": None if self.stop is None else asdict(self.stop),
            "sim": self.sim,
        }


@dataclass
class Session:
    """The state the web app serves (see the module's docstring).

    ``backend`` is None for a replay; ``sim`` is the MuJoCo backend under the pacing (for its
    true contacts and ground truth), else None; ``logs`` are the ``--log`` files (a CSV, a ROS 2
    bag, or one of each): walk 1 writes them, walk n > 1 ``STEM-n.csv`` (``.mcap``) beside them
    (:meth:`log_paths`); ``foxglove`` the ``--foxglove`` server each walk streams to, or None.
    """

    robot: Robot
    config: WalkConfig
    backend: Backend | None = None
    backend_label: str = ""
    replay: Replay | None = None
    sim: Any = None
    terrain: Any = None
    logs: tuple[Path, ...] = ()
    foxglove: Any = None
    clients: Clients = field(default_factory=Clients)
    walks: list[WalkRecord] = field(default_factory=list)
    latency_s: list[float] = field(default_factory=list)
    error: str | None = None

    def __post_init__(self) -> None:
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self.hub: Hub | None = None
        self.ended = "stand"
        self._heard: dict[int, float] = {}  # each open page's last message, time.monotonic s
        self._heard_lock = threading.Lock()
        self.in_control: int | None = None  # the page that controls (a WebSocket's number), or None
        self.failed: str | None = None  # why the last walk's thread failed, if it did

    # -- what the page is told --------------------------------------------------------------
    def hello(self, page: int | None = None) -> dict[str, Any]:
        c = self.config
        out: dict[str, Any] = {
            "type": "hello",
            "control": self.control_message(page),
            "mode": "replay" if self.replay is not None else "live",
            "backend": self.backend_label,
            "gaits": list(GAIT_NAMES),
            "walking": self.walking,
            "config": {
                "gait": c.gait,
                "period": c.period_s,
                "step_length": c.step_length_m,
                "heading": c.heading_rad,
                "yaw_rate": c.yaw_rate_rad_s,
                "control_hz": c.control_hz,
                "duration": c.duration_s,
            },
            "beat_interval_s": BEAT_INTERVAL_S,
            "limits": DRIVE_LIMITS,  # what the keyboard and gamepad (drive.js) keep their commands in
            "stroke_m": self.stroke_m(),  # the stroke a walk starts with (drive.js's first step from it)
            "robot": self.robot_info(),
            "summary": self.walks[-1].to_dict() if self.walks else None,
        }
        if self.replay is not None:
            r = self.replay
            out["replay"] = {"file": r.path.name, "t0": r.t0, "t1": r.t1, "ticks": len(r.log.t)}
        return out

    def control_message(self, page: int | None) -> dict[str, Any]:
        """What page ``page`` is told of the control: which page controls, and whether it is itself."""
        return {
            "type": "control",
            "page": page,
            "controller": self.in_control,
            "you": page is not None and page == self.in_control,
        }

    def _tell_control(self, why: str | None = None, skip: int | None = None) -> None:
        for page in list(self.clients.pages):
            if page != skip:
                msg = self.control_message(page)
                if why is not None:
                    msg["why"] = why
                self.clients.send(page, json.dumps(msg))

    def stroke_m(self) -> float:
        """m, the step length a walk of this configuration starts with (its preset's, scaled to the robot)."""
        from ..locomotion.walker import walk_mapping

        c = self.config
        return float(
            c.step_length_m if c.step_length_m is not None else walk_mapping(c.preset, self.robot).step_length_m
        )

    def robot_info(self) -> dict[str, Any]:
        """What the page needs of the description: joints per leg and each joint's servo and
        stall torque (N m, the servo catalogue's), the loads chart's full scale."""
        models = self.robot.servo_models
        return {
            "name": self.robot.name,
            "joints_per_leg": self.robot.n_joints,
            "servos": list(models),
            "stall_torque_nm": [servo_model(m).stall_torque_nm for m in models],
        }

    def log_paths(self, walk: int) -> list[Path]:
        """The telemetry files of walk number ``walk`` (1, 2, ...): none without ``--log``."""
        return [p if walk == 1 else p.with_name(f"{p.stem}-{walk}{p.suffix}") for p in self.logs]

    @property
    def walking(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    # -- the browsers' side -------------------------------------------------------------------
    def joined(self, page: int) -> None:
        """Page ``page`` opened: it is alive, and controls if no page does (the others are told)."""
        self.heard(page)
        if self.in_control is None and self.replay is None:
            self.in_control = page
            self._tell_control(f"page {page} opened and controls", skip=page)

    def take_control(self, page: int) -> None:
        """Page ``page`` takes control (an explicit action): every page is told, the one that
        had control first of all."""
        if self.replay is not None:
            raise HexcpgError("control: a replay has no walk to control")
        before = self.in_control
        self.in_control = page
        if before != page:
            why = f"page {page} took control" + ("" if before is None else f" from page {before}")
            self._tell_control(why)

    def check_control(self, page: int) -> None:
        """A HexcpgError unless page ``page`` controls (a replay has no control)."""
        if self.replay is not None or self.in_control == page:
            return
        if self.in_control is None:
            raise HexcpgError('control: no page controls this walk; take control first ({"control": true})')
        raise HexcpgError(
            f"control: another page (page {self.in_control}) controls this walk; "
            'take control first ({"control": true})'
        )

    def refused(self) -> None:
        """A page's message was refused: a running walk counts it in its ``rejected_commands``."""
        hub = self.hub
        if hub is not None and self.walking:
            hub.refused_by_server()

    def start_walk(self) -> None:
        """Start a walk in a thread of its own; refused while one runs, after a hold or a failed
        walk, or in a replay."""
        with self._lock:
            if self.backend is None:
                raise HexcpgError("walk: a replay has no robot to walk")
            if self.walking:
                raise HexcpgError("walk: a walk is already running")
            if self.ended == "hold":
                raise HexcpgError("walk: the last walk ended in a HOLD after a fault; restart the server")
            if self.failed is not None:
                raise HexcpgError(f"walk: the last walk failed ({self.failed}); restart the server")
            from ..sim.profile import sag_compensation  # a walk that asks for it takes the shipped profile's

            controller = Controller(self.config, self.robot, sag=sag_compensation(self.config, self.robot, None))
            cal = controller.walker.calibration
            contact = None
            if self.sim is not None:
                sim = self.sim

                def contact() -> np.ndarray:
                    return np.asarray(sim.truth().contact, dtype=bool)

            hub = Hub(
                self.robot,
                self.config.control_hz,
                self.clients.publish_frame,
                contact,
                cal.period_s,
                use_touch=self.config.touch_feedback,
                silence_s=self.silence_s,
                answer=self.clients.send,
            )
            self.hub = hub
            self._thread = threading.Thread(
                target=self._walk, args=(self.backend, controller, hub), name="hexcpg-walk", daemon=True
            )
            self._thread.start()

    def command(self, cmd: Command, page: int | None = None) -> None:
        """A page's command for the running walk, answered from the loop's thread once taken (a
        stop is recorded with the time it was seen)."""
        hub = self.hub
        if hub is None or not self.walking:
            raise HexcpgError("command: no walk is running (press walk first)")
        if cmd.stop and len(cmd.changes()) == 1:
            hub.stop("stop button", page)
        else:
            hub.submit(cmd, page)

    def heard(self, page: int) -> None:
        """Page ``page`` (a connection's number) sent something: it is alive."""
        with self._heard_lock:
            self._heard[page] = time.monotonic()

    def silence_s(self) -> float:
        """s since the page in control was last heard (0 when none controls or it has gone)."""
        now = time.monotonic()
        page = self.in_control
        with self._heard_lock:
            heard = self._heard.get(page) if page is not None else None
        return 0.0 if heard is None else now - heard

    def lost(self, reason: str, page: int | None = None) -> None:
        """A page went away: if it controlled, a running walk stops and no page controls."""
        if page is not None:
            with self._heard_lock:
                self._heard.pop(page, None)
            if page != self.in_control:
                return
            self.in_control = None
            self._tell_control(f"page {page} closed; no page controls")
        if self.walking and self.hub is not None:
            self.hub.stop(reason)

    # -- the walk's thread --------------------------------------------------------------------
    def _walk(self, backend: Backend, controller: Controller, hub: Hub) -> None:
        observers: list[Observer] = [hub]
        pose = None
        if self.sim is not None and (self.logs or self.foxglove is not None):
            from ..sim.base_pose import base_pose

            pose = base_pose(self.sim)  # odom -> base_link from the ground truth
        observers += walk_streams(self.log_paths(len(self.walks) + 1), self.robot, pose, self.foxglove)
        truth = None
        if self.sim is not None:
            from ..sim.run import GroundTruth

            n = int(round(self.config.duration_s * self.config.control_hz))
            truth = GroundTruth(self.sim, self.terrain, self.robot, n)
            observers.append(truth)  # last: it may stop the run at a fall
        try:
            result = run(backend, controller, self.config.duration_s, observers, [hub])
        except Exception as e:  # the loop's stop ran first: the robot is at its stand or in a hold
            why = str(e).splitlines()[0] if str(e) else type(e).__name__
            self.error = self.failed = why if isinstance(e, HexcpgError) else f"{type(e).__name__}: {why}"
            message = f"the walk failed and stopped (at the stand, or in a hold): {self.failed}"
            self.clients.publish(json.dumps({"type": "error", "message": message}))
            self.clients.publish(json.dumps({"type": "status", "walking": False, "failed": self.failed}))
            return
        sim_figures = None
        if truth is not None and truth.n >= 2:
            from ..sim.run import WalkRef, measure

            m = measure(truth.log(controller.dt), controller.dt, self.terrain, WalkRef.of(controller), truth.fell_at)
            sim_figures = {k: v for k, v in m.items() if k != "touch_accuracy"}
        record = WalkRecord(result, hub.live_figures(), hub.stop_event, json_safe(sim_figures))
        self.walks.append(record)
        self.ended = result.ending
        self.clients.publish(json.dumps({"type": "summary", **json_safe(record.to_dict())}))
        self.clients.publish(json.dumps({"type": "status", "walking": False}))

    def shutdown(self, reason: str = "the server is shutting down") -> None:
        """Stop a running walk and wait for it to reach its stand (or hold)."""
        thread = self._thread
        if thread is not None and thread.is_alive() and self.hub is not None:
            self.hub.stop(reason)
            thread.join(STOP_JOIN_S)


def open_live_backend(
    session: Session,
    *,
    sim: bool = False,
    terrain: str = "flat",
    seed: int = 0,
    dry_run: bool = False,
    port: str = "",
    baud: int = 1_000_000,
    latency_ms: float = 8.0,
) -> LiveBackend:
    """The backend ``session`` walks on, started at the stand (``sim``: MuJoCo paced to the wall
    clock; ``dry_run``; else the Dynamixel bus on ``port``), its label (and with ``sim`` its scene)
    set on the session. Every option is checked (the controller built) before anything moves."""
    from ..locomotion.controller import Controller
    from ..sim.profile import sag_compensation

    robot, cfg = session.robot, session.config
    # every option checked before anything moves; the stand the backend holds is the walks' own
    controller = Controller(cfg, robot, sag=sag_compensation(cfg, robot, None))
    if sim:
        from ..sim.run import SimConfig, scene

        model, where = scene(robot, SimConfig(walk=cfg, terrain=terrain, seed=seed))
        backend = LiveBackend(model, paced=True)
        session.sim, session.terrain = model, where
        session.backend_label = f"MuJoCo ({where.spec})"
    elif dry_run:
        from ..io.dryrun import DryRunBackend

        backend = LiveBackend(DryRunBackend(robot, controller.dt))
        session.backend_label = "dry run"
    else:
        from ..hardware.backend import DynamixelBackend
        from ..hardware.driver import bus_for

        bus = bus_for(port, robot, baud=baud, latency_ms=latency_ms)  # the robot's protocol
        backend = LiveBackend(DynamixelBackend(bus, robot, controller.dt))
        session.backend_label = f"Dynamixel bus on {port}"
    backend.start(controller.q_stand)  # a backend that fails to start: one line, exit 2
    return backend


def open_session(
    robot: Robot,
    config: WalkConfig,
    replay: Replay | None = None,
    replay_name: str = "",
    logs: Sequence[str] = (),
    foxglove: Any = None,
    **live: Any,
) -> tuple[Session, LiveBackend | None]:
    """``hexcpg serve``'s session and its backend: a ``replay`` (labelled by its file's name,
    no backend), or the live backend :func:`open_live_backend` starts with the ``live`` options,
    with the ``--log`` files and the Foxglove server each walk writes to. The caller closes the backend."""
    session = Session(robot=robot, config=config, replay=replay)
    if replay is not None:
        session.backend_label = f"replay of {replay_name}"
        return session, None
    backend = open_live_backend(session, **live)
    session.backend = backend
    session.logs = tuple(Path(p) for p in logs)
    session.foxglove = foxglove
    return session, backend
