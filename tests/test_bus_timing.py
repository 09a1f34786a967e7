"""The emulator on the wall clock: statuses no sooner than the wire and the adapter allow.

Only lower bounds are asserted on the wall clock (a loaded machine makes replies later,
never earlier); how close to the wire the emulator gets is a benchmark
(``benchmarks/bench_bus_wire.py``), not a test.
"""

import os
import select
import time

import pytest
import serial

from hexcpg.errors import ParameterError
from hexcpg.hardware import protocol1 as p1
from hexcpg.hardware.emulator import PTY_HOP_CAP_S, Emulator
from hexcpg.hardware.frames import Status
from hexcpg.hardware.wire_time import packet_time_s
from hexcpg.servos import servo_model

A = {r.name: r.address for r in servo_model("AX-12A").registers}  # the catalogue's AX-12A control table


def _transact(fd: int, packet: bytes, n_reply: int, timeout_s: float = 1.0) -> tuple[bytes, float]:
    """Write ``packet``, read ``n_reply`` bytes; (bytes, wall seconds)."""
    t0 = time.perf_counter()
    os.write(fd, packet)
    got = b""
    end = t0 + timeout_s
    while len(got) < n_reply and time.perf_counter() < end:
        if select.select([fd], [], [], max(0.0, end - time.perf_counter()))[0]:
            got += os.read(fd, 256)
    return got, time.perf_counter() - t0


def _round_trips(emu: Emulator, baud: int, n: int) -> list[float]:
    with serial.Serial(emu.device, baud, timeout=0) as ser:
        reply, _ = _transact(ser.fd, p1.write_packet(1, A["return_delay_time"], [0]), 6)
        assert p1.PacketParser(statuses=True).feed(reply) == [Status(1, 0, b"")]
        times = []
        for _ in range(n):
            reply, dt = _transact(ser.fd, p1.read_packet(1, A["present_position"], 2), 8)
            assert len(reply) == 8
            times.append(dt)
    return times


@pytest.mark.wallclock
def test_realtime_statuses_wait_for_the_wire():
    # 9600 bps: a READ of 2 bytes (8) and its status (8) are 16.7 ms on the wire
    baud = 9600
    with Emulator(ids=[1], baud=baud, realtime=True, relayed=True) as emu:
        times = _round_trips(emu, baud, 5)
        # the emulator records a status's timing after it wrote it: the client may read it first
        deadline = time.monotonic() + 1.0
        while emu.timing().replies < 6 and time.monotonic() < deadline:
            time.sleep(0.01)
        timing = emu.timing()
    wire = packet_time_s(16, baud)
    assert min(times) >= 0.98 * wire  # 2 %: the emulator's clock starts when it reads the bytes
    assert timing.replies == 6  # the write's status and five reads, each measured
    assert timing.processing_median_s < wire  # its own work is a small part of a 16.7 ms read


@pytest.mark.wallclock
def test_the_pty_hop_credited_never_makes_a_status_beat_the_wire():
    """The emulator credits the pty's own hop (measured at start, at most PTY_HOP_CAP_S each
    way) to the wire. At 1 Mbps a READ and its status are 160 us on the wire: no round trip of
    200 may be shorter, however quiet the machine (a credit above the real hop would show here:
    an uncapped one measured on a loaded machine gave a median of 159 us)."""
    baud = 1_000_000
    with Emulator(ids=[1], baud=baud, realtime=True) as emu:
        times = _round_trips(emu, baud, 200)
        timing = emu.timing()
    assert 0.0 < timing.pty_hop_in_s <= PTY_HOP_CAP_S and 0.0 < timing.pty_hop_out_s <= PTY_HOP_CAP_S
    assert min(times) >= packet_time_s(16, baud), min(times)


@pytest.mark.wallclock
def test_adapter_latency_delays_every_status():
    latency = 0.02  # 20 ms: far above a pty's and a loaded machine's own delays
    with Emulator(ids=[1], realtime=True, latency_s=latency) as emu:
        times = _round_trips(emu, 1_000_000, 5)
    assert min(times) >= latency + packet_time_s(16, 1_000_000)
    with Emulator(ids=[1], realtime=True) as emu:
        quick = _round_trips(emu, 1_000_000, 5)
    assert min(quick) < latency  # the same reads without the latency model


@pytest.mark.parametrize("bad", [-0.001, 0.3, float("nan")])
def test_latency_is_checked(bad):
    with pytest.raises(ParameterError, match="latency_s"):
        Emulator(ids=[1], latency_s=bad)


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--latency-ms", "-1"], "--latency-ms"),
        (["--latency-ms", "inf"], "--latency-ms"),
        (["--latency-ms", "2", "--adapter", "ftdi"], "--adapter ftdi"),
        (["--poll-ms", "-1"], "--poll-ms"),
        (["--poll-ms", "nan"], "--poll-ms"),
    ],
)
def test_emulate_refuses_bad_latency(capsys, argv, needle):
    from hexcpg.cli import main

    assert main(["emulate", "--duration", "1", *argv]) == 2  # refused before the emulator starts
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]
