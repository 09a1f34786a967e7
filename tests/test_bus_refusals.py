"""What the bus refuses, the same on both protocols, before anything is sent to a servo."""

import pytest

from hexcpg.errors import ParameterError
from hexcpg.hardware.backend import DynamixelBackend
from hexcpg.hardware.driver import bus_for
from hexcpg.hardware.emulator import robot_emulator
from hexcpg.robot import load_robot
from hexcpg.shipped_robots import resolve_robot

ROBOTS = {"protocol 1.0": load_robot, "protocol 2.0": lambda: resolve_robot("xl430-hexapod")}
PATIENT_LATENCY_MS = 60.0  # the emulator answers from a thread of this process


@pytest.mark.parametrize("protocol", ROBOTS)
@pytest.mark.parametrize(
    ("kw", "allowed"),
    [
        ({"touch": "sideways"}, "touch must be one of all, swing, none"),
        ({"positions_per_tick": 25}, "positions must be an integer in 0..24"),
    ],
)
def test_a_tick_no_bus_can_read_is_refused_before_anything_is_sent(protocol, kw, allowed):
    robot = ROBOTS[protocol]()
    with robot_emulator(robot) as emu:
        bus = bus_for(emu.device, robot, latency_ms=PATIENT_LATENCY_MS)
        try:
            with pytest.raises(ParameterError, match=allowed):
                DynamixelBackend(bus, robot, dt_s=0.01, **kw)
            assert emu.stats().packets_in == 0  # nothing moved: not a byte reached the servos
        finally:
            bus.close()
