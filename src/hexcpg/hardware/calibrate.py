"""Measure each servo's zero and direction by hand (``hexcpg calibrate``).

With every torque off, leg by leg:

1. the owner holds the leg in the **reference pose** (:func:`reference_pose`: the coxa straight
   out, the femur horizontal, the tibia vertical for a 3-joint leg; the stand for others), and
   every joint's ticks are read;
2. for each joint the owner moves it by hand the way that lifts the foot (or, for a joint that
   mostly swings it, moves it forward) by about :data:`HAND_MOVE_DEG`; the sign of the ticks'
   change against the sign that motion has in joint angle (the leg's Jacobian at the
   reference pose) is the servo's ``direction``;
3. the zero follows: ``zero = q_ref - direction * (ticks - centre) * rad_per_tick``
   (:class:`~hexcpg.servo_units.ServoMap`'s position formula solved for ``zero``).

Refused, before anything is written (:class:`CalibrationError`): a joint that did not move
(under :data:`MIN_MOVE_DEG`), a servo whose measured zero leaves part of its joint's range
outside the servo's travel, and a stand pose the calibrated servos cannot reach. The
description is then written atomically (:func:`write_description`: only its ``[servos]``
``direction`` and ``zero_deg`` change), and :func:`check_stand` stands the robot at low speed
and compares the joints read with the stand pose. Every torque is off on any fault or interrupt
until the stand check turns them on.
"""

from __future__ import annotations

import math
import re
import sys
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError, HexcpgError
from ..kinematics.body import foot_jacobians, foot_positions
from ..legs import LEG_NAMES
from ..robot import Robot
from ..servo_units import ServoMap
from ..servos import ServoModel, robot_protocol, servo_model

HAND_MOVE_DEG = 15.0  # asked of the owner: enough to read a sign well past the servo's dead band
MIN_MOVE_DEG = 3.0  # a joint moved less than this by hand has not been moved (a sign would be noise)
STAND_SPEED_RAD_S = 1.0  # the stand check's goal speed: about 57 deg/s, slow enough to stop by hand
STAND_TOLERANCE_DEG = 2.0  # the stand check: every joint read within this of the stand pose
STAND_TIMEOUT_S = 5.0  # s: at 1 rad/s any joint crosses its range within ~5 s
STAND_POLL_S = 0.05
STAND_TRIMS = 8  # reads and re-commands of the stand once reached (check_stand)
STAND_SETTLE_S = 0.3  # s a trimmed goal is held before the joints are read again
# half of what a joint lacks, a trim: all of it, the quantised reads and the gears' friction made it ring
STAND_TRIM_GAIN = 0.5
STAND_TRIM_MAX_DEG = 5.0  # a trim never takes a goal further than this from the stand pose
READ_TRIES = 3  # each read asked up to 3 times before its servo is called silent


class CalibrationError(HexcpgError):
    def __init__(self, joint: str, message: str):
        self.joint = joint
        super().__init__(f"{joint}: {message}")


@dataclass(frozen=True)
class Ask:
    """One thing the owner is asked to do: hold ``leg`` in the reference pose (``joint`` None),
    or move ``joint`` (0-based) by hand by ``sign`` times :data:`HAND_MOVE_DEG` from it.

    ``target``: the leg's joint angles asked (rad, as the description's joints), the reference
    pose or that pose with the joint moved; ``pose``: where an owner's view can read every
    joint now (rad, (6, n), by the description as it stands, NaN for a servo that did not
    answer), or None (:func:`run_calibration` gives it).
    """

    leg: int
    joint: int | None
    sign: int
    text: str
    target: tuple[float, ...] = ()
    pose: Callable[[], np.ndarray] | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class JointCalibration:
    leg: str
    joint: int  # 1-based
    reference_ticks: int
    moved_ticks: int
    direction: int
    zero_deg: float
    old_direction: int
    old_zero_deg: float


@dataclass(frozen=True)
class Calibration:
    joints: tuple[JointCalibration, ...]
    reference_deg: tuple[float, ...]

    def to_dict(self) -> dict[str, Any]:
        return {"reference_deg": list(self.reference_deg), "joints": [asdict(j) for j in self.joints]}

    def arrays(self, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """(direction, zero rad), each (6, n)."""
        d = np.array([j.direction for j in self.joints]).reshape(shape)
        z = np.radians([j.zero_deg for j in self.joints]).reshape(shape)
        return d, z

    def changes(self) -> str:
        """The change, joint by joint, as the CLI shows it."""
        return "\n".join(
            f"{j.leg} joint {j.joint}: direction {j.old_direction:+d} -> {j.direction:+d}, "
            f"zero_deg {j.old_zero_deg:.2f} -> {j.zero_deg:.2f}"
            for j in self.joints
        )


def reference_pose(robot: Robot) -> tuple[np.ndarray, str]:
    """(n,) rad and its description: for 3-joint legs coxa straight out, femur horizontal and
    tibia vertical (the sign that puts the foot lower); for other legs the stand pose."""
    if robot.n_joints == 3:
        lows = []
        for q3 in (math.pi / 2, -math.pi / 2):
            q = np.array([0.0, 0.0, q3])
            if np.all(q >= robot.lower) and np.all(q <= robot.upper):
                lows.append((float(foot_positions(robot, np.tile(q, (len(LEG_NAMES), 1)))[0, 2]), q3))
        if lows:
            words = "coxa straight out from the body, femur horizontal, tibia vertical (foot down)"
            return np.array([0.0, 0.0, min(lows)[1]]), words
    q = robot.standing_q.copy()
    return q, "the stand pose: joint angles " + ", ".join(f"{math.degrees(a):.0f}" for a in q) + " deg"


MOTIONS = ("lifts the foot", "moves the foot forward", "moves the foot outwards, away from the body")


def hand_signs(robot: Robot, q_ref: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """(6, n) the sign in joint angle of the motion asked of each joint, and its words per joint:
    of the foot's motions up, forward and outwards (the leg frame's x_0, in the body frame), the
    one the joint moves it along most at the reference pose on every leg (never one it barely
    moves: a tibia hanging vertical swings the foot outwards, not up)."""
    jac = foot_jacobians(robot, np.tile(q_ref, (len(LEG_NAMES), 1)))  # (6, 3, n), body frame
    outward = robot.mount_rot[:, :, 0]  # (6, 3): each leg's x_0
    along = np.stack([jac[:, 2, :], jac[:, 0, :], np.einsum("lk,lkn->ln", outward, jac)], axis=1)  # (6, 3, n)
    signs = np.zeros((len(LEG_NAMES), robot.n_joints), dtype=int)
    words = []
    for j in range(robot.n_joints):
        m = int(np.argmax(np.abs(along[:, :, j]).min(axis=0)))
        words.append(MOTIONS[m])
        signs[:, j] = np.where(along[:, m, j] >= 0, 1, -1)
    return signs, words


def calibrate(
    robot: Robot,
    read_ticks: Callable[[int], list[int]],
    ask: Callable[[Ask], None],
    torque_off: Callable[[], None],
    limits: np.ndarray | None = None,
) -> Calibration:
    """Measure every joint (see the module's docstring). ``read_ticks(leg)``: the present
    ticks of that leg's joints; ``ask`` waits for the owner; ``torque_off`` is called first;
    ``limits``: the servos' angle limits in ticks (:func:`check_reach`)."""
    torque_off()
    units = ServoMap.of(robot)
    q_ref, pose_words = reference_pose(robot)
    signs, motion = hand_signs(robot, q_ref)
    out = []
    at_ref = tuple(float(a) for a in q_ref)
    for i, leg in enumerate(LEG_NAMES):
        ask(Ask(i, None, 0, f"Hold {leg} in the reference pose: {pose_words}; then press Enter", at_ref))
        ref = read_ticks(i)
        for j in range(robot.n_joints):
            how = f"by hand about {HAND_MOVE_DEG:.0f} deg the way that {motion[j]}, hold it, then press Enter"
            moved_to = list(at_ref)
            moved_to[j] += signs[i, j] * math.radians(HAND_MOVE_DEG)
            ask(Ask(i, j, int(signs[i, j]), f"Move {leg} joint {j + 1} {how}", tuple(moved_to)))
            moved = read_ticks(i)[j]
            out.append(_joint(robot, units, i, j, ref[j], moved, int(signs[i, j]), float(q_ref[j])))
            ask(Ask(i, None, 0, f"Put {leg} back in the reference pose; then press Enter", at_ref))
    cal = Calibration(tuple(out), tuple(float(math.degrees(a)) for a in q_ref))
    check_reach(robot, cal, limits)
    return cal


def _joint(
    robot: Robot, units: ServoMap, i: int, j: int, ref: int, moved: int, sign: int, q_ref: float
) -> JointCalibration:
    name = f"{LEG_NAMES[i]} joint {j + 1}"
    rpt, centre = float(units.rad_per_tick[j]), float(units.centre[j])
    if abs(moved - ref) * rpt < math.radians(MIN_MOVE_DEG):
        raise CalibrationError(
            name,
            f"it moved {math.degrees(abs(moved - ref) * rpt):.1f} deg by hand, under {MIN_MOVE_DEG:g} deg: "
            f"move it about {HAND_MOVE_DEG:g} deg",
        )
    direction = sign if moved > ref else -sign
    zero = q_ref - direction * (ref - centre) * rpt
    return JointCalibration(
        LEG_NAMES[i],
        j + 1,
        int(ref),
        int(moved),
        direction,
        round(math.degrees(zero), 4),
        int(robot.servo_direction[i, j]),
        float(math.degrees(robot.servo_zero[i, j])),
    )


def calibrated(robot: Robot, cal: Calibration) -> Robot:
    import dataclasses

    d, z = cal.arrays(robot.servo_id.shape)
    return dataclasses.replace(robot, servo_direction=d.astype(robot.servo_direction.dtype), servo_zero=z)


LIMIT_REGISTERS = (("cw_angle_limit", "ccw_angle_limit"), ("min_position_limit", "max_position_limit"))


def check_reach(robot: Robot, cal: Calibration, limits: np.ndarray | None = None) -> None:
    """CalibrationError unless, with the measured zeros and directions, every joint's range fits
    its servo's travel (else the pose read cannot have been the reference) and the stand its
    servo's angle limits ``limits`` ((6, n, 2) ticks, low and high; default the whole travel)."""
    units = ServoMap.of(calibrated(robot, cal))
    for k, jc in enumerate(cal.joints):
        i, j = divmod(k, robot.n_joints)
        name, top = f"{jc.leg} joint {jc.joint}", int(units.max_tick[j])

        def tick(a: float, i: int = i, j: int = j) -> float:
            return float(units.centre[j] + units.direction[i, j] * (a - units.zero[i, j]) / units.rad_per_tick[j])

        span = sorted((tick(robot.lower[j]), tick(robot.upper[j])))
        if span[0] < -0.5 or span[1] > top + 0.5:
            raise CalibrationError(
                name,
                f"the pose read is outside the joint's range: its range {math.degrees(robot.lower[j]):.0f}.."
                f"{math.degrees(robot.upper[j]):.0f} deg would be ticks {span[0]:.0f}..{span[1]:.0f}, the servo "
                f"turns 0..{top} (was the leg in the reference pose?)",
            )
        lo, hi = (0, top) if limits is None else (int(limits[i, j, 0]), int(limits[i, j, 1]))
        stand = tick(robot.standing_q[j])
        if not lo - 0.5 <= stand <= hi + 0.5:
            raise CalibrationError(
                name,
                f"the calibration puts the stand ({math.degrees(robot.standing_q[j]):.0f} deg) at tick {stand:.0f}, "
                f"outside the servo's angle limits {lo}..{hi}",
            )


def description_text(robot: Robot) -> str:
    """The TOML text of ``robot``'s description (a shipped one from the package)."""
    from importlib import resources

    if robot.source.startswith("<hexcpg>/"):
        return (resources.files("hexcpg.data") / robot.source.removeprefix("<hexcpg>/")).read_text()
    from ..inputs import read_text

    return read_text(robot.source, "--robot")


def with_calibration(text: str, cal: Calibration, shape: tuple[int, int]) -> str:
    """``text`` with its ``[servos]`` ``direction`` and ``zero_deg`` arrays replaced (the rest kept, comments too)."""
    d, z = cal.arrays(shape)
    rows = {
        "direction": "[" + ", ".join("[" + ", ".join(f"{int(v)}" for v in r) + "]" for r in d) + "]",
        "zero_deg": "[" + ", ".join("[" + ", ".join(f"{math.degrees(v):.4f}" for v in r) + "]" for r in z) + "]",
    }
    start = re.search(r"^\[servos\][ \t]*$", text, re.M)
    if start is None:
        raise CalibrationError("--robot", "its description has no [servos] table")
    end = re.search(r"^\[", text[start.end() :], re.M)
    s0 = start.end()
    e0 = s0 + end.start() if end else len(text)
    body = text[s0:e0]
    for key, value in rows.items():
        m = re.search(rf"^{key}[ \t]*=[ \t]*\[", body, re.M)
        if m is None:
            body = body.rstrip("\n") + f"\n{key} = {value}\n\n"
            continue
        depth, k = 0, m.end() - 1
        while True:
            depth += {"[": 1, "]": -1}.get(body[k], 0)
            k += 1
            if depth == 0:
                break
        body = body[: m.start()] + f"{key} = {value}" + body[k:]
    return text[:s0] + body + text[e0:]


def write_description(path: str | Path, robot: Robot, cal: Calibration) -> Robot:
    """Write the calibrated description to ``path`` atomically; returns it, loaded back."""
    import tomllib

    from ..outputs import atomic_output
    from ..robot import parse_robot

    text = with_calibration(description_text(robot), cal, robot.servo_id.shape)
    new = parse_robot(tomllib.loads(text), str(path))  # checked before the file is replaced
    with atomic_output(path) as tmp:
        tmp.write_text(text)
    return new


@dataclass(frozen=True)
class StandCheck:
    """The stand check: every joint's error from the stand pose (deg, as read at the end), whether
    it passed, how long it took, and the largest trim the servos' sag took (deg)."""

    max_error_deg: float
    errors_deg: tuple[float, ...]
    passed: bool
    took_s: float
    trim_deg: float = 0.0


def check_stand(bus: Any, robot: Robot, clock: Any = None) -> StandCheck:
    """Stand at :data:`STAND_SPEED_RAD_S` and compare the joints read with the stand pose;
    ``clock`` (``now``, ``sleep_until``; default the wall clock) paces the reads.

    Once every joint is within :data:`STAND_TOLERANCE_DEG`, the stand is trimmed
    :data:`STAND_TRIMS` times: each goal moves by :data:`STAND_TRIM_GAIN` of what its joint
    still lacks, read after :data:`STAND_SETTLE_S`, at most :data:`STAND_TRIM_MAX_DEG` from the
    stand pose in all and within the joint's limits. A servo holds a load a little short of its
    goal (its compliance: 1.2-1.7 deg at the femur under the body on the twin, feet 2.8-4.6 mm
    from the description's stand); trimmed, the joints read the stand pose to a tick or two, so
    the feet stand where the description puts them as far as the calibration is right."""
    from ..io.clock import WallClock

    clock = clock if clock is not None else WallClock()
    q = np.tile(robot.standing_q, (len(LEG_NAMES), 1))
    bus.set_speed(STAND_SPEED_RAD_S)
    bus.write_goals(q)
    bus.torque(True)
    t0 = clock.now()

    def error() -> np.ndarray:
        got = bus.read_positions()
        read = np.array([[got[(i, j)] for j in range(robot.n_joints)] for i in range(len(LEG_NAMES))])
        return read - q  # rad; NaN where a joint did not answer

    err, reached = np.full(q.shape, np.inf), False
    while not reached and clock.now() - t0 < STAND_TIMEOUT_S:
        err = error()
        reached = bool(np.degrees(np.abs(err)).max() <= STAND_TOLERANCE_DEG)
        if not reached:
            clock.sleep_until(clock.now() + STAND_POLL_S)
    goal, trim_max = q.copy(), math.radians(STAND_TRIM_MAX_DEG)
    if reached:
        for _ in range(STAND_TRIMS):
            lack = np.where(np.isfinite(err), err, 0.0)  # a joint that did not answer keeps its goal
            goal = np.clip(np.clip(goal - STAND_TRIM_GAIN * lack, q - trim_max, q + trim_max), robot.lower, robot.upper)
            bus.write_goals(goal)
            clock.sleep_until(clock.now() + STAND_SETTLE_S)
            err = error()
    errors = np.degrees(np.abs(err))
    worst, trim = float(errors.max()), float(np.degrees(np.abs(goal - q)).max())
    return StandCheck(worst, tuple(errors.ravel().tolist()), worst <= STAND_TOLERANCE_DEG, clock.now() - t0, trim)


def _every_torque_off(line: Any, torque_off: Callable[[], None]) -> None:
    """After a fault or an interrupt: the port freed (a read cut short leaves it in use), then every
    torque off; a failure is said on stderr and the fault that came first goes on."""
    try:
        line.free()
        torque_off()
    except (HexcpgError, OSError) as exc:
        sys.stderr.write(f"hexcpg: the torque could not be turned off on every servo ({exc}); it was off already\n")


def pose_reader(robot: Robot, read: Callable[[int, ServoModel], int | None]) -> Callable[[], np.ndarray]:
    """:attr:`Ask.pose` over ``read(servo ID, model)``, one servo's present position ticks (None:
    no answer): every joint in rad by ``robot`` as it stands, NaN where a servo did not answer."""
    units = ServoMap.of(robot)
    models, top = [servo_model(m) for m in robot.servo_models], units.max_tick.tolist()

    def pose() -> np.ndarray:
        q = np.full(robot.servo_id.shape, np.nan)
        for (i, j), sid in np.ndenumerate(robot.servo_id):
            value = read(int(sid), models[j])
            if value is not None and 0 <= value <= top[j]:
                q[i, j] = units.tick_to_rad(i, j, value, checked=False)
        return q

    return pose


def prompts_for(robot: Robot) -> int:
    """How many things :func:`calibrate` asks: a pose and, per joint, a move and the pose again, per leg."""
    return len(LEG_NAMES) * (1 + 2 * robot.n_joints)


@dataclass(frozen=True)
class CalibrationRun:
    calibration: Calibration
    robot: Robot  # the description written
    stand: StandCheck | None

    def to_dict(self) -> dict[str, Any]:
        return {**self.calibration.to_dict(), "stand": None if self.stand is None else asdict(self.stand)}

    def summary(self, out: str | Path) -> str:
        lines = [self.calibration.changes(), f"wrote {out}"]
        if self.stand is not None:
            verdict = "stands" if self.stand.passed else "does NOT stand"
            lines.append(
                f"{verdict}: every joint within {self.stand.max_error_deg:.2f} deg of the stand pose "
                f"(limit {STAND_TOLERANCE_DEG:g} deg) after {self.stand.took_s:.1f} s at {STAND_SPEED_RAD_S:g} rad/s; "
                f"its sag trimmed by at most {self.stand.trim_deg:.2f} deg"
            )
        return "\n".join(lines)


def run_calibration(
    robot: Robot,
    port: str,
    out: str | Path,
    ask: Callable[[Ask], str],
    baud_bps: int = 1_000_000,
    latency_ms: float = 8.0,
    stand: bool = True,
    clock: Any = None,
    expected_prompts: int | None = None,
) -> CalibrationRun:
    """Calibrate the servos on ``port`` (at their description IDs and ``baud_bps``), write the
    description to ``out``, then check the stand. ``ask`` answers ``ok`` or ``quit`` (a stop:
    nothing written). Every torque is off after any fault or interrupt. ``clock``: the stand
    check's (default the wall clock; a test's emulator passes its bus clock). ``expected_prompts``:
    the answers there are (a file), refused unless one a prompt, before anything is sent."""
    from .driver import bus_for
    from .scan import ScanPort, plan_scan

    if expected_prompts is not None and expected_prompts != prompts_for(robot):
        raise ConfigError(
            "--answers", "lines", f"{prompts_for(robot)} answers, one a prompt (it has {expected_prompts})"
        )
    protocol = robot_protocol(robot)
    models = [servo_model(m) for m in robot.servo_models]
    ids = robot.servo_id
    with ScanPort(port, plan_scan([protocol], [baud_bps], ids=ids.ravel().tolist(), latency_ms=latency_ms)) as line:
        line.set_baud(baud_bps)

        def torque_off() -> None:
            for (_i, j), sid in np.ndenumerate(ids):
                line.write(protocol, int(sid), models[j], "torque_enable", 0)

        def read(sid: int, model: ServoModel, name: str) -> int | None:
            for _ in range(READ_TRIES):  # a bus loses a reply now and then; a servo gone stays silent
                value, _ = line.read(protocol, sid, model, name)
                if value is not None:
                    return value
            return None

        def read_ticks(leg: int) -> list[int]:
            ticks = []
            for j in range(robot.n_joints):
                value = read(int(ids[leg, j]), models[j], "present_position")
                if value is None:
                    raise CalibrationError(
                        f"{LEG_NAMES[leg]} joint {j + 1}",
                        f"servo {int(ids[leg, j])} did not answer at {baud_bps} bps (run hexcpg scan)",
                    )
                ticks.append(value)
            return ticks

        pose = pose_reader(robot, lambda sid, model: line.read(protocol, sid, model, "present_position")[0])

        def owner(a: Ask) -> None:
            answer = ask(replace(a, pose=pose))
            if answer != "ok":
                raise CalibrationError(
                    LEG_NAMES[a.leg], f"{answer}: stopped by the owner: nothing written, every torque off"
                )

        def limits() -> np.ndarray:
            out = np.zeros((*ids.shape, 2), dtype=np.int64)
            for (i, j), sid in np.ndenumerate(ids):
                names = next(n for n in LIMIT_REGISTERS if any(r.name == n[0] for r in models[j].registers))
                for k, name in enumerate(names):
                    value = read(int(sid), models[j], name)
                    if value is None:
                        raise CalibrationError(
                            f"{LEG_NAMES[i]} joint {j + 1}",
                            f"servo {int(sid)} did not answer its {name} at {baud_bps} bps (run hexcpg scan)",
                        )
                    out[i, j, k] = value
            return out

        try:
            cal = calibrate(robot, read_ticks, owner, torque_off, limits())
        except BaseException:
            _every_torque_off(line, torque_off)  # a Ctrl-C inside a read (the page's pose) too
            raise
    new = write_description(out, robot, cal)
    if not stand:
        return CalibrationRun(cal, new, None)
    bus = bus_for(port, new, baud=baud_bps, latency_ms=latency_ms)
    try:
        check = check_stand(bus, new, clock)
    except BaseException:
        bus.torque(False)
        raise
    finally:
        bus.close()
    return CalibrationRun(cal, new, check)


__all__ = [
    "Ask",
    "Calibration",
    "CalibrationError",
    "JointCalibration",
    "StandCheck",
    "calibrate",
    "check_stand",
    "pose_reader",
    "reference_pose",
    "write_description",
]
