"""The suite's fork server (tests/cli_zygote.py): a command forked from it is the command a user
runs, as a fresh interpreter runs it. A fresh one is asked for with ``executable=``, which the
zygote never takes."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import cli_zygote
import pytest

CLI = [sys.executable, "-m", "hexcpg.cli"]


def _both(argv, **kw):
    """(forked, fresh) ``subprocess.run`` results of ``python -m hexcpg.cli *argv``."""
    forked = subprocess.run([*CLI, *argv], capture_output=True, text=True, timeout=120, **kw)
    fresh = subprocess.run([*CLI, *argv], executable=sys.executable, capture_output=True, text=True, timeout=120, **kw)
    return forked, fresh


def _cmdline(pid: int) -> list[str]:
    return Path(f"/proc/{pid}/cmdline").read_bytes().decode().split("\0")[:-1]


def test_a_forked_command_prints_and_exits_as_a_fresh_one(tmp_path):
    assert cli_zygote.zygote() is not None  # (else both would be fresh)
    forked, fresh = _both(["bus-plan", "--rate", "100", "--json"], cwd=tmp_path)
    assert forked.returncode == fresh.returncode == 0, (forked.stderr, fresh.stderr)
    assert json.loads(forked.stdout) == json.loads(fresh.stdout) and forked.stderr == fresh.stderr
    # a bad input: exit 2, one line, no traceback, in both
    forked, fresh = _both(["walk", "--duration", "-1"], cwd=tmp_path)
    assert forked.returncode == fresh.returncode == 2
    assert forked.stderr == fresh.stderr and len(forked.stderr.splitlines()) == 1, forked.stderr


def test_a_forked_command_runs_in_its_own_directory(tmp_path):
    (tmp_path / "sub").mkdir()
    p = subprocess.run(
        [*CLI, "robot", "--dry-run", "--duration", "0.3", "--log", "run.csv", "--json"],
        cwd=tmp_path / "sub",
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "sub" / "run.csv").stat().st_size > 0  # its cwd, not the test's
    assert json.loads(p.stdout.strip().splitlines()[-1])["ticks"] > 0


def test_a_forked_command_is_this_process_s_child_and_takes_its_signals(tmp_path):
    log = tmp_path / "run.csv"
    proc = subprocess.Popen(
        [*CLI, "robot", "--dry-run", "--duration", "30", "--log", str(log), "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        # forked from the zygote (its command line is the zygote's), yet waited for here
        deadline = time.monotonic() + 60
        while "cli_zygote.py" not in " ".join(_cmdline(proc.pid)) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert any(a.endswith("cli_zygote.py") for a in _cmdline(proc.pid)), _cmdline(proc.pid)
        while not log.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)  # the log begins at the first tick, after its signal handlers are set
        assert log.exists(), proc.communicate()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    d = json.loads(out.strip().splitlines()[-1])
    assert proc.returncode == 130 and d["signal"] == "SIGINT" and d["ending"] == "stand", (proc.returncode, err)


def test_a_command_that_cannot_enter_its_directory_raises_as_a_fresh_start_does(tmp_path):
    for kw in ({}, {"executable": sys.executable}):
        with pytest.raises(FileNotFoundError) as caught:
            subprocess.run([*CLI, "robots"], cwd=tmp_path / "no-such", capture_output=True, timeout=60, **kw)
        assert str(caught.value.filename) == str(tmp_path / "no-such"), kw
