"""Sag compensation: command each joint ahead of its target by what its servo's spring gives way.

A position servo is a spring: it holds ``tau = k (q_cmd - q)``, so a joint that carries a
torque ``tau`` settles ``tau / k`` short of its command (``k``, N m/rad: the stall torque over
the position error that reaches it, the servo profile's ``ramp_rad``; ``hexcpg.sim.profile``),
and a joint moving at ``qdot`` against its motor's damping ``b`` (back-EMF, N m s/rad) trails
its command by ``b qdot / k``.
Under the body's weight every stance leg sinks, and a soft servo (a worn gear train, a sagging
supply: a lower ``torque_scale``) sinks further, which shortens every stride: the worst robot
of ``benchmarks/bench_identify_robust.py``, at 0.60 of the nominal stiffness, walks at 0.60 of
the nominal speed (docs/identify.md).

The compensation is a feed-forward from the commanded joints and their velocities alone (a
Dynamixel bus that reads one joint per leg a tick can carry it):

1. the weight ``m g`` is shared among the stance feet as linear springs share it where the feet
   do not slide (:func:`foot_forces`): the forces that balance it with no moment about the
   body's origin and stretch the legs' springs least (each foot's compliance ``J C J^T``, ``C``
   the joints' ``1 / k``);
2. each stance foot's force ``F`` (body frame, the body level) loads its joints with
   ``tau = J^T F`` (``J``: the foot's Jacobian, eq. 4.6);
3. the command is ``q - C tau + b qdot / k`` (``qdot``: the walk's own joint velocity this
   tick): the spring's deflection under that load and under its damping, taken ahead; the
   offset follows its target with a lag of :data:`OFFSET_TIME_S`.

The weight is the whole robot's (the legs' 1.56 of the default robot's 2.46 kg too), taken at
the body's origin. Left out, and why: where the legs' own weight acts (on each leg's own
joints), the body's tilt (a few degrees: cos 5 deg = 0.996), friction beyond the no-slip shares,
the armature's inertia (a walk's accelerations are small against its speeds) and the command's
delay (a prediction, where the rest is a model of the servo). One or two feet down cannot
balance the body: each takes an equal share, straight up. Measured on the twin (``tests/test_sag.py``): the
stand's worst foot on servos at 0.6 of the nominal stiffness 4.1 mm from the description's
stand, 2.2 mm compensated (vertical forces alone put joint 2's load at twice the measured and
made it worse, 7.7 mm); the default tripod on those servos at 0.62 of its nominal speed, 1.01
compensated from their own profile (a perfect identification), 0.89 from the nominal profile.
``benchmarks/bench_identify_robust.py`` measures it on five hidden robots (docs/identify.md).

The command stays a servo's command: the compensated joints are clipped to the joint limits
and to the velocity limit from the previous command, so it never asks what the walk could not.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from ..legs import N_LEGS
from ..robot import GRAVITY_MPS2, Robot
from .tick_kernel import fk_jac

# s: how fast the compensation follows its target, a first-order lag (and at least
# OFFSET_MIN_RATE_RAD_S). A foot's share comes and goes at its touchdown and lift-off: taken at
# once, a touchdown's share pressed the foot into the ground as a step of its whole load. The
# default walk, 6 s on the first drawn robot of the identify_robust benchmark, compensated from
# the nominal profile: peak joint torque 0.79 N m uncompensated, 1.50 (the stall) compensated at
# once, 1.16 with this lag. The lag on the damping's lead too: without it 1.50 again. A 0.25 rad/s
# rate limit instead kept 0.83 of a faster gait's speed on the benchmark's worst robot, this lag 1.00.
OFFSET_TIME_S = 0.2
OFFSET_MIN_RATE_RAD_S = 0.05


@numba.njit(cache=True)
def feet_and_jacobians_kernel(dh, mount_rot, mount_xyz, q, feet, jac):
    """Body-frame feet ``feet`` (6, 3) m and their Jacobians ``jac`` (6, 3, n) at joints ``q`` (6, n)."""
    frames = np.empty((dh.shape[0] + 1, 4, 4))
    p = np.empty(3)
    jl = np.empty((3, dh.shape[0]))
    for i in range(q.shape[0]):
        fk_jac(dh, q[i], mount_rot[i], mount_xyz[i], p, jl, frames)
        feet[i] = p
        jac[i] = jl


def _cross(p: np.ndarray) -> np.ndarray:
    """(m, 3, 3): [p]x of each row of ``p`` (m, 3), so that [p]x f = p x f."""
    out = np.zeros((len(p), 3, 3))
    out[:, 0, 1], out[:, 0, 2], out[:, 1, 2] = -p[:, 2], p[:, 1], -p[:, 0]
    out[:, 1, 0], out[:, 2, 0], out[:, 2, 1] = p[:, 2], -p[:, 1], p[:, 0]
    return out


def foot_forces(feet: np.ndarray, compliance: np.ndarray, weight_n: float) -> np.ndarray:
    """(m, 3) N, the forces on ``m`` feet at ``feet`` (m, 3) m that carry ``weight_n`` with no
    moment about the origin and stretch the feet's springs least: ``compliance`` (m, 3, 3) m/N, each
    foot's ``J C J^T``. The least-energy shares are the ones linear springs settle to when the feet
    do not slide (``f = G^-1 A^T (A G^-1 A^T)^+ b``, A the six equations of the balance)."""
    m = len(feet)
    g_inv = np.linalg.inv(compliance + 1e-12 * np.eye(3))  # a foot at a singular pose is stiff there
    a = np.concatenate([np.tile(np.eye(3), (m, 1, 1)), _cross(feet)], axis=1)  # (m, 6, 3): the balance
    b = np.array([0.0, 0.0, weight_n, 0.0, 0.0, 0.0])
    ag = a @ g_inv  # (m, 6, 3)
    lam = np.linalg.pinv((ag @ a.transpose(0, 2, 1)).sum(axis=0)) @ b  # one or two feet: the least-norm shares
    return np.einsum("mij,mi->mj", ag, np.broadcast_to(lam, (m, 6)))


@dataclass(frozen=True, eq=False)
class SagCompensation:
    """The feed-forward of one robot's servos (module docstring).

    stiffness (6, n) N m/rad and damping (6, n) N m s/rad, each servo's; weight_n N, the robot's; dh (n, 3), mount_rot
    (6, 3, 3), mount_xyz (6, 3) m, the legs' kinematics; lower, upper (n,) rad and vmax (n,)
    rad/s, the joint limits; dt s, the control period.
    """

    stiffness: np.ndarray
    damping: np.ndarray
    weight_n: float
    dh: np.ndarray
    mount_rot: np.ndarray
    mount_xyz: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    vmax: np.ndarray
    dt: float

    @classmethod
    def of(cls, robot: Robot, stiffness: np.ndarray, damping: np.ndarray, dt: float) -> SagCompensation:
        """For ``robot`` with servos of ``stiffness`` (6, n) N m/rad and ``damping`` (6, n) N m s/rad,
        at a control period ``dt`` s."""
        k, b = np.asarray(stiffness, dtype=float), np.asarray(damping, dtype=float)
        shape = (N_LEGS, robot.n_joints)
        if k.shape != shape or not np.all(np.isfinite(k) & (k > 0)):
            raise ValueError(f"stiffness must be {shape} positive N m/rad, got {k!r}")
        if b.shape != shape or not np.all(np.isfinite(b) & (b >= 0)):
            raise ValueError(f"damping must be {shape} non-negative N m s/rad, got {b!r}")
        return cls(
            stiffness=k,
            damping=b,
            weight_n=robot.total_mass_kg * GRAVITY_MPS2,
            dh=np.array([[r.d_m, r.a_m, r.alpha_rad] for r in robot.dh], dtype=float),
            mount_rot=np.ascontiguousarray(robot.mount_rot, dtype=float),
            mount_xyz=np.ascontiguousarray(robot.mount_xyz, dtype=float),
            lower=np.asarray(robot.lower, dtype=float),
            upper=np.asarray(robot.upper, dtype=float),
            vmax=np.asarray(robot.velocity_limit, dtype=float),
            dt=float(dt),
        )

    def offsets(self, q: np.ndarray, stance: np.ndarray) -> np.ndarray:
        """(6, n) rad: what is added to the commanded joints ``q`` (6, n) with these feet down."""
        out = np.zeros_like(self.stiffness)
        down = np.asarray(stance, dtype=bool) & np.isfinite(q).all(axis=1)  # a leg without a pose carries nothing
        if not down.any():
            return out
        feet, jac = np.empty((N_LEGS, 3)), np.empty((N_LEGS, 3, self.dh.shape[0]))
        feet_and_jacobians_kernel(self.dh, self.mount_rot, self.mount_xyz, np.ascontiguousarray(q, float), feet, jac)
        j, c = jac[down], 1.0 / self.stiffness[down]  # (m, 3, n), (m, n)
        if down.sum() < 3:  # one or two feet cannot balance the body: each its share of the weight, straight up
            force = np.zeros((int(down.sum()), 3))
            force[:, 2] = self.weight_n / down.sum()
        else:
            force = foot_forces(feet[down], np.einsum("mij,mj,mkj->mik", j, c, j), self.weight_n)
        out[down] = -c * np.einsum("mij,mi->mj", j, force)  # each joint's deflection, taken ahead
        return out

    def stand(self, q_stand: np.ndarray) -> np.ndarray:
        """The stand as commanded: every foot down, within the joint limits."""
        return np.clip(q_stand + self.offsets(q_stand, np.ones(N_LEGS, bool)), self.lower, self.upper)

    def command(
        self, q: np.ndarray, qdot: np.ndarray, stance: np.ndarray, previous: np.ndarray, offset: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``q`` (6, n) rad moving at ``qdot`` (6, n) rad/s, compensated, and the offset it carries:
        the offset follows this tick's from ``offset`` (the last tick's) with a lag of
        :data:`OFFSET_TIME_S`, and the command stays within the joint limits and one tick's
        velocity limit of ``previous`` (the last command)."""
        want = self.offsets(q, stance) + self.damping * qdot / self.stiffness
        want = np.where(np.isfinite(want), want, offset)  # a joint without a pose or a speed keeps its offset
        step = np.maximum(np.abs(want - offset) * (self.dt / OFFSET_TIME_S), OFFSET_MIN_RATE_RAD_S * self.dt)
        offset = np.clip(want, offset - step, offset + step)
        reach = self.vmax * self.dt
        out = np.clip(np.clip(q + offset, previous - reach, previous + reach), self.lower, self.upper)
        applied = out - q
        return out, np.where(np.isfinite(applied), applied, offset)  # what a bad joint's clip gave: its offset
