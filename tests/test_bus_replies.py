"""Replies are checked against their request: ID, length, error (issue 11).

Two ways to plant a bad reply: a scripted servo on a pty (the test writes every byte
the "bus" answers, so a late or misaddressed status comes exactly where it hurts), and
the emulator's random "late" fault. Each planted case is also run through the raw
dynamixel-sdk calls, to show the hazard is real: the SDK takes the planted status.
"""

import os
import threading
import tty

import dynamixel_sdk as sdk
import dynamixel_sdk.port_handler as sdk_port
import numpy as np
import pytest

from hexcpg.hardware import protocol1 as p1
from hexcpg.hardware.bus_errors import OverloadError
from hexcpg.hardware.driver import CommError, DynamixelBus
from hexcpg.hardware.emulator import Emulator
from hexcpg.hardware.frames import Instruction
from hexcpg.robot import load_robot
from hexcpg.servo_units import load_to_nm
from hexcpg.servos import servo_model

# timed on the wall clock (real-time emulator, subprocesses, browser): runs alone, after the parallel part
pytestmark = pytest.mark.wallclock

ROBOT = load_robot()
AX12A = servo_model("AX-12A")
REG = {r.name: r for r in AX12A.registers}  # the catalogue's AX-12A control table
POS, LOAD = REG["present_position"].address, REG["present_load"].address
PHANTOM_LOAD_RAW = 1024 | 700  # a CW load of 0.68 x stall: a leg pushing hard
# The scripted servo is a Python thread: on a loaded 2-core machine it can take several ms
# to answer, so the driver waits 2 x 20 ms for it (a missing status still times out).
SCRIPT_LATENCY_MS = 20.0


class ScriptedServos:
    """A pty whose other end answers each instruction with ``script(packet) -> bytes``."""

    def __init__(self, script):
        self.script, self.requests = script, []
        self.master, slave = os.openpty()
        tty.setraw(slave)
        self.device = os.ttyname(slave)
        self._slave = slave
        self._stop = False
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _serve(self):
        parser = p1.PacketParser(statuses=False)
        while not self._stop:
            try:
                data = os.read(self.master, 256)
            except OSError:
                return
            for ev in parser.feed(data):
                if isinstance(ev, Instruction):
                    self.requests.append(ev)
                    out = self.script(ev)
                    if out:
                        os.write(self.master, out)

    def close(self):
        self._stop = True
        os.close(self._slave)
        os.close(self.master)


def _status(servo_id, params=b"", error=0):
    return p1.status_packet(servo_id, error, params)


def _late_load_then_position(state):
    """Servo 3: the first READ (its load) is answered only after the next READ was sent,
    just before that READ's own answer (position 600) -- a late status."""

    def script(pkt):
        if pkt.instruction != p1.READ or pkt.servo_id != 3:
            return b""
        address, length = pkt.params
        state.append((address, length))
        if len(state) == 1:
            return b""  # times out
        late = _status(3, PHANTOM_LOAD_RAW.to_bytes(2, "little"))
        real = _status(3, (600).to_bytes(2, "little").ljust(length, b"\x00"))
        return late + real

    return script


def test_a_late_status_is_not_read_as_the_next_registers_value():
    seen = []
    servos = ScriptedServos(_late_load_then_position(seen))
    bus = DynamixelBus(servos.device, ROBOT, retries=0, latency_ms=SCRIPT_LATENCY_MS)
    try:
        with pytest.raises(CommError, match="servo 3 .*no status"):
            bus.read_register(3, "present_load")
        assert bus.read_register(3, "present_position") == 600  # not the late load
        assert seen == [(LOAD, 2), (POS, 3)]  # asked one byte more: the late status cannot match
        assert bus.stale >= 1
    finally:
        bus.close()
        servos.close()


def test_the_raw_sdk_takes_the_late_status(monkeypatch):
    """The hazard the check removes: the SDK returns the late load as the position.

    The SDK's timeout is 2 x LATENCY_TIMER + 2 ms plus the bytes' time; 50 ms of latency
    gives the scripted servo's thread 100 ms to answer on a loaded 2-core CI machine
    (at 1 ms it once missed the ~4 ms window and the read timed out instead)."""
    monkeypatch.setattr(sdk_port, "LATENCY_TIMER", 50)
    servos = ScriptedServos(_late_load_then_position([]))
    port = sdk.PortHandler(servos.device)
    assert port.openPort()
    ph = sdk.PacketHandler(1.0)
    try:
        assert ph.read2ByteTxRx(port, 3, LOAD)[1] == sdk.COMM_RX_TIMEOUT
        value, result, _ = ph.read2ByteTxRx(port, 3, POS)
        assert result == sdk.COMM_SUCCESS and value == PHANTOM_LOAD_RAW
    finally:
        port.closePort()
        servos.close()


def test_a_status_from_another_servo_is_skipped_and_faults_name_the_sender():
    def script(pkt):
        if pkt.instruction != p1.READ:
            return b""
        if pkt.servo_id == 3:  # servo 4 answers too, overloaded, before servo 3 answers
            return _status(4, b"\x00\x00", error=0x20) + _status(3, (512).to_bytes(2, "little"))
        if pkt.servo_id == 5:  # only servo 4 answers a request to 5
            return _status(4, b"\x00\x00", error=0x20)
        if pkt.servo_id == 4:
            return _status(4, b"\x00\x00", error=0x20)
        return b""

    servos = ScriptedServos(script)
    bus = DynamixelBus(servos.device, ROBOT, retries=0, latency_ms=SCRIPT_LATENCY_MS)
    try:
        assert bus.read_register(3, "present_position") == 512
        with pytest.raises(CommError) as info:
            bus.read_register(5, "present_position")
        assert info.value.servo_id == 5 and "no status" in str(info.value)
        with pytest.raises(OverloadError, match="servo 4"):
            bus.read_register(4, "present_position")
    finally:
        bus.close()
        servos.close()


def test_a_write_status_is_not_a_reads_answer():
    """A status with no parameters (a WRITE's or PING's) left on the line, from the same
    servo: the SDK's READ would index past its end; the driver waits for the real one."""

    def script(pkt):
        if pkt.instruction == p1.READ and pkt.servo_id == 3:
            return _status(3) + _status(3, (700).to_bytes(2, "little"))
        return b""

    servos = ScriptedServos(script)
    bus = DynamixelBus(servos.device, ROBOT, retries=0, latency_ms=SCRIPT_LATENCY_MS)
    try:
        assert bus.read_register(3, "present_position") == 700
    finally:
        bus.close()
        servos.close()


def test_no_phantom_load_under_random_late_statuses():
    """The emulator's 'late' fault on 30 % of statuses, later than the driver's timeout:
    every load the driver returns is the plant's (0, a KinematicPlant has no load) and every
    position the servo's."""
    with Emulator(faults="late=0.3,late_s=0.02,seed=3") as emu:
        bus = DynamixelBus(emu.device, ROBOT, retries=2, latency_ms=4.0)  # 10 ms timeout < 20 ms late
        loads, positions, failed = [], [], 0
        sid = int(ROBOT.servo_id[0, 0])
        truth = emu.register(sid, "present_position")
        try:
            for _ in range(60):
                try:
                    loads.append(bus.read_register(sid, "present_load"))
                    positions.append(bus.read_register(sid, "present_position"))
                except CommError:
                    failed += 1
        finally:
            bus.close()
        late = emu.stats().late
    assert late >= 10  # the fault was planted often enough to matter
    assert len(loads) >= 30
    assert all(v == 0 for v in loads), sorted(set(loads))
    assert all(p == truth for p in positions), sorted(set(positions))
    assert np.all(load_to_nm(AX12A, np.array(loads)) == 0.0)
