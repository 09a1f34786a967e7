"""What a ``hexcpg`` process imports before it does anything: every robot, emulator, scan and
calibration a user (or a test) starts pays it. numba's import alone took 1.2-1.5 s of the 2.4-3.0 s
that ``import hexcpg.cli`` took on the 2-core machine, for commands that compile nothing."""

from __future__ import annotations

import json
import subprocess
import sys

# what the CLI's parser and the servo-side commands (emulate, scan, setup-ids, calibrate) never need
HEAVY = ("numba", "mujoco", "matplotlib", "ray", "mcap", "starlette")


def _imported(*modules: str, heavy: tuple[str, ...] = HEAVY) -> list[str]:
    code = (
        "import importlib, json, sys\n"
        f"for m in {list(modules)!r}: importlib.import_module(m)\n"
        f"print(json.dumps([h for h in {list(heavy)!r} if h in sys.modules]))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    return json.loads(out.stdout)


def test_the_cli_and_the_servo_side_commands_import_no_compiler_physics_or_plotting():
    modules = (
        "hexcpg.cli",
        "hexcpg.hardware.emulate_process",
        "hexcpg.hardware.scan",
        "hexcpg.hardware.setup_ids",
        "hexcpg.hardware.calibrate",
    )
    assert _imported(*modules) == []


def test_the_production_bus_loads_no_emulator():
    # the bus's traffic plans count the wire's time from hexcpg.hardware.wire_time, not the emulator
    emulators = ("hexcpg.hardware.emulator", "hexcpg.hardware.emulator_plants", "hexcpg.hardware.emulator_table")
    assert _imported("hexcpg.hardware.driver", "hexcpg.hardware.backend", heavy=emulators) == []
