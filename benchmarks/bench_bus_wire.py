"""The servo bus on the wall clock: hexcpg's driver, pypot's DxlIO and the raw dynamixel-sdk calls
on one emulated bus (``hexcpg emulate``, its own process, paced to the wall clock), taking turns.

Per tick, every client writes the 24 goals (one SYNC_WRITE) and reads six joint-1 loads and four
positions (the traffic of the issue's comparison: 240 bytes, ten READs). hexcpg also runs two of
its traffic plans: "all" (joint 1's position and load in one READ for the six legs, and four
positions: the same loads, six more positions, 24 more bytes) and "swing" (the legs whose touch
matters, a tripod's three in swing, and one position: 156 bytes, four READs; the stance legs'
loads are not read). Three buses: 1 Mbps with 0 and 1 ms of adapter latency, and the 230400 bps
Bluetooth link. The wire's limit of each traffic comes from its packet sizes
(:class:`hexcpg.hardware.plan.BusModel`). Rates are the median tick of each round, and the median
of the rounds, the clients taking turns in each round (a different one first each round). The
emulator's own reply time is measured first: raw READ round trips (write, select, read) against
their wire time.

pypot is in the ``bench`` extra (``pip install -e ".[bench]"``); without it its rows say so.

Protocol 2.0 (:func:`run_protocol2`): the 18 XL430-W250s of ``xl430-hexapod`` on
``hexcpg emulate --robot xl430-hexapod``; per tick one SYNC_WRITE of the 18 goals and one SYNC_READ
of every servo's load, velocity and position (10 bytes each), by hexcpg's DynamixelBus and by the
raw SDK's GroupSyncWrite/GroupSyncRead taking turns, against the wire's limit from the packet sizes
(:class:`hexcpg.hardware.plan2.SyncReadPlan`); at 1 Mbps (0 and 1 ms adapter latency) and at
4 Mbps, the fastest rate the SDK's port and the X-series have in common (the AX-12A's is 1 Mbps).
"""

from __future__ import annotations

import json
import math
import os
import select
import statistics
import subprocess
import sys
import time
from functools import partial

import numpy as np

NAME = "bus_wire"
BUSES = ((1_000_000, 0.0), (1_000_000, 1.0), (230400, 0.0))  # (bps, adapter latency ms)
ROUNDS, ROUND_S = 5, 1.0
POSITIONS = 4
GOAL_EMULATOR_RATIO = 1.2  # issue 16: median reply <= 1.2 x its wire time
GOAL_PROCESSING_SHARE = 0.2  # the emulator's own work < 20 % of a READ's wire time
GOAL_WIRE_SHARE = 0.9  # hexcpg >= 0.9 of the wire's limit for its traffic
GOAL_VS_PYPOT = 1.5
POLL_MS = 2.0  # `emulate --poll-ms` of the polling emulator's row: longer than a client's gap between requests
TRIPOD = ([0, 2, 4], [1, 3, 5])  # L1 L3 R2 and L2 R3 R1 (leg order L1 L2 L3 R3 R2 R1): a tripod's halves
HEXCPG = {"hexcpg_same": "same", "hexcpg_all": "all", "hexcpg_swing": "swing"}


def _emulator(baud: int, latency_ms: float, poll_ms: float = 0.0) -> tuple[subprocess.Popen, str]:
    argv = [sys.executable, "-m", "hexcpg.cli", "emulate", "--json", "--baud", str(baud)]
    argv += ["--latency-ms", f"{latency_ms:g}", "--duration", "600", "--poll-ms", f"{poll_ms:g}"]
    if baud != 1_000_000:
        argv.append("--relayed")
    emu = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert emu.stdout is not None
    device = emu.stdout.readline().strip()
    if not device.startswith("/dev/"):
        raise RuntimeError(f"hexcpg emulate did not start: {emu.communicate(timeout=5)[1]}")
    return emu, device


def _stop(emu: subprocess.Popen) -> dict:
    emu.terminate()
    out = emu.communicate(timeout=20)[0].strip().splitlines()
    return json.loads(out[-1]) if out else {}


def _emulator_reply(device: str, baud: int, n: int) -> dict:
    """Raw READ round trips on the wall clock (no library): the emulator's reply time, the probe
    taking turns between waiting in ``select`` (the figure judged; it has the probe's own wake-up
    in it) and polling the port as the SDK does (no wake-up of the probe's, but on a machine
    without a free core the polling takes the emulator's)."""
    import serial

    from hexcpg.hardware import protocol1 as p1
    from hexcpg.hardware.wire_time import packet_time_s

    with serial.Serial(device, baud, timeout=0) as ser:
        fd = ser.fileno()
        packet = p1.read_packet(1, 36, 2)
        times: dict[str, list[float]] = {"select": [], "poll": []}
        for k in range(2 * n):
            how = "poll" if k % 2 else "select"
            t0 = time.perf_counter()
            os.write(fd, packet)
            got = b""
            while len(got) < 8 and time.perf_counter() - t0 < 0.5:
                if how == "poll" or select.select([fd], [], [], 0.5)[0]:
                    got += os.read(fd, 64)
            times[how].append(time.perf_counter() - t0)
    wire = packet_time_s(16, baud)  # the READ (8 bytes) and its status (8)
    med = {how: statistics.median(t[n // 10 :]) for how, t in times.items()}
    return {
        "median_ms": med["select"] * 1e3,
        "ratio": med["select"] / wire,
        "poll_median_ms": med["poll"] * 1e3,
        "poll_ratio": med["poll"] / wire,
        "wire_ms": wire * 1e3,
        "n": n,
    }


_ECHO = """
import os, select, sys
fd = int(sys.argv[1])
os.set_blocking(fd, False)
while True:
    select.select([fd], [], [])
    data = os.read(fd, 4096)
    if data == b"q":
        break
    os.write(fd, data)
"""


def _pty_floor(n: int) -> dict:
    """The host's own cost of one transaction: an 8-byte packet through a pty to a process that
    sends it straight back (no timing model, no servo, no parsing; the sender polls, as the
    fastest client does), the median round trip, and what is left of it once the emulator's
    credit for the pty's hops (2 x ``PTY_HOP_CAP_S``) is taken off: no client on this host can
    see a READ sooner than its wire time plus that."""
    import tty

    from hexcpg.hardware.emulator import PTY_HOP_CAP_S

    master, slave = os.openpty()
    tty.setraw(master)
    tty.setraw(slave)
    echo = subprocess.Popen([sys.executable, "-c", _ECHO, str(master)], pass_fds=(master,))
    try:
        os.set_blocking(slave, False)
        times = []
        for _ in range(n):
            t0 = time.perf_counter()
            os.write(slave, b"\xff\xff\x01\x04\x02\x24\x02\xd2")
            got = 0
            while got < 8 and time.perf_counter() - t0 < 0.5:
                try:
                    got += len(os.read(slave, 64))
                except BlockingIOError:
                    pass
            times.append(time.perf_counter() - t0)
        os.write(slave, b"q")
        echo.wait(timeout=10)
    finally:
        if echo.poll() is None:
            echo.kill()
        os.close(master)
        os.close(slave)
    rtt = statistics.median(times[n // 10 :])
    return {"rtt_us": rtt * 1e6, "uncredited_us": (rtt - 2 * PTY_HOP_CAP_S) * 1e6, "n": n}


class _Hexcpg:
    """hexcpg's driver: ``traffic`` "same" (the issue's packets), "all" (its plan with the six
    touch reads: joint 1's position and load in one READ) or "swing" (its plan with the legs
    whose touch matters: a tripod's three swing legs, the halves in turn, and one position)."""

    def __init__(self, device, robot, baud, traffic: str):
        from hexcpg.hardware.driver import DynamixelBus

        self.bus = DynamixelBus(device, robot, baud=baud, latency_ms=60.0)
        self.q = np.tile(robot.standing_q, (6, 1))
        self.traffic, self.k = traffic, 0
        self.rest = [(i, j) for i in range(6) for j in range(1, 4)]
        self.pairs = [(i, j) for i in range(6) for j in range(4)]

    def tick(self):
        self.bus.write_goals(self.q)
        if self.traffic == "all":
            self.bus.read_state(list(range(6)), [self.rest[(self.k + m) % 18] for m in range(POSITIONS)])
        elif self.traffic == "swing":
            self.bus.read_state(TRIPOD[self.k % 2], [self.pairs[self.k % 24]])
        else:
            self.bus.read_loads(0)
            self.bus.read_positions([self.pairs[(self.k + m) % 24] for m in range(POSITIONS)])
        self.k += POSITIONS if self.traffic != "swing" else 1

    def close(self):
        self.bus.close()


class _Sdk:
    """The floor: ROBOTIS's own calls, no conversion, no checks beyond the SDK's."""

    def __init__(self, device, robot, baud):
        import dynamixel_sdk as sdk

        self.sdk, self.port = sdk, sdk.PortHandler(device)
        if not (self.port.openPort() and self.port.setBaudRate(baud)):
            raise RuntimeError("the SDK cannot open the port")
        self.ph = sdk.PacketHandler(1.0)
        self.ids = [int(v) for v in robot.servo_id.ravel()]
        self.j1 = [int(v) for v in robot.servo_id[:, 0]]
        self.goal = sdk.GroupSyncWrite(self.port, self.ph, 30, 2)
        self.k = 0

    def tick(self):
        self.goal.clearParam()
        for sid in self.ids:
            self.goal.addParam(sid, [0x00, 0x02])
        self.goal.txPacket()
        for sid in self.j1:
            self.ph.read2ByteTxRx(self.port, sid, 40)
        for m in range(POSITIONS):
            self.ph.read2ByteTxRx(self.port, self.ids[(self.k + m) % 24], 36)
        self.k += POSITIONS

    def close(self):
        self.port.closePort()


class _Pypot:
    def __init__(self, device, robot, baud):
        from pypot.dynamixel import DxlIO

        self.io = DxlIO(device, baudrate=baud)
        self.ids = [int(v) for v in robot.servo_id.ravel()]
        self.j1 = [int(v) for v in robot.servo_id[:, 0]]
        self.goal = {sid: 0.0 for sid in self.ids}
        self.k = 0

    def tick(self):
        self.io.set_goal_position(self.goal)
        self.io.get_present_load(self.j1)
        self.io.get_present_position([self.ids[(self.k + m) % 24] for m in range(POSITIONS)])
        self.k += POSITIONS

    def close(self):
        self.io.close()


def _rate(client, seconds: float) -> float:
    """Median ticks per second of a client running back to back for ``seconds``."""
    for _ in range(3):
        client.tick()  # warm up
    starts = []
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        starts.append(time.perf_counter())
        client.tick()
    starts.append(time.perf_counter())
    return 1.0 / float(np.median(np.diff(starts)))


def _robot_loop(device: str, robot, baud: int, seconds: float) -> dict:
    """The default robot (100 Hz, the controller, touch on all six legs) through the one loop
    on the wall clock: the plan fitted at bring-up, the rate achieved, the overruns."""
    import contextlib
    import io

    from hexcpg.hardware.backend import DynamixelBackend
    from hexcpg.hardware.driver import DynamixelBus
    from hexcpg.io.loop import run as run_loop
    from hexcpg.locomotion.config import WalkConfig
    from hexcpg.locomotion.controller import Controller

    controller = Controller(WalkConfig(), robot)
    bus = DynamixelBus(device, robot, baud=baud)
    # the clients above left the servos answering READs only; bring-up expects the factory
    # level (its handling of any level is issue 11's), so put it back first
    for sid in robot.servo_id.ravel():
        bus._write_tx_only(int(sid), "status_return_level", 2)
    said = io.StringIO()
    try:
        backend = DynamixelBackend(bus, robot, controller.dt)
        with contextlib.redirect_stderr(said):
            rep = run_loop(backend, controller, seconds)
        timing = bus.timing()
    finally:
        bus.close()
    return {
        "rate_hz": 1.0 / controller.dt,
        "achieved_hz": rep.achieved_hz,
        "overruns": rep.overruns,
        "ticks": rep.ticks,
        "touch": backend.plan.touch,
        "positions_per_tick": backend.plan.positions,
        "planned_tick_ms": backend.plan.tick_s * 1e3,
        "bus_tick_median_ms": timing.tick_median_s * 1e3,
        "bus_tick_p90_ms": timing.tick_p90_s * 1e3,
        "said_on_stderr": said.getvalue().strip(),
        "reason": rep.reason,
    }


def _pypot_status() -> str | None:
    try:
        import pypot.dynamixel  # noqa: F401
    except Exception as exc:  # any import failure is what the report must say
        return f"pypot does not import: {type(exc).__name__}: {exc}"
    return None


def _round(makers: dict, round_s: float, rates: dict, failed: dict) -> None:
    """One round: each client in turn for ``round_s``. A client whose library raises (pypot
    gives up on a status after 50 ms, which a stall of a loaded machine can cause) scores NaN
    for the round, and the error is kept in the results."""
    for name, make in makers.items():
        client = make()
        try:
            rates[name].append(_rate(client, round_s))
        except Exception as exc:  # pypot's and the SDK's own errors: recorded, not hidden
            rates[name].append(float("nan"))
            failed.setdefault(name, []).append(f"{type(exc).__name__}: {exc}")
        finally:
            client.close()


def _polling_reply(robot, n: int) -> dict:
    """The emulator's reply at 1 Mbps with ``emulate --poll-ms``: polling the pty after each
    status instead of sleeping, so that its own wake-up leaves the reply (a core to spare)."""
    from hexcpg.hardware.driver import DynamixelBus

    emu, device = _emulator(1_000_000, 0.0, POLL_MS)
    try:
        setup = DynamixelBus(device, robot, latency_ms=60.0)
        try:
            setup.ping_all()
            setup.configure()
        finally:
            setup.close()
        reply = _emulator_reply(device, 1_000_000, n)
    finally:
        stats = _stop(emu)
    reply["processing_median_ms"] = (stats.get("timing", {}).get("processing_median_s") or float("nan")) * 1e3
    reply["poll_ms"] = POLL_MS
    return reply


def _traffic(model) -> dict:
    """The wire's limit and bytes of each client's traffic, from packet sizes."""
    from hexcpg.hardware.plan import TrafficPlan

    same_s = model.write_s(80) + 6 * model.read_s(2) + POSITIONS * model.read_s(2)
    plans = {"all": TrafficPlan(model, "all", POSITIONS), "swing": TrafficPlan(model, "swing", 1)}
    out = {"same": {"wire_limit_hz": 1.0 / same_s, "bytes": 80 + 10 * 16, "reads": 10}}
    for k, plan in plans.items():
        out[k] = {"wire_limit_hz": plan.max_rate_hz, "bytes": plan.bytes_per_tick, "reads": plan.touch_reads + 1}
    out["all"]["reads"] = 6 + POSITIONS
    return out


def run(quick: bool) -> dict:
    from hexcpg.hardware.driver import DynamixelBus
    from hexcpg.hardware.plan import BusModel
    from hexcpg.robot import load_robot

    robot = load_robot()
    rounds, round_s = (1, 0.5) if quick else (ROUNDS, ROUND_S)
    pypot_missing = _pypot_status()
    out: dict = {"rounds": rounds, "round_s": round_s, "positions": POSITIONS, "pypot": pypot_missing or "5.0.2"}
    out["load_average_before"] = os.getloadavg()[0]
    out["pty_floor"] = floor = _pty_floor(300 if quick else 3000)
    out["emulator_polling"] = _polling_reply(robot, 300 if quick else 3000)
    for baud, latency_ms in BUSES:
        model = BusModel(baud, latency_ms * 1e-3)
        traffic = _traffic(model)
        res: dict = {"baud": baud, "latency_ms": latency_ms, "traffic": traffic}
        emu, device = _emulator(baud, latency_ms)
        try:
            setup = DynamixelBus(device, robot, baud=baud, latency_ms=60.0)
            try:
                setup.ping_all()
                setup.configure()  # return delay 0, status on READ only: the same bus for every client
            finally:
                setup.close()
            if baud == 1_000_000 and latency_ms == 0.0:
                res["emulator_reply"] = _emulator_reply(device, baud, 300 if quick else 3000)
            makers = {name: partial(_Hexcpg, device, robot, baud, t) for name, t in HEXCPG.items()}
            makers["sdk"] = partial(_Sdk, device, robot, baud)
            if pypot_missing is None:
                makers["pypot"] = partial(_Pypot, device, robot, baud)
            rates: dict[str, list[float]] = {k: [] for k in makers}
            failed: dict[str, list[str]] = {}
            names = list(makers)
            for r in range(rounds):  # each client first in turn
                _round(
                    {n: makers[n] for n in names[r % len(names) :] + names[: r % len(names)]}, round_s, rates, failed
                )
            res["rates_hz"], res["failed"] = rates, failed
            res["median_hz"] = {
                k: float(np.nanmedian(v)) if np.isfinite(v).any() else math.nan for k, v in rates.items()
            }
            res["best_hz"] = {k: float(np.nanmax(v)) if np.isfinite(v).any() else math.nan for k, v in rates.items()}
            if latency_ms == 1.0:
                res["robot_100hz"] = _robot_loop(device, robot, baud, 1.0 if quick else 4.0)
        finally:
            stats = _stop(emu)
        timing = stats.get("timing", {})
        res["emulator_processing_median_ms"] = (timing.get("processing_median_s") or float("nan")) * 1e3
        res["emulator_pty_hop_us"] = [(timing.get(k) or 0.0) * 1e6 for k in ("pty_hop_in_s", "pty_hop_out_s")]
        res["emulator_read_wire_ms"] = model.write_s(16) * 1e3
        med = res["median_hz"]
        res["share_of_wire"] = {t: med[n] / traffic[t]["wire_limit_hz"] for n, t in HEXCPG.items()}
        # the best any client can do on this host: the wire plus the host's floor a READ
        res["host_ceiling_hz"] = ceiling = {
            t: 1.0 / (1.0 / v["wire_limit_hz"] + v["reads"] * floor["uncredited_us"] * 1e-6) for t, v in traffic.items()
        }
        res["share_of_host_ceiling"] = {t: med[n] / ceiling[t] for n, t in HEXCPG.items()}
        if "pypot" in med:
            res["over_pypot"] = {t: med[n] / med["pypot"] for n, t in HEXCPG.items()}
            res["bytes_pypot_over_swing"] = traffic["same"]["bytes"] / traffic["swing"]["bytes"]
        res["over_sdk"] = {t: med[n] / med["sdk"] for n, t in HEXCPG.items()}
        out[f"{baud}_{latency_ms:g}ms"] = res
    out["protocol2"] = run_protocol2(quick)
    out["load_average_after"] = os.getloadavg()[0]
    return out


def _buses(result: dict):
    return [(k, v) for k, v in result.items() if isinstance(v, dict) and "median_hz" in v]


def _met(ok: bool) -> str:
    return " (met)" if ok else " (not met)"


def rows(result: dict) -> list[tuple[str, str, str, str, str]]:
    out = []
    if "pty_floor" in result:
        f = result["pty_floor"]
        out.append(
            (
                f"the host's floor: an 8-byte packet through a pty to a process that sends it straight back "
                f"({f['n']} round trips; no servo, no timing model)",
                f"{f['rtt_us']:.0f} us median; {f['uncredited_us']:.0f} us once the emulator's credit for the "
                "pty's two hops is taken off",
                "0 (a wire)",
                "-",
                "what every READ on this host costs beyond its wire time, at least",
            )
        )
    if "emulator_polling" in result:
        e = result["emulator_polling"]
        out.append(
            (
                f"the emulator's reply with `emulate --poll-ms {e['poll_ms']:g}` (it polls the pty after each "
                f"status instead of sleeping), 1 Mbps, 0 ms: raw 2-byte READ round trips ({e['n']} waiting in "
                "select, as many polling the port)",
                f"{e['median_ms'] * 1e3:.0f} us median (polling: {e['poll_median_ms'] * 1e3:.0f} us, "
                f"{e['poll_ratio']:.2f}x); processing {e['processing_median_ms'] * 1e3:.0f} us",
                f"the READ and its status on the wire: {e['wire_ms'] * 1e3:.0f} us",
                f"{e['ratio']:.2f}",
                f"<= {GOAL_EMULATOR_RATIO:g} (needs a core to spare)",
            )
        )
    for _key, r in _buses(result):
        m, tr, share = r["median_hz"], r["traffic"], r["share_of_wire"]
        where = f"{r['baud'] / 1e6:g} Mbps" if r["baud"] >= 1e6 else f"{r['baud']} bps"
        where += f", {r['latency_ms']:g} ms adapter latency"
        if "emulator_reply" in r:
            e = r["emulator_reply"]
            out.append(
                (
                    f"the emulator's reply on the wall clock, {where}: a raw 2-byte READ round trip "
                    f"(write, select, read; {e['n']} of them, taking turns with as many polling the port as the "
                    "SDK does) and the emulator's own processing per status",
                    f"{e['median_ms'] * 1e3:.0f} us median (polling: {e['poll_median_ms'] * 1e3:.0f} us, "
                    f"{e['poll_ratio']:.2f}x); processing "
                    f"{r['emulator_processing_median_ms'] * 1e3:.0f} us = "
                    f"{r['emulator_processing_median_ms'] / r['emulator_read_wire_ms'] * 100:.0f} % of the READ's "
                    "wire time; pty hop counted as wire "
                    + " and ".join(f"{h:.0f}" for h in r.get("emulator_pty_hop_us", []))
                    + " us",
                    f"the READ and its status on the wire: {e['wire_ms'] * 1e3:.0f} us",
                    f"{e['ratio']:.2f}",
                    f"<= {GOAL_EMULATOR_RATIO:g}{_met(e['ratio'] <= GOAL_EMULATOR_RATIO)}; processing < "
                    f"{GOAL_PROCESSING_SHARE:.0%}"
                    + _met(r["emulator_processing_median_ms"] / r["emulator_read_wire_ms"] < GOAL_PROCESSING_SHARE),
                )
            )
        pypot = f"pypot DxlIO {m['pypot']:.0f} Hz" if "pypot" in m else f"pypot: {result.get('pypot')}"
        vs = r.get("over_pypot", {})
        out.append(
            (
                f"servo bus on the wall clock, {where}, the issue's traffic: per tick one 24-goal SYNC_WRITE, "
                f"six joint-1 load READs and {result['positions']} position READs ({tr['same']['bytes']} bytes), "
                "each client in turn on one `hexcpg emulate`",
                f"hexcpg {m['hexcpg_same']:.0f} Hz = {share['same']:.2f} of the wire's "
                f"{tr['same']['wire_limit_hz']:.0f} Hz"
                + (
                    f" ({r['share_of_host_ceiling']['same']:.2f} of the {r['host_ceiling_hz']['same']:.0f} Hz "
                    "the host's floor leaves)"
                    if "host_ceiling_hz" in r
                    else ""
                ),
                f"{pypot}; raw dynamixel-sdk {m['sdk']:.0f} Hz",
                (f"{vs['same']:.2f}x pypot, " if vs else "") + f"{r['over_sdk']['same']:.2f}x the SDK",
                f">= {GOAL_WIRE_SHARE:g} of the wire{_met(share['same'] >= GOAL_WIRE_SHARE)}; "
                f">= {GOAL_VS_PYPOT:g}x pypot{_met(bool(vs) and vs['same'] >= GOAL_VS_PYPOT)}",
            )
        )
        out.append(
            (
                f"hexcpg's traffic plans, {where}: all six legs' touch (joint 1's position and load in one READ) "
                f"and {result['positions']} positions ({tr['all']['bytes']} bytes); the legs whose touch matters "
                f"(a tripod's 3 in swing) and 1 position ({tr['swing']['bytes']} bytes, "
                f"{tr['swing']['reads']} READs)",
                f"all: {m['hexcpg_all']:.0f} Hz = {share['all']:.2f} of {tr['all']['wire_limit_hz']:.0f} Hz; "
                f"swing: {m['hexcpg_swing']:.0f} Hz = {share['swing']:.2f} of {tr['swing']['wire_limit_hz']:.0f} Hz",
                pypot + f" on the issue's {tr['same']['bytes']} bytes",
                (f"swing {vs['swing']:.2f}x pypot, {r['bytes_pypot_over_swing']:.2f}x fewer bytes" if vs else "-"),
                f">= {GOAL_VS_PYPOT:g}x pypot by fewer bytes{_met(bool(vs) and vs['swing'] >= GOAL_VS_PYPOT)}",
            )
        )
        if "robot_100hz" in r:
            d = r["robot_100hz"]
            out.append(
                (
                    f"the default robot through the one loop, {where}: 100 Hz, the controller, the traffic "
                    "plan fitted at bring-up",
                    f"{d['achieved_hz']:.1f} Hz achieved, {d['overruns']} overruns in {d['ticks']} ticks; touch "
                    f"reads: {d['touch']}, {d['positions_per_tick']} position read(s) a tick; bus busy "
                    f"{d['bus_tick_median_ms']:.2f} ms a tick (median; p90 {d['bus_tick_p90_ms']:.2f})"
                    + (f"; it said: {d['said_on_stderr']}" if d["said_on_stderr"] else ""),
                    f"the plan's {d['planned_tick_ms']:.2f} ms a tick, the period 10 ms",
                    f"{d['achieved_hz'] / d['rate_hz']:.2f}",
                    "100 Hz with touch on all six legs, or said at bring-up"
                    + _met(d["achieved_hz"] >= 0.99 * d["rate_hz"] or bool(d["said_on_stderr"])),
                )
            )
    return out + rows_protocol2(result)


def notes(result: dict) -> str:
    return (
        "Bus rows (`bus_wire`): wall clock, the emulator in its own process; the median of "
        f"{result['rounds']} rounds of {result['round_s']:g} s (each the median tick), the clients in turn, "
        "a different one first each round; load average "
        f"{result.get('load_average_before', float('nan')):.1f} before, "
        f"{result.get('load_average_after', float('nan')):.1f} after. The host's own "
        "delay per transaction (a pty hop each way, two process wake-ups) is in every client's figure."
    )


# --- Protocol 2.0: Sync Read ---------------------------------------------------------------
P2_ROBOT = "xl430-hexapod"
P2_BUSES = ((1_000_000, 0.0), (1_000_000, 1.0), (4_000_000, 0.0))  # (bps, adapter latency ms)


class _Hexcpg2:
    """hexcpg's Protocol 2.0 tick: the goals by SYNC_WRITE, every servo's feedback by one SYNC_READ."""

    def __init__(self, device, robot, baud):
        from hexcpg.hardware.driver import DynamixelBus

        self.bus = DynamixelBus(device, robot, baud=baud, latency_ms=60.0)
        self.q = np.tile(robot.standing_q, (6, 1))
        self.rest = [(i, j) for i in range(6) for j in range(1, robot.n_joints)]

    def tick(self):
        self.bus.write_goals(self.q)
        self.bus.read_state(list(range(6)), self.rest)

    def close(self):
        self.bus.close()


class _Sdk2:
    """The floor: ROBOTIS's GroupSyncWrite and GroupSyncRead, the same packets, no conversion."""

    def __init__(self, device, robot, baud):
        import dynamixel_sdk as sdk

        from hexcpg.servo_units import ServoMap

        self.port = sdk.PortHandler(device)
        if not (self.port.openPort() and self.port.setBaudRate(baud)):
            raise RuntimeError("the SDK cannot open the port")
        ph = sdk.PacketHandler(2.0)
        self.ids = [int(v) for v in robot.servo_id.ravel()]
        ticks = ServoMap.of(robot).to_ticks(np.tile(robot.standing_q, (6, 1))).ravel()
        self.goals = {sid: list(int(t).to_bytes(4, "little")) for sid, t in zip(self.ids, ticks)}
        self.write = sdk.GroupSyncWrite(self.port, ph, 116, 4)
        self.read = sdk.GroupSyncRead(self.port, ph, 126, 10)
        for sid in self.ids:
            self.read.addParam(sid)

    def tick(self):
        self.write.clearParam()
        for sid, goal in self.goals.items():
            self.write.addParam(sid, goal)
        self.write.txPacket()
        self.read.txRxPacket()
        for sid in self.ids:
            self.read.getData(sid, 132, 4)
            self.read.getData(sid, 126, 2)

    def close(self):
        self.port.closePort()


def _x_series_emulator(baud: int, latency_ms: float) -> tuple[subprocess.Popen, str]:
    argv = [sys.executable, "-m", "hexcpg.cli", "emulate", "--json", "--robot", P2_ROBOT, "--baud", str(baud)]
    argv += ["--latency-ms", f"{latency_ms:g}", "--duration", "600"]
    emu = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert emu.stdout is not None
    device = emu.stdout.readline().strip()
    if not device.startswith("/dev/"):
        raise RuntimeError(f"hexcpg emulate did not start: {emu.communicate(timeout=5)[1]}")
    return emu, device


def run_protocol2(quick: bool) -> dict:
    """The X-series robot's loop rate with Sync Read against the wire's limit (issue 12)."""
    from hexcpg.hardware.driver import DynamixelBus
    from hexcpg.hardware.plan import BusModel
    from hexcpg.hardware.plan2 import plan_for
    from hexcpg.shipped_robots import resolve_robot

    robot = resolve_robot(P2_ROBOT)
    rounds, round_s = (1, 0.5) if quick else (ROUNDS, ROUND_S)
    out: dict = {"robot": P2_ROBOT, "servos": int(robot.servo_id.size), "rounds": rounds, "round_s": round_s}
    for baud, latency_ms in P2_BUSES:
        plan = plan_for(robot, BusModel(baud, latency_ms * 1e-3))
        res: dict = {"baud": baud, "latency_ms": latency_ms, "wire_limit_hz": plan.max_rate_hz}
        res["bytes_per_tick"] = plan.bytes_per_tick
        emu, device = _x_series_emulator(baud, latency_ms)
        try:
            setup = DynamixelBus(device, robot, baud=baud, latency_ms=60.0)
            try:
                setup.ping_all()
                setup.configure()  # return delay 0, status on READ only
            finally:
                setup.close()
            makers = {"hexcpg": partial(_Hexcpg2, device, robot, baud), "sdk": partial(_Sdk2, device, robot, baud)}
            rates: dict[str, list[float]] = {k: [] for k in makers}
            names = list(makers)
            for r in range(rounds):
                for name in names[r % len(names) :] + names[: r % len(names)]:
                    client = makers[name]()
                    try:
                        rates[name].append(_rate(client, round_s))
                    finally:
                        client.close()
        finally:
            _stop(emu)
        res["rates_hz"] = rates
        res["p2_best_hz"] = best = {k: max(v) for k, v in rates.items()}
        res["hexcpg_share_of_wire"] = best["hexcpg"] / plan.max_rate_hz
        res["hexcpg_over_sdk"] = best["hexcpg"] / best["sdk"]
        out[f"{baud}_{latency_ms:g}ms"] = res
    return out


def rows_protocol2(result: dict) -> list[tuple[str, str, str, str, str]]:
    p2 = result.get("protocol2")
    if not isinstance(p2, dict):
        return []
    out = []
    for r in (v for v in p2.values() if isinstance(v, dict) and "rates_hz" in v):
        h, s = r["rates_hz"]["hexcpg"], r["rates_hz"]["sdk"]
        mh, ms = statistics.median(h), statistics.median(s)
        share = mh / r["wire_limit_hz"]
        where = f"{r['baud'] / 1e6:g} Mbps, {r['latency_ms']:g} ms adapter latency"
        out.append(
            (
                f"Protocol 2.0 bus on the wall clock, {where}: {p2['servos']} XL430-W250s ({p2['robot']}), per tick "
                f"one SYNC_WRITE of the goals and one SYNC_READ of every servo's load, velocity and position "
                f"({r['bytes_per_tick']} bytes), each client in turn on one `hexcpg emulate --robot {p2['robot']}`, "
                f"median of {len(h)} rounds (range)",
                f"hexcpg {mh:.0f} Hz ({min(h):.0f}-{max(h):.0f}) = {share:.3f} of the wire's "
                f"{r['wire_limit_hz']:.0f} Hz (every position and load every tick)",
                f"raw dynamixel-sdk GroupSyncWrite + GroupSyncRead {ms:.0f} Hz ({min(s):.0f}-{max(s):.0f})",
                f"{mh / ms:.2f}x the SDK",
                f">= {GOAL_WIRE_SHARE:g} of the wire" + _met(share >= GOAL_WIRE_SHARE),
            )
        )
    return out
