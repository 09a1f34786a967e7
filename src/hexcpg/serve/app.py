"""The web side of ``hexcpg serve``: a Starlette app (page, static files, one WebSocket).

Messages on ``/ws`` are JSON objects. The server sends ``hello`` (mode, backend, gaits,
configuration, who controls), ``tick`` frames (:mod:`.frames`) at :data:`~.hub.SEND_HZ`,
``status``, ``control`` (which page controls the walk, and whether it is this one),
``summary`` (a walk's figures when it ends), ``replay`` frames, ``ack`` and ``error``.
A browser sends:

* a command, exactly a ``--commands -`` line (``{"gait": "wave"}``, ``{"stop": true}``, ...,
  keys of :data:`hexcpg.locomotion.config.COMMAND_KEYS`), checked by
  :meth:`~hexcpg.locomotion.config.Command.from_json_obj` as every command source is; the
  controller takes it at the loop's next tick, and only then is it answered: ``ack`` if it
  was applied (with ``t``, the controller's time at the tick before it was taken), ``error``
  if it was refused;
* ``{"walk": true}``: start a walk (the robot stands until then);
* ``{"control": true}``: take control of the walk (the page that had it is told);
* ``{"seek": T}``: the replayed frame at T s;
* ``{"echo": TS}``: a tick's ``ts`` sent back (the latency benchmark);
* ``{"beat": true}``: the heartbeat, every :data:`~.hub.BEAT_INTERVAL_S` (no reply). A walk
  stops when the page in control has sent nothing for :data:`~.hub.HEARTBEAT_TIMEOUT_S`.

One page controls at a time (:mod:`.session`): walk and commands from another page are
refused until it takes control. A malformed or refused message is answered with ``error``
and changes nothing; during a walk it is counted in the walk's ``rejected_commands``. A
message is parsed defensively: at most :data:`MAX_MESSAGE_CHARS` characters, integers of at
most :data:`MAX_INT_DIGITS` digits, no ``NaN``/``Infinity``, nesting caught.

Every request must name this server in its ``Host`` (the bound address, ``localhost``,
``127.0.0.1`` or ``[::1]``, with the port: a DNS-rebound name is refused, HTTP 421), come
from a page of one of those origins if it says where it comes from (``Origin``, HTTP 403),
and carry the token when one is set (``?token=`` once, then a same-site cookie; HTTP 403).
Every HTTP response forbids framing (``frame-ancestors 'none'``, ``X-Frame-Options``) and
referrers; the page's own policy (:data:`PAGE_CSP`) lets it load scripts, styles and data
from this server only, without eval. ``GET /robot.urdf`` is the export's URDF, which the
page's 3D view draws (:mod:`.robot_model`).
"""

from __future__ import annotations

import asyncio
import hmac
import itertools
import json
import time
import traceback
from collections.abc import Awaitable, Callable, Collection, MutableMapping
from pathlib import Path
from typing import TYPE_CHECKING, Any
from urllib.parse import parse_qs

from starlette.applications import Starlette
from starlette.responses import FileResponse, Response
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from ..errors import HexcpgError
from ..locomotion.config import Command
from .clients import Outbox
from .robot_model import RobotUrdf

if TYPE_CHECKING:
    from .session import Session

STATIC = Path(__file__).parent / "static"
COOKIE = "hexcpg_token"
MAX_MESSAGE_CHARS = 4096  # a command is a flat object of a few keys: ~100 characters
MAX_INT_DIGITS = 32  # digits of a JSON integer (a 5000-digit one is a ValueError in Python's int())
WS_MAX_BYTES = 1 << 20  # a WebSocket message over 1 MiB closes the connection (1009), unread
SECURITY_HEADERS = (
    (b"x-frame-options", b"DENY"),
    (b"referrer-policy", b"no-referrer"),
    (b"x-content-type-options", b"nosniff"),
)
FRAME_ANCESTORS = b"frame-ancestors 'none'"
# the page's own policy: scripts (module or classic), styles, workers, fetches and the WebSocket
# from this server only ('self'; CSP 3 counts ws:// of the same host), no eval, no inline script
PAGE_CSP = (
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data:; connect-src 'self'; "
    "worker-src 'self'; object-src 'none'; base-uri 'none'; form-action 'none'"
)

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
ASGIApp = Callable[[Scope, Receive, Send], Awaitable[None]]


class MessageError(HexcpgError):
    """A browser message refused before it reaches the controller (the reply says why)."""


def _headers(scope: Scope, key: bytes) -> list[bytes]:
    return [value for name, value in scope.get("headers", []) if name == key]


def _token_of(scope: Scope) -> bytes | None:
    """The token a request carries, as bytes (``?token=``, else the cookie), or None."""
    try:
        query = parse_qs(bytes(scope.get("query_string", b"")), max_num_fields=16)
    except ValueError:  # too many fields
        return None
    if query.get(b"token"):
        return query[b"token"][0]
    for value in _headers(scope, b"cookie"):
        for part in value.split(b";"):
            name, eq, got = part.strip().partition(b"=")
            if eq and name == COOKIE.encode():
                return got
    return None


def with_security_headers(headers: list[tuple[bytes, bytes]]) -> list[tuple[bytes, bytes]]:
    """``headers`` with framing and referrers forbidden: ``frame-ancestors 'none'`` merged into
    any Content-Security-Policy (or one of its own), ``X-Frame-Options: DENY``,
    ``Referrer-Policy: no-referrer``."""
    ours = {name for name, _ in SECURITY_HEADERS}
    out = [(n, v) for n, v in headers if n.lower() not in ours]
    csp = [i for i, (n, _) in enumerate(out) if n.lower() == b"content-security-policy"]
    if not csp:
        out.append((b"content-security-policy", FRAME_ANCESTORS))
    for i in csp:  # a policy of the response's own keeps its directives, and gains ours
        name, value = out[i]
        kept = [d.strip() for d in value.split(b";") if d.strip() and not d.strip().startswith(b"frame-ancestors")]
        out[i] = (name, b"; ".join([*kept, FRAME_ANCESTORS]))
    out.extend(SECURITY_HEADERS)
    return out


class Guard:
    """ASGI middleware in front of the dashboard (see the module's docstring): a request whose
    ``Host`` is not one of ``hosts`` gets HTTP 421; one with a foreign ``Origin``, or without
    ``token`` when one is set, HTTP 403 (a WebSocket is refused before it opens). Every HTTP
    response gets :func:`with_security_headers`."""

    def __init__(self, app: ASGIApp, token: str | None, hosts: Collection[str]) -> None:
        self.app = app
        self.token = None if token is None else token.encode()
        self.hosts = frozenset(h.lower().encode("ascii") for h in hosts)
        self.origins = frozenset(b"http://" + h for h in self.hosts)

    def refusal(self, scope: Scope) -> tuple[int, str] | None:
        """(status, why) if the request is refused, else None."""
        host = _headers(scope, b"host")
        if len(host) != 1 or host[0].lower() not in self.hosts:
            return 421, "refused: this server answers only to its own address (the URL it printed) as Host\n"
        origin = _headers(scope, b"origin")
        if origin and (len(origin) != 1 or origin[0].lower() not in self.origins):
            return 403, "refused: a page of another origin\n"
        if self.token is not None:
            got = _token_of(scope)
            if got is None or not hmac.compare_digest(got, self.token):
                return 403, "refused: this server needs its token (?token=..., printed at start)\n"
        return None

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        kind = scope["type"]
        if kind not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        refused = self.refusal(scope)
        if kind == "websocket":
            if refused is None:
                await self.app(scope, receive, send)
                return
            await receive()  # websocket.connect
            if "websocket.http.response" in scope.get("extensions", {}):
                await send(
                    {
                        "type": "websocket.http.response.start",
                        "status": refused[0],
                        "headers": with_security_headers([(b"content-type", b"text/plain; charset=utf-8")]),
                    }
                )
                await send({"type": "websocket.http.response.body", "body": refused[1].encode()})
            else:  # the server answers HTTP 403
                await send({"type": "websocket.close", "code": 1008})
            return
        set_cookie = refused is None and self.token is not None and b"token=" in bytes(scope.get("query_string", b""))

        async def guarded(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = with_security_headers(list(message.get("headers", [])))
                if set_cookie and self.token is not None:
                    cookie = COOKIE.encode() + b"=" + self.token + b"; HttpOnly; SameSite=Strict; Path=/"
                    headers.append((b"set-cookie", cookie))
                message["headers"] = headers
            await send(message)

        if refused is not None:
            await Response(refused[1], refused[0])(scope, receive, guarded)
            return
        await self.app(scope, receive, guarded)


def error_reply(message: str) -> str:
    """An ``error`` message to a page."""
    return json.dumps({"type": "error", "message": message})


async def send_outbox(websocket: WebSocket, box: Outbox) -> None:
    """Send ``box``'s messages down ``websocket`` as they come, until the page is gone (its
    receive loop then ends the connection): one page's sender, a task beside its receive loop."""
    while True:
        text = await box.get()
        try:
            await websocket.send_text(text)
        except (OSError, RuntimeError, WebSocketDisconnect):
            return


def _parse_int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_INT_DIGITS:
        raise MessageError(f"not a command: an integer of {len(text.lstrip('-'))} digits (at most {MAX_INT_DIGITS})")
    return int(text)


def _parse_constant(text: str) -> float:
    raise MessageError(f"not a command: {text} is not a JSON number (send a finite number)")


def parse_message(text: str) -> dict[str, Any]:
    """The JSON object of one browser message; :class:`MessageError` (one line) for anything else."""
    if len(text) > MAX_MESSAGE_CHARS:
        raise MessageError(f"not a command: {len(text)} characters (a message has at most {MAX_MESSAGE_CHARS})")
    try:
        obj = json.loads(text, parse_int=_parse_int, parse_constant=_parse_constant)
    except json.JSONDecodeError as e:
        raise MessageError(f"not JSON: {e.msg} (column {e.colno})") from None
    except RecursionError:
        raise MessageError("not a command: JSON nested too deeply (a command is a flat object)") from None
    except ValueError as e:  # int() of a form the digit limit let through
        raise MessageError(f"not a command: {e}") from None
    if not isinstance(obj, dict):
        raise MessageError(f"expected a JSON object, got {type(obj).__name__}")
    return obj


def handle_message(session: Session, page: int, text: str) -> list[str]:
    """The immediate replies to one message of page ``page``; a refused one gets an ``error``
    (counted in a running walk's ``rejected_commands``), and changes nothing. A command's
    answer comes later, from the loop's thread (:class:`~.hub.Hub`)."""
    try:
        return _handle(session, page, text)
    except HexcpgError as e:
        session.refused()
        return [error_reply(str(e).splitlines()[0] if str(e) else type(e).__name__)]


def _handle(session: Session, page: int, text: str) -> list[str]:
    obj = parse_message(text)
    if "beat" in obj:
        if len(obj) == 1 and obj["beat"] is True:
            return []
        raise MessageError('beat: send {"beat": true}')
    if "echo" in obj:
        ts = obj["echo"]
        if isinstance(ts, (int, float)) and not isinstance(ts, bool):
            session.latency_s.append(time.perf_counter() - float(ts))
            return []
        raise MessageError("echo: a tick's ts number")
    if "seek" in obj:
        t = obj["seek"]
        if session.replay is None:
            raise MessageError("seek: only a replay (--replay FILE.csv) has a time slider")
        if not isinstance(t, (int, float)) or isinstance(t, bool) or t != t or abs(t) == float("inf"):
            raise MessageError(f"seek: a time in s, got {t!r}")
        return [json.dumps(session.replay.frame_at(session.robot, float(t)), separators=(",", ":"))]
    if "control" in obj:
        if len(obj) != 1 or obj["control"] is not True:
            raise MessageError('control: send {"control": true} to take control of the walk')
        session.take_control(page)
        return []
    session.check_control(page)
    if "walk" in obj:
        if len(obj) != 1 or obj["walk"] is not True:  # 1 == True in Python: not a walk
            raise MessageError('walk: send {"walk": true}')
        session.start_walk()
        return [json.dumps({"type": "status", "walking": True})]
    cmd = Command.from_json_obj(obj, "message")
    session.command(cmd, page)
    return []


def build_app(session: Session, token: str | None, hosts: Collection[str], urdf: RobotUrdf | None = None) -> ASGIApp:
    """The dashboard's ASGI app over ``session``, answering only to ``hosts`` (``name:port``)
    and guarded by ``token`` (None = no token); ``urdf``: the robot's URDF route (one is made)."""
    clients = session.clients
    numbers = itertools.count(1)  # each WebSocket's number: its page

    async def index(request: Any) -> Response:
        headers = {"Cache-Control": "no-store", "Content-Security-Policy": PAGE_CSP}
        return FileResponse(STATIC / "index.html", headers=headers)

    async def ws(websocket: WebSocket) -> None:
        clients.loop = asyncio.get_running_loop()
        await websocket.accept()
        page = next(numbers)
        box = Outbox()
        clients.pages[page] = box
        session.joined(page)  # it controls if no page does; the others are told
        box.put(json.dumps(session.hello(page)), False)

        task = asyncio.create_task(send_outbox(websocket, box))
        try:
            while True:
                message = await websocket.receive()
                if message["type"] == "websocket.disconnect":
                    break
                session.heard(page)
                text = message.get("text")
                if text is None:  # a binary frame
                    session.refused()
                    box.put(error_reply("a binary frame: send a JSON text message"), False)
                    continue
                try:
                    replies = handle_message(session, page, text)
                except Exception as e:  # a bug: said on stderr and to the page; the connection stays
                    traceback.print_exc()
                    session.refused()
                    replies = [error_reply(f"internal error: {type(e).__name__}: {e}".splitlines()[0])]
                for reply in replies:
                    box.put(reply, False)
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            clients.pages.pop(page, None)
            task.cancel()
            session.lost("browser connection lost", page)

    routes = [
        Route("/", index),
        Route("/robot.urdf", (urdf or RobotUrdf(session.robot)).response),  # the 3D view's robot
        WebSocketRoute("/ws", ws),
        Mount("/static", app=StaticFiles(directory=STATIC), name="static"),
    ]
    return Guard(Starlette(routes=routes), token, hosts)
