"""Shipped robots and --robot NAME|FILE.toml."""

import json
from importlib import resources

import numpy as np
import pytest

from hexcpg.cli import main
from hexcpg.errors import ConfigError
from hexcpg.robot import load_robot
from hexcpg.shipped_robots import SHIPPED_ROBOTS, resolve_robot, robot_summary, shipped_robot


def _same(a, b):
    return a.name == b.name and all(
        np.array_equal(getattr(a, f), getattr(b, f)) for f in ("mount_xyz", "standing_q", "lower", "upper", "servo_id")
    )


def test_the_default_is_the_thesis_robot_by_name_and_by_file(tmp_path):
    default = load_robot()
    assert _same(resolve_robot(None), default) and _same(resolve_robot("thesis-hexapod"), default)
    copy = tmp_path / "mine.toml"
    copy.write_text(
        (resources.files("hexcpg.data") / "default_robot.toml")
        .read_text()
        .replace('name = "thesis-hexapod"', 'name = "mine"')
    )
    mine = resolve_robot(str(copy))
    assert mine.name == "mine" and mine.source == str(copy)


def test_every_shipped_robot_loads_and_a_misspelt_name_is_refused_with_the_nearest():
    for name in SHIPPED_ROBOTS:
        r = shipped_robot(name)
        s = robot_summary(name, r)
        assert sum(s["servos"].values()) == 6 * len(r.dh)
        assert s["stand_height_m"] > 0  # every foot below its hip at the stand
    with pytest.raises(ConfigError, match="did you mean 'thesis-hexapod'"):
        resolve_robot("thesis-hexapd")
    with pytest.raises(ConfigError, match="cannot be read"):
        resolve_robot("missing.toml")


def test_cli_robots_lists_them_and_export_takes_a_name(tmp_path, capsys):
    rc = main(["robots", "--json"])
    res = capsys.readouterr()
    assert rc == 0, res.err
    rows = {r["name"]: r for r in json.loads(res.out)["robots"]}
    assert set(rows) == set(SHIPPED_ROBOTS)
    assert rows["thesis-hexapod"]["servos"] == {"AX-12A": 24}
    rc = main(["export", "--robot", "thesis-hexapd", "--urdf", str(tmp_path / "a.urdf")])
    err = capsys.readouterr().err
    assert rc == 2 and "did you mean 'thesis-hexapod'" in err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "a.urdf").exists()
