"""``hexcpg serve``: bind, bring the backend up, serve the dashboard, stop safely.

Everything that can be refused is refused before anything moves: the address (a port in
use), the ``--replay`` file, the walking options, then the backend's start (the robot
goes to its stand, or the simulation settles). Only then is the address printed and
served. Ctrl-C, SIGTERM or SIGHUP stops a running walk at the stand before the process ends.

The server answers only to its own names (:func:`allowed_hosts`: the bound address,
``localhost``, ``127.0.0.1`` and ``[::1]``, with the port), so a page of another site whose
name was rebound to this machine's address (DNS rebinding) is refused. Bound anywhere but
``127.0.0.1``, ``::1`` or ``localhost`` (:func:`needs_token`), every request also needs the
token it prints.
"""

from __future__ import annotations

import ipaddress
import secrets
import signal
import socket
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Any

import uvicorn

from ..errors import ParameterError
from ..io.signals import STOP_SIGNALS, restore_handlers, signal_of
from .app import WS_MAX_BYTES, build_app
from .robot_model import RobotUrdf
from .session import Session

if TYPE_CHECKING:
    from ..locomotion.config import WalkConfig
    from ..robot import Robot

# the addresses served without a token: this machine's own loopback names (not the rest of
# 127.0.0.0/8, which other users' containers or services may route to)
TOKENLESS_HOSTS = ("127.0.0.1", "::1", "localhost")
LOCAL_NAMES = ("localhost", "127.0.0.1", "[::1]")  # always accepted as Host, beside the bound address
GRACEFUL_SHUTDOWN_S = 2  # s, uvicorn takes whole seconds


def needs_token(host: str) -> bool:
    """True unless ``host`` is ``127.0.0.1``, ``::1`` or ``localhost``."""
    return host.strip().lower() not in TOKENLESS_HOSTS


def allowed_hosts(host: str, port: int) -> frozenset[str]:
    """The ``Host`` headers the server on ``host:port`` answers to: the bound address,
    ``localhost``, ``127.0.0.1`` and ``[::1]``, each with the port (and without it on port 80)."""
    typed = host.strip().lower()
    names = {f"[{typed}]" if ":" in typed else typed, *LOCAL_NAMES}
    try:  # and its normal form, which a browser sends (0:0::1 -> [::1])
        ip = ipaddress.ip_address(typed)
        names.add(f"[{ip}]" if ip.version == 6 else str(ip))
    except ValueError:
        pass
    out = {f"{n}:{port}" for n in names}
    if port == 80:
        out |= names
    return frozenset(out)


def bind(host: str, port: int) -> socket.socket:
    """A listening TCP socket on ``host:port`` (port 0 = any free one); a ParameterError if it cannot be had."""
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise ParameterError("--http-port", port, "a TCP port in 0..65535 (0 = any free port)")
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror as e:
        raise ParameterError("--host", host, f"an address of this machine ({e.strerror})") from None
    family, _, _, _, addr = infos[0]
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind(addr)
        sock.listen(64)
    except OSError as e:
        sock.close()
        why = "already in use" if e.errno == 98 else e.strerror
        allowed = f"a free port on {host} ({port} is {why}; 0 picks a free one)"
        raise ParameterError("--http-port", port, allowed) from None
    sock.set_inheritable(True)
    return sock


@dataclass
class Served:
    """What ``serve`` reports: the address, and every walk's record."""

    url: str
    token: str | None
    session: Session
    signal: str | None = None  # the stop signal that ended the serving ("SIGINT", "SIGTERM"), if one did

    def to_dict(self) -> dict[str, Any]:
        s = self.session
        lat = sorted(s.latency_s)
        return {
            "url": self.url,
            "token_required": self.token is not None,
            "mode": "replay" if s.replay is not None else "live",
            "backend": s.backend_label,
            "walks": [w.to_dict() for w in s.walks],
            "ending": s.walks[-1].run.ending if s.walks else "stand",
            "signal": self.signal,
            "error": s.error,
            "echoes": len(lat),
        }

    def summary(self) -> str:
        """What ``hexcpg serve`` prints at the end: the mode, backend and address, a line a walk."""
        d = self.to_dict()
        lines = [f"served {d['mode']} ({d['backend']}) at {d['url']}; {len(d['walks'])} walks"]
        for i, w in enumerate(d["walks"], 1):
            r = w["run"]
            stop = f"; stop seen: {w['stop']['reason']}" if w["stop"] else ""
            lines.append(
                f"  walk {i}: {r['ticks']} ticks ({r['duration_s']:g} s); {r['reason']}{stop}; "
                f"ended {'in a HOLD' if r['held'] else 'at the stand'}"
            )
        return "\n".join(lines)


def page_url(host: str, port: int, token: str | None) -> str:
    """The address a server on ``host:port`` prints: its page, with the token where one is set."""
    shown = f"[{host}]" if ":" in host else host
    return f"http://{shown}:{port}/" + (f"?token={token}" if token else "")


def uvicorn_config(app: Any) -> uvicorn.Config:
    """The server's settings for ``app``: quiet, no pings, WebSocket messages of at most
    :data:`~.app.WS_MAX_BYTES`, and no proxy headers believed (nothing stands in front of it)."""
    return uvicorn.Config(
        app,
        log_level="warning",
        timeout_graceful_shutdown=GRACEFUL_SHUTDOWN_S,
        ws_ping_interval=None,
        ws_max_size=WS_MAX_BYTES,
        lifespan="off",
        proxy_headers=False,
    )


class DashboardServer:
    """The uvicorn server of one session on a bound socket; :meth:`run` blocks, or
    :meth:`start_thread` serves from a thread (tests, benchmarks)."""

    def __init__(self, session: Session, sock: socket.socket, host: str, token: str | None) -> None:
        self.session, self.sock, self.token = session, sock, token
        port = sock.getsockname()[1]
        self.url = page_url(host, port, token)
        self.urdf = RobotUrdf(session.robot)  # the 3D view's robot (:meth:`RobotUrdf.prepare`)
        self.server = uvicorn.Server(uvicorn_config(build_app(session, token, allowed_hosts(host, port), self.urdf)))
        self._thread: threading.Thread | None = None
        self.signal: str | None = None

    def run(self) -> None:
        try:  # uvicorn shuts down on SIGINT or SIGTERM, then raises the signal again: here
            self.server.run(sockets=[self.sock])
        except KeyboardInterrupt as exc:
            self.signal = signal_of(exc)

    def on_stop_signal(self, signum: int, frame: FrameType | None) -> None:
        """A stop signal's handler: the first one names the ending, each asks the server to end."""
        self.signal = self.signal or signal.Signals(signum).name
        self.server.should_exit = True

    def start_thread(self) -> DashboardServer:
        self._thread = threading.Thread(target=self.run, name="hexcpg-serve", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self.session.shutdown()
        self.server.should_exit = True
        if self._thread is not None:
            self._thread.join(10.0)
        self.sock.close()


def serve(
    session: Session, sock: socket.socket, host: str, announce: Callable[[str], None], token: str | None = None
) -> Served:
    """Serve ``session`` on the bound ``sock`` until Ctrl-C / SIGTERM; ``announce`` gets the URL first.

    A token is made (``secrets.token_urlsafe``) when ``host`` is not ``127.0.0.1``, ``::1`` or
    ``localhost``.
    The session's backend must be started already; the caller closes it. A running walk
    is stopped (at its stand) before this returns.
    """
    if token is None and needs_token(host):
        token = secrets.token_urlsafe(16)
    try:
        server = DashboardServer(session, sock, host, token)
        server.server.config.load()  # uvicorn's protocols imported before the address is out
        server.urdf.prepare()  # and the robot's URDF built: not in a request during a walk
        # A stop signal only asks the server to end (never an exception at an arbitrary bytecode:
        # one that lands inside an import is dropped by importlib, the signal with it). uvicorn takes
        # SIGINT and SIGTERM over while it runs and gives them back here when it has shut down;
        # SIGHUP (a closed terminal) stays ours throughout.
        old: dict[int, Any] = {sig: signal.signal(sig, server.on_stop_signal) for sig in STOP_SIGNALS}
        try:
            announce(server.url)
            server.run()
        finally:
            try:  # the walk reaches its stand with the handlers still ours: a second signal is only recorded
                session.shutdown()
            finally:
                restore_handlers(old)
        return Served(server.url, token, session, server.signal)
    finally:
        sock.close()


def serve_dashboard(
    robot: Robot,
    config: WalkConfig,
    host: str,
    http_port: int,
    announce: Callable[[str], None],
    replay: str | None = None,
    logs: Sequence[str] = (),
    foxglove: str | None = None,
    foxglove_public: bool = False,
    **live: Any,
) -> Served:
    """``hexcpg serve``: the ``replay`` log read (or the live backend of the ``live`` options of
    :func:`~.session.open_live_backend` started), the page served on ``host:http_port`` until
    Ctrl-C / SIGTERM (:func:`serve`), with each walk's ``logs`` and the ``--foxglove`` stream.
    A port in use is refused before anything moves; the socket, the backend and the stream are
    closed on the way out, whatever ended it."""
    from ..io.foxglove_live import foxglove_server
    from .replay import read_replay
    from .session import LiveBackend, open_session

    replayed = read_replay(replay, robot) if replay else None
    sock = bind(host, http_port)  # a port in use is refused before anything moves
    backend: LiveBackend | None = None
    fox = None
    try:
        fox = foxglove_server(foxglove, foxglove_public, robot)  # before anything moves; a port in use is refused
        replay_name = Path(replay).name if replay else ""
        session, backend = open_session(robot, config, replayed, replay_name, logs, fox, **live)
        return serve(session, sock, host, announce)
    finally:
        sock.close()
        if backend is not None:
            backend.close()
        if fox is not None:
            fox.stop()
