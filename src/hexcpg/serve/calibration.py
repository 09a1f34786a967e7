"""``hexcpg calibrate --dashboard``: the owner's side of the calibration in the browser.

The page shows each prompt of :func:`hexcpg.hardware.calibrate.run_calibration` with a done
and a stop button, the 3D robot twice (the pose asked, a ghost, and the pose its servos read
now) and the asked leg joint by joint: the angle asked, the angle read and their difference.

:class:`CalibrationDesk` is the calibration's ``ask``: called on the calibration's thread, it
sends the prompt to every open page, then every :data:`POSE_S` the joints read (the
:attr:`~hexcpg.hardware.calibrate.Ask.pose` reader), until a page answers. It returns the
answer: ``ok`` (done) or ``quit`` (stop: nothing is written, every torque off). The answer
names the prompt it answers (``n``), so a click on a prompt that has gone is refused, never
taken for the next one.

Messages on ``/ws``, JSON objects. The server sends ``{"type": "ask", "n", "text", "leg",
"joint", "target"}``, ``{"type": "pose", "n", "q", "ghost", "legs"}`` (rad, (6, n), null where a
servo did not answer; ``legs``: each foot read, body frame, m, for the 3D view) and
``{"type": "done", "text", "passed"}``; a page sends ``{"answer": "ok" | "quit", "n": N}``.
The app is behind the dashboard's :class:`~.app.Guard` (``Host``, ``Origin``, and the token
off loopback), with its page policy.
"""

from __future__ import annotations

import asyncio
import itertools
import json
import math
import secrets
import threading
import time
from collections.abc import Callable, Collection
from typing import Any

import numpy as np
import uvicorn
from starlette.applications import Starlette
from starlette.responses import FileResponse, Response
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from ..errors import HexcpgError
from ..hardware.calibrate import Ask, CalibrationRun, reference_pose
from ..kinematics.body import foot_positions
from ..robot import Robot
from .app import PAGE_CSP, STATIC, ASGIApp, Guard, MessageError, error_reply, parse_message, send_outbox
from .clients import Clients, Outbox
from .robot_model import RobotUrdf

POSE_S = 0.1  # s between two reads of the pose while the owner works (24 servos: ~25 ms at 1 Mbps)
ANSWERS = ("ok", "quit")
PAGE = "calibrate.html"
DONE_SHOWN_S = 0.5  # s the server stays up once the end is sent, for the pages to get it


def _rows(a: np.ndarray, digits: int = 5) -> list[list[float | None]]:
    return [[round(float(v), digits) if math.isfinite(v) else None for v in row] for row in a]


class CalibrationDesk:
    """The calibration's ``ask`` (see the module's docstring), and the pages it talks to."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.clients = Clients()
        self.q_ref = np.tile(reference_pose(robot)[0], (len(robot.servo_id), 1))
        self._lock = threading.Condition()
        self._n = 0
        self._answer: str | None = None
        self._last: list[str] = []  # the prompt and the latest pose, for a page that opens now
        self._reference = np.full(self.q_ref.shape, np.nan)  # each leg as read when it was held at the reference

    def __call__(self, a: Ask) -> str:
        with self._lock:
            self._n += 1
            n, self._answer = self._n, None
            ask = {"type": "ask", "n": n, "text": a.text, "leg": a.leg, "joint": a.joint, "target": list(a.target)}
            self._last = [json.dumps(ask)]
        self.clients.publish(self._last[0])
        while True:
            q = a.pose() if a.pose is not None else np.full(self.q_ref.shape, np.nan)
            frame = self.frame(n, a, q)
            with self._lock:
                self._last = [self._last[0], frame]
            self.clients.publish_frame(frame)
            with self._lock:
                if self._lock.wait_for(lambda: self._answer is not None, timeout=POSE_S):
                    if a.joint is None and self._answer == "ok":  # held at the reference: what the moves start from
                        self._reference[a.leg] = q[a.leg]
                    return str(self._answer)

    def frame(self, n: int, a: Ask, q: np.ndarray) -> str:
        """The ``pose`` message of prompt ``n``: the joints read ``q``, the pose asked (every leg
        at the reference pose, the asked leg at its target), the feet read (where a servo did
        not answer, its joint is drawn as asked) and ``moved``, each joint of the asked leg since
        it was read at the reference (null before): the readings are by the description as it
        stands, whose zeros the calibration measures, so only their changes mean anything yet."""
        ghost = self.q_ref.copy()
        if a.target:
            ghost[a.leg] = a.target
        feet = foot_positions(self.robot, np.where(np.isfinite(q), q, ghost))
        legs = [[[round(float(v), 5) for v in foot]] for foot in feet]
        moved = _rows((q[a.leg] - self._reference[a.leg])[None, :])[0]
        return json.dumps({"type": "pose", "n": n, "q": _rows(q), "ghost": _rows(ghost), "legs": legs, "moved": moved})

    def answer(self, obj: dict[str, Any]) -> None:
        """A page's answer (MessageError for one that is not ``{"answer": "ok" | "quit", "n": N}``
        of the prompt now asked)."""
        text, n = obj.get("answer"), obj.get("n")
        if set(obj) != {"answer", "n"} or text not in ANSWERS or isinstance(n, bool) or not isinstance(n, int):
            raise MessageError('answer: send {"answer": "ok" or "quit", "n": the prompt\'s n}')
        with self._lock:
            if self._answer is not None and n == self._n:
                raise MessageError(f"answer: prompt {n} is answered already")
            if n != self._n:
                raise MessageError(f"answer: prompt {n} is not the one asked now ({self._n})")
            self._answer = str(text)
            self._lock.notify_all()

    def done(self, text: str, passed: bool) -> None:
        """The end, to every page: the calibration's summary, and whether it stood."""
        message = json.dumps({"type": "done", "text": text, "passed": passed})
        with self._lock:
            self._last = [message]
        self.clients.publish(message)

    def opened(self) -> list[str]:
        """What a page that opens now is sent first."""
        with self._lock:
            return list(self._last)


def calibration_app(desk: CalibrationDesk, token: str | None, hosts: Collection[str], urdf: RobotUrdf) -> ASGIApp:
    """The calibration page's ASGI app over ``desk``, behind :class:`~.app.Guard`."""
    clients = desk.clients
    numbers = itertools.count(1)

    async def index(request: Any) -> Response:
        return FileResponse(STATIC / PAGE, headers={"Cache-Control": "no-store", "Content-Security-Policy": PAGE_CSP})

    async def ws(websocket: WebSocket) -> None:
        clients.loop = asyncio.get_running_loop()
        await websocket.accept()
        page, box = next(numbers), Outbox()
        clients.pages[page] = box
        for text in desk.opened():
            box.put(text, False)

        task = asyncio.create_task(send_outbox(websocket, box))
        try:
            while True:
                message = await websocket.receive()
                if message["type"] == "websocket.disconnect":
                    break
                try:
                    desk.answer(parse_message(message.get("text") or "{}"))
                except HexcpgError as e:
                    box.put(error_reply(str(e).splitlines()[0]), False)
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            clients.pages.pop(page, None)
            task.cancel()

    routes = [
        Route("/", index),
        Route("/robot.urdf", urdf.response),
        WebSocketRoute("/ws", ws),
        Mount("/static", app=StaticFiles(directory=STATIC), name="static"),
    ]
    return Guard(Starlette(routes=routes), token, hosts)


class CalibrationServer:
    """The page's server on a bound socket, from a thread (the calibration runs on the caller's,
    which keeps Ctrl-C: uvicorn takes no signal off the main thread)."""

    def __init__(self, desk: CalibrationDesk, sock: Any, host: str, token: str | None) -> None:
        from .server import allowed_hosts, page_url, uvicorn_config

        self.sock = sock
        port = sock.getsockname()[1]
        self.url = page_url(host, port, token)
        urdf = RobotUrdf(desk.robot)
        urdf.prepare()  # built before the address is out, as serve's
        self.server = uvicorn.Server(uvicorn_config(calibration_app(desk, token, allowed_hosts(host, port), urdf)))
        self.server.config.load()
        self._thread = threading.Thread(target=self.server.run, kwargs={"sockets": [sock]}, daemon=True)

    def __enter__(self) -> CalibrationServer:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.server.should_exit = True
        self._thread.join(10.0)
        self.sock.close()


def calibrate_in_browser(
    robot: Robot,
    port: str,
    out: str,
    sock: Any,
    host: str,
    announce: Callable[[str], None],
    baud_bps: int = 1_000_000,
    latency_ms: float = 8.0,
    clock: Any = None,
) -> CalibrationRun:
    """:func:`~hexcpg.hardware.calibrate.run_calibration` with the owner at the page served on
    the bound ``sock`` (``announce`` gets its URL first; a token where ``host`` is off loopback).
    Its end, or the error that ended it, is shown on the page before the server stops; ``clock``:
    the stand check's (:func:`~hexcpg.hardware.calibrate.run_calibration`)."""
    from ..hardware.calibrate import run_calibration
    from .server import needs_token

    token = secrets.token_urlsafe(16) if needs_token(host) else None
    desk = CalibrationDesk(robot)
    with CalibrationServer(desk, sock, host, token) as server:
        announce(server.url)
        try:
            run = run_calibration(robot, port, out, desk, baud_bps, latency_ms, clock=clock)
        except HexcpgError as e:
            desk.done(f"stopped: {str(e).splitlines()[0]}", False)
            raise
        except BaseException:
            desk.done("stopped: interrupted; nothing written, every torque off", False)
            raise
        desk.done(run.summary(out), run.stand is not None and run.stand.passed)
        time.sleep(DONE_SHOWN_S)
    return run


__all__ = ["POSE_S", "CalibrationDesk", "CalibrationServer", "calibrate_in_browser", "calibration_app"]
