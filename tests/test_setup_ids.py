"""hexcpg setup-ids (issue 25): factory-fresh servos, plugged in one at a time by the emulated
owner, brought to the description's IDs and baud rate through the real SDK."""

import json

import numpy as np
import pytest
from sdk_helpers import IN_PROCESS_LATENCY_MS

from hexcpg.cli import main
from hexcpg.errors import ConfigError
from hexcpg.hardware.emulator import Emulator, robot_emulator
from hexcpg.hardware.setup_ids import SetupError, read_answers, setup_ids
from hexcpg.shipped_robots import resolve_robot

LATENCY_MS = IN_PROCESS_LATENCY_MS  # beside an in-process emulator (tests/sdk_helpers.py)


def _fresh_bus(name):
    """Every servo factory-fresh (ID 1, factory rate) and unplugged: emulator keyed by the description's IDs."""
    robot = resolve_robot(name)
    emu = robot_emulator(robot, line_baud=True)
    for key in emu.ids:
        model = emu.models[key]
        emu.preset(key, id=1, baud_rate=model.register("baud_rate").initial)
        emu.disconnect(key)
    return robot, emu


def _owner(emu, asked):
    def ask(prompt):  # the owner plugs in the servo the prompt names, then presses Enter
        asked.append(prompt)
        emu.connect(prompt.target_id)
        return "ok"

    return ask


# the X series untraced: its lines are traced by other tests (tests/README.md)
@pytest.mark.parametrize("name", [pytest.param("xl430-hexapod", marks=pytest.mark.no_cover), "phantomx-ax12a"])
def test_eighteen_fresh_servos_get_the_description_ids(name):
    robot, emu = _fresh_bus(name)
    asked = []
    with emu:
        res = setup_ids(robot, emu.device, _owner(emu, asked), baud_bps=1_000_000, latency_ms=LATENCY_MS)
        ids = {key: emu.bus_id(key) for key in emu.ids}
        bauds = {emu.register(key, "baud_rate") for key in emu.ids}
    assert len(res.assigned) == 18 and not res.stopped
    assert ids == {key: key for key in emu.ids}  # each servo at its description ID
    assert len(bauds) == 1  # and all at the one rate: 1 Mbps (register 3 on X, 1 on Protocol 1.0)
    assert bauds == {3 if name.startswith("xl") else 1}
    assert asked[-1].target_id == 1  # the factory ID's joint last: no fresh servo ever meets it
    assert [p.leg for p in asked[:2]] == ["L1", "L1"]


def test_resumes_where_it_stopped():
    robot, emu = _fresh_bus("xl430-hexapod")
    with emu:
        answers = iter(["ok", "ok", "quit"])

        def ask(prompt):
            emu.connect(prompt.target_id)
            return next(answers)

        first = setup_ids(robot, emu.device, ask, latency_ms=LATENCY_MS)
        assert first.stopped and len(first.assigned) == 2
        asked = []
        second = setup_ids(robot, emu.device, _owner(emu, asked), latency_ms=LATENCY_MS, expected_prompts=16)
        assert len(second.already) == 2 and len(second.assigned) == 16


def test_refuses_to_write_an_id_already_on_the_bus():
    """A stray servo (not in the description) sits at ID 2 at the fresh servo's rate: nothing is written."""
    robot = resolve_robot("xl430-hexapod")
    models = {int(s): robot.servo_models[0] for s in robot.servo_id.ravel()}
    emu = Emulator({**models, 99: "XL430-W250"}, line_baud=True, set_baud=True)
    for key in models:
        emu.preset(key, id=1, baud_rate=1)  # factory-fresh, 57600 bps
        emu.disconnect(key)
    emu.preset(99, id=2, baud_rate=1)
    with emu:
        with pytest.raises(SetupError, match="ID 2 already answers at 57600 bps"):
            setup_ids(robot, emu.device, _owner(emu, []), latency_ms=LATENCY_MS)
        assert emu.bus_id(2) == 1 and emu.register(2, "baud_rate") == 1  # L1 joint 2's servo untouched


def test_answers_file_must_match_the_prompts(tmp_path, capsys):
    robot, emu = _fresh_bus("xl430-hexapod")
    bad = tmp_path / "answers.txt"
    with emu:
        emu.connect(int(robot.servo_id[0, 0]))
        for text in ("ok\nok\n", "ok\n" * 17 + "maybe\n"):
            bad.write_text(text)
            rc = main(["setup-ids", "--robot", "xl430-hexapod", "--port", emu.device, "--answers", str(bad)])
            err = capsys.readouterr().err.strip().splitlines()
            assert rc == 2 and len(err) == 1 and "answers" in err[0], err
        assert [emu.bus_id(k) for k in emu.ids] == [1] * 18  # nothing written
        assert {emu.register(k, "baud_rate") for k in emu.ids} == {1}
    with pytest.raises(ConfigError):
        read_answers("ok\nyes\n", "answers.txt")
    assert read_answers("\nOK\n skip \nquit", "f") == ["ok", "ok", "skip", "quit"]
    assert np.all(robot.servo_id > 0)


def test_cli_with_an_answers_file_sets_the_one_fresh_servo(tmp_path, capsys):
    robot = resolve_robot("xl430-hexapod")
    key = int(robot.servo_id[4, 2])  # R2 joint 3's servo replaced by a new one
    answers = tmp_path / "answers.txt"
    answers.write_text("ok\n")
    with robot_emulator(robot, line_baud=True) as emu:  # the others at their IDs, 1 Mbps
        emu.preset(key, id=1, baud_rate=1)
        argv = ["setup-ids", "--robot", "xl430-hexapod", "--port", emu.device, "--answers", str(answers), "--json"]
        assert main([*argv, "--latency-ms", str(LATENCY_MS)]) == 0
        assert emu.bus_id(key) == key and emu.register(key, "baud_rate") == 3
    out = json.loads(capsys.readouterr().out)
    assert [(a["from_id"], a["from_baud_bps"], a["to_id"]) for a in out["assigned"]] == [(1, 57_600, key)]
    assert len(out["already"]) == 17
