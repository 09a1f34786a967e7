"""Tests of hexcpg.locomotion.config: the one walking configuration and its commands."""

import argparse
import math
import os

import numpy as np
import pytest

from hexcpg.cli.common import add_walk_options, config_from_args
from hexcpg.errors import ConfigError, ParameterError, UnknownNameError
from hexcpg.locomotion.config import (
    Command,
    CommandStream,
    WalkConfig,
    load_config,
    load_script,
    parse_transitions,
)


def parser():
    p = argparse.ArgumentParser()
    add_walk_options(p)
    return p


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_defaults():
    c = WalkConfig()
    assert (c.gait, c.preset, c.law) == ("tripod", "default", "pinv")
    assert c.period_s is None and c.step_length_m is None and c.lift_m is None
    assert (c.heading_rad, c.yaw_rate_rad_s, c.control_hz, c.duration_s) == (0.0, 0.0, 100.0, 20.0)
    assert (c.attitude_control, c.heading_hold, c.touch_feedback) == (False, True, False)
    assert c.schedule == ()


@pytest.mark.parametrize(
    "kwargs, option, allowed",
    [
        ({"period_s": 0.0}, "--period", "> 0"),
        ({"period_s": math.inf}, "--period", "> 0"),
        ({"step_length_m": 0.3}, "--step-length", "[0, 0.2]"),
        ({"step_length_m": -0.01}, "--step-length", "[0, 0.2]"),
        ({"lift_m": 0.1}, "--lift", "[0, 0.08]"),
        ({"heading_rad": math.nan}, "--heading", "finite"),
        ({"yaw_rate_rad_s": math.inf}, "--yaw-rate", "finite"),
        ({"control_hz": 0.0}, "--rate", "[10, 1000]"),
        ({"control_hz": 9.99}, "--rate", "[10, 1000] Hz (ticks of at most 0.1 s)"),
        ({"control_hz": 2000.0}, "--rate", "[10, 1000]"),
        ({"duration_s": -1.0}, "--duration", "> 0"),
        ({"heading_hold": 1}, "--no-heading-hold", "true or false"),
        ({"schedule": (Command(gait="wave"),)}, "schedule", "t given"),
        ({"duty_factor": 0.4}, "duty_factor", "[0.5, 0.95] for the tripod"),
        ({"duty_factor": 0.6, "schedule": (Command(t_s=1, gait="wave"),)}, "duty_factor", "for the wave"),
        ({"duty_factor": 1.0}, "duty_factor", "(0, 0.95]"),
        ({"stand_femur_rad": 2.0}, "stand_femur", "+-1.571 rad"),
        ({"coupling_lag": 1.0}, "coupling_lag", "[0, 1) cycles"),
        ({"coupling_scale": 0.0}, "coupling_scale", "> 0"),
        ({"coupling_sharpness": 1.0, "preset": "thesis"}, "coupling_scale", "unset with the thesis preset"),
        ({"attitude_kp": 1.5}, "attitude_kp", "[0, 1] rad/rad"),
        ({"attitude_ki_per_s": 150.0}, "attitude_ki", "<= the control rate, 100 /s"),
        ({"heading_gain_per_s": -1.0}, "heading_gain", ">= 0 /s"),
    ],
)
def test_walkconfig_parameter_errors(kwargs, option, allowed):
    with pytest.raises(ParameterError) as e:
        WalkConfig(**kwargs)
    assert e.value.name == option
    assert option in str(e.value) and allowed in str(e.value)


@pytest.mark.parametrize(
    "kwargs, kind", [({"gait": "gallop"}, "gait"), ({"preset": "fast"}, "preset"), ({"law": "jt"}, "tracking law")]
)
def test_walkconfig_unknown_names(kwargs, kind):
    with pytest.raises(UnknownNameError) as e:
        WalkConfig(**kwargs)
    assert e.value.kind == kind and "choose one of" in str(e.value)


def test_schedule_sorted_and_open_loop():
    c = WalkConfig(
        schedule=(Command(t_s=5, gait="wave"), Command(t_s=1, stop=True)), attitude_control=True, touch_feedback=True
    )
    assert [x.t_s for x in c.schedule] == [1.0, 5.0]
    o = c.open_loop()
    assert (o.attitude_control, o.heading_hold, o.touch_feedback) == (False, False, False)
    assert o.schedule == c.schedule and c.attitude_control


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"t_s": -1, "gait": "wave"}, "t"),
        ({"period_s": 0}, "period"),
        ({"step_length_m": 0.25}, "step_length"),
        ({"speed_mps": -0.1}, "speed"),
        ({"heading_rad": math.nan}, "heading"),
        ({"yaw_rate_rad_s": math.inf}, "yaw_rate"),
        ({"t_s": 1.0}, "command"),
        ({}, "command"),
        ({"leg_scale": (1.0,) * 5}, "leg_scale"),
        ({"leg_scale": (1.0,) * 5 + (2.5,)}, "leg_scale"),
        ({"leg_scale": 1.0}, "leg_scale"),
    ],
)
def test_command_errors(kwargs, name):
    with pytest.raises(ParameterError) as e:
        Command(**kwargs)
    assert e.value.name == name


def test_command_changes_and_unknown_gait():
    with pytest.raises(UnknownNameError):
        Command(gait="gallop")
    c = Command(t_s=2, gait="wave", speed_mps=0.1)
    assert c.changes() == {"gait": "wave", "speed_mps": 0.1}
    assert Command(stop=True).changes() == {"stop": True}
    assert Command(heading_rad=0.5).changes() == {"heading_rad": 0.5}


def test_command_from_json_obj():
    c = Command.from_json_obj(
        {
            "t": 1,
            "gait": "wave",
            "heading": 0.5,
            "yaw_rate": 0.1,
            "period": 1.5,
            "step_length": 0.05,
            "speed": 0.02,
            "stop": True,
        },
        "x",
    )
    assert c == Command(1.0, "wave", 0.5, 0.1, 1.5, 0.05, 0.02, True)
    with pytest.raises(ConfigError) as e:
        Command.from_json_obj({"step_lenght": 0.05}, "stdin:4")
    assert "stdin:4" in str(e.value) and "did you mean 'step_length'" in str(e.value)
    assert e.value.key == "step_lenght"
    with pytest.raises(ConfigError) as e:
        Command.from_json_obj({"period": "2"}, "w")
    assert e.value.key == "period" and "number" in str(e.value)
    with pytest.raises(ConfigError) as e:
        Command.from_json_obj({"speed": True}, "w")
    assert e.value.key == "speed" and "number" in str(e.value)
    with pytest.raises(ConfigError) as e:
        Command.from_json_obj({"stop": 1}, "w")
    assert e.value.key == "stop" and "true or false" in str(e.value)
    with pytest.raises(ConfigError) as e:
        Command.from_json_obj({"period": -2}, "w")
    assert e.value.key == "period" and "> 0" in str(e.value)
    with pytest.raises(ConfigError) as e:
        Command.from_json_obj({"gait": "gallop"}, "w")
    assert e.value.key == "gait" and "tripod" in str(e.value)


def test_parse_transitions():
    cmds = parse_transitions("wave@8, quadruped@4")
    assert [(c.t_s, c.gait) for c in cmds] == [(4.0, "quadruped"), (8.0, "wave")]
    for bad in ("wave", "wave@", "@3", "wave@x", "wave@-1", "wave@inf", ""):
        with pytest.raises(ParameterError) as e:
            parse_transitions(bad)
        assert e.value.name == "--transitions" and "quadruped@10,wave@20" in str(e.value)
    with pytest.raises(UnknownNameError):
        parse_transitions("gallop@3")


def test_toml_round_trip(tmp_path):
    c = WalkConfig(
        gait="wave",
        preset="thesis",
        law="dls",
        period_s=1.5,
        step_length_m=0.05,
        lift_m=0.03,
        heading_rad=-0.25,
        yaw_rate_rad_s=0.1,
        control_hz=250.0,
        attitude_control=True,
        heading_hold=False,
        touch_feedback=True,
        duration_s=7.5,
        schedule=(
            Command(t_s=3, gait="tripod", speed_mps=0.02),
            Command(t_s=1e-5, heading_rad=0.3),
            Command(t_s=6, stop=True),
        ),
    )
    path = write(tmp_path, "walk.toml", c.to_toml())
    assert load_config(path) == c
    assert load_config(write(tmp_path, "d.toml", WalkConfig().to_toml())) == WalkConfig()
    d = c.to_dict()
    assert d["period"] == 1.5 and d["schedule"][0] == {"t": 1e-5, "heading": 0.3}
    assert WalkConfig().to_dict()["lift"] is None
    searched = WalkConfig(
        duty_factor=0.6,
        stand_femur_rad=0.1,
        stand_tibia_rad=-0.05,
        coupling_scale=1.4,
        coupling_lag=0.3,
        coupling_sharpness=2.5,
        attitude_kp=0.5,
        attitude_ki_per_s=4.0,
        heading_gain_per_s=2.0,
    )
    assert load_config(write(tmp_path, "s.toml", searched.to_toml())) == searched


def test_leg_scale_round_trips_and_a_stroke_over_the_limit_is_refused():
    from hexcpg.locomotion.controller import Controller

    cmd = Command.from_json_obj({"t": 1, "leg_scale": [1, 1, 1, 0.5, 0.5, 0.5]}, "x")
    assert cmd.leg_scale == (1.0, 1.0, 1.0, 0.5, 0.5, 0.5)
    assert Command.from_json_obj(cmd.to_json_obj(), "x") == cmd
    c = Controller(WalkConfig(step_length_m=0.12, schedule=(cmd,)))
    with pytest.raises(ParameterError, match="at most 0.2 m"):
        c.submit(Command(leg_scale=(2.0,) * 6))  # 0.24 m strokes
    with pytest.raises(ConfigError, match="a list of 6 numbers"):
        Command.from_json_obj({"leg_scale": "wide"}, "x")


def test_a_stand_the_robot_cannot_take_is_refused_before_anything_moves():
    from hexcpg.locomotion.controller import Controller

    with pytest.raises(ParameterError, match="joint 3's limits"):
        Controller(WalkConfig(stand_tibia_rad=0.9))  # the shipped leg's joint 3 stands at 0 of +-45 degrees
    c = Controller(WalkConfig(stand_femur_rad=0.1))
    assert c.q_stand[:, 1] == pytest.approx(np.radians(60.0) + 0.1)  # leg.standing_q_deg joint 2 + 0.1
    with pytest.raises(ParameterError, match="duty factor 0.6 allows"):
        Controller(WalkConfig(duty_factor=0.6)).submit(Command(gait="wave"))


def test_load_config_errors(tmp_path):
    with pytest.raises(ConfigError) as e:
        load_config(tmp_path / "missing.toml")
    assert e.value.key == "file" and "not found" in str(e.value)
    with pytest.raises(ConfigError) as e:
        load_config(write(tmp_path, "a.toml", "gait = 'wave'\nstep_lenght = 0.05\n"))
    assert e.value.key == "step_lenght" and "did you mean 'step_length'" in str(e.value)
    assert "a.toml" in str(e.value) and "allowed:" in str(e.value)
    with pytest.raises(ConfigError) as e:
        load_config(write(tmp_path, "bad.toml", "gait = 'wave'\nperiod = = 2\n"))
    assert e.value.key == "toml" and "bad.toml" in str(e.value) and "line 2" in str(e.value)
    with pytest.raises(ConfigError) as e:
        load_config(write(tmp_path, "b.toml", "period = '2'\n"))
    assert e.value.key == "period" and "number" in str(e.value)
    with pytest.raises(ConfigError) as e:
        load_config(write(tmp_path, "c.toml", "heading_hold = 1\n"))
    assert e.value.key == "heading_hold" and "true or false" in str(e.value)
    with pytest.raises(ConfigError) as e:
        load_config(write(tmp_path, "d.toml", "control_hz = 5000\n"))
    assert e.value.key == "control_hz" and "[10, 1000]" in str(e.value)
    with pytest.raises(ConfigError) as e:
        load_config(write(tmp_path, "e.toml", "law = 'jt'\n"))
    assert e.value.key == "law" and "pinv" in str(e.value)
    with pytest.raises(ConfigError) as e:
        load_config(write(tmp_path, "f.toml", "[[schedule]]\nt = 1\ngait = 'wave'\n[[schedule]]\nt = 2\nperiod = -1\n"))
    assert e.value.key == "schedule[1].period" and "> 0" in str(e.value)
    with pytest.raises(ConfigError) as e:
        load_config(write(tmp_path, "g.toml", "[[schedule]]\ngait = 'wave'\n"))
    assert e.value.key == "schedule[0].t"


def test_load_script(tmp_path):
    path = write(
        tmp_path, "plan.jsonl", '# a plan\n{"t": 5, "stop": true}\n\n{"t": 2, "gait": "wave"}\n{"t": 2, "heading": 1}\n'
    )
    cmds = load_script(path)
    assert [(c.t_s, c.gait, c.heading_rad, c.stop) for c in cmds] == [
        (2.0, "wave", None, False),
        (2.0, None, 1.0, False),
        (5.0, None, None, True),
    ]
    for text, key in (
        ('{"t": 1, "gait": "wave"}\n\n{"t": 2, "gait": }\n', "json"),
        ('{"t": 1, "gait": "wave"}\n#\n{"gait": "wave"}\n', "t"),
        ('{"t": 1, "stop": true}\n\n{"t": 2, "speeed": 1}\n', "speeed"),
        ('{"t": 1, "stop": true}\n\n{"t": 2}\n', "command"),
    ):
        with pytest.raises(ConfigError) as e:
            load_script(write(tmp_path, "plan.jsonl", text))
        assert "plan.jsonl:3" in str(e.value) and e.value.key == key
    with pytest.raises(ConfigError) as e:
        load_script(tmp_path / "none.jsonl")
    assert e.value.key == "file"


def test_config_from_args_precedence(tmp_path):
    cfg = write(
        tmp_path,
        "walk.toml",
        "gait = 'wave'\nperiod = 3.0\nlaw = 'dls'\nattitude_control = true\n[[schedule]]\nt = 9\nstop = true\n",
    )
    script = write(tmp_path, "plan.jsonl", '{"t": 6, "speed": 0.01}\n')
    args = parser().parse_args(
        [
            "--config",
            str(cfg),
            "--period",
            "1.25",
            "--rate",
            "200",
            "--transitions",
            "quadruped@4",
            "--script",
            str(script),
            "--no-heading-hold",
            "--touch-feedback",
        ]
    )
    c = config_from_args(args)
    assert (c.gait, c.law, c.period_s, c.control_hz) == ("wave", "dls", 1.25, 200.0)
    assert (c.attitude_control, c.heading_hold, c.touch_feedback) == (True, False, True)
    assert [x.t_s for x in c.schedule] == [4.0, 6.0, 9.0]
    c = config_from_args(parser().parse_args(["--config", str(cfg), "--attitude-control", "--open-loop"]))
    assert (c.attitude_control, c.heading_hold, c.touch_feedback) == (False, False, False)
    assert c.gait == "wave"
    assert config_from_args(parser().parse_args([])) == WalkConfig()
    base = WalkConfig(gait="wave")
    assert config_from_args(parser().parse_args(["--law", "thesis"]), base) == WalkConfig(gait="wave", law="thesis")
    with pytest.raises(ParameterError) as e:
        config_from_args(parser().parse_args(["--period", "-1"]))
    assert e.value.name == "--period"


def test_walk_options_reject_bad_numbers(capsys):
    for argv in (["--period", "abc"], ["--heading", "nan"], ["--duration", "inf"], ["--commands", "x"]):
        with pytest.raises(SystemExit):
            parser().parse_args(argv)
        assert argv[0] in capsys.readouterr().err
    args = parser().parse_args(["--commands", "-", "--log", "w.csv", "--heading", "-0.5"])
    assert (args.commands, args.log, args.heading, args.gait, args.open_loop) == ("-", ["w.csv"], -0.5, None, False)


def test_command_stream_over_pipe():
    r, w = os.pipe()
    errors = []
    stream = CommandStream(r, on_error=errors.append)
    try:
        assert stream.poll() == [] and not stream.eof
        os.write(w, b'{"gait": "wave"}\n{"speed": "fast"}\n{"t": 3, "stop": true}\n{"heading"')
        cmds = stream.poll()
        assert cmds == [Command(gait="wave"), Command(t_s=3.0, stop=True)]
        assert len(errors) == 1 and "stdin:2" in errors[0] and "speed" in errors[0]
        os.write(w, b': 0.5}\n{"yaw_rate": 0.2}')
        assert stream.poll() == [Command(heading_rad=0.5)]
        os.close(w)
        w = None
        assert stream.poll() == [Command(yaw_rate_rad_s=0.2)]
        assert stream.eof and stream.poll() == [] and len(errors) == 1
    finally:
        if w is not None:
            os.close(w)
        os.close(r)


def test_command_stream_default_on_error(capsys):
    r, w = os.pipe()
    try:
        os.write(w, b"not json\n")
        os.close(w)
        assert CommandStream(r, name="cmds").poll() == []
    finally:
        os.close(r)
    assert "hexcpg: ignored command: cmds:1" in capsys.readouterr().err


def test_option_fields_maps_every_walking_option_to_its_field_and_a_switch_only_when_on():
    from hexcpg.locomotion.config import option_fields

    assert option_fields(vars(parser().parse_args([]))) == {}
    argv = "--gait wave --preset thesis --law dls --period 1.5 --step-length 0.05 --lift 0.02 --heading 0.1"
    argv += " --yaw-rate 0.2 --rate 200 --duration 3 --attitude-control --touch-feedback --no-heading-hold"
    assert option_fields(vars(parser().parse_args(argv.split()))) == {
        "gait": "wave",
        "preset": "thesis",
        "law": "dls",
        "period_s": 1.5,
        "step_length_m": 0.05,
        "lift_m": 0.02,
        "heading_rad": 0.1,
        "yaw_rate_rad_s": 0.2,
        "control_hz": 200.0,
        "duration_s": 3.0,
        "attitude_control": True,
        "touch_feedback": True,
        "heading_hold": False,
    }
    assert option_fields({"period": 0.0, "no_heading_hold": False, "duty_factor": 0.9}) == {"period_s": 0.0}
