"""`hexcpg scan` (issue 25) on a scrambled emulator (18 servos at unknown IDs 0-30 and rates,
one factory-fresh; ``hexcpg emulate --scramble``, real time: a byte costs its wire time), one protocol, all 8 standard
rates, IDs 0-30, at the CLI's default 8 ms latency; against dynamixel-sdk's own defaults in the
same run: its stock PortHandler (its 16 ms latency allowance) and PacketHandler's ping per ID
(Protocol 1.0) or broadcastPing (2.0, its wait sized for 253 IDs), at the rates its port can set
(not 400k, 250k, 200k or 4.5M). Goal: every servo found right, within 10 s."""

from __future__ import annotations

import json
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

NAME = "scan"
LIBRARIES = ("dynamixel-sdk", "pyserial")
ROBOTS = {1.0: "phantomx-ax12a", 2.0: "xl430-hexapod"}
SEED = 3
LATENCY_MS = 8.0  # hexcpg scan's default
GOAL_S = 10.0


@contextmanager
def _emulator(name: str):
    """``hexcpg emulate --scramble`` in a process of its own (as the CLI runs it; in this process
    the SDK's reply loop would share a GIL with it): (device, {(bus ID, bps)} of the truth)."""
    with tempfile.TemporaryDirectory() as tmp:
        truth = Path(tmp) / "truth.json"
        argv = ["emulate", "--robot", name, "--scramble", str(SEED), "--truth", str(truth), "--duration", "600"]
        p = subprocess.Popen(
            [sys.executable, "-m", "hexcpg.cli", *argv], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True
        )
        try:
            device = (p.stdout.readline() if p.stdout else "").strip()
            joints = json.loads(truth.read_text())["joints"]
            yield device, {(j["bus_id"], j["baud_bps"]) for j in joints}
        finally:
            p.send_signal(signal.SIGINT)
            p.wait(timeout=30)


def _sdk_scan(device: str, protocol: float) -> tuple[float, set]:
    """The SDK's stock way: its PortHandler's timeouts, ping per ID or broadcastPing."""
    import dynamixel_sdk as sdk

    from hexcpg.hardware.bauds import protocol_bauds

    port, ph, found = sdk.PortHandler(device), sdk.PacketHandler(protocol), set()
    port.openPort()
    t0 = time.monotonic()
    try:
        for baud in protocol_bauds(protocol):
            if not port.setBaudRate(baud):  # the SDK's port refuses the rate: not scanned
                continue
            if protocol == 2.0:
                data, _ = ph.broadcastPing(port)
                found |= {(int(i), baud) for i in data if int(i) <= 30}
                continue
            for sid in range(31):
                _, result, _ = ph.ping(port, sid)
                if result == sdk.COMM_SUCCESS:
                    found.add((sid, baud))
    finally:
        port.closePort()
    return time.monotonic() - t0, found


def _hexcpg_scan(device: str, protocol: float) -> tuple[float, set, float]:
    from hexcpg.hardware.scan import plan_scan, scan

    plan = plan_scan([protocol], latency_ms=LATENCY_MS)
    res = scan(device, plan)
    return res.elapsed_s, {(s.id, s.baud_bps) for s in res.servos}, plan.bound_s


def run(quick: bool) -> dict:
    rounds = 1 if quick else 3
    out = {}
    for protocol, name in ROBOTS.items():
        ours, sdk_s, ours_right, sdk_found, bound = [], [], True, 0, 0.0
        with _emulator(name) as (device, truth):
            for _ in range(rounds):  # interleaved: ours, then the SDK's, each round
                t, got, bound = _hexcpg_scan(device, protocol)
                ours.append(t)
                ours_right = ours_right and got == truth
                t, got = _sdk_scan(device, protocol)
                sdk_s.append(t)
                sdk_found = len(got & truth)
        out[f"{protocol:.1f}"] = {
            "robot": name,
            "servos": len(truth),
            "hexcpg_s": statistics.median(ours),
            "hexcpg_range_s": [min(ours), max(ours)],
            "hexcpg_all_right": ours_right,
            "bound_s": bound,
            "sdk_s": statistics.median(sdk_s),
            "sdk_range_s": [min(sdk_s), max(sdk_s)],
            "sdk_found": sdk_found,
            "rounds": rounds,
        }
    return out


def rows(r: dict) -> list[tuple[str, str, str, str, str]]:
    out = []
    for protocol, x in r.items():
        lo, hi = x["hexcpg_range_s"]
        out.append(
            (
                f"`hexcpg scan`, Protocol {protocol}: a scrambled {x['servos']} x {x['robot']} bus, all 8 rates, "
                f"IDs 0-30, 8 ms latency (median of {x['rounds']}, real-time emulator)",
                f"{x['hexcpg_s']:.1f} s ({lo:.1f}-{hi:.1f}); {'every' if x['hexcpg_all_right'] else 'NOT every'} "
                f"servo right; bound {x['bound_s']:.1f} s with nothing answering",
                f"dynamixel-sdk's defaults at the rates its port sets: {x['sdk_s']:.1f} s, "
                f"{x['sdk_found']}/{x['servos']} found",
                f"{x['sdk_s'] / x['hexcpg_s']:.1f}x",
                f"every servo within {GOAL_S:g} s (issue 25)",
            )
        )
    return out
