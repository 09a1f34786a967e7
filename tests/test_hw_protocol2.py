"""Protocol 2.0 on the emulator, through the real dynamixel-sdk and hexcpg's driver (issue 12)."""

import dynamixel_sdk as sdk
import numpy as np
import pytest
from sdk_helpers import PATIENT_LATENCY_MS, expect_silence

from hexcpg.errors import ParameterError
from hexcpg.hardware import protocol2 as p2
from hexcpg.hardware.bus_errors import OverloadError
from hexcpg.hardware.emulator import Emulator, EmulatorClock, robot_emulator
from hexcpg.legs import LEG_NAMES
from hexcpg.servos import servo_model
from hexcpg.shipped_robots import resolve_robot

# the emulator answers on its own bus clock (the SDK patient): these run in the parallel part, but for the
# few marked wallclock (a walk timed on the wall clock, or whose ticks must keep up with the emulator thread)
pytestmark = pytest.mark.usefixtures("patient_sdk")

XL430 = resolve_robot("xl430-hexapod")
MODEL = servo_model("XL430-W250")
# see tests/test_hw_runner.py: the emulator answers from a thread of this loaded process
TEST_LATENCY_MS = 60.0


def _sdk_port(emu):
    port = sdk.PortHandler(emu.device)
    assert port.openPort() and port.setBaudRate(1_000_000)
    return port


def test_the_sdk_pings_all_18_servos_and_gets_the_catalogues_model_number():
    with robot_emulator(XL430) as emu:
        port, handler = _sdk_port(emu), sdk.PacketHandler(2.0)
        try:
            answers = {int(sid): handler.ping(port, int(sid)) for sid in XL430.servo_id.ravel()}
            assert len(answers) == 18
            assert {sid: a[1:] for sid, a in answers.items()} == dict.fromkeys(answers, (sdk.COMM_SUCCESS, 0))
            assert {a[0] for a in answers.values()} == {MODEL.model_number} == {1060}
            # no servo answers an ID that is not on the bus
            with expect_silence():  # an answer that never comes: 82 ms, not 302
                assert handler.ping(port, 99)[1] == sdk.COMM_RX_TIMEOUT
        finally:
            port.closePort()


def test_a_goal_written_at_the_x_series_address_moves_the_present_position():
    goal, present, torque = (MODEL.register(n) for n in ("goal_position", "present_position", "torque_enable"))
    assert (goal.address, present.address, torque.address) == (116, 132, 64)  # e-manual, XL430-W250
    with Emulator({5: "XL430-W250"}, set_baud=True) as emu:
        port, handler = _sdk_port(emu), sdk.PacketHandler(2.0)
        try:
            start, result, error = handler.read4ByteTxRx(port, 5, present.address)
            assert (result, error) == (sdk.COMM_SUCCESS, 0) and start == MODEL.centre_tick
            assert handler.write1ByteTxRx(port, 5, torque.address, 1) == (sdk.COMM_SUCCESS, 0)
            assert handler.write4ByteTxRx(port, 5, goal.address, 3000) == (sdk.COMM_SUCCESS, 0)
            emu.idle(0.05)  # 50 ms at the no-load speed, 61 rpm: 0.32 rad = 208 ticks
            mid = handler.read4ByteTxRx(port, 5, present.address)[0]
            expected = MODEL.centre_tick + 0.05 * MODEL.no_load_speed_rad_s / MODEL.rad_per_tick
            assert mid == pytest.approx(expected, abs=3)  # bus time of the packets themselves: < 1 ms
            emu.idle(1.0)
            assert handler.read4ByteTxRx(port, 5, present.address)[0] == 3000
            # the X-series refusals: an EEPROM write with the torque on, a goal beyond the limit
            assert handler.write1ByteTxRx(port, 5, MODEL.register("return_delay_time").address, 0)[1] == 7
            assert handler.write4ByteTxRx(port, 5, goal.address, 5000)[1] == 6
        finally:
            port.closePort()


def test_sync_read_answers_in_order_and_a_missing_servo_leaves_a_gap():
    with Emulator(dict.fromkeys((1, 2, 3), "XL430-W250"), faults="missing=2", set_baud=True) as emu:
        port, handler = _sdk_port(emu), sdk.PacketHandler(2.0)
        try:
            group = sdk.GroupSyncRead(port, handler, 132, 4)
            for sid in (1, 3):
                group.addParam(sid)
            assert group.txRxPacket() == sdk.COMM_SUCCESS
            assert [group.getData(s, 132, 4) for s in (1, 3)] == [2048, 2048]
            stats = emu.stats()
            # one instruction, two statuses of 15 bytes each (11 + 4 data)
            assert stats.packets_in == 1 and stats.packets_out == 2 and stats.bytes_out == 2 * p2.status_length(4)
        finally:
            port.closePort()


def _bus(emu, robot=XL430, latency_ms=TEST_LATENCY_MS, **kw):
    from hexcpg.hardware.driver import bus_for

    return bus_for(emu.device, robot, latency_ms=latency_ms, **kw)


def test_the_driver_reads_positions_and_loads_with_one_sync_read():
    from hexcpg.hardware.codec import PROTOCOL_2

    with robot_emulator(XL430) as emu:
        bus = _bus(emu)
        try:
            assert bus.codec is PROTOCOL_2 and bus.protocol == 2.0 and bus.has_bus_watchdog
            assert set(bus.ping_all().values()) == {1060}
            bus.configure()
            sid = int(XL430.servo_id[2, 1])
            assert emu.register(sid, "return_delay_time") == 0 and emu.register(sid, "status_return_level") == 1
            bus.torque(True)
            q = np.tile(XL430.standing_q, (6, 1)) + 0.1
            ticks = bus.write_goals(q)
            bus.read_position(0, 0)  # a reply: the writes before it have been handled
            emu.idle(1.0)
            emu.reset_stats()
            loads, back = bus.read_state(list(range(6)), [(i, j) for i in range(6) for j in (1, 2)])
            assert emu.register(sid, "goal_position") == ticks[2, 1]
            assert emu.stats().packets_in == 1 and emu.stats().packets_out == 18  # one SYNC_READ, 18 statuses
            err = max(abs(back[(i, j)] - q[i, j]) for i in range(6) for j in range(3))
            assert err <= MODEL.rad_per_tick  # one tick
            assert np.all(loads == 0.0)  # the kinematic plant carries no load
            with pytest.raises(Exception, match="finite"):
                bus.write_goals(q * np.nan)
        finally:
            bus.close()


def test_a_bus_no_servo_hears_is_refused_unless_asked_for():
    # the XL430-W250 ships at 57600 bps; the bus runs 1 Mbps: a silent bus, by mistake
    with pytest.raises(ParameterError, match="XL430-W250 57600 bps.*set_baud=True"):
        Emulator({1: "XL430-W250"})
    assert Emulator({1: "XL430-W250"}, set_baud=True).register(1, "baud_rate") == 3  # 1 Mbps
    assert Emulator({1: "XL430-W250"}, baud=57600).register(1, "baud_rate") == 1  # its factory rate
    # one servo hearing is enough (a scan's bus has others elsewhere), and a caller may ask for none
    assert Emulator({1: "XL430-W250", 2: "XL430-W250"}, baud=57600).ids == (1, 2)
    for deaf in ({"deaf_ok": True}, {"line_baud": True}, {"relayed": True}):
        assert Emulator({1: "XL430-W250"}, **deaf).ids == (1,)
    with pytest.raises(ParameterError, match="AX-12A 1000000 bps"):
        Emulator(ids=[1], baud=57600)  # AX-12As at their factory 1 Mbps


# e-manual, Protocol 2.0 "Factory Reset": option -> (the ID after it, the baud-rate register after it)
FACTORY_RESETS = {0xFF: (1, 1), 0x01: (3, 1), 0x02: (3, 3)}  # baud_rate 1: 57600 (factory), 3: 1 Mbps


@pytest.mark.parametrize("option", sorted(FACTORY_RESETS))
def test_factory_reset_keeps_what_its_option_says(option):
    delay = MODEL.register("return_delay_time")
    with Emulator({3: "XL430-W250"}, set_baud=True) as emu:  # ID 3 at 1 Mbps
        port, handler = _sdk_port(emu), sdk.PacketHandler(2.0)
        try:
            assert handler.write1ByteTxRx(port, 3, delay.address, 10) == (sdk.COMM_SUCCESS, 0)
            assert handler.factoryReset(port, 3, option) == (sdk.COMM_SUCCESS, 0)  # answered as ID 3
            assert (emu.bus_id(3), emu.register(3, "baud_rate")) == FACTORY_RESETS[option]
            assert emu.register(3, "return_delay_time") == delay.initial == 250  # the rest: factory
            if option == 0x02:  # still on the bus, at its ID and rate
                assert handler.read1ByteTxRx(port, 3, delay.address) == (250, sdk.COMM_SUCCESS, 0)
            else:  # at 57600 bps now: deaf to the 1 Mbps line
                with expect_silence():
                    assert handler.ping(port, emu.bus_id(3))[1] == sdk.COMM_RX_TIMEOUT
        finally:
            port.closePort()


def test_factory_reset_with_an_option_the_e_manual_does_not_list_resets_nothing():
    with Emulator({3: "XL430-W250"}, set_baud=True) as emu:
        port, handler = _sdk_port(emu), sdk.PacketHandler(2.0)
        try:
            assert handler.factoryReset(port, 3, 0x03) == (sdk.COMM_SUCCESS, p2.ERROR_CODE["data length error"])
            assert (emu.bus_id(3), emu.register(3, "baud_rate")) == (3, 3)
        finally:
            port.closePort()


def test_an_overloaded_servo_is_raised_as_an_overload():
    with robot_emulator(XL430, faults="overload=4") as emu:
        bus = _bus(emu)
        try:
            emu.idle(0.01)  # the onset
            with pytest.raises(OverloadError, match="servo 4: overload"):
                bus.read_state([1], [])
        finally:
            bus.close()


def test_a_servo_of_another_model_stops_bring_up_naming_leg_and_joint():
    from hexcpg.hardware.backend import BringUpError, DynamixelBackend

    models = {int(s): "XL430-W250" for s in XL430.servo_id.ravel()}
    models[int(XL430.servo_id[1, 1])] = "XM430-W350"  # L2's femur
    with Emulator(models, set_baud=True) as emu:
        bus = _bus(emu)
        try:
            backend = DynamixelBackend(bus, XL430, 0.01, clock=EmulatorClock(emu))
            with pytest.raises(
                BringUpError,
                match=r"servo 5 \(L2 joint 2\) is model 1020 \(XM430-W350\), the "
                r"description names 1060 \(XL430-W250\)",
            ):
                backend.start(np.tile(XL430.standing_q, (6, 1)))
            assert emu.register(5, "torque_enable") == 0 and emu.register(1, "torque_enable") == 0  # nothing moved
        finally:
            bus.close()


# 2.5 s of walking (the move to the stand before it): a whole tripod cycle and more on the bus; the
# retry bound is 5 a second, as 25 in the 5 s walks measured before (0 on a quiet machine)
WALK_S = "2.5"


@pytest.mark.wallclock
@pytest.mark.parametrize("name", ["xl430-hexapod", "phantomx-ax12a"])
def test_three_joint_robots_walk_on_their_emulated_bus(name):
    from hexcpg.hardware.backend import DynamixelBackend
    from hexcpg.io.loop import run
    from hexcpg.locomotion.config import WalkConfig
    from hexcpg.locomotion.controller import Controller

    robot = resolve_robot(name)
    stand = np.tile(robot.standing_q, (6, 1))
    with robot_emulator(robot) as emu:
        # no failed transaction is allowed here, so the reply timeout outlasts the longest stall
        # of this process seen on CI (302 ms; at 122 ms one SYNC_READ once timed out and was retried)
        bus = _bus(emu, robot, latency_ms=PATIENT_LATENCY_MS)
        try:
            controller = Controller(WalkConfig(), robot)
            backend = DynamixelBackend(bus, robot, controller.dt, clock=EmulatorClock(emu))
            rep = run(backend, controller, 2.0, [])
            walking = backend.q_meas.copy()  # the last angles measured while walking
            bus.read_position(0, 0)  # a reply: the emulator has taken in every goal sent before it
            emu.idle(1.0)  # the servos reach the stand the stop returned to
            back = bus.read_positions()
        finally:
            bus.close()
    assert rep.reason == "completed" and rep.ending == "stand" and not rep.held
    # 2 s of bus time at 100 Hz. The bring-up's move to the stand sends its goals without waiting
    # for a reply, so the emulator can take the last ones in (1 ms of bus time each) after the
    # client has started the walk's clock (each 1.04 ms of bus time; the emulator's thread lags
    # the client by tens of ms on a loaded machine): the first tick takes them in (and may
    # overrun), and the ticks they fill have no room (measured 0-3 of 200 at load 4-5, and 6 in
    # 1 of 4 runs on a quiet but slow machine, before and after the driver's loop was shared; at
    # most 10 asked, 100 ms of lag); every later tick fits its 10 ms
    assert rep.ticks >= 190 and bus.errors == 0 and bus.stale == 0
    assert np.all(rep.tick_ms[1:] < 10.0), np.flatnonzero(rep.tick_ms >= 10.0)
    assert np.max(np.abs(walking - stand)) > 0.1  # the legs moved (strides of ~0.2-0.5 rad)
    if robot.servo_models[0] == "XL430-W250":  # the tick's bytes are the plan's, from packet sizes
        from hexcpg.hardware.plan import BusModel
        from hexcpg.hardware.plan2 import plan_for

        assert bus.timing().bytes_per_tick == pytest.approx(plan_for(robot, BusModel(1e6)).bytes_per_tick, abs=1)
    # and went back: goals out in the model's ticks, angles back in radians, within half a tick
    rad_per_tick = servo_model(robot.servo_models[0]).rad_per_tick
    err = max(abs(back[(i, j)] - stand[i, j]) for i in range(6) for j in range(robot.n_joints))
    assert err <= rad_per_tick / 2 + 1e-12


def _emulate(*args):
    import subprocess
    import sys

    emu = subprocess.Popen(
        [sys.executable, "-m", "hexcpg.cli", "emulate", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    device = emu.stdout.readline().strip()
    assert device.startswith("/dev/"), emu.stderr.read()
    return emu, device


# 2.5 s of walking (the move to the stand before it): a whole tripod cycle and more on the bus; the
# retry bound is 5 a second, as 25 in the 5 s walks measured before (0 on a quiet machine)
WALK_S = "2.5"


@pytest.mark.wallclock
@pytest.mark.parametrize("name", ["xl430-hexapod", "phantomx-ax12a"])  # Protocol 2.0 and 1.0
def test_cli_robot_walks_a_3_joint_robot_2_5_s_on_hexcpg_emulate(capsys, name):
    import json

    from hexcpg.cli import main

    emu, device = _emulate("--robot", name, "--duration", "60")
    try:
        assert main(["robot", "--robot", name, "--port", device, "--duration", WALK_S, "--json"]) == 0
        d = json.loads(capsys.readouterr().out)
    finally:
        emu.terminate()
        emu.wait(10)
    # --duration is wall time; a shared machine may overrun ticks, which leaves fewer of them.
    # The robot's reply timeout (driver.ADAPTER_LATENCY_MS, 18 ms) is the hardware's: a loaded
    # machine that stalls the emulator's process longer makes a SYNC_READ try again (comm_errors;
    # 0 on a quiet machine, 14 at load 4.5), but no read fails after its tries and nothing holds
    # (phantomx-ax12a at load 4.5: 917 ticks, 0 errors).
    assert d["reason"] == "completed" and d["ending"] == "stand" and not d["held"], d
    assert d["tolerated_reads"] == 0 and d["comm_errors"] <= 13 and 2.49 <= d["wall_s"] < 3.0, d
    assert 0 < d["ticks"] <= 250, d  # 10 s walks: 977 ticks at load 4, 739 at load 5.5 (overruns of a busy host)


def test_cli_bring_up_names_the_joint_whose_servo_is_another_model(tmp_path, capsys):
    from importlib import resources

    from hexcpg.cli import main
    from hexcpg.shipped_robots import SHIPPED_ROBOTS

    text = (resources.files("hexcpg.data") / SHIPPED_ROBOTS["phantomx-ax12a"]).read_text()
    assert 'model = "AX-12A"' in text
    other = tmp_path / "ax18.toml"
    other.write_text(text.replace('model = "AX-12A"', 'model = "AX-18A"'))
    emu, device = _emulate("--robot", "phantomx-ax12a", "--duration", "60")  # AX-12As on the bus
    try:
        assert main(["robot", "--robot", str(other), "--port", device, "--duration", "1"]) == 2
        err = capsys.readouterr().err
    finally:
        emu.terminate()
        emu.wait(10)
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "servo 1 (L1 joint 1) is model 12 (AX-12A), the description names 18 (AX-18A)" in err


def test_bus_plan_of_the_x_series_robot_is_one_sync_read_from_packet_sizes(capsys):
    import json

    from hexcpg.cli import main

    assert main(["bus-plan", "--robot", "xl430-hexapod", "--json"]) == 0
    plan = json.loads(capsys.readouterr().out)["plan"]
    # SYNC_WRITE 14 + 18 x 5, SYNC_READ 14 + 18, 18 statuses of 11 + 10 (e-manual packet layouts)
    assert plan["bytes_per_tick"] == (14 + 18 * 5) + (14 + 18) + 18 * (11 + 10) == 514
    assert plan["max_rate_hz"] == pytest.approx(1e6 / (514 * 10))
    assert main(["bus-plan", "--robot", "xl430-hexapod", "--baud", "4000000", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["plan"]["max_rate_hz"] == pytest.approx(4e6 / (514 * 10))
    assert main(["bus-plan", "--robot", "phantomx-ax12a", "--baud", "4000000"]) == 2  # the AX-12A stops at 1 Mbps
    assert "--baud" in capsys.readouterr().err


def test_corrupt_and_dropped_statuses_are_retried_and_counted():
    # 5 % of statuses corrupted and 2 % dropped (a status drawn once per fault kind, as on
    # Protocol 1.0): a SYNC_READ of 18 loses a status in ~1 of 2 tries, and asks the missing again
    with robot_emulator(XL430, faults="corrupt=0.05,drop=0.02,seed=3") as emu:
        bus = _bus(emu)
        try:
            pairs = [(i, j) for i in range(6) for j in (1, 2)]
            for _ in range(50):
                loads, q = bus.read_state(list(range(6)), pairs)
                assert len(q) == 18 and np.all(np.isfinite(loads))
        finally:
            bus.close()
        stats = emu.stats()
    assert stats.corrupted > 0 and stats.dropped > 0 and bus.errors > 0
    assert bus.errors <= stats.corrupted + stats.dropped  # each failed try is one of the planted faults


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["emulate", "--robot", "xl430-hexapod", "--baud", "230400"], "X-series bit rate"),
        (["robot", "--robot", "xl430-hexapod", "--port", "/dev/null", "--baud", "230400"], "--baud"),
    ],
)
def test_bad_protocol_2_input_is_one_line_and_exit_2(argv, message, capsys):
    from hexcpg.cli import main

    assert main([*argv, "--duration", "1"]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


@pytest.mark.parametrize("name", ["xl430-hexapod", "phantomx-ax12a", "thesis-hexapod"])
def test_the_dry_run_echoes_whole_ticks_of_each_joints_servo_model(name):
    from hexcpg.io.dryrun import DryRunBackend
    from hexcpg.servo_units import rad_to_ticks

    robot = resolve_robot(name)
    dry = DryRunBackend(robot, 0.01, paced=False)
    rng = np.random.default_rng(0)
    q = np.clip(
        np.tile(robot.standing_q, (6, 1)) + rng.uniform(-0.3, 0.3, (6, robot.n_joints)), robot.lower, robot.upper
    )
    dry.command(q)
    rad_per_tick = np.array([servo_model(m).rad_per_tick for m in robot.servo_models])
    ticks = (dry.read().q - robot.servo_zero) * robot.servo_direction / rad_per_tick
    np.testing.assert_allclose(ticks, np.rint(ticks), atol=1e-6)  # whole ticks of the model
    assert np.max(np.abs(dry.read().q - q)) <= rad_per_tick.max() / 2 + 1e-12
    # the map's ticks are the units module's, joint by joint from its catalogue model
    args = (robot.servo_zero, robot.servo_direction, robot.lower, robot.upper)
    each = [rad_to_ticks(servo_model(m), q[:, j], *(a[..., j] for a in args)) for j, m in enumerate(robot.servo_models)]
    np.testing.assert_array_equal(dry.map.to_ticks(q), np.stack(each, axis=1))


def test_a_servo_lost_mid_walk_holds_the_x_series_robot_naming_it():
    import time

    from hexcpg.hardware.backend import DynamixelBackend
    from hexcpg.io.loop import run
    from hexcpg.locomotion.config import WalkConfig
    from hexcpg.locomotion.controller import Controller

    lost = int(XL430.servo_id[4, 2])  # R2's tibia, read in every tick's SYNC_READ

    class Saboteur:
        def on_tick(self, k, obs, action):
            if k == 99:  # after one second of walking
                emu.disconnect(lost)

        def close(self):
            pass

    with robot_emulator(XL430) as emu:
        bus = _bus(emu)
        # "1 reads" is a wall-time property (a 126 ms reply timeout outlasts the 50 ms budget at the
        # first failed read): the watchdog on the wall clock, not the quiet one, on which a starved
        # first read was judged before the budget and the hold came at the second (CI, 2026-12-25)
        bus.watch_clock = time.perf_counter  # type: ignore[method-assign]
        try:
            controller = Controller(WalkConfig(), XL430)
            backend = DynamixelBackend(bus, XL430, controller.dt, clock=EmulatorClock(emu))
            rep = run(backend, controller, 3.0, [Saboteur()])
        finally:
            bus.close()
    assert rep.held and rep.ending == "hold" and rep.failed == f"servo {lost}", rep
    assert f"servo {lost} (R2 joint 3)" in rep.reason and "1 reads" in rep.reason
    # as on Protocol 1.0 (tests/test_hw_runner.py): the first failed SYNC_READ (its tries) holds,
    # its failures having lasted the watchdog's 50 ms (which the test's 60 ms reply timeout makes
    # sure of), in the tick after the cut
    assert rep.ticks == 100


@pytest.mark.wallclock
def test_a_servo_cut_mid_walk_holds_the_x_series_robot_within_100_ms_of_wall_time():
    # As tests/test_safe_stop.py's Protocol 1.0 case, with the real reply timeout: the first
    # SYNC_READ without servo sid waits 22.1 ms, its two retries (sid alone) 18.5 ms each: the
    # hold <= 10 ms until the next tick + 59 ms = 69 ms. Every cut is a measurement (issue 23:
    # no run dropped, no skip): a hold that is not the cut servo's fails, and so does a slow one,
    # with the figures.
    import json
    import statistics
    import subprocess
    import sys
    import time

    from hexcpg.hardware.backend import HOLD_BUDGET_S

    latencies, rates = [], []
    for leg in (4, 1):
        sid = int(XL430.servo_id[leg, 0])
        with robot_emulator(XL430, realtime=True) as emu:
            argv = ["robot", "--robot", "xl430-hexapod", "--port", emu.device, "--json", "--duration", "5"]
            proc = subprocess.Popen(
                [sys.executable, "-m", "hexcpg.cli", *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
            )
            end = time.monotonic() + 60
            while emu.stats().packets_in == 0:
                assert proc.poll() is None and time.monotonic() < end, proc.communicate()
                time.sleep(0.001)
            time.sleep(1.5)  # walking by then (the walk began 0.65 s after the first packet, measured)
            t_cut = time.monotonic()
            emu.disconnect(sid)
            out, err = proc.communicate(timeout=60)
        assert out.strip(), err  # a bring-up that refused (the bus too slow to watch every servo) says why
        d = json.loads(out.strip().splitlines()[-1])
        assert proc.returncode == 3 and d["held"] and d["stopped_in"] == "walk", (d, err)
        assert d["failed"] == f"servo {sid}" and f"servo {sid} ({LEG_NAMES[leg]} joint 1)" in d["reason"], (d, err)
        latencies.append(d["stop_monotonic_s"] - t_cut)
        rates.append(d["achieved_hz"])
    figures = f"hold latencies {[round(x * 1e3, 1) for x in latencies]} ms, loop rates {rates} Hz"
    assert statistics.median(latencies) < HOLD_BUDGET_S and max(latencies) < 1.25 * HOLD_BUDGET_S, figures


def test_a_return_delay_locked_by_the_torque_is_a_bring_up_refusal_naming_the_servo():
    # a robot left holding by a run that did not configure it: return delay 250 (EEPROM), torque on
    from hexcpg.hardware.backend import BringUpError, DynamixelBackend

    with robot_emulator(XL430) as emu:
        port, handler = _sdk_port(emu), sdk.PacketHandler(2.0)
        try:
            assert handler.write1ByteTxRx(port, 9, MODEL.register("torque_enable").address, 1)[1] == 0
        finally:
            port.closePort()
        bus = _bus(emu)
        try:
            backend = DynamixelBackend(bus, XL430, 0.01, clock=EmulatorClock(emu))
            with pytest.raises(BringUpError, match=r"locks its EEPROM while the torque is on \(servo 9, L3 joint 3"):
                backend.start(np.tile(XL430.standing_q, (6, 1)))
        finally:
            bus.close()


def test_a_robot_whose_servos_speak_two_protocols_is_refused_on_the_bus(tmp_path, capsys):
    from importlib import resources

    from hexcpg.cli import main
    from hexcpg.shipped_robots import SHIPPED_ROBOTS

    text = (resources.files("hexcpg.data") / SHIPPED_ROBOTS["phantomx-ax12a"]).read_text()
    mixed = tmp_path / "mixed.toml"
    mixed.write_text(text.replace('model = "AX-12A"\nprotocol = 1.0', 'model = ["AX-12A", "AX-12A", "XL430-W250"]'))
    assert resolve_robot(str(mixed)).servo_models[2] == "XL430-W250"  # a valid description
    for argv in (["emulate", "--duration", "1"], ["robot", "--port", "/dev/null", "--duration", "1"], ["bus-plan"]):
        assert main([*argv, "--robot", str(mixed)]) == 2
        err = capsys.readouterr().err
        assert "servos.model: one bus speaks one protocol" in err and len(err.strip().splitlines()) == 1, err
