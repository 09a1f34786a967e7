"""A fork server for the suite's ``python -m hexcpg.cli`` processes (issue 26).

A fresh ``python -m hexcpg.cli robot ...`` spends 1.5-2 CPU-s before its first packet: importing
numpy, numba, SciPy and MuJoCo, and numba's first dispatch (its registries, then each cached
kernel). The suite starts ~130 of them, most in the wall-clock part, one after another. Here one
process per test process (the zygote) imports every hexcpg module and loads the kernels once; each
command then forks from it, and is in every other way the command a user runs: its own process, its
argv, environment, working directory and standard streams, its signals and exit status, the
interpreter's own exit (threads joined, atexit run, streams flushed).

The fork is double: the zygote's child forks the command and exits, and the command is reparented
to the test process, which is a child subreaper (Linux's ``PR_SET_CHILD_SUBREAPER``). So it is the
test process's own child: ``subprocess.Popen`` waits for it, signals it and reads its exit status
as for any child, and only ``Popen._execute_child`` differs (``ZygotePopen``).

A command is forked only where it would run the same as a fresh one: exactly
``[sys.executable, "-m", "hexcpg.cli", ...]``, no shell, no ``preexec_fn``, ``pass_fds``, user or
group change, and an environment that agrees with the zygote's on every variable read when a
library is imported (``IMPORT_TIME_ENV``). Anything else, or no zygote (not Linux, or it died),
starts as before. ``HEXCPG_TEST_NO_ZYGOTE=1`` turns it off.

What a forked command cannot show, a fresh one must: a module that uses another it never imports
runs here (the zygote imported them all), and every command has the zygote's string hash seed.
``tests/test_startup.py``, ``test_cli_zygote.py``'s fresh runs and CI's own ``hexcpg demo`` start
afresh.
"""

from __future__ import annotations

import ctypes
import gc
import json
import os
import signal
import socket
import struct
import subprocess
import sys
import threading

PR_SET_CHILD_SUBREAPER = 36  # <linux/prctl.h>
OFF_ENV = "HEXCPG_TEST_NO_ZYGOTE"
# prefixes of the variables a library reads when it is imported (MUJOCO_GL, NUMBA_*, PYTHON*...):
# a command whose environment differs from the zygote's in one of them starts afresh
IMPORT_TIME_ENV = (
    "MUJOCO_",
    "NUMBA_",
    "PYTHON",
    "COVERAGE_",
    "LD_",
    "OMP_",
    "OPENBLAS",
    "MKL_",
    "PYOPENGL",
    "LANG",
    "LC_",
    "TZ",
)
_HEADER = struct.Struct("!I")
# s, its imports and the kernels' load: ~3 s, longer at idle priority beside the wall-clock part
READY_TIMEOUT_S = 300.0
_SAID = struct.Struct("!ii")  # the command's pid, and 0 or the errno of its setup (a bad cwd)


def _import_time_env(env) -> dict[str, str]:
    return {k: v for k, v in env.items() if k.startswith(IMPORT_TIME_ENV) and k != OFF_ENV}


def _send(sock: socket.socket, message: dict, fds: list[int]) -> None:
    data = json.dumps(message).encode()
    socket.send_fds(sock, [_HEADER.pack(len(data)) + data], fds)


def _recv_exact(sock: socket.socket, n: int) -> bytes:
    out = b""
    while len(out) < n:
        part = sock.recv(n - len(out))
        if not part:
            raise EOFError("the zygote's socket closed")
        out += part
    return out


class CommandSetupError(OSError):
    """The forked command could not be set up (its cwd): it never ran, as ``fork_exec`` reports."""


class Zygote:
    """The fork server of one test process: started on first use, ended with the process."""

    def __init__(self) -> None:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) != 0:
            raise OSError(ctypes.get_errno(), "prctl(PR_SET_CHILD_SUBREAPER)")
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
        self.env = _import_time_env(os.environ)
        self.process = subprocess.Popen(
            [sys.executable, __file__, str(theirs.fileno())],
            pass_fds=[theirs.fileno()],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
        )
        theirs.close()
        self.sock = ours
        self.lock = threading.Lock()
        self.sock.settimeout(READY_TIMEOUT_S)
        try:
            ready = _recv_exact(self.sock, 1)  # after its imports and the kernels' first load
        except (OSError, EOFError):
            self.close()
            raise
        self.sock.settimeout(None)
        if ready != b"R":
            self.close()
            raise RuntimeError(f"the zygote did not start: {ready!r}")

    def spawn(self, message: dict, fds: list[int]) -> int:
        """The pid of the forked command: a child of this process, its cwd, session and group
        set. Raises :class:`CommandSetupError` where it could not be set up (a bad cwd), EOFError
        or another OSError where the zygote is gone (then it is closed: a reply left unread would
        answer the next request)."""
        with self.lock:
            try:
                _send(self.sock, message, fds)
                pid, err = _SAID.unpack(_recv_exact(self.sock, _SAID.size))
            except BaseException:
                self.sock.close()
                raise
        if err:
            if pid > 0:
                os.waitpid(pid, 0)  # it exited at once
            raise CommandSetupError(err, os.strerror(err))
        return pid

    def close(self) -> None:
        self.sock.close()
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()


_zygote: Zygote | None = None
_broken = False
_start_lock = threading.Lock()


def zygote() -> Zygote | None:
    """This process's zygote, started on first use; None where it cannot run."""
    global _zygote, _broken
    with _start_lock:
        if _zygote is None and not _broken and os.environ.get(OFF_ENV) != "1" and sys.platform == "linux":
            try:
                _zygote = Zygote()
            except (OSError, RuntimeError, EOFError) as exc:
                _broken = True
                print(f"tests: the CLI's zygote did not start ({exc}); commands start afresh", file=sys.stderr)
        if _zygote is not None and _zygote.process.poll() is not None:
            _zygote, _broken = None, True
        return _zygote


def _lost(z: Zygote) -> None:
    global _zygote, _broken
    with _start_lock:
        if _zygote is z:
            _zygote, _broken = None, True
    print("tests: the CLI's zygote is gone; commands start afresh", file=sys.stderr)


def shutdown() -> None:
    global _zygote
    if _zygote is not None:
        _zygote.close()
        _zygote = None


class ZygotePopen(subprocess.Popen):
    """``subprocess.Popen`` that forks a ``python -m hexcpg.cli`` command from the zygote."""

    def _execute_child(  # type: ignore[override]
        self, args, executable, preexec_fn, close_fds, pass_fds, cwd, env, startupinfo, creationflags, shell,
        p2cread, p2cwrite, c2pread, c2pwrite, errread, errwrite, restore_signals,
        gid, gids, uid, umask, start_new_session, process_group,
    ):  # fmt: skip
        everything = (
            args, executable, preexec_fn, close_fds, pass_fds, cwd, env, startupinfo, creationflags, shell,
            p2cread, p2cwrite, c2pread, c2pwrite, errread, errwrite, restore_signals,
            gid, gids, uid, umask, start_new_session, process_group,
        )  # fmt: skip
        argv = [os.fsdecode(a) for a in args] if isinstance(args, (list, tuple)) else None
        forkable = (
            argv is not None
            and argv[:3] == [sys.executable, "-m", "hexcpg.cli"]
            and not shell
            and executable is None
            and preexec_fn is None
            and not pass_fds
            and (gid, gids, uid) == (None, None, None)
            and umask < 0
        )
        child_env = dict(os.environ if env is None else env)
        z = zygote() if forkable else None
        if argv is None or z is None or _import_time_env(child_env) != z.env:
            return super()._execute_child(*everything)
        message = {
            "argv": argv[3:],
            "cwd": os.path.abspath(os.fspath(cwd)) if cwd is not None else os.getcwd(),
            "env": {os.fsdecode(k): os.fsdecode(v) for k, v in child_env.items()},
            "new_session": bool(start_new_session),
            "process_group": process_group,
        }
        fds = [p2cread if p2cread != -1 else 0, c2pwrite if c2pwrite != -1 else 1, errwrite if errwrite != -1 else 2]
        try:
            self.pid = z.spawn(message, fds)
        except CommandSetupError as exc:
            self._close_pipe_fds(p2cread, p2cwrite, c2pread, c2pwrite, errread, errwrite)
            raise OSError(exc.errno, exc.strerror, cwd) from None  # as a fresh start says it
        except (EOFError, OSError):  # the zygote is gone: this command, and those after, afresh
            _lost(z)
            return super()._execute_child(*everything)
        except BaseException:
            _lost(z)
            self._close_pipe_fds(p2cread, p2cwrite, c2pread, c2pwrite, errread, errwrite)
            raise
        self._child_created = True
        self._close_pipe_fds(p2cread, p2cwrite, c2pread, c2pwrite, errread, errwrite)


# --- the zygote itself (run as a script by Zygote) -------------------------------------------


def _warm() -> None:
    """Import every hexcpg module, and load the control tick's kernels from numba's cache."""
    import importlib
    import pkgutil

    import numpy as np

    import hexcpg

    for info in pkgutil.walk_packages(hexcpg.__path__, "hexcpg."):
        if info.name.endswith("__main__"):
            continue
        try:
            importlib.import_module(info.name)
        except Exception:  # an optional extra not installed: the command imports it, as afresh
            pass
    from hexcpg.locomotion.config import WalkConfig
    from hexcpg.locomotion.controller import Controller, Observation

    controller = Controller(WalkConfig())
    for k in range(3):
        controller.step(Observation(0.01 * k, np.zeros((6, 4)), np.zeros((6, 4)), np.zeros(3)))


def _setup(message: dict, fds: list[int]) -> None:
    """In the forked command, before its pid is told: its standard descriptors (and no other, as
    ``close_fds``), signals, session or group, and cwd (an OSError: a command that cannot run)."""
    for target, fd in enumerate(fds):  # each fd received is 3 or more (the zygote has its own 0-2)
        os.dup2(fd, target)
    os.closerange(len(fds), os.sysconf("SC_OPEN_MAX"))
    # the signals as a fresh interpreter started by the test has them: SIGINT at Python's handler
    # (the test process keeps it so, conftest), SIGPIPE and SIGXFSZ ignored, the rest at their
    # default, none blocked; whatever the zygote's imports or its own parent set
    for sig in signal.valid_signals():
        if sig in (signal.SIGKILL, signal.SIGSTOP):
            continue
        try:
            signal.signal(sig, signal.SIG_IGN if sig in (signal.SIGPIPE, signal.SIGXFSZ) else signal.SIG_DFL)
        except (OSError, ValueError):
            pass
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.pthread_sigmask(signal.SIG_SETMASK, set())
    if message["new_session"]:
        os.setsid()
    if message["process_group"] >= 0:
        os.setpgid(0, message["process_group"])
    os.chdir(message["cwd"])


def _child(message: dict) -> None:
    """In the forked command, set up: become ``python -m hexcpg.cli *argv`` (returns to run it)."""
    import io
    import random

    os.environ.clear()
    os.environ.update(message["env"])
    unbuffered = bool(os.environ.get("PYTHONUNBUFFERED"))

    def stream(fd: int, like: io.TextIOWrapper) -> io.TextIOWrapper:
        """As the interpreter opens its standard streams (pylifecycle.c's ``create_stdio``): the
        encoding and errors of the zygote's own (the same environment, the same locale); stdin
        always buffered; -u / PYTHONUNBUFFERED: stdout and stderr raw and written through; line
        buffering on a tty, and always on stderr."""
        raw_out = unbuffered and fd > 0
        binary = open(fd, "rb" if fd == 0 else "wb", buffering=0 if raw_out else -1, closefd=False)
        return io.TextIOWrapper(
            binary,
            encoding=like.encoding,
            errors=like.errors,
            newline="\n",
            line_buffering=not raw_out and (os.isatty(fd) or fd == 2),
            write_through=raw_out,
        )

    sys.stdin = sys.__stdin__ = stream(0, sys.__stdin__)  # type: ignore[arg-type]
    sys.stdout = sys.__stdout__ = stream(1, sys.__stdout__)  # type: ignore[arg-type]
    sys.stderr = sys.__stderr__ = stream(2, sys.__stderr__)  # type: ignore[arg-type]
    sys.path[0] = os.getcwd()  # as `python -m` sets it
    random.seed()
    if "numpy" in sys.modules:
        sys.modules["numpy"].random.seed()


def _serve(fd: int) -> dict | None:
    """Fork a command for each request; returns in the command (its request), None at the end."""
    sock = socket.socket(fileno=fd)
    _warm()
    # The warm heap goes to the collector's permanent generation: a command's collections (its
    # exit's among them) would otherwise walk all of it and write to every page it shares with
    # the zygote (about 1 s a command at exit, measured; 0.15 s frozen).
    gc.collect()
    gc.freeze()
    sock.sendall(b"R")
    while True:
        # the header carries the descriptors (a plain recv of it would drop them)
        head, fds, _flags, _addr = socket.recv_fds(sock, _HEADER.size, 3)
        if not head:
            return None
        head += _recv_exact(sock, _HEADER.size - len(head))
        (n,) = _HEADER.unpack(head)
        message = json.loads(_recv_exact(sock, n))
        said_r, said_w = os.pipe()
        sys.stdout.flush()
        sys.stderr.flush()
        middle = os.fork()
        if middle == 0:  # the middle process: fork the command and exit
            os.close(said_r)
            try:
                if os.fork() == 0:  # the command: set up, say its pid (or why it cannot run), run
                    sock.close()
                    try:
                        _setup(message, [*fds, said_w])  # said_w is kept (as fd 3) to say it
                    except OSError as exc:
                        os.write(3, _SAID.pack(os.getpid(), exc.errno or 1))
                        os._exit(255)
                    os.write(3, _SAID.pack(os.getpid(), 0))
                    os.close(3)
                    _child(message)
                    return message
            except OSError as exc:
                os.write(said_w, _SAID.pack(-1, exc.errno or 1))
            os._exit(0)
        os.close(said_w)
        # the command is the test process's child once the middle has exited
        os.waitpid(middle, 0)
        for f in fds:
            os.close(f)
        said = b""
        while len(said) < _SAID.size:
            part = os.read(said_r, _SAID.size - len(said))
            if not part:
                break
            said += part
        os.close(said_r)
        sock.sendall(said if len(said) == _SAID.size else _SAID.pack(-1, 5))  # EIO: it died unheard


if __name__ == "__main__":
    request = _serve(int(sys.argv[1]))
    if request is not None:
        import runpy

        sys.argv = [sys.argv[0], *request["argv"]]
        del request
        runpy.run_module("hexcpg.cli", run_name="__main__", alter_sys=True)
