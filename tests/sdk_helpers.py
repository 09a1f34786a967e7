"""The raw dynamixel-sdk beside an emulator that answers from a thread of the test's process.

The SDK's status timeout is wall-clock time, 2 x LATENCY_TIMER + 2 ms (34 ms at the SDK's
default 16), and a loaded CI machine sometimes stalls the whole process for longer. The tests
raise LATENCY_TIMER (its allowance for the USB adapter's latency: a module constant, no method
is replaced) for calls that must succeed, and lower it for calls expected to get no answer.
"""

from contextlib import contextmanager

import dynamixel_sdk.port_handler as sdk_port

# For calls expected to time out: 2 x 40 + 2 = 82 ms. (The SDK's default LATENCY_TIMER, 16, gives
# 34 ms, which a slow CI machine's emulator thread overran often enough to count extra timeouts.)
SDK_LATENCY_MS = 40
PATIENT_LATENCY_MS = 150  # a 302 ms timeout: answers stalled 100+ ms on a busy VM pass
# The adapter latency that scan, setup-ids and calibrate are given beside an in-process emulator:
# a 62 ms reply timeout. Their default 8 ms (18 ms) is a real adapter's; under coverage's tracer,
# beside xdist's other worker on 2 busy cores, the emulator thread answered systematically later
# than 18 ms (3 of 22 such tests failed in each of 3 runs beside 2 CPU hogs; all passed at 30).
IN_PROCESS_LATENCY_MS = 30.0


def patient_sdk(monkeypatch):
    """Every call of the raw SDK waits 302 ms for its answer (``PATIENT_LATENCY_MS``): at the
    SDK's default 34 ms a CI run's stall timed out a ping that the emulator answered."""
    monkeypatch.setattr(sdk_port, "LATENCY_TIMER", PATIENT_LATENCY_MS)


@contextmanager
def expect_silence():
    """The short timeout (82 ms), for calls expected to time out (or to fail fast)."""
    patient = sdk_port.LATENCY_TIMER
    sdk_port.LATENCY_TIMER = SDK_LATENCY_MS
    try:
        yield
    finally:
        sdk_port.LATENCY_TIMER = patient
