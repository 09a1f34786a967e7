"""hexcpg scan and the scrambled emulator (issue 25): servos at unknown IDs and baud rates found
through the real dynamixel-sdk over the emulator's pty, which hears each servo at its own rate."""

import json
import time

import numpy as np
import pytest

from hexcpg.cli import main
from hexcpg.errors import ParameterError
from hexcpg.hardware.bauds import P1_BAUDS_BPS, P2_BAUDS_BPS, register_baud
from hexcpg.hardware.emulator import robot_emulator
from hexcpg.hardware.scan import ScanError, against, plan_scan, scan
from hexcpg.hardware.scramble import HORN_OFFSET_MAX_DEG, SCRAMBLE_MAX_ID, hand_pose, scramble
from hexcpg.servos import servo_model
from hexcpg.shipped_robots import resolve_robot

SEED = 3
# A real adapter's 8 ms (an 18 ms reply timeout), not IN_PROCESS_LATENCY_MS: the scan waits out
# that timeout at every silent ID, polling (about half this file's CPU at 30 ms), and the quiet
# clock (tests/quiet_clock.py) stops while the in-process emulator holds a request, so its
# starved answers do not time out (the 30 ms predates that clock)
LATENCY_MS = 8.0
SCAN_GOAL_S = 10.0  # issue 25: a one-protocol scan of all baud rates at IDs 0-30


def _scrambled(name, seed=SEED):
    robot = resolve_robot(name)
    drawn = scramble(robot, seed)
    emu = robot_emulator(drawn.truth_robot(robot), line_baud=True)
    drawn.apply(emu)
    return robot, drawn, emu


def _truth(drawn, bauds):
    return {(j.bus_id, j.baud_bps, j.model) for j in drawn.joints if j.baud_bps in bauds}


def test_scan_finds_every_scrambled_xl430_at_every_rate():
    """Broadcast PING at all 8 Protocol 2.0 rates: every servo, its ID, model and baud, within the goal."""
    _, drawn, emu = _scrambled("xl430-hexapod")
    plan = plan_scan([2.0], latency_ms=LATENCY_MS)
    with emu:
        res = scan(emu.device, plan)
    assert {(s.id, s.baud_bps, s.model) for s in res.servos} == _truth(drawn, P2_BAUDS_BPS)
    assert len(res.servos) == 18
    assert res.elapsed_s <= SCAN_GOAL_S, res.elapsed_s
    fresh = [s for s in res.servos if s.id == 1]
    assert [(s.baud_bps, s.return_delay_us, s.status_return_level) for s in fresh] == [(57_600, 500.0, 2)]


@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
def test_scan_finds_scrambled_ax12a_only_at_their_rates():
    """Protocol 1.0, unicast PINGs at three rates (400 kbps one the SDK's own port refuses): the
    servos at those rates answer, those at the five others stay silent."""
    _, drawn, emu = _scrambled("phantomx-ax12a")
    bauds = (1_000_000, 400_000, 9_600)
    with emu:
        res = scan(emu.device, plan_scan([1.0], bauds, latency_ms=LATENCY_MS))
    want = _truth(drawn, bauds)
    assert len(want) >= 3  # the draw puts servos at these rates (else the test proves nothing)
    assert {(s.id, s.baud_bps, s.model) for s in res.servos} == want
    assert all(s.voltage_v == 12.0 and s.temperature_c == 25.0 for s in res.servos)


def test_default_scan_is_bounded_under_the_goal():
    """The stated length, nothing answering, at the CLI's default 8 ms latency, per protocol."""
    for protocol in (1.0, 2.0):
        bound = plan_scan([protocol], latency_ms=8.0).bound_s
        assert 0.5 < bound <= SCAN_GOAL_S, (protocol, bound)
    assert plan_scan([2.0], ids=range(0, 5)).bound_s < plan_scan([2.0]).bound_s


def test_scan_names_silent_and_unexpected_servos():
    robot, drawn, emu = _scrambled("xl430-hexapod")
    with emu:
        res = against(scan(emu.device, plan_scan([2.0], [57_600], latency_ms=LATENCY_MS)), robot)
    at_57600 = [j for j in drawn.joints if j.baud_bps == 57_600]
    expected = {int(i) for i in robot.servo_id.ravel()}
    assert len(res.unexpected) == sum(j.bus_id not in expected for j in at_57600)
    assert len(res.missing) == len(expected - {j.bus_id for j in at_57600})


def test_scramble_draws_within_the_issue_bounds():
    robot = resolve_robot("phantomx-ax12a")
    a, b = scramble(robot, 7), scramble(robot, 7)
    assert a == b  # the seed is the draw
    offsets = np.array([j.horn_offset_deg for j in a.joints])
    assert np.all(np.abs(offsets) <= HORN_OFFSET_MAX_DEG) and np.std(offsets) > 5.0
    assert {j.direction for j in a.joints} == {-1, 1}
    assert len({(j.bus_id, j.baud_bps) for j in a.joints}) == 18
    assert all(0 <= j.bus_id <= SCRAMBLE_MAX_ID for j in a.joints)
    fresh = [j for j in a.joints if j.factory_fresh]
    factory = register_baud(servo_model("AX-12A"), servo_model("AX-12A").register("baud_rate").initial)
    assert [(j.bus_id, j.baud_bps) for j in fresh] == [(1, factory)]
    assert all(j.baud_bps in P1_BAUDS_BPS for j in a.joints)


def test_hands_move_torque_off_servos_only():
    """The test channel: a hand pose lands on the true robot's ticks; a servo with torque on resists."""
    robot, drawn, emu = _scrambled("phantomx-ax12a")
    truth = drawn.truth_robot(robot)
    q = np.radians([10.0, -20.0, 80.0])
    with emu:
        assert hand_pose(emu, truth, 0, q) == [True, True, True]
        sid = int(robot.servo_id[0, 0])
        tick = emu.register(sid, "present_position")
        j = drawn.joints[0]
        want = 512 + j.direction * (10.0 - j.zero_deg) / (300.0 / 1024)
        assert abs(tick - want) <= 0.5
        emu.preset(sid, torque_enable=1)
        assert hand_pose(emu, truth, 0, q + 0.2)[0] is False
        assert emu.register(sid, "present_position") == tick


def test_two_servos_at_one_id_is_a_collision(capsys):
    """Two servos at one ID and rate answer with garbled bytes: exit 2, one line, nothing written."""
    robot = resolve_robot("phantomx-ax12a")
    emu = robot_emulator(robot, line_baud=True)
    with emu:
        emu.preset(3, id=1)  # servo 3 now shares ID 1 with servo 1
        emu.hand_move(3, 700)
        with pytest.raises(ScanError, match="ID 1 .*two servos share"):
            scan(emu.device, plan_scan([1.0], [1_000_000], ids=range(0, 3), latency_ms=LATENCY_MS))
        rc = main(
            [
                "scan",
                "--port",
                emu.device,
                "--protocol",
                "1",
                "--bauds",
                "1M",
                "--ids",
                "0-2",
                "--latency-ms",
                str(LATENCY_MS),
            ]
        )
        assert emu.stats().packets_in > 0
    out = capsys.readouterr()
    err = out.err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "two servos share" in err[0], out
    assert emu.register(3, "id") == 1 and emu.register(1, "id") == 1


def test_silent_port_and_bad_options_exit_2(capsys, tmp_path):
    robot = resolve_robot("xl430-hexapod")
    with robot_emulator(robot, line_baud=True) as emu:  # every servo at 1 Mbps
        rc = main(["scan", "--port", emu.device, "--protocol", "2", "--bauds", "57600", "--json"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "no servo answered" in err[-1]
    for bad in (["--ids", "0-300"], ["--ids", "a-b"], ["--bauds", "12345"], ["--bauds", "fast"]):
        assert main(["scan", "--port", str(tmp_path / "none"), *bad]) == 2
        assert "is not allowed" in capsys.readouterr().err
    for argv in (["scan", "--protocol", "2"], ["setup-ids", "--robot", "xl430-hexapod"]):  # no such port
        assert main([*argv, "--port", str(tmp_path / "none")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "cannot open it" in err[0], err
    with pytest.raises(ParameterError):
        scramble(robot, -1)


def test_emulate_scramble_writes_its_truth(tmp_path, capsys):
    truth = tmp_path / "truth.json"
    rc = main(["emulate", "--robot", "phantomx-ax12a", "--scramble", "11", "--truth", str(truth), "--duration", "0.1"])
    assert rc == 0
    d = json.loads(truth.read_text())
    assert d == json.loads(json.dumps(scramble(resolve_robot("phantomx-ax12a"), 11).to_dict()))
    assert main(["emulate", "--truth", str(tmp_path / "t.json"), "--duration", "0.1"]) == 2
    assert not (tmp_path / "t.json").exists()


def _stall(emu, seconds: float):
    """The bus held for ``seconds`` (the emulator answers nothing, then every request heard, in
    order and late), from a thread started and holding when this returns; join it."""
    import threading

    held = threading.Event()

    def stall():
        with emu.held():
            held.set()
            time.sleep(seconds)

    staller = threading.Thread(target=stall)
    staller.start()
    held.wait()
    return staller


@pytest.mark.parametrize("name", ["phantomx-ax12a", "xl430-hexapod"])
def test_a_reply_later_than_its_timeout_never_answers_another_read(name):
    """The bus stalls (the emulator held, then answering every request in order, late) for 0.5 to
    4 reply timeouts while two registers of one size are read: a read answers its own register or
    nothing, and the next reads answer. CI once read a late min_position_limit as the max."""
    from hexcpg.hardware.calibrate import LIMIT_REGISTERS
    from hexcpg.hardware.scan import ScanPort

    robot = resolve_robot(name)
    model = servo_model(robot.servo_models[2])
    names = next(n for n in LIMIT_REGISTERS if any(r.name == n[0] for r in model.registers))
    truth = dict(zip(names, (100, 900)))
    sid, protocol = int(robot.servo_id[3, 2]), model.protocol
    plan = plan_scan([protocol], [1_000_000], ids=[sid], latency_ms=LATENCY_MS)
    timeout_s = plan.reply_timeout_ms(1_000_000, 4 + 11) / 1e3
    emu = robot_emulator(robot, line_baud=True)
    with emu, ScanPort(emu.device, plan) as line:
        emu.preset(sid, **truth)
        line.set_baud(1_000_000)
        for hold in (0.5, 1.5, 2.5, 4.0):
            staller = _stall(emu, hold * timeout_s)
            during = {n: line.read(protocol, sid, model, n)[0] for n in names}
            staller.join()
            after = {n: line.read(protocol, sid, model, n)[0] for n in names}
            assert all(v in (None, truth[n]) for n, v in during.items()), (hold, during, truth)
            assert after == truth, (hold, after, truth)


@pytest.mark.parametrize("late", ["ping", "read"])
@pytest.mark.parametrize("name", ["phantomx-ax12a", "xl430-hexapod"])
def test_a_ping_answered_later_than_its_timeout_still_names_the_servo(name, late):
    """The bus stalls for 0.5 to 4 ping timeouts while one servo is pinged (three tries, as
    setup-ids verifies a new ID), or while a register of it is read just before: the ping finds
    the servo's model or nothing, never raises, and the next ping finds it. CI once read a late
    PING status as the answer to the next, and the SDK's Protocol 1.0 ping then read the next
    PING's status as its model number (IndexError); a late position read answered a ping as
    model 512, a late temperature read as 2585 (a review). At CPython's default switch interval
    (5 ms) the emulator's thread answers in the order that showed it; conftest's shorter one had
    hidden it."""
    import sys

    from hexcpg.hardware.scan import ScanPort

    robot = resolve_robot(name)
    model = servo_model(robot.servo_models[2])
    sid, protocol = int(robot.servo_id[3, 2]), model.protocol
    plan = plan_scan([protocol], [1_000_000], ids=[sid], latency_ms=LATENCY_MS)
    timeout_s = plan.reply_timeout_ms(1_000_000, 6) / 1e3
    register = "present_position" if protocol == 1.0 else "present_temperature"  # 2 bytes; 1 byte
    emu = robot_emulator(robot, line_baud=True)
    with emu, ScanPort(emu.device, plan) as line:
        line.set_baud(1_000_000)
        sys.setswitchinterval(5e-3)  # conftest restores its own after the test
        for hold in np.arange(0.5, 4.01, 0.25):
            staller = _stall(emu, hold * timeout_s)
            if late == "read":  # a request nothing fenced (read() fences its own): its status comes late
                reg = model.register(register)
                line._read_once(protocol, sid, reg.address, reg.size)
            during = line.ping_ids(protocol, [sid], tries=3)
            staller.join()
            after = line.ping_ids(protocol, [sid], tries=3)
            assert during in ([], [(sid, model.model_number)]), (hold, during)
            assert after == [(sid, model.model_number)], (hold, after)
