"""The parallel part's SDK clock (tests/quiet_clock.py): a stalled in-process emulator is no lost
status, a silent bus still times out, and on the SDK's own wall clock the same stall does lose the
status (so the first check can fail)."""

import threading
import time

import dynamixel_sdk as sdk
import dynamixel_sdk.port_handler as sdk_port
import pytest
from quiet_clock import QuietClock

from hexcpg.hardware.emulator import Emulator

STALL_S = 0.3  # ~9 x the SDK's default reply timeout (2 x 16 + 2 = 34 ms)


def _ping(emu, servo_id, stall_s=0.0):
    """PING ``servo_id``, the emulator's thread stalled ``stall_s`` inside its answer (its lock
    held, as a starved thread's would be): the SDK's result, and the wall time it took."""
    port = sdk.PortHandler(emu.device)
    assert port.openPort() and port.setBaudRate(1_000_000)
    lock = emu._lock
    if stall_s:
        lock.acquire()
        threading.Thread(target=lambda: (time.sleep(stall_s), lock.release()), daemon=True).start()
    try:
        t0 = time.monotonic()
        _, result, _ = sdk.PacketHandler(1.0).ping(port, servo_id)
        return result, time.monotonic() - t0
    finally:
        port.closePort()


def test_a_stalled_emulator_loses_no_status_and_a_silent_one_still_times_out():
    with Emulator(ids=[1]) as emu:
        result, took = _ping(emu, 1, STALL_S)
        assert result == sdk.COMM_SUCCESS, sdk.PacketHandler(1.0).getTxRxResult(result)
        assert took >= STALL_S * 0.9  # the answer did wait for the stalled thread
        result, took = _ping(emu, 7)  # no servo 7: silence
    assert result == sdk.COMM_RX_TIMEOUT
    # the SDK's 34 ms, polled every few us: about 34 ms; 1 s allows a loaded host's stalls
    assert took < 1.0, took


def test_on_the_sdk_s_own_wall_clock_the_same_stall_loses_the_status(monkeypatch):
    monkeypatch.setattr(sdk_port.PortHandler, "getCurrentTime", lambda port: time.time() * 1e3)
    with Emulator(ids=[1]) as emu:
        result, _ = _ping(emu, 1, STALL_S)
    assert result == sdk.COMM_RX_TIMEOUT


class _Emulator:
    def __init__(self, answering):
        self.busy = answering

    def answering(self):
        return self.busy


class _Wall:
    """A wall clock that the test moves."""

    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_the_clock_counts_only_what_passed_with_every_emulator_quiet_at_both_ends():
    wall, emu = _Wall(), _Emulator(False)
    clock = QuietClock(wall)
    clock.emulators.add(emu)
    t0 = clock.now_s()
    wall.t += 0.05
    assert clock.now_s() - t0 == pytest.approx(0.05)  # a quiet bus: the wall's time
    emu.busy = True  # a request waits for the emulator (or it answers)
    wall.t += 0.3
    t1 = clock.now_s()
    assert t1 - t0 == pytest.approx(0.05)  # answering at the end: not counted
    emu.busy = False
    wall.t += 0.2  # it answered meanwhile; the client read the clock only now (its own stall)
    assert clock.now_s() == t1  # answering at the start: not counted either
    wall.t += 0.01
    assert clock.now_s() - t1 == pytest.approx(0.01)  # quiet at both ends again
    assert clock.now_ms() == pytest.approx(clock.now_s() * 1e3)
