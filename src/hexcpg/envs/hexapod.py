"""``hexcpg/Hexapod-v0``: a Gymnasium environment in which a policy steers the CPG walk in MuJoCo.

The CPG keeps the gait's rhythm; every decision (``decision_s``, default 0.1 s = 10 control
ticks) the policy's action modulates it through the controller's own API
(:meth:`hexcpg.locomotion.controller.Controller.submit`, a :class:`~hexcpg.locomotion.config.Command`),
so each change is applied at its safe phase:

=====  =====================  =====================================================
index  action in [-1, 1]      becomes
=====  =====================  =====================================================
0      frequency              period = base period x 2^(-a/2), on :data:`PERIOD_LEVELS`
1      step length            stroke = base stroke x (1 + a/2), within [0, 0.2] m
2      heading                walking direction a x :data:`MAX_HEADING_RAD`
3      yaw rate               turning a x :data:`MAX_YAW_RATE_RAD_S`
4-9    per-leg amplitude      leg i's stroke x (1 + a/2), L1 L2 L3 R3 R2 R1, so no
                              stroke exceeds 0.2 m
=====  =====================  =====================================================

The frequency is quantised to :data:`PERIOD_LEVELS` levels because each new CPG cycle is a new
network the controller builds (0.1-0.7 s) and, through the environment's cache, keeps across
episodes; the other modulations are continuous.

Observation (float32): the IMU's roll, pitch, yaw (3, rad) and their rates (3, rad/s, from
successive IMU readings), the 6 x n measured joint angles (rad; n = 3 or 4 joints per leg),
the CPG's 24 oscillator states, and the touch detector's 6 contacts (0/1): 60 numbers for the
thesis robot's 4-joint legs, 54 for 3-joint legs (:func:`obs_size`).

Reward: by default forward speed along the heading the walk started with, minus
``energy_weight`` x the actuators' positive mechanical power / (m g) (both m/s); or any
``reward(info) -> float`` given. The episode terminates when the robot falls (the rule of
:class:`hexcpg.sim.run.GroundTruth`) or the physics goes unstable, and is truncated at
``episode_s`` or when an observer stops it (a :class:`~hexcpg.io.backend.StopRun`, whose reason
is ``info["stopped"]``). Each control tick is the loop's own (:class:`hexcpg.io.loop.Loop`), as a walk's:
the observers given see every one.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np

from ..errors import ParameterError
from ..io.backend import StopRun
from ..io.loop import Loop, Observer
from ..legs import N_LEGS
from ..locomotion.config import MAX_STEP_LENGTH_M, Command, WalkConfig
from ..locomotion.controller import Controller
from ..locomotion.walker import Walker, WalkerState, walk_mapping
from ..robot import Robot
from ..shipped_robots import resolve_robot
from ..sim.backend import MujocoBackend, SimulationError, mat_rpy
from ..sim.model import parse_terrain, standing_height_m
from ..sim.profile import ServoProfile, load_profile, sag_compensation, sample_profile
from ..sim.run import FALL_HEIGHT_FRACTION, FALL_TILT_DEG, SimConfig, scene

DEFAULT_PERIOD_S = 2.0  # the default preset's cycle
PERIOD_LEVELS = 5  # frequency steps of 2^(1/4) from 2^(-1/2) to 2^(1/2) times the base's
MAX_HEADING_RAD = math.pi / 4
MAX_YAW_RATE_RAD_S = 0.3
DEFAULT_ENERGY_WEIGHT = 0.05  # on power / (m g): a CoT of 1 at 0.1 m/s costs 0.005 m/s of reward
FALL_REWARD = -1.0  # once, at a fall
CPG_STATES = 24  # 6 Kimura oscillators x 4 states


def obs_size(n_joints: int) -> int:
    """The observation's length for legs of ``n_joints`` joints."""
    return 3 + 3 + N_LEGS * n_joints + CPG_STATES + N_LEGS


OBS_SIZE = obs_size(4)  # the thesis robot's
# Observation bounds (values beyond are clipped): body rates beyond 20 rad/s only in a crash;
# the Kimura states stay within a few units of their rest (hexcpg gait --json shows |x| < 3).
MAX_RATE_RAD_S = 20.0
MAX_CPG_STATE = 20.0
LEG_AMPLITUDE_RANGE = 0.5  # a leg's stroke from 0.5 to 1.5 times the walk's
ACT_SIZE = 4 + N_LEGS


def _rpy_of_quat(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    m = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    return mat_rpy(m.ravel())


class HexapodEnv(gym.Env[np.ndarray, np.ndarray]):
    """A policy modulating the CPG walk of ``robot`` on ``terrain`` (see the module's docstring).

    Parameters
    ----------
    robot : a shipped robot's name, a robot description TOML path, a :class:`~hexcpg.robot.Robot`,
        or None (the shipped default).
    terrain : ``flat``, ``slope:DEG[:DIR_DEG]`` or ``rough:HEIGHT_M`` (a new terrain each reset).
    walk : the base walk (gait, period, stroke, feedback); default :class:`WalkConfig`.
    decision_s : s between actions (a whole number of control ticks).
    episode_s : s, the time limit (truncation).
    energy_weight : weight of power / (m g) in the default reward.
    reward : ``reward(info) -> float`` to replace the default (info: ``speed_mps``,
        ``power_w``, ``mass_kg``, ``fell``, ...).
    observers : :class:`~hexcpg.io.loop.Observer` s that see every control tick, as a walk's do
        (e.g. :class:`~hexcpg.io.telemetry.TelemetryCSV`): the env steps through the loop's own
        tick (:class:`~hexcpg.io.loop.Loop`). They see every episode's ticks, ``k`` from 0 in
        each (one CSV holds them one after the other); :meth:`close` closes them, and the env is
        not reset after that.
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        robot: str | Robot | None = None,
        terrain: str = "flat",
        walk: WalkConfig | None = None,
        decision_s: float = 0.1,
        episode_s: float = 10.0,
        energy_weight: float = DEFAULT_ENERGY_WEIGHT,
        reward: Callable[[dict[str, Any]], float] | None = None,
        servo_profile: str | ServoProfile | None = None,
        randomize: bool = False,
        observers: Sequence[Observer] = (),
    ):
        self.robot = robot if isinstance(robot, Robot) else resolve_robot(robot)
        # the servos (--servo-profile); randomize: one robot drawn from its uncertainty each episode
        self.servo_profile = load_profile(servo_profile) if isinstance(servo_profile, str) else servo_profile
        if randomize and (self.servo_profile is None or not self.servo_profile.uncertainty):
            raise ParameterError("randomize", randomize, "a servo_profile with [uncertainty] tables to draw from")
        self.randomize = randomize
        self.observers = list(observers)
        parse_terrain(terrain)
        self.terrain = terrain
        self.walk = walk or WalkConfig()
        self.ticks_per_action = int(round(decision_s * self.walk.control_hz))
        if self.ticks_per_action < 1 or not math.isfinite(decision_s):
            raise ParameterError("decision_s", decision_s, f">= one control tick ({1 / self.walk.control_hz:g} s)")
        if not (math.isfinite(episode_s) and episode_s >= decision_s):
            raise ParameterError("episode_s", episode_s, f">= decision_s ({decision_s:g} s)")
        if not (math.isfinite(energy_weight) and energy_weight >= 0):
            raise ParameterError("energy_weight", energy_weight, ">= 0")
        self.decision_s = self.ticks_per_action / self.walk.control_hz
        self.max_actions = int(round(episode_s / self.decision_s))
        self.energy_weight = energy_weight
        self.reward_fn = reward
        self.base_period_s = self.walk.period_s or DEFAULT_PERIOD_S
        self.base_step_m = (
            self.walk.step_length_m
            if self.walk.step_length_m is not None
            else walk_mapping(self.walk.preset, self.robot).step_length_m  # the robot's default stroke
        )
        self.action_space = gym.spaces.Box(-1.0, 1.0, (ACT_SIZE,), np.float32)
        high = np.concatenate(
            [
                np.full(3, math.pi),
                np.full(3, MAX_RATE_RAD_S),
                np.full(N_LEGS * self.robot.n_joints, 2 * math.pi),
                np.full(CPG_STATES, MAX_CPG_STATE),
                [1.0] * 6,
            ]
        ).astype(np.float32)
        self.observation_space = gym.spaces.Box(-high, high, dtype=np.float32)
        self._high = high
        self._stand_h = standing_height_m(self.robot)
        self._fall_cos = math.cos(math.radians(FALL_TILT_DEG))
        self._controller: Controller | None = None
        self._walkers: dict[tuple[str, float | None], tuple[Walker, WalkerState]] = {}  # across episodes
        self._backend: MujocoBackend | None = None
        self._loop: Loop | None = None

    # -- the modulation ---------------------------------------------------------------------
    def period_for(self, a: float) -> float:
        """The CPG cycle, s, that frequency action ``a`` selects (one of :data:`PERIOD_LEVELS`)."""
        half = (PERIOD_LEVELS - 1) / 2
        level = round(float(np.clip(a, -1, 1)) * half) / half
        return float(self.base_period_s * 2.0 ** (-level / 2))

    def command_for(self, action: np.ndarray) -> Command:
        """The controller command an action asks for (every field set; the controller applies each at its phase)."""
        a = np.asarray(action, dtype=float)
        if a.shape != (ACT_SIZE,) or not np.isfinite(a).all():
            raise ParameterError("action", a.tolist(), f"{ACT_SIZE} finite numbers in [-1, 1] (see ACT_SIZE)")
        a = np.clip(a, -1.0, 1.0)
        step = float(np.clip(self.base_step_m * (1 + a[1] / 2), 0.0, MAX_STEP_LENGTH_M))
        scale = 1.0 + LEG_AMPLITUDE_RANGE * a[4 : 4 + N_LEGS]
        if step > 0:  # every leg's stroke within the 0.2 m a command may ask for
            scale = np.minimum(scale, MAX_STEP_LENGTH_M / step)
        return Command(
            period_s=self.period_for(a[0]),
            step_length_m=step,
            heading_rad=float(a[2] * MAX_HEADING_RAD),
            yaw_rate_rad_s=float(a[3] * MAX_YAW_RATE_RAD_S),
            leg_scale=tuple(float(v) for v in scale),
        )

    # -- gymnasium --------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        sim_seed = int(self.np_random.integers(2**31 - 1))
        walk = replace(self.walk, period_s=self.base_period_s, schedule=())
        # a sag compensation knows the servos as given (a drawn robot's are its own: optimize --randomize's rule)
        sag = sag_compensation(walk, self.robot, self.servo_profile)
        self._controller = Controller(walk, self.robot, self._walkers, sag=sag)
        prof = self.servo_profile
        if prof is not None and self.randomize:
            prof = sample_profile(prof, self.np_random)
        self._backend, self._terrain = scene(self.robot, SimConfig(walk, self.terrain, sim_seed, servo_profile=prof))
        # the loop's own ticks (io.loop.Loop): its command answers, observers and fault handling
        self._loop = Loop(self._backend, self._controller, self.max_actions * self.ticks_per_action, self.observers)
        self._loop.start(self.max_actions * self.decision_s)
        self._mass = float(np.sum(self._backend.model.body_mass))
        self._g = float(np.linalg.norm(self._backend.model.opt.gravity))
        self._power = self._backend.data.actuator_force, self._backend.data.actuator_velocity
        self._last = Command(
            period_s=self.base_period_s,
            step_length_m=self.base_step_m,
            heading_rad=walk.heading_rad,
            yaw_rate_rad_s=walk.yaw_rate_rad_s,
            leg_scale=(1.0,) * N_LEGS,
        )
        self._n = 0
        self._heading0 = float(_rpy_of_quat(self._backend.truth().base_quat)[2])
        self._obs = self._loop.observe()
        self._rpy_prev = self._obs.rpy.copy() if self._obs.rpy is not None else np.zeros(3)
        return self._observation(np.zeros(3), np.zeros(N_LEGS)), {"sim_seed": sim_seed}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        c, b, loop = self._controller, self._backend, self._loop
        if c is None or b is None or loop is None:
            raise ParameterError("step", "before reset", "reset() first")
        cmd = self.command_for(action)
        change = {
            f: getattr(cmd, f)
            for f in ("period_s", "step_length_m", "heading_rad", "yaw_rate_rad_s", "leg_scale")
            if getattr(cmd, f) != getattr(self._last, f)
        }
        if change:  # only what changed: a period sent again would restart the switch to it
            c.submit(Command(**change))
        self._last = cmd
        p0 = b.truth().base_pos
        energy, fell, unstable, touch = 0.0, False, None, np.zeros(N_LEGS)
        force, vel = self._power
        stopped = None
        for _ in range(self.ticks_per_action):
            try:
                act = loop.tick(loop.done)
            except SimulationError as e:
                unstable = str(e)
                break
            except StopRun as e:  # an observer ended the episode (as it would end a walk)
                stopped = e.reason
                break
            if act is None:  # the controller stopped
                break
            energy += float(np.sum(np.maximum(force * vel, 0.0))) * c.dt
            touch = act.touch
        ended = unstable is not None or stopped is not None  # mid-tick: the last tick's reading stands
        obs = self._obs = (loop.obs if loop.obs is not None else self._obs) if ended else loop.observe()
        truth = b.truth()
        rpy_true = _rpy_of_quat(truth.base_quat)
        height = truth.base_pos[2] - self._terrain.height(*truth.base_pos[:2])
        fell = bool(
            height < FALL_HEIGHT_FRACTION * self._stand_h
            or math.cos(rpy_true[0]) * math.cos(rpy_true[1]) < self._fall_cos
        )
        heading = self._heading0 + c.heading_rad
        d = truth.base_pos[:2] - p0[:2]
        speed = float(d @ np.array([math.cos(heading), math.sin(heading)])) / self.decision_s
        power = energy / self.decision_s
        self._n += 1
        info: dict[str, Any] = {
            "speed_mps": speed,
            "power_w": power,
            "mass_kg": self._mass,
            "fell": fell,
            "unstable": unstable,
            "period_s": cmd.period_s,
            "step_length_m": cmd.step_length_m,
            "leg_scale": cmd.leg_scale,
            "t_s": self._n * self.decision_s,
            "stopped": stopped,
        }
        terminated = fell or unstable is not None
        if self.reward_fn is not None:
            reward = float(self.reward_fn(info))
        else:
            reward = speed - self.energy_weight * power / (self._mass * self._g)
            if terminated:
                reward += FALL_REWARD
        # an observer's stop cuts the episode off from outside (Gymnasium's truncation, no fall's penalty)
        truncated = not terminated and (self._n >= self.max_actions or stopped is not None)
        rates = np.zeros(3)
        if obs.rpy is not None:
            rates = (np.unwrap(np.array([self._rpy_prev, obs.rpy]), axis=0)[1] - self._rpy_prev) / self.decision_s
            self._rpy_prev = obs.rpy.copy()
        return self._observation(rates, touch), reward, terminated, truncated, info

    def _observation(self, rates: np.ndarray, touch: np.ndarray) -> np.ndarray:
        c, o = self._controller, self._obs
        if c is None:
            raise ParameterError("observation", "before reset", "reset() first")
        rpy = o.rpy if o.rpy is not None else np.zeros(3)
        q = np.nan_to_num(o.q, nan=0.0) if o.q is not None else np.zeros(N_LEGS * self.robot.n_joints)
        out = np.concatenate([rpy, rates, q.ravel(), c.state.cpg.ravel(), np.asarray(touch, dtype=float)])
        clipped: np.ndarray = np.clip(out, -self._high, self._high).astype(np.float32)
        return clipped

    def close(self) -> None:
        self._controller = self._backend = self._loop = None
        for o in self.observers:
            o.close()


__all__ = ["HexapodEnv", "PERIOD_LEVELS", "OBS_SIZE", "ACT_SIZE", "LEG_AMPLITUDE_RANGE", "obs_size"]
