"""The robot walking in MuJoCo, measured from ground truth against issue 4's goals."""

import numpy as np
import pytest

from hexcpg.cli import main
from hexcpg.cpg.gaits import GAIT_NAMES
from hexcpg.locomotion import touch as sensors
from hexcpg.locomotion.config import parse_transitions
from hexcpg.locomotion.controller import TOUCH_SIGN
from hexcpg.servos import servo_model
from hexcpg.sim.run import SimConfig, simulate_walk

AX12A = servo_model("AX-12A")  # the thesis robot's servo (Table 2.1), the catalogue's entry
SLOPES = {"uphill": "slope:10:0", "downhill": "slope:10:180", "across": "slope:10:90"}


@pytest.fixture(scope="module")
def flat():
    return {g: simulate_walk(SimConfig.of(gait=g, duration_s=60.0)) for g in GAIT_NAMES}


@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
@pytest.mark.parametrize("gait", GAIT_NAMES)
def test_flat_ground_each_gait(flat, gait):
    # Goals (thesis parameters: 2 s cycle, r = 70 mm): >= 90 % of the kinematic speed,
    # heading drift <= 2 deg/m, no fall in 60 s.
    r = flat[gait]
    assert not r.fell and r.duration_s == pytest.approx(60.0)
    assert r.speed_ratio >= 0.90
    assert r.heading_drift_deg_per_m <= 2.0
    # The actuator clamps at stall, so the peak torque cannot exceed it; bound the clamp's share
    # of joint-ticks and the torque the servo law demands before the clamp instead (measured
    # 60 s: no tick at the clamp; demand max 0.97-1.17 N m, p99 0.55-0.78 N m).
    assert r.torque_clamp_share <= 1e-3
    assert r.torque_demand_max_nm <= AX12A.stall_torque_nm and r.torque_demand_p99_nm <= 0.6 * AX12A.stall_torque_nm
    # actual contacts: duty factors near the design, and the body stays level
    # (feet touch a little longer than the schedule says: they land before the swing ends)
    designed = {"tripod": 0.5, "quadruped": 2 / 3, "wave": 5 / 6}[gait]
    assert all(abs(d - designed) < 0.08 for d in r.duty_factor.values())
    assert r.roll_max_deg < 3 and r.pitch_max_deg < 3


def test_thesis_touch_detector_works_with_these_joint_axes(flat):
    # Joint 1 turns about the vertical: in stance the ground's friction loads it one way,
    # in swing the leg's own swing loads it the other way. Its direction detects contact.
    for r in flat.values():
        assert r.touch_accuracy["joint1_direction"] >= 0.9
        assert r.touch_accuracy["joint1_direction"] > r.touch_accuracy["joint2_load"]
    log = flat["tripod"].log
    np.testing.assert_array_equal(sensors.calibrate_direction_sign(log.load[200:, :, 0], log.contact[200:]), TOUCH_SIGN)


# 10 s: the first 2 s cycle settles, four are measured. A uniform slope is the same under every
# cycle: over 30 s each cycle's roll and pitch maxima stayed within 0.15 deg of the others (with
# attitude control 0.5-0.8 and 0.85-1.3 deg, against the 2 deg bound; without, pitch 16.7-17.8),
# and the 10 s walks measured the same speeds to 0.3 % and the same pitch maxima.
SLOPE_S = 10.0


@pytest.fixture(scope="module")
def slopes():
    out = {
        name: simulate_walk(SimConfig.of(terrain=spec, duration_s=SLOPE_S, attitude_control=True))
        for name, spec in SLOPES.items()
    }
    out["uphill, no attitude control"] = simulate_walk(SimConfig.of(terrain=SLOPES["uphill"], duration_s=SLOPE_S))
    return out


@pytest.mark.parametrize("name", list(SLOPES))
def test_ten_degree_slopes_with_attitude_control(flat, slopes, name):
    r = slopes[name]
    assert not r.fell
    assert r.speed_mps >= 0.8 * flat["tripod"].speed_mps
    # the body is held level within +-2 deg (after the first cycle, which settles it)
    assert r.roll_max_deg <= 2.0 and r.pitch_max_deg <= 2.0


def test_without_attitude_control_the_body_tilts_with_the_slope(slopes):
    r = slopes["uphill, no attitude control"]
    assert not r.fell
    assert r.pitch_rms_deg > 8.0  # ~the 10 deg slope (the IMU sees it, nothing corrects it)


@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
def test_rough_terrain_for_60_s():
    r = simulate_walk(SimConfig.of(terrain="rough:0.02", duration_s=60.0, seed=3))
    assert not r.fell and r.speed_ratio > 0.8


def test_gait_transitions_while_walking():
    r = simulate_walk(SimConfig.of(duration_s=40.0, schedule=parse_transitions("quadruped@10,wave@20,tripod@30")))
    assert not r.fell
    # no jump in joint commands: no tick moves a joint further than the servo can turn in
    # it (59 rpm x 10 ms) plus one tick of quantisation
    assert r.command_step_max_rad <= AX12A.no_load_speed_rad_s * 0.01 + AX12A.rad_per_tick
    swing = r.log.swing
    assert swing[:1000].mean() == pytest.approx(0.5, abs=0.05)  # tripod ...
    assert swing[2200:3000].mean() == pytest.approx(1 / 6, abs=0.05)  # ... wave ...
    assert swing[3300:].mean() == pytest.approx(0.5, abs=0.05)  # ... and tripod again


def test_a_fast_tripod_within_the_servo_limits():
    # PhantomX's ROS stack (AX-12A) configures 0.082 m/s; the goal is twice that.
    r = simulate_walk(SimConfig.of(duration_s=20.0, period_s=1.0, step_length_m=0.1))
    assert not r.fell and r.speed_mps >= 2 * 0.082
    # within the limits: (almost) no tick at the clamp, and 99 % of joint-ticks demand less than
    # stall (measured 20 s: share 0, p99 1.21 N m; the max demand, 1.56 N m, passes stall briefly)
    assert r.torque_clamp_share <= 1e-3 and r.torque_demand_p99_nm < AX12A.stall_torque_nm


def test_sim_cli_contract(capsys, tmp_path):
    import json

    plot = tmp_path / "sim.png"
    assert (
        main(["sim", "--duration", "6", "--gait", "wave", "--terrain", "slope:5:90", "--plot", str(plot), "--json"])
        == 0
    )
    d = json.loads(capsys.readouterr().out)
    keys = {
        "gait",
        "terrain",
        "duration_s",
        "speed_mps",
        "ideal_speed_mps",
        "speed_ratio",
        "heading_drift_deg_per_m",
        "lateral_drift_m",
        "roll_max_deg",
        "pitch_max_deg",
        "fell",
        "duty_factor",
        "stability_margin_min_m",
        "touch_accuracy",
        "torque_max_nm",
        "realtime_factor",
    }
    assert (
        keys <= d.keys()
        and d["terrain"] == "slope:5:90"
        and set(d["duty_factor"]) == {"L1", "L2", "L3", "R3", "R2", "R1"}
    )
    assert plot.stat().st_size > 10_000
    for argv, words in [
        (["sim", "--terrain", "slope:90"], "< 90"),
        (["sim", "--duration", "-1"], "duration"),
        (["sim", "--video", "x.avi"], "ending in .mp4 or .gif"),
        (["sim", "--transitions", "wave"], "GAIT@"),
        (["sim", "--script", str(tmp_path / "none.jsonl")], "not found"),
    ]:
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert words in err and len(err.splitlines()) == 1
