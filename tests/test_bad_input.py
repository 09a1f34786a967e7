"""Hostile input, every command (issue 11, "Bad input, everywhere").

Each case is refused before any work starts: exit code 2, one line on stderr that names
the option the user typed, no traceback, and nothing written into the folder.
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from hexcpg.cli import main
from hexcpg.inputs import MAX_TEXT_BYTES

UNWRITABLE = "/proc/hexcpg-no-such/out"  # procfs: no file can be created there, even by root

# (argv, words the one stderr line must contain). ``afile`` is a file, ``adir`` a folder,
# ``d.csv`` a folder with a file's suffix; all exist before each case.
CASES = [
    # output paths: a folder, a path under a file, an unwritable place, an unsupported suffix
    (["gait", "tripod", "--plot", "adir"], "--plot"),
    (["gait", "tripod", "--plot", "afile/x.png"], "afile is a file"),
    (["gait", "tripod", "--plot", f"{UNWRITABLE}.png"], "writable place"),
    (["gait", "tripod", "--plot", "x.xyz"], ".png"),
    (["sweep", "u0", "1", "--plot", "x.txt"], "--plot"),
    (["transition", "tripod", "wave", "--plot", "afile/t.png"], "--plot"),
    (["map", "--n", "3", "--plot", "map.mp4"], "--plot"),
    (["track", "--plot", f"{UNWRITABLE}.png"], "--plot"),
    (["walk", "--export", "walk.txt"], ".npz"),
    (["walk", "--export", "afile/w.npz"], "--export"),
    (["walk", "--log", "d.csv"], "is a folder"),
    (["walk", "--log", "walk.txt"], ".csv"),
    (["sim", "--video", "walk.avi"], ".mp4"),
    (["sim", "--video", "afile/w.mp4"], "--video"),
    (["sim", "--plot", f"{UNWRITABLE}.png"], "--plot"),
    (["robot", "--dry-run", "--log", f"{UNWRITABLE}.csv"], "--log"),
    (["demo", "--out", "afile"], "--out"),
    (["demo", "--out", UNWRITABLE], "--out"),
    (["reproduce", "--out", "afile"], "--out"),
    (["emulate", "--sim", "--truth-log", "truth.txt"], "--truth-log"),
    (["twin-check", "--truth-log", "afile/t.csv"], "--truth-log"),
    (["log", "run.csv", "--plot", "x.xyz"], "--plot"),
    # sizes and times that cannot fit: refused with the limit named
    (["oscillator", "--duration", "1e12"], "--duration must be <= 50000 s"),
    (["oscillator", "--dt", "1e-9"], "--dt must be >="),
    (["gait", "tripod", "--cycles", "1000000"], "--cycles must be a whole number in 1..3000"),
    (["map", "--n", "100000"], "--n must be a whole number in 2..1000"),
    (["track", "--dt", "1e-9"], "--dt must be in"),
    (["walk", "--duration", "1e9"], "at most 500,000 ticks"),
    (["sim", "--duration", "1e300"], "--duration must be <="),
    (["robot", "--dry-run", "--duration", "1e9"], "at most 20,000,000 ticks"),
    (["walk", "--rate", "1e9"], "--rate must be in [10, 1000] Hz"),
    (["walk", "--rate", "1e-6"], "--rate must be in [10, 1000] Hz (ticks of at most 0.1 s)"),
    (["sim", "--rate", "5"], "--rate must be in [10, 1000] Hz"),
    (["twin-check", "--rate", "0.001"], "--rate must be in [10, 1000] Hz"),
    (["robot", "--dry-run", "--rate", "0.5"], "--rate must be in [10, 1000] Hz"),
    (["walk", "--period", "1e6"], "--period must be <= 20 s"),
    (["tune", "--period", "1e9"], "--period must be in"),
    (["optimize", "--rollout", "1e9"], "--rollout must be <= 5000 s at the walk's 100 Hz"),
    (["optimize", "--workers", "100000"], "--workers must be a whole number in 1.."),
    (["optimize", "--budget", "1e12"], "--budget must be a whole number (digits, e.g. 120), got '1e12'"),
    # numbers: negative seeds, NaN / inf, negative option values, --dt 0 and --dt 10
    (["gait", "tripod", "--seed", "-1"], "--seed must be a whole number >= 0"),
    (["transition", "tripod", "wave", "--seed", "-4"], "--seed"),
    (["sim", "--seed", "-1"], "--seed"),
    (["emulate", "--seed", "-1"], "--seed"),
    (["oscillator", "--beta", "nan"], "--beta must be finite"),
    (["oscillator", "--tau", "inf"], "--tau must be finite"),
    (["oscillator", "--u0", "-inf"], "--u0 must be finite"),
    (["walk", "--heading", "nan"], "--heading must be a finite number"),
    (["track", "--k0", "-1e9"], "--k0=-1000000000.0 is not allowed: --k0 must be >= 0"),
    (["track", "--gain", "-1e3"], "--gain"),
    (["track", "--dt", "0"], "--dt"),
    (["track", "--dt", "10"], "--dt"),
    (["oscillator", "--dt", "0"], "--dt=0.0"),
    (["oscillator", "--dt", "10"], "--dt=10.0"),
    (["oscillator", "--duration", "-1e3"], "--duration"),
    (["walk", "--duration", "-5e1"], "--duration"),
    (["map", "--n", "1.5"], "--n"),
    (["map", "--beta-min", "-1"], "--beta-min"),
    (["map", "--beta-min", "4", "--beta-max", "2"], "--beta-max"),
    (["sweep", "tau", "-1"], "tau=-1.0 is not allowed: tau must be > 0"),  # the name typed
    (["sweep", "tau", "0.04", "1e-12"], "tau=1e-12 is not allowed: tau must be >= 2.4e-06 s"),  # the step budget
    (["tune", "--period", "2", "--amplitude", "-1e-3"], "--amplitude"),
    (["robot", "--dry-run", "--baud", "-1"], "--baud"),
    (["emulate", "--duration", "-1"], "--duration must be > 0"),
    (["walk", "--yaw-rate", "-1e300"], "--yaw-rate"),
    (["walk", "--heading", "1e9"], "--heading"),
    (["transition", "tripod", "tripod"], "a gait other than FROM"),
    # transition and script specs, checked at parse time
    (["walk", "--transitions", "trot@3"], "unknown gait 'trot'"),
    (["walk", "--transitions", "wave@nan"], "--transitions"),
    (["walk", "--transitions", "wave@-1"], "--transitions"),
    (["walk", "--transitions", "wave@1e9"], "--transitions"),
    (["walk", "--script", "late.jsonl"], "--script"),
    (["walk", "--script", "nan.jsonl"], "nan.jsonl:1"),
    (["walk", "--script", "gait.jsonl"], "gait"),
    # robot files (the rest: tests/test_robot.py)
    (["walk", "--robot", "binary.toml"], "binary.toml"),
    # a telemetry log that is not text (the same check as serve --replay's)
    (["log", "binary.toml"], "binary.toml: file: not text (UTF-8)"),
    # walk configurations and scripts that are not text, or never end (hexcpg.inputs; issue 23)
    (["walk", "--config", "binary.toml"], "binary.toml: file: a binary file: a walk configuration is UTF-8 text"),
    (["sim", "--script", "binary.toml"], "binary.toml: file: a binary file: a script is UTF-8 text"),
    (["walk", "--config", "/dev/zero"], "/dev/zero: file: over 1,000,000 bytes"),
    (["walk", "--config", "adir"], "adir: file: cannot be read: a folder"),
    # options the CLI reads before anything moves (issue 23)
    (["emulate", "--faults", "seed=-1"], "faults seed=-1 is not allowed: faults seed must be a whole number >= 0"),
    (["robot", "--dry-run", "--imu-port", "/dev/hexcpg-no-such-imu"], "--imu-port must be left out with --dry-run"),
    (["robot", "--dry-run", "--attitude-control"], "the dry run reads none"),
]


def _files(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


@pytest.mark.parametrize("argv, words", CASES, ids=[" ".join(a) for a, _ in CASES])
def test_hostile_input_is_one_line_exit_2_and_writes_nothing(capsys, tmp_path, argv, words):
    (tmp_path / "afile").write_text("x")
    (tmp_path / "adir").mkdir()
    (tmp_path / "d.csv").mkdir()
    (tmp_path / "late.jsonl").write_text(json.dumps({"t": 1e6, "gait": "wave"}) + "\n")
    (tmp_path / "nan.jsonl").write_text('{"t": NaN, "gait": "wave"}\n')
    (tmp_path / "gait.jsonl").write_text('{"t": 1, "gait": "gallop"}\n')
    (tmp_path / "binary.toml").write_bytes(b"\x89PNG\r\n\x1a\n\0\0\0")
    before = _files(tmp_path)
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse's own errors
        rc = exc.code
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert rc == 2, (argv, err)
    assert len(lines) == 1 and words in lines[0], err
    assert "Traceback" not in err and out == ""
    assert _files(tmp_path) == before


@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
def test_in_a_real_process_no_traceback_and_no_progress_bar(tmp_path):
    """The same contract seen from a shell: one line, even for commands that draw a bar."""
    for argv in (["sweep", "tau", "-1"], ["gait", "tripod", "--plot", "x.xyz"], ["track", "--k0", "-1e9"]):
        p = subprocess.run([sys.executable, "-m", "hexcpg.cli", *argv], capture_output=True, text=True, cwd=tmp_path)
        assert p.returncode == 2 and len(p.stderr.splitlines()) == 1 and "Traceback" not in p.stderr, p.stderr
    assert list(tmp_path.iterdir()) == []


def test_missing_parent_folders_are_created(capsys, tmp_path):
    """The one policy (hexcpg.outputs): a missing parent folder is created, like mkdir -p."""
    log, plot = tmp_path / "new" / "deep" / "walk.csv", tmp_path / "figs" / "walk.png"
    assert main(["walk", "--duration", "4.1", "--log", str(log), "--plot", str(plot), "--json"]) == 0
    assert log.stat().st_size > 1000 and plot.stat().st_size > 10_000
    # and nothing is left beside them: the figure went through a temporary file and a rename
    assert sorted(p.name for p in plot.parent.iterdir()) == ["walk.png"]


def test_a_failed_write_leaves_the_old_file(tmp_path):
    """Atomic output: a write that fails midway leaves the previous file as it was."""
    from hexcpg.outputs import atomic_output

    target = tmp_path / "result.json"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_output(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("the writer failed")
    assert target.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["result.json"]
    with atomic_output(target) as tmp:
        tmp.write_text("new")
    assert target.read_text() == "new" and sorted(p.name for p in tmp_path.iterdir()) == ["result.json"]


def test_an_internal_error_is_one_line_exit_1_unless_hexcpg_debug(capsys, monkeypatch):
    """A bug (not a HexcpgError) is one line naming its type, exit 1; HEXCPG_DEBUG=1 re-raises it."""
    import hexcpg.cli.cpg

    def broken(args):
        raise ZeroDivisionError("a bug\nover two lines")

    monkeypatch.setattr(hexcpg.cli.cpg, "cmd_gait", broken)
    monkeypatch.delenv("HEXCPG_DEBUG", raising=False)
    assert main(["gait", "tripod"]) == 1
    out, err = capsys.readouterr()
    assert err == (
        "hexcpg: internal error: ZeroDivisionError: a bug over two lines (set HEXCPG_DEBUG=1 for the traceback)\n"
    )
    assert out == ""
    monkeypatch.setenv("HEXCPG_DEBUG", "1")
    with pytest.raises(ZeroDivisionError, match="a bug"):
        main(["gait", "tripod"])


@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
def test_ctrl_c_interrupts_a_sweep_with_exit_130_and_no_traceback(tmp_path):
    """A sweep near its step budget (about 5e7 steps: seconds) stops at Ctrl-C between its chunks."""
    import signal
    import time

    # the child inherits this process's SIGINT, at Python's handler and unblocked for every test
    # (tests/conftest.py): a sweep started with SIGINT ignored ran to exit 0 after the signal
    argv = [sys.executable, "-m", "hexcpg.cli", "sweep", "tau", *["2.5e-6"] * 4]
    p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=tmp_path)
    assert p.stderr is not None
    seen, deadline = b"", time.monotonic() + 120
    while b"sweep tau" not in seen and time.monotonic() < deadline:  # the bar: the sweep has started
        seen += p.stderr.read1(256)
    assert b"sweep tau" in seen, seen
    sent = time.monotonic()
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    err_text = (seen + err).decode()
    # a chunk is 1/20 of the sweep (network.PROGRESS_CHUNKS): well under 5 s even on 2 loaded cores
    assert p.returncode == 130 and time.monotonic() - sent < 5, (p.returncode, err_text)
    assert "hexcpg: interrupted" in err_text and "Traceback" not in err_text and out == b""


# --- huge integers, deep nesting and huge files in every file option (issue 23) ----------
# Every file is generated here: (name, content, words its one line must contain).
_INT_64 = "integers must fit in 64 bits"
HOSTILE_TOML = [
    (
        "bigint.toml",
        "period = " + "1" * 5000 + "\n",
        f"an integer of over 4300 digits: {_INT_64}",  # Python's int_max_str_digits, inside tomllib
    ),
    ("int65.toml", f"period = {2**64}\n", f"period: an integer of 20 digits: {_INT_64}"),  # parses, then refused
    (
        "deep.toml",
        "x = " + "[" * 100_000 + "]" * 100_000 + "\n",
        "toml: nested too deeply: arrays and tables nest at most 32",
    ),
    ("deep40.toml", "x = " + "[" * 40 + "]" * 40 + "\n", "nested over 32 deep"),  # under the recursion limit
    ("huge.toml", "# " + "x" * MAX_TEXT_BYTES + "\n", "must be at most 1,000,000 bytes (1 MB)"),
]
HOSTILE_SCRIPTS = [
    (
        "bigint.jsonl",
        '{"t": 1, "period": ' + "1" * 5000 + "}\n",
        "bigint.jsonl:1: json: an integer of over 4300 digits",
    ),
    (
        "int65.jsonl",
        '{"t": 1, "stop": true}\n{"t": ' + str(2**64) + ', "stop": true}\n',
        "int65.jsonl:2: t: an integer",
    ),
    (
        "deep.jsonl",
        '{"t": 1, "gait": ' + "[" * 100_000 + "]" * 100_000 + "}\n",
        "deep.jsonl:1: json: nested too deeply: arrays and objects nest at most 32",
    ),
    ("deep40.jsonl", '{"t": 1, "gait": ' + "[" * 40 + "]" * 40 + "}\n", "deep40.jsonl:1: gait[0]"),
    ("huge.jsonl", '{"t": 1, "stop": true}\n' * (MAX_TEXT_BYTES // 20), "must be at most 1,000,000 bytes (1 MB)"),
]
# every command and option that reads a TOML file of the user's (but serve's: hexcpg.serve reads them the same way)
TOML_OPTIONS = [
    *(([*cmd, "--config"]) for cmd in (["walk"], ["sim"], ["robot", "--dry-run"], ["optimize"], ["twin-check"])),
    ["emulate", "--sim", "--config"],
    *(
        ([*cmd, "--robot"])
        for cmd in (["walk"], ["sim"], ["robot", "--dry-run"], ["track"], ["export", "--urdf", "r.urdf"])
    ),
    *(([*cmd, "--robot"]) for cmd in (["emulate"], ["twin-check"], ["optimize"], ["bus-plan"])),
]
SCRIPT_OPTIONS = [["walk", "--script"], ["sim", "--script"], ["robot", "--dry-run", "--script"]]
FILE_CASES = [(opt, name, text, words) for opt in TOML_OPTIONS for name, text, words in HOSTILE_TOML] + [
    (opt, name, text, words) for opt in SCRIPT_OPTIONS for name, text, words in HOSTILE_SCRIPTS
]


@pytest.fixture(scope="module")
def hostile_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("hostile")
    for name, text, _ in HOSTILE_TOML + HOSTILE_SCRIPTS:
        (root / name).write_text(text)
    return root


@pytest.mark.parametrize(
    "option, name, text, words", FILE_CASES, ids=[f"{' '.join(o)} {n}" for o, n, _, _ in FILE_CASES]
)
def test_huge_integers_deep_nesting_and_huge_files_are_one_line_exit_2(
    capsys, tmp_path, hostile_dir, option, name, text, words
):
    path = hostile_dir / name
    assert path.read_text() == text  # no test before changed it
    rc = main([*option, str(path)])
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert rc == 2, (option, err[-300:])
    assert len(lines) == 1 and str(path) in lines[0] and words in lines[0], err[:300]
    assert len(lines[0]) < 300 and "Traceback" not in err and "internal error" not in err and out == ""
    assert list(tmp_path.iterdir()) == []


def test_a_telemetry_log_over_its_size_limit_is_refused(capsys, monkeypatch):
    """``hexcpg log`` reads the whole CSV into memory: a file over the limit is one line, exit 2.
    The limit (200 MB) is lowered here to a log's own size, so the test writes a few kB."""
    import hexcpg.io.telemetry as telemetry
    from hexcpg.inputs import MAX_LOG_BYTES

    assert main(["walk", "--duration", "4.1", "--log", "run.csv"]) == 0
    size = Path("run.csv").stat().st_size
    capsys.readouterr()
    monkeypatch.setattr(telemetry, "MAX_LOG_BYTES", size)
    assert main(["log", "run.csv", "--json"]) == 0  # exactly at the limit: read
    capsys.readouterr()
    monkeypatch.setattr(telemetry, "MAX_LOG_BYTES", size - 1)
    assert main(["log", "run.csv", "--json"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.strip().splitlines() == [
        f"hexcpg: error: run.csv: file: {size:,} bytes: a telemetry log must be at most {size - 1:,} bytes "
        f"({(size - 1) / 1e6:g} MB)"
    ]
    assert MAX_LOG_BYTES == 200_000_000  # the limit docs/safety.md states


def test_a_fall_at_the_first_tick_is_a_result_not_a_usage_error(capsys):
    """``sim --terrain slope:40``: the robot falls at once. The summary reports the fall and the
    command exits 0, as for any simulated fall (docs/safety.md)."""
    rc = main(["sim", "--terrain", "slope:40", "--duration", "1", "--json"])
    out, err = capsys.readouterr()
    assert rc == 0, err[-300:]
    d = json.loads(out)
    assert d["fell"] is True and d["fell_at_s"] is not None and d["fell_at_s"] < 0.05
    assert d["run"]["ending"] == "stand" and d["run"]["ticks"] < 5 and d["run"]["reason"].startswith("fell")
    assert "error" not in err
