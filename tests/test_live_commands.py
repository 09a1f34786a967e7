"""Live commands (issue 23 items 3 and 4): no tick waits for a walker to be built, and every
command source is checked against the one table of limits.

Tick times are taken on a clock of this thread's CPU time (:class:`CpuClock`: the backend's
``now`` is ``time.thread_time``, and a wait jumps it forward), so the dry run's pacing, its
slack and its overruns are those of the work done, whatever else the machine runs.
"""

import json
import math
import os
import time

import numpy as np
import pytest

from hexcpg.cli import main
from hexcpg.cpg.analysis import measure_oscillation
from hexcpg.cpg.gaits import GAIT_NAMES, gait_network
from hexcpg.cpg.network import simulate
from hexcpg.cpg.oscillator import initial_state
from hexcpg.cpg.theory import run_length_s
from hexcpg.errors import ConfigError, HexcpgError, ParameterError
from hexcpg.io.dryrun import DryRunBackend
from hexcpg.io.loop import run
from hexcpg.locomotion import walker as walker_mod
from hexcpg.locomotion.config import (
    LIMITS,
    MAX_COMMAND_LINE_BYTES,
    MAX_LINES_PER_POLL,
    MAX_READ_PER_POLL,
    Command,
    CommandStream,
    WalkConfig,
)
from hexcpg.locomotion.controller import WALKER_CACHE_SIZE, Controller, Observation, WalkerCache
from hexcpg.robot import load_robot

ROBOT = load_robot()
DT_S = 0.01  # the default 100 Hz


class CpuClock:
    """s, this thread's CPU time; ``sleep_until`` jumps it forward instead of sleeping."""

    def __init__(self) -> None:
        self.offset = -time.thread_time()

    def now(self) -> float:
        return time.thread_time() + self.offset

    def sleep_until(self, t: float) -> None:
        self.offset += max(0.0, t - self.now())


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6


def _stream(lines: list[bytes]) -> CommandStream:
    """A CommandStream on a pipe holding ``lines`` (then closed), its refusals collected."""
    r, w = os.pipe()
    data = b"".join(line + b"\n" for line in lines)
    assert len(data) < 60_000  # fits in the pipe: written at once
    os.write(w, data)
    os.close(w)
    errors: list[str] = []
    src = CommandStream(r, on_error=errors.append)
    src.errors = errors  # type: ignore[attr-defined]
    return src


class Counting:
    """A command source around a CommandStream that counts the loop's answers."""

    def __init__(self, stream: CommandStream) -> None:
        self.stream, self.applied_n, self.refused_n = stream, 0, 0
        self.messages: list[str] = []

    def poll(self):
        return self.stream.poll()

    @property
    def rejected(self) -> int:
        return self.stream.rejected

    def applied(self, cmd):
        self.applied_n += 1

    def refused(self, cmd, error):
        self.refused_n += 1
        self.messages.append(str(error))


def _paced_dry_run(controller: Controller) -> DryRunBackend:
    return DryRunBackend(ROBOT, controller.dt, paced=True, clock=CpuClock())


def _burst(n: int = 100) -> list[bytes]:
    """``n`` distinct valid changes: periods, gaits and step lengths in turn."""
    out = []
    for i in range(n):
        if i % 3 == 0:
            out.append({"period": round(1.0 + 0.013 * i, 3)})
        elif i % 3 == 1:
            out.append({"gait": GAIT_NAMES[(i // 3) % 3]})
        else:
            out.append({"step_length": round(0.02 + 0.0005 * i, 4)})
    return [json.dumps(c).encode() for c in out]


class NeverDefers(Controller):
    """A planted defect: a controller that builds its walkers in the tick, whatever the loop asks."""

    @property
    def defer_builds(self) -> bool:
        return False

    @defer_builds.setter
    def defer_builds(self, value: bool) -> None:
        pass


def _walk_burst(cls: type[Controller], duration_s: float, n: int = 100):
    controller = cls(WalkConfig(duration_s=duration_s), ROBOT)
    src = Counting(_stream(_burst(n)))
    rss0 = _rss_mb()
    result = run(_paced_dry_run(controller), controller, duration_s, sources=[src])
    return controller, src, result, _rss_mb() - rss0


# timed on this thread's CPU time, which coverage's tracer inflates (CI: one 20.07 ms interval
# against the 20 ms bound lost a tick of 800): measured untraced; and alone (wallclock), because
# xdist's other worker on the 2 cores inflated it too (untraced, CI: a 21.3 ms interval)
@pytest.mark.wallclock
def test_a_burst_of_100_live_changes_never_holds_a_tick_up():
    controller, src, r, grown_mb = _walk_burst(Controller, 8.0)
    # every tick of the 8 s ran but those an allowed overrun (a tick over dt, below) pushed past the
    # end (the loop counts lost_ticks as 800 - ticks of a completed walk)
    assert r.reason == "completed" and r.ending == "stand" and r.lost_ticks <= r.overruns, r
    # no tick's work, and no gap between two ticks' starts (what the servos go without a goal),
    # over 2 x dt of this thread's CPU time
    assert float(np.max(r.tick_ms)) <= 2e3 * DT_S and r.interval_ms_max <= 2e3 * DT_S, (
        float(np.max(r.tick_ms)),
        r.interval_ms_max,
    )
    assert grown_mb < 50.0  # (a tick over dt, an overrun, is allowed: CI's coverage tracer made one)
    # every command was taken, in order: the last of each kind is in force
    assert r.rejected == 0 and src.applied_n == 100 and src.refused_n == 0
    assert (controller.gait, controller.period_s) == ("tripod", 2.287)
    assert controller.step_length_m == pytest.approx(0.069)
    assert controller.walker.calibration.period_s == pytest.approx(2.287, rel=2e-3)  # the switch was made
    assert len(controller._walkers) <= WALKER_CACHE_SIZE


def test_the_burst_check_catches_a_controller_that_builds_in_the_tick():
    # one walker built in a tick is what the check must see: 3 changes (one of each kind), not 100
    _, _, r, _ = _walk_burst(NeverDefers, 2.0, n=3)
    assert float(np.max(r.tick_ms)) > 2e3 * DT_S  # a walker built inside a tick: tens of ms


def _recorded_q(controller: Controller, backend, duration_s: float, sources=()) -> np.ndarray:
    qs: list[np.ndarray] = []

    class Rec:
        def on_tick(self, k, obs, action):
            qs.append(action.q)

        def close(self):
            pass

    run(backend, controller, duration_s, [Rec()], sources)
    return np.array(qs)


def test_building_off_the_tick_leaves_a_walk_without_live_changes_as_it_was():
    """Deferred builds and walkers built ahead of time change nothing in a walk (issue 10's
    'same commands on every backend'): the paced dry run's commands equal the unpaced one's."""
    cfg = WalkConfig(duration_s=3.0, schedule=(Command(t_s=1.0, gait="wave"), Command(t_s=1.5, period_s=1.7)))
    fast = Controller(cfg, ROBOT)
    q_fast = _recorded_q(fast, DryRunBackend(ROBOT, fast.dt, paced=False), cfg.duration_s)
    paced = Controller(cfg, ROBOT)
    q_paced = _recorded_q(paced, _paced_dry_run(paced), cfg.duration_s)
    assert q_fast.shape == q_paced.shape == (300, 6, 4)
    assert np.array_equal(q_fast, q_paced)
    assert (paced.gait, paced.period_s) == ("wave", 1.7)


def test_a_live_change_waits_for_its_walker_and_switches_at_the_safe_phase():
    controller = Controller(WalkConfig(duration_s=6.0), ROBOT)
    controller.defer_builds = True
    controller.submit(Command(period_s=1.5))
    assert controller.building and controller.period_s is None  # nothing built in submit
    assert controller.take_answers() == []  # not answered before its walker is there
    ticks = 0
    while controller.building:
        controller.work()  # between ticks
        ticks += 1
    assert ticks < 1000
    [(cmd, err)] = controller.take_answers()
    assert cmd.period_s == 1.5 and err is None
    for k in range(300):
        controller.step(Observation(t_s=k * controller.dt))
    assert controller.period_s == 1.5 and controller.walker.calibration.period_s == pytest.approx(1.5, rel=2e-3)


def test_a_gait_that_cannot_walk_is_refused_late_and_the_walk_goes_on():
    """The thesis preset's printed tripod weights do not oscillate: its walker fails to build off
    the tick, and the command is refused then, to the source that sent it."""
    controller = Controller(WalkConfig(preset="thesis", gait="wave", duration_s=4.0), ROBOT)
    src = Counting(_stream([b'{"gait": "tripod"}', b'{"heading": 0.3}']))
    r = run(_paced_dry_run(controller), controller, 4.0, sources=[src])
    assert r.reason == "completed" and r.ending == "stand" and r.ticks >= 395  # walked on to its end
    assert r.rejected == 1 and src.refused_n == 1 and src.applied_n == 1
    assert "oscillat" in src.messages[0] and controller.gait == "wave" and controller.heading_rad == 0.3


def test_a_stop_does_not_wait_behind_a_build():
    controller = Controller(WalkConfig(duration_s=5.0), ROBOT)
    src = Counting(_stream([b'{"period": 19}', b'{"speed": 0.001}', b'{"stop": true}']))
    r = run(_paced_dry_run(controller), controller, 5.0, sources=[src])
    assert r.reason == "stopped by a command" and r.ending == "stand" and r.ticks <= 2
    # the two commands still waiting for the 19 s cycle's walker were never taken
    assert r.rejected == 2 and src.refused_n == 2


@pytest.mark.parametrize("duration", [60.0, None])  # too short for the last third alone; a walker's
def test_the_sliced_warm_up_measures_what_the_whole_run_does(duration):
    net = gait_network("quadruped", "default").with_period_scale(1.7)
    dt = 1e-3
    duration = duration or run_length_s(net.params, walker_mod.WARMUP_CYCLES)
    whole = simulate(net, duration, initial_state(6), dt=dt)
    warm = walker_mod.finish(walker_mod._warm_up(net, duration, initial_state(6), dt))
    assert warm.osc == measure_oscillation(whole.t, whole.y[:, 0])
    assert np.array_equal(warm.final_state, whole.final_state)
    assert np.array_equal(warm.y_end, whole.y[-len(warm.y_end) :])
    assert len(warm.y_end) >= round(warm.osc.period_s / dt)  # a whole cycle to calibrate on
    # a walker from a cached base is the walker make_walker builds
    base, _ = walker_mod.make_walker("wave", robot=ROBOT)
    a, sa = walker_mod.make_walker("wave", robot=ROBOT, period_s=2.6)
    b, sb = walker_mod.finish(walker_mod.make_walker_steps("wave", robot=ROBOT, period_s=2.6, base=base))
    assert np.array_equal(a.consts.P, b.consts.P) and np.array_equal(a.calibration.threshold, b.calibration.threshold)
    assert np.array_equal(sa.cpg, sb.cpg)


def test_the_walker_cache_is_bounded_and_keeps_what_the_walk_uses():
    kept = {("wave", 3.0)}
    cache = WalkerCache(size=4, keep=lambda: kept)
    cache[("wave", 3.0)] = "w3"  # type: ignore[assignment]
    for i in range(40):
        cache[("tripod", float(i))] = i  # type: ignore[assignment]
    assert len(cache) == 4 and ("wave", 3.0) in cache and ("tripod", 39.0) in cache


# -- item 4: one validation for every command source -------------------------------------------

TWO_PI = 2 * math.pi
KEYS = ("t", "gait", "heading", "yaw_rate", "period", "step_length", "speed", "leg_scale", "stop")


def _real(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _verdict(line: bytes) -> str:
    """What the documented limits say of a --commands - line: "ignored", "refused" or "applied".

    Written from the documentation (README, config.LIMITS' phrases), not from the code: a line
    is at most 4096 bytes of UTF-8 JSON, one object of the keys above; t >= 0, period in
    [0.1, 20] s, step_length in [0, 0.2] m, heading and yaw_rate within 2 pi, speed >= 0 (the
    stroke it asks, speed x duty x period, at most 0.2 m), leg_scale 6 numbers in [0, 2], stop a
    bool; at least one change."""
    if len(line) > 4096:
        return "refused"
    try:
        text = line.decode("utf-8")
    except UnicodeDecodeError:
        return "refused"
    if not text.strip() or text.strip().startswith("#"):
        return "ignored"
    try:
        obj = json.loads(text)
    except (ValueError, RecursionError):
        return "refused"
    if not isinstance(obj, dict):
        return "refused"
    ranges = {
        "t": (0, math.inf),
        "period": (0.1, 20),
        "step_length": (0, 0.2),
        "heading": (-TWO_PI, TWO_PI),
        "yaw_rate": (-TWO_PI, TWO_PI),
    }
    for k, v in obj.items():
        if k not in KEYS:
            return "refused"
        if k == "gait" and v not in ("tripod", "quadruped", "wave"):
            return "refused"
        if k == "stop" and not isinstance(v, bool):
            return "refused"
        if k == "leg_scale" and not (isinstance(v, list) and len(v) == 6 and all(_real(x) and 0 <= x <= 2 for x in v)):
            return "refused"
        if k == "speed" and not (_real(v) and 0 <= v <= 0.01):  # the fuzz's speeds: <= 0.01 or >= 5 m/s
            return "refused"
        if k in ranges and not (_real(v) and ranges[k][0] <= v <= ranges[k][1]):
            return "refused"
    if not [k for k in obj if k != "t" and (k != "stop" or obj[k])]:
        return "refused"
    return "applied"


def _fuzz_lines(seed: int, n: int) -> list[bytes]:
    """``n`` seeded lines, about half valid, then the hand-picked nasties."""
    rng = np.random.default_rng(seed)
    u = lambda lo, hi: float(rng.uniform(lo, hi))  # noqa: E731
    valid = [
        lambda: {"period": round(u(0.5, 3.0), 4)},
        lambda: {"gait": str(rng.choice(GAIT_NAMES))},
        lambda: {"step_length": round(u(0, 0.1), 4)},
        lambda: {"heading": u(-TWO_PI, TWO_PI)},
        lambda: {"yaw_rate": u(-1, 1)},
        lambda: {"leg_scale": [u(0, 2) for _ in range(6)]},
        lambda: {"speed": u(0, 0.01)},
        lambda: {"t": u(0, 0.5), "heading": u(-1, 1)},
        lambda: {"gait": str(rng.choice(GAIT_NAMES)), "period": round(u(0.5, 3.0), 4), "step_length": u(0, 0.1)},
        lambda: {"stop": False, "yaw_rate": 0.1},
    ]
    invalid = [
        lambda: {"period": u(20.001, 1e9)},
        lambda: {"period": u(-10, 0.0999)},
        lambda: {"heading": float(rng.choice([-1, 1])) * u(TWO_PI + 1e-6, 1e300)},
        lambda: {"yaw_rate": float(rng.choice([-1, 1])) * u(TWO_PI + 1e-6, 1e300)},
        lambda: {"step_length": u(0.2001, 10)},
        lambda: {"step_length": -u(1e-9, 1)},
        lambda: {"speed": u(5, 1e9)},
        lambda: {"speed": -u(1e-9, 1)},
        lambda: {"leg_scale": [u(0, 2) for _ in range(int(rng.integers(0, 12)))] + [u(2.01, 9)]},
        lambda: {"t": -u(1e-9, 5), "gait": "wave"},
        lambda: {"gait": str(rng.choice(["gallop", "Tripod", "", "wave "]))},
        lambda: {"step_lenght": 0.05},
        lambda: {"period": str(round(u(1, 2), 2))},
        lambda: {"stop": int(rng.integers(0, 2))},
        lambda: {"t": u(0, 1)},
    ]
    out = []
    for _ in range(n):
        pick = valid if rng.random() < 0.5 else invalid
        out.append(json.dumps(pick[int(rng.integers(len(pick)))]()).encode())
    nasties = [
        b'{"period": ' + b"9" * 5000 + b"}",
        b'{"heading": ' + b"1" * 5000 + b"}",
        b'{"yaw_rate": 1e300}',
        b'{"heading": 1e300}',
        b'{"period": 1e9}',
        b'{"period": 1e-6}',
        b'{"speed": 1e9}',
        b'{"period": NaN}',
        b'{"heading": Infinity}',
        b'{"yaw_rate": -Infinity}',
        b'{"period": -0}',
        b'{"period": -0.0}',
        b'{"heading": -0}',
        b'{"leg_scale": [[1, 1], [1], 1, 1, 1, 1]}',
        b'{"leg_scale": ' + b"[" * 40 + b"]" * 40 + b"}",
        b"[" * 100_000 + b"]" * 100_000,  # over the line limit too
        b'{"leg_scale": ' + b"[" * 2000 + b"]" * 2000 + b"}",
        b'{"gait": "tr\xc3\xafpod"}',
        '{"gait": "\u6b65\u884c"}'.encode(),
        b'{"\xe2\x98\x83": 1}',
        b"\xff\xfe{}",
        b'\xef\xbb\xbf{"period": 2}',
        b'{"period": 2' + b" " * 4083 + b"}",  # 4096 bytes: a line at the limit is read
        b'{"period": 2' + b" " * 4084 + b"}",  # 4097 bytes: over it
        b"x" * 100_000,
        b"",
        b"   ",
        b"# a comment",
        b"null",
        b"42",
        b'"period"',
        b"[]",
        b"{}",
        b'{"period": 2,}',
        b"{'period': 2}",
        b'{"period": true}',
        b'{"stop": "yes"}',
        b'{"stop": false}',
        b'{"t": 1e308, "heading": 0.1}',
        b'{"period": 1.5, "period": 2.5}',
        b'{"period": 2}\x00',
        b'{"period": 18446744073709551617}',
        b'{"leg_scale": [1, 1, 1, 1, 1, 18446744073709551617]}',
        b'{"leg_scale": [1, 1, 1, 1, 1, true]}',
        b'{"leg_scale": "111111"}',
        b'{"gait": null}',
        b'{"gait": ["wave"]}',
        b'{"heading": {"x": 1}}',
        b'{"yaw_rate": 0.2}\r',
        b'  {"step_length": 0.05}  ',
    ]
    return out + nasties


# timed on this thread's CPU time, which coverage's tracer inflates (CI: one 20.07 ms interval
# against the 20 ms bound lost a tick of 800): measured untraced; the code is traced elsewhere
@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
@pytest.mark.no_cover
def test_a_fuzz_of_the_stdin_commands_is_refused_or_applied_never_an_internal_error():
    lines = _fuzz_lines(seed=23, n=220)
    verdicts = [_verdict(line) for line in lines]
    assert len(lines) >= 250 and 60 <= verdicts.count("applied") and 100 <= verdicts.count("refused")
    controller = Controller(WalkConfig(duration_s=8.0), ROBOT)
    # stdin as the robot's --commands - reads it, in several writes: a pipe holds 64 KiB at most
    r_fd, w_fd = os.pipe()
    os.set_blocking(w_fd, False)
    data = b"".join(line + b"\n" for line in lines)
    stream = CommandStream(r_fd, on_error=lambda msg: None)
    src = Counting(stream)

    class Writer:  # an observer that feeds the pipe between ticks until all of it is in
        sent = 0

        def on_tick(self, k, obs, action):
            if self.sent < len(data):
                try:
                    self.sent += os.write(w_fd, data[self.sent : self.sent + 16384])
                except BlockingIOError:
                    pass
                if self.sent == len(data):
                    os.close(w_fd)

        def close(self):
            pass

    r = run(_paced_dry_run(controller), controller, 8.0, [Writer()], [src])
    # it kept walking to its end (a poll of 64 lines, nasties among them, may outlast a tick's CPU
    # time under coverage's tracer: a tick or two lost, not a stop)
    assert r.reason == "completed" and r.ending == "stand" and r.ticks >= 790, r
    assert stream.eof
    refused = src.refused_n + src.rejected
    # a paced loop builds a new gait's or period's walker only in its ticks' slack: on a loaded
    # machine the last few such changes still wait for theirs at the walk's end, and are answered
    # refused for it, not lost (CI: 3 of the fuzz's valid lines, the rest applied)
    unbuilt = sum("before its walker was built" in m for m in src.messages)
    assert unbuilt <= 10, (unbuilt, src.messages[-12:])
    assert r.rejected == refused == verdicts.count("refused") + unbuilt, (r.rejected, refused, unbuilt)
    assert src.applied_n == verdicts.count("applied") - unbuilt


@pytest.mark.parametrize(
    "obj",
    [
        {"period": 10**5000},
        {"heading": float("nan")},
        {"yaw_rate": 1e300},
        {"leg_scale": [[1]] * 6},
        {"leg_scale": list(range(10**5))},
        {"gait": "x" * 10**6},
        {"x" * 10**6: 1},
        {10**5000: 1},
        {("a", 1): 1},
        {"speed": 10**400},
        {"period": "2"},
        {"stop": 1},
        {"t": -1, "gait": "wave"},
        {},
        [1] * 10**5,
        None,
        "period",
    ],
)
def test_every_bad_command_object_is_one_config_error_line(obj):
    with pytest.raises(ConfigError) as e:
        Command.from_json_obj(obj, "ws")
    text = str(e.value)
    assert "\n" not in text and len(text) < 300 and text.startswith("ws: ")


def test_a_deeply_nested_value_is_one_config_error_line():
    deep: list = []
    for _ in range(100_000):
        deep = [deep]
    with pytest.raises(ConfigError) as e:
        Command.from_json_obj({"leg_scale": deep}, "ws")
    assert "leg_scale" in str(e.value) and len(str(e.value)) < 300


@pytest.mark.parametrize(
    "option, key, field, value",
    [
        ("--heading", "heading", "heading_rad", 7.0),
        ("--yaw-rate", "yaw_rate", "yaw_rate_rad_s", -7.0),
        ("--period", "period", "period_s", 1e9),
        ("--period", "period", "period_s", 0.05),
        ("--step-length", "step_length", "step_length_m", 0.3),
    ],
)
def test_one_table_of_limits_for_the_cli_a_config_a_script_a_live_line_and_the_api(
    tmp_path, capsys, option, key, field, value
):
    allowed = LIMITS[field].allowed
    assert main(["walk", option, repr(value)]) == 2  # the CLI option
    assert allowed in capsys.readouterr().err
    toml = tmp_path / "walk.toml"
    toml.write_text(f"{key} = {value!r}\n")
    assert main(["walk", "--config", str(toml)]) == 2  # --config
    assert allowed in capsys.readouterr().err
    script = tmp_path / "plan.jsonl"
    script.write_text(json.dumps({"t": 1.0, key: value}) + "\n")
    assert main(["walk", "--script", str(script)]) == 2  # --script
    assert allowed in capsys.readouterr().err
    src = _stream([json.dumps({key: value}).encode()])  # --commands - (and the dashboard's lines)
    assert src.poll() == [] and src.rejected == 1 and allowed in src.errors[0]
    with pytest.raises(ParameterError) as pe:  # the Python API
        Command(**{field: value})
    assert pe.value.allowed == allowed
    with pytest.raises(ParameterError) as pe:
        WalkConfig(**{field: value})
    assert pe.value.allowed == allowed


def test_the_stream_refuses_an_overlong_line_and_reads_a_flood_a_few_lines_a_poll():
    src = _stream([b'{"period": 2' + b" " * MAX_COMMAND_LINE_BYTES + b"}", b'{"heading": 0.2}'])
    assert src.poll() == [Command(heading_rad=0.2)]
    assert src.rejected == 1 and "stdin:1" in src.errors[0] and str(MAX_COMMAND_LINE_BYTES) in src.errors[0]
    flood = _stream([b'{"yaw_rate": 0.1}'] * 1000)
    sizes = [len(flood.poll()) for _ in range(20)]
    assert max(sizes) == MAX_LINES_PER_POLL and sum(sizes) == 1000 and flood.eof


def test_a_line_that_never_ends_is_read_a_bounded_amount_a_poll(tmp_path):
    path = tmp_path / "stdin"
    path.write_bytes(b"x" * 2_000_000 + b'\n{"heading": 0.2}\n')
    with open(path, "rb") as f:
        errors: list[str] = []
        src = CommandStream(f.fileno(), on_error=errors.append)
        polls, got = 0, []
        while not got and polls < 1000:
            before = os.lseek(f.fileno(), 0, os.SEEK_CUR)
            got = src.poll()
            assert os.lseek(f.fileno(), 0, os.SEEK_CUR) - before <= MAX_READ_PER_POLL
            polls += 1
    assert got == [Command(heading_rad=0.2)] and polls >= 2_000_000 // MAX_READ_PER_POLL
    assert src.rejected == 1 and len(errors) == 1 and "stdin:1" in errors[0]


@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
def test_a_refused_live_command_reaches_no_internal_error_on_the_robot_dry_run(tmp_path):
    """The issue's own lines, on `hexcpg robot --dry-run --commands -`: a 5000-digit integer,
    1e300 headings and yaw rates, a 1e9 s period; each refused on one stderr line, the walk
    ends at the stand (exit 0)."""
    import subprocess
    import sys

    lines = [
        '{"period": ' + "1" * 5000 + "}",
        '{"yaw_rate": 1e300}',
        '{"heading": 1e300}',
        '{"period": 1e9}',
        '{"heading": 0.2}',
    ]
    p = subprocess.run(
        [sys.executable, "-m", "hexcpg.cli", "robot", "--dry-run", "--duration", "2", "--commands", "-", "--json"],
        input="\n".join(lines) + "\n",
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert d["ending"] == "stand" and d["rejected_commands"] == 4
    refusals = [line for line in p.stderr.splitlines() if "stdin:" in line]
    assert len(refusals) == 4 and "internal error" not in p.stderr


def test_take_answers_is_empty_without_deferred_builds():
    controller = Controller(WalkConfig(), ROBOT)
    controller.submit(Command(period_s=1.8))
    assert controller.take_answers() == [] and not controller.building
    with pytest.raises(HexcpgError):
        controller.submit(Command(speed_mps=5.0))


def test_walkers_built_ahead_of_time_are_built_once_even_where_the_cache_drops_them():
    """The other gaits' walkers at this period are built ahead of time in the slack; a cache too
    small for them (a walk whose kept walkers fill it: a script of many periods) drops each as the
    next comes, and they must not be rebuilt for ever: the builder runs out of work."""
    held: dict = {}
    cache = WalkerCache(size=1, keep=lambda: {(held["c"].gait, held["c"].period_s)})
    controller = held["c"] = Controller(WalkConfig(), ROBOT, walkers=cache)
    controller.defer_builds = True
    slices = [0]

    def more() -> bool:  # the slack: a slice more, up to 20,000 in all
        slices[0] += 1
        return slices[0] < 20_000

    controller.work(more)
    assert not controller.building, f"still building ahead after {slices[0]} slices"
    assert 10 < slices[0] < 20_000 and len(cache) == 1
