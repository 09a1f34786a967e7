"""The web side of ``hexcpg serve``: a Starlette app (page, static files, one WebSocket).

Messages on ``/ws`` are JSON objects. The server sends ``hello`` (mode, backend, gaits,
configuration), ``tick`` frames (:mod:`.frames`) at :data:`~.hub.SEND_HZ`, ``status``,
``summary`` (a walk's figures when it ends), ``replay`` frames, ``ack`` and ``error``.
A browser sends:

* a command, exactly a ``--commands -`` line (``{"gait": "wave"}``, ``{"stop": true}``, ...,
  keys of :data:`hexcpg.locomotion.config.COMMAND_KEYS`);
* ``{"walk": true}``: start a walk (the robot stands until then);
* ``{"seek": T}``: the replayed frame at T s;
* ``{"echo": TS}``: a tick's ``ts`` sent back (the latency benchmark);
* ``{"beat": true}``: the heartbeat, every :data:`~.hub.BEAT_INTERVAL_S` (no reply). A walk
  stops when an open browser has sent nothing for :data:`~.hub.HEARTBEAT_TIMEOUT_S`.

A malformed message is answered with ``error`` and changes nothing. Every request must
carry the token when one is set (``?token=`` once, then a same-site cookie), and a
WebSocket must come from a page of the same origin.
"""

from __future__ import annotations

import asyncio
import hmac
import itertools
import json
import time
from collections.abc import Awaitable, Callable, MutableMapping
from http.cookies import SimpleCookie
from pathlib import Path
from typing import TYPE_CHECKING, Any
from urllib.parse import parse_qs, urlsplit

from starlette.applications import Starlette
from starlette.responses import FileResponse, Response
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from ..errors import HexcpgError
from ..locomotion.config import Command

if TYPE_CHECKING:
    from .session import Session

STATIC = Path(__file__).parent / "static"
COOKIE = "hexcpg_token"
QUEUE_FRAMES = 8  # frames held for a slow browser; older ones are dropped, never the newest

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
ASGIApp = Callable[[Scope, Receive, Send], Awaitable[None]]


def _token_of(scope: Scope) -> str | None:
    query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
    if query.get("token"):
        return query["token"][0]
    for name, value in scope.get("headers", []):
        if name == b"cookie":
            c: SimpleCookie = SimpleCookie()
            c.load(value.decode("latin-1"))
            if COOKIE in c:
                return c[COOKIE].value
    return None


def _header(scope: Scope, key: bytes) -> str | None:
    for name, value in scope.get("headers", []):
        if name == key:
            return str(value.decode("latin-1"))
    return None


class Guard:
    """ASGI middleware: refuse (HTTP 403, or a WebSocket closed before it opens) a request
    without ``token`` when one is set, and a WebSocket from another origin."""

    def __init__(self, app: ASGIApp, token: str | None) -> None:
        self.app, self.token = app, token

    def _allowed(self, scope: Scope) -> bool:
        if self.token is None:
            return True
        got = _token_of(scope)
        return got is not None and hmac.compare_digest(got, self.token)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        kind = scope["type"]
        if kind not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        ok = self._allowed(scope)
        if kind == "websocket":
            origin, host = _header(scope, b"origin"), _header(scope, b"host")
            if origin is not None and urlsplit(origin).netloc != host:
                ok = False
            if not ok:
                await receive()  # websocket.connect
                await send({"type": "websocket.close", "code": 1008})
                return
            await self.app(scope, receive, send)
            return
        if not ok:
            await Response("refused: this server needs its token (?token=..., printed at start)\n", 403)(
                scope, receive, send
            )
            return
        if self.token is not None and "token=" in scope.get("query_string", b"").decode("latin-1"):

            async def with_cookie(message: Message) -> None:
                if message["type"] == "http.response.start":
                    headers = list(message.get("headers", []))
                    cookie = f"{COOKIE}={self.token}; HttpOnly; SameSite=Strict; Path=/"
                    headers.append((b"set-cookie", cookie.encode()))
                    message["headers"] = headers
                await send(message)

            await self.app(scope, receive, with_cookie)
            return
        await self.app(scope, receive, send)


class Clients:
    """The open WebSockets and their send queues, fed from any thread by :meth:`publish`."""

    def __init__(self) -> None:
        self.loop: asyncio.AbstractEventLoop | None = None
        self.queues: set[asyncio.Queue[str]] = set()

    def publish(self, text: str) -> None:
        """Thread-safe: queue ``text`` for every browser (dropping a slow one's oldest frame)."""
        loop = self.loop
        if loop is None or loop.is_closed():
            return
        try:
            loop.call_soon_threadsafe(self._put, text)
        except RuntimeError:  # the event loop closed meanwhile
            pass

    def _put(self, text: str) -> None:
        for q in self.queues:
            if q.full():
                q.get_nowait()
            q.put_nowait(text)


def _error(message: str) -> str:
    return json.dumps({"type": "error", "message": message})


def handle_message(session: Session, text: str) -> list[str]:
    """The replies to one browser message (a malformed one gets an ``error``; nothing changes)."""
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as e:
        return [_error(f"not JSON: {e.msg} (column {e.colno})")]
    except RecursionError:
        return [_error("not a command: JSON nested too deeply (a command is a flat object)")]
    if not isinstance(obj, dict):
        return [_error(f"expected a JSON object, got {type(obj).__name__}")]
    if "beat" in obj:
        return [] if len(obj) == 1 and obj["beat"] is True else [_error('beat: send {"beat": true}')]
    if "echo" in obj:
        ts = obj["echo"]
        if isinstance(ts, (int, float)) and not isinstance(ts, bool):
            session.latency_s.append(time.perf_counter() - float(ts))
            return []
        return [_error("echo: a tick's ts number")]
    if "seek" in obj:
        t = obj["seek"]
        if session.replay is None:
            return [_error("seek: only a replay (--replay FILE.csv) has a time slider")]
        if not isinstance(t, (int, float)) or isinstance(t, bool) or t != t:
            return [_error(f"seek: a time in s, got {t!r}")]
        return [json.dumps(session.replay.frame_at(session.robot, float(t)), separators=(",", ":"))]
    if "walk" in obj:
        if len(obj) != 1 or obj["walk"] is not True:  # 1 == True in Python: not a walk
            return [_error('walk: send {"walk": true}')]
        try:
            session.start_walk()
        except HexcpgError as e:
            return [_error(str(e))]
        return [json.dumps({"type": "status", "walking": True})]
    try:
        cmd = Command.from_json_obj(obj, "message")
    except HexcpgError as e:
        return [_error(str(e))]
    try:
        session.command(cmd)
    except HexcpgError as e:
        return [_error(str(e))]
    return [json.dumps({"type": "ack", "command": cmd.to_json_obj()})]


def build_app(session: Session, token: str | None) -> ASGIApp:
    """The dashboard's ASGI app over ``session``, guarded by ``token`` (None = no token)."""
    clients = session.clients
    numbers = itertools.count(1)  # each WebSocket's number, for its heartbeat

    async def index(request: Any) -> Response:
        return FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-store"})

    async def ws(websocket: WebSocket) -> None:
        clients.loop = asyncio.get_running_loop()
        await websocket.accept()
        browser = next(numbers)
        session.heard(browser)
        q: asyncio.Queue[str] = asyncio.Queue(QUEUE_FRAMES)
        await websocket.send_text(json.dumps(session.hello()))
        clients.queues.add(q)

        async def sender() -> None:
            while True:
                await websocket.send_text(await q.get())

        task = asyncio.create_task(sender())
        try:
            while True:
                message = await websocket.receive()
                if message["type"] == "websocket.disconnect":
                    break
                session.heard(browser)
                text = message.get("text")
                if text is None:  # a binary frame
                    await websocket.send_text(_error("a binary frame: send a JSON text message"))
                    continue
                for reply in handle_message(session, text):
                    await websocket.send_text(reply)
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            clients.queues.discard(q)
            task.cancel()
            session.lost("browser connection lost", browser)

    routes = [
        Route("/", index),
        WebSocketRoute("/ws", ws),
        Mount("/static", app=StaticFiles(directory=STATIC), name="static"),
    ]
    return Guard(Starlette(routes=routes), token)
