"""Shared by the serve tests: start ``hexcpg serve`` as a process, and a headless Chromium."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    # WebGL for the 3D view in software (SwiftShader through ANGLE): there is no GPU here, and
    # Chromium's silent fallback to software WebGL is deprecated
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
# The stop and drive tests' browser: no WebGL at all (no GPU, no software GL), so the 3D view is
# off, says so, and draws nothing. In software GL each render costs this GPU-less machine's CPU
# 20-200 ms (view3d-render.js), beside the server's 100 Hz loop and the emulator that these tests
# time a stop on (CI: one stop at 168 ms, one walk that did not start within 14 s, against
# 31-69 ms quiet); a user's browser renders on its GPU. tests/test_serve_view3d.py tests the view.
NO_WEBGL_ARGS = [a for a in CHROMIUM_ARGS if "swiftshader" not in a] + ["--disable-software-rasterizer"]


def busy_processes(n: int = 8) -> str:
    """The host's load and its busiest processes: what a wall-clock failure's reader needs to know
    of what else ran (``ps``; the processes' CPU shares over their lives)."""
    import subprocess

    ps = subprocess.run(["ps", "-eo", "pcpu,etimes,args", "--sort=-pcpu"], capture_output=True, text=True).stdout
    lines = [line[:140] for line in ps.splitlines()[: n + 1]]
    return f"load {os.getloadavg()}; " + " | ".join(lines)


# The browser's niceness: the robot's side (the server's loop, the emulator) wins the CPU from it.
# A user's browser is on a laptop or tablet beside the robot, or it is on the robot's computer and
# the loop runs first. Chromium run as root (as CI runs) raises its own browser and GPU processes
# to niceness -8 (its "display critical" threads), above the server and the emulator: on the
# 2-core test machine the server saw a dead-man's release 21 ms after it and the servos got the
# stand 182 ms after it (CI, 2026-12-24; 34-67 ms quiet). So it starts at this niceness, without
# the capability to lower it (CAP_SYS_NICE dropped by util-linux's setpriv).
BROWSER_NICENESS = 10


def chromium_path() -> str:
    """The system Chromium, started through a wrapper at :data:`BROWSER_NICENESS`, unable to raise
    its priority (in a temporary directory: ``exec`` keeps the process, so the pipes Playwright
    talks to it on)."""
    import atexit
    import tempfile

    path = os.environ.get("HEXCPG_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
    if not Path(path).exists():
        raise RuntimeError("the browser tests need the system Chromium: apt-get install -y chromium")
    folder = tempfile.mkdtemp(prefix="hexcpg-chromium-")
    atexit.register(shutil.rmtree, folder, True)
    wrapper = Path(folder) / "chromium"
    setpriv = shutil.which("setpriv")
    no_boost = f"{setpriv} --bounding-set -sys_nice --inh-caps -sys_nice " if os.geteuid() == 0 and setpriv else ""
    wrapper.write_text(f'#!/bin/sh\nexec {no_boost}nice -n {BROWSER_NICENESS} "{path}" "$@"\n')
    wrapper.chmod(0o755)
    return str(wrapper)


def shown_pixels(page, selector: str = "#robot"):
    """(h, w, 3) uint8, what the page shows of ``selector`` (a screenshot: the 3D view is drawn by
    a worker on an OffscreenCanvas, so the page's own canvas cannot be read back)."""
    import imageio.v3 as iio

    return iio.imread(page.locator(selector).screenshot(animations="disabled"))[..., :3]


def shown_once(page, check, timeout_s: float = 10.0, selector: str = "#robot"):
    """What the page shows of ``selector`` once ``check(pixels)`` holds (the compositor shows the
    3D view's worker's render a moment after it is drawn), or the last look after ``timeout_s``."""
    import time

    end = time.monotonic() + timeout_s
    px = shown_pixels(page, selector)
    while not check(px) and time.monotonic() < end:
        page.wait_for_timeout(200)
        px = shown_pixels(page, selector)
    return px


def orange_px(px) -> int:
    """The pixels of the robot's body colour (#ffa500, lit: its faces from bright to brown-orange)."""
    r, g, b = (px[..., k].astype(int) for k in range(3))
    return int(((r > 150) & (g > 70) & (g < 200) & (b < 70) & (r - g > 40)).sum())


def foot_down_px(px) -> int:
    """The pixels of the unlit rings under the feet down (#3ddc5a, drawn as it is; 8 of slack for
    the antialiased edges' blend)."""
    return int((abs(px.astype(int) - (0x3D, 0xDC, 0x5A)).max(axis=2) <= 8).sum())


class Served:
    """A running ``hexcpg serve``: its URL, and (after :meth:`finish`) its JSON summary."""

    def __init__(self, proc: subprocess.Popen[str], url: str):
        self.proc, self.url = proc, url
        self.result: dict | None = None
        self.stderr = ""

    @property
    def base(self) -> str:
        return self.url.split("?")[0]

    def finish(self, timeout: float = 40.0) -> dict:
        """Ctrl-C, then the summary it prints."""
        if self.result is None:
            self.proc.send_signal(signal.SIGINT)
            out, self.stderr = self.proc.communicate(timeout=timeout)
            lines = [ln for ln in out.splitlines() if ln.strip()]
            self.result = json.loads(lines[-1])
        return self.result


@contextmanager
def serving(*args: str, timeout: float = 60.0):
    """``hexcpg serve ARGS --http-port 0 --json`` until the block ends."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "hexcpg.cli", "serve", *args, "--http-port", "0", "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    url = proc.stdout.readline().strip()
    if not url.startswith("http"):
        proc.kill()
        raise RuntimeError(f"serve did not start: {url!r} {proc.stderr.read()}")
    s = Served(proc, url)
    try:
        yield s
    finally:
        if proc.poll() is None:
            try:
                s.finish()
            except Exception:
                proc.kill()
                proc.communicate()


class FreezableLink:
    """A TCP proxy on 127.0.0.1 to ``port`` that can freeze: after :meth:`freeze` it keeps both
    sockets open and forwards nothing, a link that died without closing (a cable pulled, Wi-Fi
    gone). ``last_up_s`` is the ``time.monotonic`` just before it last forwarded bytes to the server."""

    def __init__(self, port: int):
        import socket
        import threading

        self._frozen, self._closed = threading.Event(), threading.Event()
        self.last_up_s = 0.0
        self._listen = socket.create_server(("127.0.0.1", 0))
        self.port = self._listen.getsockname()[1]
        self._socks: list[socket.socket] = []

        def pump(a: socket.socket, b: socket.socket, up: bool) -> None:
            import time

            while True:
                try:
                    data = a.recv(65536)
                except OSError:
                    return
                if not data:
                    return
                if self._frozen.is_set():
                    self._closed.wait()  # hold these bytes and read no more: nothing forwarded, nothing closed
                    return
                if up:  # before the bytes go: the server cannot have heard them earlier
                    self.last_up_s = time.monotonic()
                b.sendall(data)

        def accept() -> None:
            client, _ = self._listen.accept()
            server = socket.create_connection(("127.0.0.1", port))
            self._socks += [client, server]
            threading.Thread(target=pump, args=(client, server, True), daemon=True).start()
            threading.Thread(target=pump, args=(server, client, False), daemon=True).start()

        threading.Thread(target=accept, daemon=True).start()

    def freeze(self) -> None:
        self._frozen.set()

    def close(self) -> None:
        self._closed.set()
        for s in [*self._socks, self._listen]:
            s.close()


@contextmanager
def beating(ws, interval_s: float = 0.1):
    """Send the page's heartbeat (``{"beat": true}``) on ``ws`` every ``interval_s`` while the block runs."""
    import threading

    done = threading.Event()

    def beat() -> None:
        while not done.wait(interval_s):
            try:
                ws.send(json.dumps({"beat": True}))
            except Exception:
                return

    t = threading.Thread(target=beat, daemon=True)
    t.start()
    try:
        yield
    finally:
        done.set()
        t.join()
