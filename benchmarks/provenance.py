"""Where, when and on what each benchmark section was measured, kept per section.

``benchmarks/results.json`` holds ``"provenance": {section: record}``; ``run.py`` writes one
record for each section it runs (measured around that section alone), so an ``--only`` run
leaves every other section's record as it was. A new section (a ``benchmarks/bench_*.py``
module) gets its record with no code of its own; a section that needs a library not in
``LIBRARIES`` may list it in a module constant ``LIBRARIES = ("name", ...)``.
"""

from __future__ import annotations

import os
import platform
import subprocess
import time
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# the distributions whose versions can change a figure (pip names)
LIBRARIES = ("numpy", "numba", "mujoco", "dynamixel-sdk", "pyserial", "ray", "starlette", "uvicorn", "playwright")


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def _git(*args: str) -> str:
    try:
        done = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, timeout=10, check=True)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return done.stdout.strip()


def versions(extra: tuple[str, ...] = ()) -> dict:
    """The installed version of each library of ``LIBRARIES`` and ``extra`` (absent ones left out)."""
    found = {}
    for name in dict.fromkeys(LIBRARIES + tuple(extra)):
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return found


OUTPUTS = ("results.json", "sim_scenarios.json")  # what the benchmarks write: not a change to the code measured


def start() -> dict:
    """What holds before a section runs: the time and the load average."""
    return {"started": time.time(), "load_average_before": os.getloadavg()[0]}


def record(before: dict, quick: bool, extra: tuple[str, ...] = ()) -> dict:
    """One section's provenance, from ``start()``'s ``before`` and the state after it ran."""
    outputs = [f":(exclude)benchmarks/{name}" for name in OUTPUTS]  # a run before this one wrote them
    dirty = _git("status", "--porcelain", "--untracked-files=no", "--", "src", "benchmarks", *outputs)
    return {
        "date": time.strftime("%Y-%m-%d", time.gmtime(before["started"])),
        "time_utc": time.strftime("%H:%M", time.gmtime(before["started"])),
        "wall_s": round(time.time() - before["started"], 1),
        "commit": _git("rev-parse", "--short=10", "HEAD"),
        "uncommitted_changes": dirty not in ("", "unknown"),
        "platform": platform.platform(),
        "processor": _cpu(),
        "python": platform.python_version(),
        "libraries": versions(extra),
        "cores_allowed": len(os.sched_getaffinity(0)),
        "load_average_before": before["load_average_before"],
        "load_average_after": os.getloadavg()[0],
        "quick": quick,
    }
