"""``hexcpg serve`` refuses what is not its own (issue 23, item 5): a foreign ``Host`` (DNS
rebinding), a foreign ``Origin``, a wrong or non-ASCII token; every HTTP response forbids
framing and referrers; only 127.0.0.1, ::1 and localhost serve without a token.

Each check has its positive twin (the same request with the server's own name, origin or
token is served), so a guard that refused everything would fail here too.
"""

from __future__ import annotations

import base64
import http.client
import socket
import urllib.parse
from contextlib import contextmanager

import pytest
from serve_helpers import serving

from hexcpg.io.dryrun import DryRunBackend
from hexcpg.locomotion.config import WalkConfig
from hexcpg.locomotion.controller import Controller
from hexcpg.robot import load_robot
from hexcpg.serve.app import with_security_headers
from hexcpg.serve.server import DashboardServer, allowed_hosts, bind
from hexcpg.serve.session import LiveBackend, Session

ROBOT = load_robot()
TOKEN = "s3cret-token_0123456789"
EVIL = "evil.example"


@contextmanager
def dashboard(token: str | None = None):
    """A dry-run dashboard on 127.0.0.1 (any free port) in this process, with ``token``."""
    cfg = WalkConfig(duration_s=30.0)
    controller = Controller(cfg, ROBOT)
    backend = LiveBackend(DryRunBackend(ROBOT, controller.dt))
    backend.start(controller.q_stand)
    session = Session(robot=ROBOT, config=cfg, backend=backend, backend_label="dry run")
    server = DashboardServer(session, bind("127.0.0.1", 0), "127.0.0.1", token).start_thread()
    try:
        yield server, server.sock.getsockname()[1]
    finally:
        server.stop()


def _get(port: int, path: str = "/", headers: dict[str, str] | None = None) -> http.client.HTTPResponse:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    conn.request("GET", path, headers={"Host": f"127.0.0.1:{port}", **(headers or {})})
    r = conn.getresponse()
    r.read()
    conn.close()
    return r


def _raw(port: int, request: bytes) -> tuple[int, bytes]:
    """Send ``request`` as it is; the status code of the answer, and the answer."""
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        s.sendall(request)
        data = b""
        while b"\r\n\r\n" not in data:
            chunk = s.recv(4096)
            if not chunk:
                break
            data += chunk
    return int(data.split(b" ", 2)[1]), data


def _handshake(port: int, host: str, origin: str | None, path: str = "/ws") -> int:
    """The status of a browser-like WebSocket handshake naming ``host`` and ``origin`` (101 = opened)."""
    key = base64.b64encode(b"0123456789abcdef").decode()
    lines = [
        f"GET {path} HTTP/1.1",
        f"Host: {host}",
        "Upgrade: websocket",
        "Connection: Upgrade",
        f"Sec-WebSocket-Key: {key}",
        "Sec-WebSocket-Version: 13",
    ]
    if origin is not None:
        lines.append(f"Origin: {origin}")
    return _raw(port, ("\r\n".join(lines) + "\r\n\r\n").encode())[0]


def test_a_foreign_host_is_refused_for_http_and_the_websocket():
    # issue 23: Host evil.example:PORT with Origin http://evil.example:PORT got 101, and {"walk": true} walked
    with dashboard() as (server, port):
        own = [f"127.0.0.1:{port}", f"localhost:{port}", f"[::1]:{port}", f"LOCALHOST:{port}"]
        for host in own:
            assert _get(port, headers={"Host": host}).status == 200, host
            assert _handshake(port, host, f"http://{host.lower()}") == 101, host
        for host in (f"{EVIL}:{port}", EVIL, f"127.0.0.1:{port + 1}", "127.0.0.1", f"127.0.0.2:{port}", ""):
            assert _get(port, headers={"Host": host}).status == 421, host
            assert _handshake(port, host, f"http://{host}") in (403, 421), host
        # no Host at all (HTTP/1.0), and two of them
        assert _raw(port, b"GET / HTTP/1.0\r\n\r\n")[0] == 421
        two = f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nHost: {EVIL}:{port}\r\n\r\n".encode()
        assert _raw(port, two)[0] in (400, 421)
        assert not server.session.walking and server.session.walks == []


def test_the_allowed_hosts_are_the_bound_address_and_the_loopback_names_with_the_port():
    assert allowed_hosts("127.0.0.1", 8765) == {"127.0.0.1:8765", "localhost:8765", "[::1]:8765"}
    assert "[::1]:9000" in allowed_hosts("0:0::1", 9000) and "192.168.1.5:9000" in allowed_hosts("192.168.1.5", 9000)
    assert "robot.local:9000" in allowed_hosts("Robot.local", 9000)
    assert "localhost" in allowed_hosts("127.0.0.1", 80) and "localhost" not in allowed_hosts("127.0.0.1", 81)


def test_a_websocket_from_a_foreign_origin_is_refused():
    with dashboard() as (server, port):
        host = f"127.0.0.1:{port}"
        assert _handshake(port, host, f"http://{host}") == 101
        assert _handshake(port, host, f"http://localhost:{port}") == 101  # another of its own names
        assert _handshake(port, host, None) == 101  # not a browser: no Origin (the Host still counts)
        for origin in (
            f"http://{EVIL}:{port}",
            "null",
            f"https://{host}",
            f"http://127.0.0.1:{port + 1}",
            f"http://{host}.{EVIL}",
        ):
            assert _handshake(port, host, origin) == 403, origin
        # a page of another origin reading the dashboard through fetch
        assert _get(port, headers={"Origin": f"http://{EVIL}"}).status == 403
        assert not server.session.walking


def _framing_ok(r: http.client.HTTPResponse) -> None:
    csp = r.getheader("Content-Security-Policy") or ""
    assert "frame-ancestors 'none'" in csp, (r.status, r.getheaders())
    assert r.getheader("X-Frame-Options") == "DENY" and r.getheader("Referrer-Policy") == "no-referrer"


def test_every_http_response_forbids_framing_and_referrers():
    with dashboard(TOKEN) as (_, port):
        served = _get(port, f"/?token={TOKEN}")
        assert served.status == 200
        responses = [
            served,
            _get(port, "/static/app.js", {"Cookie": f"hexcpg_token={TOKEN}"}),
            _get(port, "/no-such-page", {"Cookie": f"hexcpg_token={TOKEN}"}),
            _get(port, "/"),  # 403: no token
            _get(port, "/", {"Host": f"{EVIL}:{port}"}),  # 421
        ]
        assert [r.status for r in responses] == [200, 200, 404, 403, 421]
        for r in responses:
            _framing_ok(r)


def test_a_policy_of_its_own_keeps_its_directives_and_gains_frame_ancestors():
    headers = with_security_headers(
        [(b"content-security-policy", b"default-src 'self'; frame-ancestors *"), (b"x-frame-options", b"ALLOW")]
    )
    d = dict(headers)
    assert d[b"content-security-policy"] == b"default-src 'self'; frame-ancestors 'none'"
    assert [v for n, v in headers if n == b"x-frame-options"] == [b"DENY"]
    assert dict(with_security_headers([]))[b"content-security-policy"] == b"frame-ancestors 'none'"


def test_a_wrong_or_non_ascii_token_is_refused_with_403_never_500():
    with dashboard(TOKEN) as (server, port):
        ok = _get(port, f"/?token={TOKEN}")
        assert ok.status == 200 and f"hexcpg_token={TOKEN}" in (ok.getheader("Set-Cookie") or "")
        assert _get(port, "/", {"Cookie": f"hexcpg_token={TOKEN}"}).status == 200  # the cookie carries it
        wrong = [
            TOKEN[:-1] + "x",
            TOKEN[:-1],
            "",
            "é" * len(TOKEN),  # issue 23: a non-ASCII token gave HTTP 500
            TOKEN + "é",
            "\u2603 snow",
        ]
        for token in wrong:
            assert _get(port, "/?token=" + urllib.parse.quote(token)).status == 403, token
            cookie = "hexcpg_token=" + urllib.parse.quote(token)
            assert _get(port, "/", {"Cookie": cookie}).status == 403, token
        # raw non-ASCII bytes in the query and the cookie, as a client may send them
        status, _ = _raw(port, f"GET /?token=\xe9\xff HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n".encode("latin-1"))
        assert status in (400, 403), status
        raw_cookie = f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nCookie: hexcpg_token=\xe9\r\n\r\n"
        assert _raw(port, raw_cookie.encode("latin-1"))[0] == 403
        # the WebSocket: the right token opens, a wrong or non-ASCII one does not
        host = f"127.0.0.1:{port}"
        assert _handshake(port, host, f"http://{host}", f"/ws?token={TOKEN}") == 101
        for token in wrong:
            assert _handshake(port, host, f"http://{host}", "/ws?token=" + urllib.parse.quote(token)) == 403, token
        assert not server.session.walking


@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
def test_any_address_but_127_0_0_1_needs_the_token():
    # issue 23: --host 127.0.0.2 ran with no token
    with serving("--dry-run", "--host", "127.0.0.2") as srv:
        assert "?token=" in srv.url, srv.url
        token = srv.url.split("token=")[1]
        port = int(srv.base.rsplit(":", 1)[1].strip("/"))
        conn = http.client.HTTPConnection("127.0.0.2", port, timeout=10)
        for path, want in (("/", 403), (f"/?token={token}x", 403), (f"/?token={token}", 200)):
            conn.request("GET", path)
            r = conn.getresponse()
            r.read()
            assert r.status == want, (path, r.status)
        conn.close()
        d = srv.finish()
    assert d["token_required"] is True
