"""The excitation walk (``--excite``): chirps per joint at the stand, for ``hexcpg identify``.

A walk moves every joint at its own cycle's rate (0.5 Hz) and never asks a servo for more than it
can give, so a walk's log cannot fix the torque limit (``torque_scale``) and fixes the inertia,
friction and play only loosely (docs/identify.md). The excitation asks for each of them, safely:

1. the stand, held for :data:`HOLD_S` (the loads under the body's weight, at rest);
2. for each tripod (:data:`TRIPODS`, the tripod gait's triples): its three legs lifted by
   :data:`LIFT_RAD` on joint 2, each joint type in turn (joint 1, then 2, ...) swept on the three
   lifted legs at once by a logarithmic chirp of :data:`CHIRP_S` from :data:`CHIRP_F0_HZ` to
   :data:`CHIRP_F1_HZ` about its angle, the legs lowered, the stand held for :data:`SETTLE_S`.

Joint types are swept one after another, the same type on three legs at once: the fit's unknowns
are per servo model or per joint row (``j1..jn``, shared by the six legs), so what it needs is
every joint row excited, and three legs give it three times the data for the time. The other
tripod stands still, on the ground, so the body never sags (its static margin is checked).

The chirp's amplitude is at most :data:`CHIRP_AMPLITUDE_RAD`, and less where its speed would
pass :data:`SPEED_SHARE` of the joint's velocity limit (the amplitude falls as 1/f at the top of
the sweep): there a servo of the catalogue's model needs 1.1 x its stall torque, so the log shows
the torque limit (where the servo is weaker or slower than the catalogue's it shows it earlier).

Every command is checked before anything moves (:func:`check_plan`): finite, within the joint
limits, within :data:`SPEED_SHARE` of the velocity limits, the chirping feet :data:`MIN_CLEARANCE_M`
above the ground feet and :data:`MIN_FOOT_GAP_M` from them, the stance's static stability margin
at least :data:`MIN_MARGIN_M` (the body's centre over the three feet; the lifted legs' own weight
moves it by millimetres), first and last command the stand. :class:`ExciteController` plays it
through the one loop (:func:`hexcpg.io.loop.run`) as a :class:`~.controller.Controller` would walk,
so ``--log`` writes the same telemetry; :func:`walk_or_excite` picks it for ``hexcpg robot --excite``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

from ..errors import ParameterError
from ..kinematics.body import dh_rows, foot_positions
from ..kinematics.dh import chain_origins
from ..legs import N_LEGS, leg_indices
from ..robot import Robot
from ..stability import margins
from .config import Command, WalkConfig
from .controller import Action, Controller, Observation
from .sag import SagCompensation
from .walker import Tick

EXCITE_GAIT = "excite"  # the telemetry's gait column during the excitation
# the tripod gait's two triples (hexcpg.cpg.gaits): three legs on the ground hold the body, as they do walking
TRIPODS = (("L1", "L3", "R2"), ("L2", "R3", "R1"))
HOLD_S = 1.0  # s at the stand first: the move there settles, and the loads at rest fix the gain under load
SETTLE_S = 0.5  # s at the stand after each tripod's chirps (the last one ends the excitation)
LIFT_RAD = 0.5  # rad on joint 2, the way that raises the foot: 50 mm on the thesis robot (FK), 26 mm left under chirps
LIFT_S = 0.6  # s, the lift and the lowering, each a half cosine: peak 1.31 rad/s (21 % of the AX-12A's no-load speed)
CHIRP_S = 1.5  # s per joint type and tripod: 2.9 cycles of the sweep below
# Hz, the sweep: from the walk's own rate (its 2 s cycle; slower, a servo tracks statically and the
# stand and the walk show it) to about the servo's bandwidth (the default AX-12A model: kp = 1.5 N m /
# 0.15 rad, J = 5e-3 kg m^2: sqrt(kp / J) / 2 pi = 7.1 Hz; a slower servo, ramp 0.24 rad, J 8e-3:
# 4.2 Hz), where the delay and the inertia move the phase most (30 ms is 54 deg at 5 Hz). 6 Hz showed
# the torque limit on fewer ticks of a slow servo than 5 (17 against 20, 1 % of the log being 15)
CHIRP_F0_HZ = 0.5
CHIRP_F1_HZ = 5.0
# rad, at most, about each joint's angle (joint 1 outwards): joint 1 swings the lifted leg
# sideways, clear of the ground at any angle, and carries the whole leg's inertia, so it sweeps
# widest (a third of its +-60 deg) and is the joint whose servo shows its torque limit: with 0.3 rad
# the gain asked 10 % over the peak load on 6-14 ticks of its 150 (identify needs 1 % of the log, 15),
# with 0.4 on 18-23 (the catalogue's servo and a slow one); the others move the foot up and down
CHIRP_AMPLITUDE_RAD = (0.4, 0.2, 0.2, 0.2)
# of each joint's velocity limit (the robot's: the AX-12A's no-load speed, 6.18 rad/s), the most a
# command asks: at 5 Hz a catalogue servo's damping and inertia alone need 5.56 rad/s x |d + j w J|
# = 1.66 N m (d 0.243 N m s/rad, J 5.5e-3 kg m^2 with the leg), 1.1 x its stall torque, so its limit shows
SPEED_SHARE = 0.9
TAPER_S = 0.1  # s, each chirp fades in and out (a raised cosine): it starts and ends at rest; half a 5 Hz cycle
LIMIT_MARGIN_RAD = 0.05  # rad, the chirps keep this far inside the joint limits
MIN_CLEARANCE_M = 0.015  # m, a lifted foot's height over the stance feet, at every tick
MIN_FOOT_GAP_M = 0.05  # m, a chirping foot's distance (horizontal) from every foot on the ground
MIN_MARGIN_M = 0.03  # m, the stance tripod's static stability margin, ahead, behind and to the sides
# on a loop paced by the wall clock (hexcpg robot) a run lasts its duration on that clock, and ticks
# that overrun leave fewer ticks in it (the twin on this 2-core machine: 81 Hz of 100): the excitation
# is given this much more time, and ends itself once played (down to 67 Hz it plays whole)
PACED_SLACK = 1.5
# what a walk would change, and that an excitation does not have: argparse dest -> option
WALK_OPTIONS = {
    "gait": "--gait",
    "preset": "--preset",
    "law": "--law",
    "period": "--period",
    "step_length": "--step-length",
    "lift": "--lift",
    "heading": "--heading",
    "yaw_rate": "--yaw-rate",
    "duration": "--duration",
    "transitions": "--transitions",
    "script": "--script",
    "commands": "--commands",
    "attitude_control": "--attitude-control",
    "touch_feedback": "--touch-feedback",
    "sag_compensation": "--sag-compensation",
}


def excite_length_s(n_joints: int) -> float:
    """s, the excitation's length for legs of ``n_joints``: 16.4 s with four, 13.4 s with three."""
    return HOLD_S + len(TRIPODS) * (2 * LIFT_S + n_joints * CHIRP_S + SETTLE_S)


@dataclass(frozen=True)
class ExcitePlan:
    """The excitation, tick by tick: ``q`` (T, 6, n) rad commands, ``lifted`` (T, 6) bool,
    ``chirping`` (T,) bool, and ``segments`` (name, start s, end s): "stand", "lift L1 L3 R2",
    "chirp j1 L1 L3 R2", ..."""

    dt_s: float
    q: np.ndarray
    lifted: np.ndarray
    chirping: np.ndarray  # (T,) bool: a joint type is swept (the lifted legs fully up)
    segments: tuple[tuple[str, float, float], ...]

    @property
    def duration_s(self) -> float:
        return len(self.q) * self.dt_s


def chirp(t: np.ndarray, duration_s: float, amplitude_rad: float, speed_rad_s: float) -> np.ndarray:
    """A logarithmic sweep from :data:`CHIRP_F0_HZ` to :data:`CHIRP_F1_HZ` over ``duration_s``
    at times ``t`` (s from its start): amplitude ``amplitude_rad``, less where ``2 pi f A`` would
    pass ``speed_rad_s``, faded in and out over :data:`TAPER_S`."""
    k = CHIRP_F1_HZ / CHIRP_F0_HZ
    f = CHIRP_F0_HZ * k ** (t / duration_s)
    phase = 2 * math.pi * CHIRP_F0_HZ * duration_s / math.log(k) * (k ** (t / duration_s) - 1.0)
    amp = np.minimum(amplitude_rad, speed_rad_s / (2 * math.pi * f))
    edge = np.clip(np.minimum(t, duration_s - t) / TAPER_S, 0.0, 1.0)
    return amp * 0.5 * (1.0 - np.cos(math.pi * edge)) * np.sin(phase)


def _ramp(t: np.ndarray, duration_s: float) -> np.ndarray:
    """0 to 1 over ``duration_s``, a half cosine (at rest at both ends)."""
    return 0.5 * (1.0 - np.cos(math.pi * np.clip(t / duration_s, 0.0, 1.0)))


def lift_direction(robot: Robot, stand: np.ndarray) -> float:
    """+1 or -1: the way joint 2 turns to raise the foot from the stand (forward kinematics)."""
    z = []
    for s in (1.0, -1.0):
        q = np.array(stand, dtype=float)
        q[:, 1] += s * LIFT_RAD
        z.append(float(foot_positions(robot, q)[0, 2]))
    return 1.0 if z[0] > z[1] else -1.0


def excitation_plan(robot: Robot, dt_s: float, stand: np.ndarray) -> ExcitePlan:
    """The excitation at the control period ``dt_s`` from the stand ``stand`` (6, n) rad, checked
    (:func:`check_plan`; a robot it cannot excite safely: :class:`ParameterError`)."""
    stand = np.array(stand, dtype=float)
    n = robot.n_joints
    ticks = int(round(excite_length_s(n) / dt_s))
    t = np.arange(ticks) * dt_s
    lift = np.zeros((ticks, N_LEGS))  # 0 to 1: each leg's lift
    wave = np.zeros((ticks, N_LEGS, n))  # rad, the chirps
    chirping = np.zeros(ticks, bool)
    segments: list[tuple[str, float, float]] = [("stand", 0.0, HOLD_S)]
    sign = lift_direction(robot, stand)
    up = stand.copy()
    up[:, 1] += sign * LIFT_RAD
    # each joint's chirp fits inside its limits about the lifted pose
    room = np.minimum(up.min(axis=0) - robot.lower, robot.upper - up.max(axis=0)) - LIMIT_MARGIN_RAD
    amp = np.minimum(CHIRP_AMPLITUDE_RAD[:n], room)
    if np.any(amp <= 0):
        j = int(np.argmin(amp))
        raise ParameterError(
            "--excite", robot.name, f"a robot whose joint {j + 1} has room for a chirp about its lifted stand"
        )
    t0 = HOLD_S
    for tripod in TRIPODS:
        legs = np.array(leg_indices(tripod))
        names = " ".join(tripod)
        end = t0 + 2 * LIFT_S + n * CHIRP_S
        during = (t >= t0) & (t < end)
        height = np.where(t < end - LIFT_S, _ramp(t - t0, LIFT_S), 1.0 - _ramp(t - (end - LIFT_S), LIFT_S))
        lift[np.ix_(during, legs)] = height[during, None]
        segments.append((f"lift {names}", t0, t0 + LIFT_S))
        c0 = t0 + LIFT_S
        for j in range(n):
            inside = (t >= c0) & (t < c0 + CHIRP_S)
            speed = SPEED_SHARE * float(robot.velocity_limit[j])
            w = chirp(t[inside] - c0, CHIRP_S, float(amp[j]), speed)
            wave[np.ix_(inside, legs, np.array([j]))] = w[:, None, None]
            chirping |= inside
            segments.append((f"chirp j{j + 1} {names}", c0, c0 + CHIRP_S))
            c0 += CHIRP_S
        segments.append((f"lower {names}", c0, end))
        segments.append(("stand", end, end + SETTLE_S))
        t0 = end + SETTLE_S
    # a chirp's taper adds a little to its sweep's speed: each joint's chirps scaled to stay under
    # SPEED_SHARE (a leg is fully lifted while it chirps, so the lifts' speed does not add)
    top = np.abs(np.diff(wave, axis=0)).max(axis=(0, 1)) / dt_s
    wave *= np.minimum(1.0, SPEED_SHARE * robot.velocity_limit / np.maximum(top, 1e-12))
    q = stand + wave
    q[:, :, 1] += sign * LIFT_RAD * lift
    plan = ExcitePlan(dt_s, q, lift > 0, chirping, tuple(segments))
    check_plan(plan, robot, stand)
    return plan


def feet_of(robot: Robot, q: np.ndarray) -> np.ndarray:
    """(K, 6, 3) m, the feet in the body frame at K ticks' joint angles ``q`` (K, 6, n) at once
    (:func:`hexcpg.kinematics.dh.chain_origins` over every leg of every tick, then each mount)."""
    k, legs, n = q.shape
    ends = chain_origins(q.reshape(k * legs, n), dh_rows(robot))[:, -1].reshape(k, legs, 3)
    return np.einsum("lij,klj->kli", robot.mount_rot, ends) + robot.mount_xyz


def check_plan(plan: ExcitePlan, robot: Robot, stand: np.ndarray) -> None:
    """Every command of ``plan`` safe, or :class:`ParameterError` naming the first fault: finite,
    within the limits and :data:`SPEED_SHARE` of the velocity limits, the chirping feet clear of the
    ground, the stance stable, the first and last command the stand."""
    q, dt = plan.q, plan.dt_s

    def fail(what: str) -> ParameterError:
        return ParameterError("--excite", robot.name, f"a robot the excitation keeps safe ({what})")

    if not np.isfinite(q).all():
        raise fail("a command is not finite")
    if np.any(q < robot.lower - 1e-12) or np.any(q > robot.upper + 1e-12):
        raise fail("a command passes a joint limit")
    speed = np.abs(np.diff(q, axis=0)).max(axis=(0, 1)) / dt
    if np.any(speed > SPEED_SHARE * robot.velocity_limit * (1 + 1e-9)):
        raise fail(f"a joint moves at {speed.max():.2f} rad/s, over {SPEED_SHARE:.0%} of its limit")
    if not (np.allclose(q[0], stand, rtol=0, atol=1e-12) and np.allclose(q[-1], stand, rtol=0, atol=1e-12)):
        raise fail("it does not start and end at the stand")
    ground = float(foot_positions(robot, stand)[:, 2].min())
    ticks = np.flatnonzero(plan.chirping)
    feet, lifted = feet_of(robot, q[ticks]), plan.lifted[ticks]  # (K, 6, 3), (K, 6)
    z = np.where(lifted, feet[:, :, 2], np.inf).min()
    if z < ground + MIN_CLEARANCE_M:
        raise fail(f"a lifted foot {1e3 * (z - ground):.0f} mm up, under {1e3 * MIN_CLEARANCE_M:g} mm")
    apart = np.linalg.norm(feet[:, :, None, :2] - feet[:, None, :, :2], axis=3)  # (K, 6, 6)
    gap = np.where(lifted[:, :, None] & ~lifted[:, None, :], apart, np.inf).min()
    if gap < MIN_FOOT_GAP_M:
        raise fail(f"a lifted foot {1e3 * gap:.0f} mm from a foot on the ground, under {1e3 * MIN_FOOT_GAP_M:g} mm")
    for tripod in {tuple(row) for row in plan.lifted if row.any()}:  # the stance feet stand still at the stand
        down = ~np.array(tripod)
        feet = foot_positions(robot, stand)[:, :2]
        m = min(margins(feet, down, (0.0, 0.0), h).longitudinal_m for h in (0.0, 0.5 * math.pi))
        if m < MIN_MARGIN_M:
            raise fail(f"a static margin of {1e3 * m:.0f} mm on three legs, under {1e3 * MIN_MARGIN_M:g} mm")


def excite_config(options: Mapping[str, object], cfg: WalkConfig, robot: Robot) -> WalkConfig:
    """``--excite``'s walk: ``cfg`` (its rate and stand) lasting the excitation, or one line
    (:class:`ParameterError`) naming an option an excitation has no use for, before anything moves."""
    for dest, option in WALK_OPTIONS.items():
        if options.get(dest) not in (None, False):
            raise ParameterError(
                "--excite",
                f"with {option}",
                "without walking options: the excitation is fixed (chirps per joint at the stand, "
                f"{excite_length_s(robot.n_joints):g} s; docs/identify.md); it takes --rate, --config's stand, --log",
            )
    for name, on in (
        ("a schedule", bool(cfg.schedule)),
        ("attitude control", cfg.attitude_control),
        ("sag compensation", cfg.sag_compensation),
    ):
        if on:
            raise ParameterError("--excite", f"with {name} (--config)", "given a walk without one")
    if cfg.touch_feedback:
        raise ParameterError("--excite", "with touch feedback (--config)", "given a walk without it")
    return replace(cfg, duration_s=excite_length_s(robot.n_joints))


def walk_or_excite(
    options: Mapping[str, object], cfg: WalkConfig, robot: Robot, sag: SagCompensation | None = None
) -> tuple[WalkConfig, Controller]:
    """The walk's config and controller (``sag``: its servos' compensation, where it asks for one),
    or where ``options["excite"]`` (``hexcpg robot --excite``) the excitation's
    (:func:`excite_config`, :class:`ExciteController`), given :data:`PACED_SLACK` times its length
    on the wall clock; each checked before anything moves."""
    if not options.get("excite"):
        return cfg, Controller(cfg, robot, sag=sag)
    cfg = excite_config(options, cfg, robot)
    return replace(cfg, duration_s=PACED_SLACK * cfg.duration_s), ExciteController(cfg, robot)


class ExciteController(Controller):
    """The excitation as the loop's controller: each tick the plan's next command (then the
    stand), with a :class:`~.walker.Tick` for the telemetry (the lifted legs in swing, the feet
    where the commands put them, no CPG: its outputs 0). It takes no live command, and once the
    plan is played it stops the loop (``stopped``, :attr:`stop_reason`) at the stand."""

    def __init__(self, config: WalkConfig, robot: Robot | None = None):
        super().__init__(replace(config, schedule=()), robot)
        self.stop_reason = "the excitation completed"
        self.q_stand = self._stand.copy()  # the stand itself, not a walk's first pose
        self.plan = excitation_plan(self.robot, self.dt, self.q_stand)
        self._zeros = (np.zeros(N_LEGS), np.zeros((N_LEGS, 3)), np.zeros(N_LEGS, bool))

    def submit(self, cmd: Command) -> None:
        raise ParameterError("command", cmd, "none during --excite (a fixed excitation)")

    def lean(self) -> None:
        return None

    def step(self, obs: Observation) -> Action:
        p = self.plan
        self.stopped = self.k >= len(p.q)  # played: the loop ends here, at the stand
        i = min(self.k, len(p.q) - 1)
        q = p.q[i].copy()
        qdot = (q - p.q[i - 1]) / self.dt if i > 0 else np.zeros_like(q)
        lifted = p.lifted[i].copy() if self.k < len(p.q) else np.zeros(N_LEGS, bool)
        foot = self.walker.feet(q)
        y, err, no = self._zeros
        t = self.k * self.dt
        tick = Tick(t, y.copy(), lifted, q.copy(), qdot, foot, foot.copy(), err.copy(), no.copy(), no.copy(), no.copy())
        self.k += 1
        return Action(t, q, EXCITE_GAIT, tick, ~lifted, 0.0, 0.0)
