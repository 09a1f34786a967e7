"""The MuJoCo backend: joint commands in, servo-like sensor readings out.

:class:`MujocoBackend` implements :class:`hexcpg.io.backend.Backend`, as the Dynamixel
bus does: ``command(q)`` sends 6 x n joint angles (n = 3 or 4 joints per leg; checked:
finite and inside the limits, quantised to each servo's ticks), ``advance()`` lets one
control period of physics pass, and ``read()`` returns what the servos and the IMU would
report. ``truth()`` and ``joint_state()`` give what only a simulation knows (base pose,
foot contacts, the joints' true state), for measuring and for the digital twin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numba
import numpy as np

from ..errors import HexcpgError, ParameterError, ShapeError
from ..export.geometry import FOOT_RADIUS_M
from ..io.loop import move_to
from ..legs import LEG_NAMES, N_LEGS
from ..locomotion.controller import Observation
from ..robot import Robot
from ..servos import servo_model
from . import sensors
from .model import BASE_BODY, Terrain
from .profile import ServoProfile, servo_shaper

SETTLE_S = 0.5  # standing still after the drop onto the ground, before the walk


class SimulationError(HexcpgError):
    """The simulation went unstable (a MuJoCo warning or a non-finite state)."""

    def __init__(self, t: float, what: str):
        self.t = t
        self.what = what
        super().__init__(f"simulation unstable at t = {t:.3f} s: {what}; no metrics are reported")


@dataclass(frozen=True)
class Truth:
    """Ground truth: base position (3,), orientation (4,), COM (3,), foot positions (6, 3),
    foot contacts (6,) bool, actuator torques (6, n)."""

    base_pos: np.ndarray
    base_quat: np.ndarray
    com: np.ndarray
    foot_pos: np.ndarray
    contact: np.ndarray
    torque: np.ndarray


@numba.njit(cache=True)
def sense_kernel(
    qpos: np.ndarray,
    qadr: np.ndarray,
    zero: np.ndarray,
    res: np.ndarray,
    force: np.ndarray,
    act: np.ndarray,
    q_out: np.ndarray,
    load_out: np.ndarray,
    site_xmat: np.ndarray,
    imu_site: int,
    rpy_out: np.ndarray,
) -> None:
    """Quantised joint positions and the actuator loads, (6, n) each, in place (whole ticks of each joint's servo);
    ``res`` (n,) rad per tick of each joint's servo; the IMU site's true roll, pitch and yaw
    (3,) rad into ``rpy_out`` (:func:`mat_rpy`)."""
    n = q_out.shape[1]
    for k in range(qadr.shape[0]):
        i, j = k // n, k % n
        z = zero[i, j]
        q_out[i, j] = z + np.round((qpos[qadr[k]] - z) / res[j]) * res[j]
        load_out[i, j] = force[act[k]]
    m = site_xmat[imu_site]
    rpy_out[0] = math.atan2(m[7], m[8])
    rpy_out[1] = math.asin(max(-1.0, min(1.0, -m[6])))
    rpy_out[2] = math.atan2(m[3], m[0])


@numba.njit(cache=True)
def command_kernel(
    q: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    zero: np.ndarray,
    res: np.ndarray,
    ctrl: np.ndarray,
    act: np.ndarray,
    out: np.ndarray,
) -> int:
    """Check, quantise and clip 6 x n commands into ``ctrl``; -1, or the first bad flat index
    (nothing is written then)."""
    n = q.shape[1]
    for k in range(q.shape[0] * n):
        v = q[k // n, k % n]
        if not (math.isfinite(v) and lo[k % n] <= v <= hi[k % n]):
            return k
    for k in range(q.shape[0] * n):
        i, j = k // n, k % n
        z = zero[i, j]
        c = z + np.round((q[i, j] - z) / res[j]) * res[j]
        c = min(hi[j] - 1e-9, max(lo[j] + 1e-9, c))
        out[i, j] = c
        ctrl[act[k]] = c
    return -1


@numba.njit(cache=True)
def _healthy(warnings: np.ndarray, a: np.ndarray, b: np.ndarray) -> bool:
    """No MuJoCo warning has been counted and the state is finite."""
    for n in warnings:
        if n != 0:
            return False
    return _finite(a, b)


@numba.njit(cache=True)
def _finite(a: np.ndarray, b: np.ndarray) -> bool:
    for v in a:
        if not math.isfinite(v):
            return False
    for v in b:
        if not math.isfinite(v):
            return False
    return True


@numba.njit(cache=True)
def truth_kernel(
    xpos: np.ndarray,
    xmat: np.ndarray,
    com: np.ndarray,
    site_xpos: np.ndarray,
    sensordata: np.ndarray,
    base: int,
    sites: np.ndarray,
    touch: np.ndarray,
    i: int,
    pos_out: np.ndarray,
    rpy_out: np.ndarray,
    com_out: np.ndarray,
    feet_out: np.ndarray,
    contact_out: np.ndarray,
) -> None:
    """Row ``i`` of the ground-truth record: base position and roll/pitch/yaw, COM, feet, contacts."""
    for c in range(3):
        pos_out[i, c] = xpos[base, c]
        com_out[i, c] = com[base, c]
    m = xmat[base]
    rpy_out[i, 0] = math.atan2(m[7], m[8])
    rpy_out[i, 1] = math.asin(max(-1.0, min(1.0, -m[6])))
    rpy_out[i, 2] = math.atan2(m[3], m[0])
    for leg in range(sites.shape[0]):
        for c in range(3):
            feet_out[i, leg, c] = site_xpos[sites[leg], c]
        contact_out[i, leg] = sensordata[touch[leg]] > 0.0


@dataclass(frozen=True)
class SenseLayout:
    """Where a tick's readings and commands sit in a :class:`MujocoBackend`'s ``MjData``, and their
    units (for code that ticks many backends in one compiled call: :mod:`hexcpg.sim.batch`).

    qadr, act (6 n,): each joint's ``qpos`` address and actuator, legs L1..R1, joints outwards;
    zero (6, n) rad, each servo's zero; res (n,) rad per tick; lo, hi (n,) rad, the joint limits
    (with 1e-9 of slack); base: the base body; imu_site; foot_site (6,) sites; touch (6,) the feet's
    touch sensors' ``sensordata`` addresses.
    """

    qadr: np.ndarray
    act: np.ndarray
    zero: np.ndarray
    res: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    base: int
    imu_site: int
    foot_site: np.ndarray
    touch: np.ndarray


def mat_rpy(m: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (rad) of a row-major 3x3 rotation (9,), R = Rz(yaw) Ry(pitch) Rx(roll)."""
    return np.array([math.atan2(m[7], m[8]), math.asin(max(-1.0, min(1.0, -m[6]))), math.atan2(m[3], m[0])])


class MujocoBackend:
    """One robot in one scene, stepped at a fixed control period.

    Parameters
    ----------
    model : the compiled scene (:func:`hexcpg.sim.model.build_model`).
    robot : its description.  control_dt : s, a whole multiple of the model's timestep.
    terrain : the scene's terrain (for :meth:`start`; default flat).
    rng : the IMU's noise and bias (default: seed 0).  imu : the IMU model (default mySen-M).
    """

    name = "mujoco"
    realtime = False

    def __init__(
        self,
        model: mujoco.MjModel,
        robot: Robot,
        control_dt: float,
        terrain: Terrain | None = None,
        rng: np.random.Generator | None = None,
        imu: sensors.ImuModel | None = None,
        profile: ServoProfile | None = None,
    ):
        self.model, self.robot = model, robot
        self._shaper = servo_shaper(model, robot, control_dt, profile)
        self.dt_s = float(control_dt)
        self.terrain = terrain
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self._imu_model = imu or sensors.ImuModel.mysen_m()
        self._imu: sensors.ImuSampler | None = None
        self._stand: np.ndarray | None = None
        self.data = mujoco.MjData(model)
        d = self.data  # MjData's arrays are views of memory it keeps: taken once, for the loop
        self._qpos, self._qvel, self._force, self._ctrl = d.qpos, d.qvel, d.actuator_force, d.ctrl
        self._xpos, self._xmat, self._com, self._site_xpos = d.xpos, d.xmat, d.subtree_com, d.site_xpos
        self._site_xmat, self._sensordata, self._warnings = d.site_xmat, d.sensordata, d.warning.number
        self.substeps = int(round(control_dt / model.opt.timestep))
        if self.substeps < 1 or abs(self.substeps * model.opt.timestep - control_dt) > 1e-9:
            raise ParameterError("control_dt", control_dt, f"a whole multiple of the {model.opt.timestep:g} s timestep")
        self.n_joints = n = robot.n_joints
        # rad per tick of each joint's servo (the catalogue's resolution): commands and readings are whole ticks
        self._res = np.array([servo_model(name).rad_per_tick for name in robot.servo_models])
        names = [f"{leg}_j{j + 1}" for leg in LEG_NAMES for j in range(n)]
        self._qadr = np.array([model.jnt_qposadr[model.joint(n).id] for n in names])
        self._dadr = np.array([model.jnt_dofadr[model.joint(n).id] for n in names])
        self._act = np.array([model.actuator(n).id for n in names])
        self._foot_geom = np.array([model.geom(f"{leg}_foot").id for leg in LEG_NAMES])
        self._foot_site = np.array([model.site(f"{leg}_foot").id for leg in LEG_NAMES])
        self._floor = model.geom("floor").id
        adr = model.sensor_adr
        self._touch = np.array([adr[model.sensor(f"{leg}_touch").id] for leg in LEG_NAMES])
        self._base = model.body(BASE_BODY).id
        self._imu_site = model.site("imu").id
        self._rpy_true = np.empty(3)  # rad, the IMU site's attitude, rewritten by each read
        self.zero = np.asarray(robot.servo_zero, dtype=float)
        self._lo, self._hi = np.asarray(robot.lower, float) - 1e-9, np.asarray(robot.upper, float) + 1e-9
        self.last_command = np.tile(robot.standing_q, (N_LEGS, 1))
        self._started: np.ndarray | None = None  # the integration state its start ended at

    @property
    def t(self) -> float:
        return float(self.data.time)

    @property
    def layout(self) -> SenseLayout:
        """Where the readings and commands sit in :attr:`data`."""
        return SenseLayout(
            self._qadr,
            self._act,
            self.zero,
            self._res,
            self._lo,
            self._hi,
            self._base,
            self._imu_site,
            self._foot_site,
            self._touch,
        )

    def _integration_state(self) -> np.ndarray:
        """MuJoCo's integration state (time, positions, velocities, controls, warm start, ...)."""
        sig = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(self.model, sig))
        mujoco.mj_getState(self.model, self.data, state, sig)
        return state

    @property
    def just_started(self) -> bool:
        """Whether its state is the one :meth:`start` ended at: not commanded, stepped, reset or moved
        since (MuJoCo's integration state, compared with the one taken then)."""
        return self._started is not None and np.array_equal(self._integration_state(), self._started)

    @property
    def stand(self) -> np.ndarray | None:
        """The joint angles (6, n) rad it started at (:meth:`start`), or None before."""
        return self._stand

    @property
    def shaped(self) -> bool:
        """Whether a servo profile delays or plays its commands (:func:`~.profile.servo_shaper`)."""
        return self._shaper is not None

    @property
    def imu(self) -> tuple[sensors.ImuSampler, float] | None:
        """The IMU's sampler and the time it reads 0 at (the walk's start), once :meth:`start` ran."""
        return None if self._imu is None else (self._imu, self._t_start)

    # -- the backend interface ------------------------------------------------------------
    def start(self, q_stand: np.ndarray) -> None:
        """Drop the robot at ``q_stand`` onto the terrain and let it settle for :data:`SETTLE_S`."""
        from .model import parse_terrain

        self.reset(self.terrain or parse_terrain("flat"), q_stand)
        self._stand = np.array(q_stand, dtype=float)
        self.command(self._stand)  # the servos hold the stand (and the command path is compiled now)
        for _ in range(int(round(SETTLE_S / self.dt_s))):
            self.step()
        self._imu = sensors.ImuSampler(self._imu_model, self._rng)
        self._t_start = self.t
        self.warm()  # compiled before the walk
        self._started = self._integration_state()

    def warm(self) -> None:
        """Compile (or load from numba's cache) every kernel this backend's reads, commands, steps
        and truth records call, and write nothing: a process that serves the backend (the twin's
        emulator) does it before it announces its device, where a cold compile, holding the GIL,
        kept its first client's PINGs unanswered for seconds ("servo 6 does not answer")."""
        n = (N_LEGS, self.n_joints)
        sense_kernel(
            self._qpos, self._qadr, self.zero, self._res, self._force, self._act, np.empty(n), np.empty(n),
            self._site_xmat, self._imu_site, np.empty(3),
        )  # fmt: skip
        ctrl = self._ctrl.copy()
        command_kernel(self.last_command.copy(), self._lo, self._hi, self.zero, self._res, ctrl, self._act, np.empty(n))
        feet = (1, N_LEGS)
        truth_kernel(
            self._xpos, self._xmat, self._com, self._site_xpos, self._sensordata, self._base, self._foot_site,
            self._touch, 0, np.empty((1, 3)), np.empty((1, 3)), np.empty((1, 3)), np.empty((*feet, 3)),
            np.empty(feet, dtype=bool),
        )  # fmt: skip
        _healthy(self._warnings, self._qpos, self._qvel)

    def start_as(self, q_stand: np.ndarray, settled: MujocoBackend) -> None:
        """:meth:`start`, from the state ``settled`` reached in its own :meth:`start` at the same
        stand: the drop and the settling are not simulated again (for a batch of walks on one scene).

        ``settled`` must share this backend's model (its terrain and seed), control period and
        command path, and not have been commanded, stepped or moved since its start (``just_started``):
        MuJoCo steps the same model from the same
        state to the same state, so the copy (``mj_copyData``: positions, velocities, contacts and the
        solver's warm start) is the state this backend's own settling reaches, bit for bit
        (``tests/test_sim_batch.py``). The IMU is this backend's own, drawn from its own generator."""
        stand = np.array(q_stand, dtype=float)
        same = (
            settled.model is self.model
            and settled.dt_s == self.dt_s
            and settled.terrain == self.terrain
            and not (self.shaped or settled.shaped)
            and settled.stand is not None  # (set with just_started: for the type)
            and np.array_equal(settled.stand, stand)
            and settled.just_started
        )
        if not same:
            raise ParameterError(
                "settled",
                "a backend of another scene or stand, or one that walked",
                "one settled at this stand on this model, not stepped since",
            )
        mujoco.mj_copyData(self.data, self.model, settled.data)
        self._stand = stand
        self.last_command = settled.last_command.copy()
        self._imu = sensors.ImuSampler(self._imu_model, self._rng)
        self._t_start = self.t
        self._started = self._integration_state()

    def read(self) -> Observation:
        """Servo positions (ticks), joint loads and the IMU's attitude (bias, noise, 100 Hz)."""
        q, load, true_rpy = np.empty((N_LEGS, self.n_joints)), np.empty((N_LEGS, self.n_joints)), self._rpy_true
        sense_kernel(
            self._qpos,
            self._qadr,
            self.zero,
            self._res,
            self._force,
            self._act,
            q,
            load,
            self._site_xmat,
            self._imu_site,
            true_rpy,
        )  # one compiled call for the servos and the IMU's truth
        t = self.data.time
        rpy = None if self._imu is None else self._imu.read(t - self._t_start, true_rpy)
        return Observation(t_s=t, q=q, load=load, rpy=rpy)

    def advance(self) -> None:
        self.step()

    def now(self) -> float:
        return self.t

    def stop(self, hold: bool) -> str:
        if hold or self._stand is None:
            return "hold"
        move_to(self, self.last_command, self._stand)
        return "stand"

    def close(self) -> None:
        pass

    # -- what only a simulation knows ---------------------------------------------------
    def joint_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The joints' true angles (rad), velocities (rad/s) and actuator torques (N m), (6, n) each."""
        d = self.data
        return (
            d.qpos[self._qadr].reshape(N_LEGS, self.n_joints).copy(),
            d.qvel[self._dadr].reshape(N_LEGS, self.n_joints).copy(),
            d.actuator_force[self._act].reshape(N_LEGS, self.n_joints).copy(),
        )

    def joint(self, leg: int, joint: int) -> tuple[float, float, float]:
        """One joint's true angle (rad), velocity (rad/s) and actuator torque (N m)."""
        k = leg * self.n_joints + joint
        return float(self._qpos[self._qadr[k]]), float(self._qvel[self._dadr[k]]), float(self._force[self._act[k]])

    def place_joint(self, leg: int, joint: int, q: float) -> None:
        """Put one joint at ``q`` (rad), at rest: a hand holding it (the twin's emulated owner)."""
        k = leg * self.n_joints + joint
        self._qpos[self._qadr[k]] = q
        self._qvel[self._dadr[k]] = 0.0

    def reset(self, terrain: Terrain, q: np.ndarray | None = None, clearance_m: float = 0.005) -> None:
        """The ``home`` keyframe, lifted so the lowest foot is ``clearance_m`` above the ground."""
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
        if q is not None:
            d.qpos[self._qadr] = np.asarray(q).ravel()
        mujoco.mj_forward(m, d)
        feet = d.site_xpos[self._foot_site]
        gap = min(f[2] - terrain.height(f[0], f[1]) for f in feet) - FOOT_RADIUS_M
        d.qpos[2] += clearance_m - gap + self._rough_top(terrain)
        d.ctrl[self._act] = d.qpos[self._qadr]
        self.last_command = d.qpos[self._qadr].reshape(N_LEGS, self.n_joints).copy()
        if self._shaper is not None:
            self._shaper.reset(self.last_command)
        mujoco.mj_forward(m, d)

    @staticmethod
    def _rough_top(terrain: Terrain) -> float:
        return terrain.bump_height_m / 2 if terrain.kind == "rough" else 0.0

    def command(self, q: np.ndarray) -> None:
        """Send the joint angles, (6, n) rad. Non-finite or out-of-limit commands are refused."""
        q = np.asarray(q, dtype=float)
        if q.shape != (N_LEGS, self.n_joints):
            raise ShapeError("q", q.shape, f"({N_LEGS}, {self.n_joints})")
        cmd = np.empty((N_LEGS, self.n_joints))
        bad = command_kernel(q, self._lo, self._hi, self.zero, self._res, self._ctrl, self._act, cmd)
        if bad >= 0:
            i, j = divmod(bad, self.n_joints)
            if not math.isfinite(q[i, j]):
                raise ParameterError("q", "non-finite", "finite joint angles (nothing was sent)")
            raise ParameterError(
                f"q[{LEG_NAMES[i]} joint {j + 1}]",
                float(q[i, j]),
                f"within [{self.robot.lower[j]:.3f}, {self.robot.upper[j]:.3f}] rad (nothing was sent)",
            )
        self.last_command = cmd
        if self._shaper is not None:  # the profile's delay and backlash (sim.servo.CommandShaper)
            self._ctrl[self._act] = self._shaper.shape(cmd).ravel()

    def step(self) -> None:
        """One control period of physics; raises :class:`SimulationError` if it goes unstable."""
        mujoco.mj_step(self.model, self.data, self.substeps)  # MuJoCo's loop of mj_step: one call
        if not _healthy(self._warnings, self._qpos, self._qvel):
            bad = [mujoco.mjtWarning(i).name for i in np.flatnonzero(self._warnings)]
            raise SimulationError(self.t, ", ".join(bad) or "non-finite state")

    def record_truth(
        self, i: int, base_pos: np.ndarray, rpy: np.ndarray, com: np.ndarray, foot_pos: np.ndarray, contact: np.ndarray
    ) -> None:
        """Write the ground truth now into row ``i`` of the given (T, ...) arrays (the loop's fast path)."""
        truth_kernel(
            self._xpos,
            self._xmat,
            self._com,
            self._site_xpos,
            self._sensordata,
            self._base,
            self._foot_site,
            self._touch,
            i,
            base_pos,
            rpy,
            com,
            foot_pos,
            contact,
        )

    def truth(self) -> Truth:
        d = self.data
        contact = d.sensordata[self._touch] > 0.0  # MuJoCo's touch sensors at the feet
        return Truth(
            base_pos=d.xpos[self._base].copy(),
            base_quat=d.xquat[self._base].copy(),
            com=d.subtree_com[self._base].copy(),
            foot_pos=d.site_xpos[self._foot_site].copy(),
            contact=contact,
            torque=d.actuator_force[self._act].reshape(N_LEGS, self.n_joints).copy(),
        )
