"""The twin's emulator compiles nothing while it serves.

A kernel compiled (or loaded from numba's cache) on its first call holds the GIL: called first
from the emulator's pacer thread, once the device was announced, it kept a client's bring-up PINGs
unanswered ("servo 6 (L2 joint 3) does not answer"; reproduced with backend.py's cache made stale
by an edit). So every kernel that serving calls (the pacer's physics, commands and truth records,
the servos' reports) must have been called when the plant is built, before its device is announced.
Checked in a fresh interpreter, where nothing else has called them.
"""

import json
import subprocess
import sys

SERVE = r"""
import json, sys
import numba
from hexcpg.shipped_robots import resolve_robot
from hexcpg.sim.twin import MujocoPlant

def compiled():
    out = {}
    for name, mod in list(sys.modules.items()):
        if not name.startswith("hexcpg"):
            continue
        for attr, v in vars(mod).items():
            if isinstance(v, numba.core.dispatcher.Dispatcher):
                out[f"{name}.{attr}"] = len(v.signatures)
    return out

robot = resolve_robot(sys.argv[1])
plant = MujocoPlant(robot)
before = compiled()
sid = int(robot.servo_id[0, 1])
pos, _, _ = plant.present(sid)
plant.set_goal(sid, pos + 20)
plant.advance(0.2)  # 40 physics steps, 20 truth records
plant.present(sid), plant.rpy(), plant.set_torque(sid, False), plant.advance(0.02)
after = compiled()
print(json.dumps({"n": len(before), "new": {k: v for k, v in after.items() if v > before.get(k, 0)}}))
"""


def test_the_twins_serving_calls_no_kernel_for_the_first_time():
    for robot in ("thesis-hexapod", "xl430-hexapod"):
        p = subprocess.run([sys.executable, "-c", SERVE, robot], capture_output=True, text=True, timeout=120)
        assert p.returncode == 0, p.stderr[-2000:]
        got = json.loads(p.stdout.strip().splitlines()[-1])
        assert got["n"] >= 4, got  # the backend's kernels were found at all
        assert got["new"] == {}, f"{robot}: kernels first called while serving: {got['new']}"
