"""Issue 23's goal on the wall clock: a burst of 100 distinct live changes on
``hexcpg robot --dry-run --commands -``, paced as the robot is. Timed on the wall clock, so
run alone (``-m wallclock``); tests/test_live_commands.py checks the same on this thread's CPU time."""

import json
import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.wallclock

GAITS = ("wave", "quadruped", "tripod")


def _robot(lines: list[str], duration_s: float) -> tuple[dict, int]:
    """The dry run's summary and its peak memory (KB), fed ``lines`` on stdin at once: the
    command is this process's child (forked from the tests' zygote, tests/cli_zygote.py), reaped
    here by ``os.wait4`` for its own resource usage."""
    argv = [sys.executable, "-m", "hexcpg.cli", "robot", "--dry-run", "--duration", str(duration_s)]
    p = subprocess.Popen(
        [*argv, "--commands", "-", "--json"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    p.stdin.write("".join(line + "\n" for line in lines))
    p.stdin.close()
    out, err = p.stdout.read(), p.stderr.read()  # a summary and a few lines: no pipe fills
    _, status, usage = os.wait4(p.pid, 0)
    p.returncode = os.waitstatus_to_exitcode(status)
    assert p.returncode == 0, err
    return json.loads(out), usage.ru_maxrss


def test_a_burst_of_100_live_changes_keeps_the_dry_run_on_time():
    burst = []
    for i in range(100):
        if i % 3 == 0:
            burst.append({"period": round(1.0 + 0.013 * i, 3)})
        elif i % 3 == 1:
            burst.append({"gait": GAITS[(i // 3) % 3]})
        else:
            burst.append({"step_length": round(0.02 + 0.0005 * i, 4)})
    quiet, rss_quiet = _robot([], 1.0)  # the baseline's memory (the 4 s walk's tick records add ~10 kB)
    # 4 s: every command answered by 0.6 s and the walkers they asked for built by 2.3 s (measured)
    d, rss = _robot([json.dumps(c) for c in burst], 4.0)
    dt_ms = 10.0
    # measured on 2 cores: longest tick 3-7 ms, longest gap between ticks 12-13 ms (the old
    # code's first tick after 40 periods: 2.6-4.5 s). 3 x dt: a walker built in a tick (100-700 ms)
    # still fails it, and a shared machine's stall does not (the dashboard's burst, on the same
    # bound, once measured a 20.7 ms gap in CI)
    assert d["tick_ms_max"] <= 3 * dt_ms and d["interval_ms_max"] <= 3 * dt_ms, d
    assert d["ending"] == "stand" and d["reason"] == "completed" and d["rejected_commands"] == 0
    assert (rss - rss_quiet) / 1e3 < 50.0, (rss, rss_quiet)  # measured: +1 MB
    assert quiet["ending"] == "stand"
