"""One compiled control tick: CPG substeps, mapping and tracking of six legs (numba).

It computes exactly what :meth:`hexcpg.locomotion.walker.Walker.tick_reference` computes with
numpy (``tests/test_walker.py`` holds them to 1e-9), in one call without temporaries,
so a tick costs microseconds (``benchmarks/run.py``). Arrays are updated in place;
:meth:`hexcpg.locomotion.walker.Walker.tick` gives it copies, so the tick stays a pure function.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from ..cpg.kernels import euler_steps

LAW_CODES = {"thesis": 0, "pinv": 1, "dls": 2}
# Columns of the per-leg flag output (saturated: a velocity or a position limit acted).
FLAG_VELOCITY, FLAG_POSITION, FLAG_INVALID, FLAG_UNREACHABLE, FLAG_SATURATED = 0, 1, 2, 3, 4
N_FLAGS = 5


@numba.njit(cache=True, inline="always")
def _inv3(a, out):
    """out = a^-1 for a 3x3 matrix (cofactors)."""
    c00 = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
    c01 = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
    c02 = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
    det = a[0, 0] * c00 + a[0, 1] * c01 + a[0, 2] * c02
    inv = 1.0 / det
    out[0, 0] = c00 * inv
    out[1, 0] = c01 * inv
    out[2, 0] = c02 * inv
    out[0, 1] = (a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2]) * inv
    out[1, 1] = (a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]) * inv
    out[2, 1] = (a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]) * inv
    out[0, 2] = (a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]) * inv
    out[1, 2] = (a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2]) * inv
    out[2, 2] = (a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]) * inv


@numba.njit(cache=True, inline="always")
def _right_inverse(jac, jjt, inv, out):
    """out (n, 3) = J^T (jjt)^-1, with ``inv`` (3, 3) scratch: eq. 4.16 (or its damped form)."""
    _inv3(jjt, inv)
    for j in range(jac.shape[1]):
        for c in range(3):
            acc = 0.0
            for r in range(3):
                acc += jac[r, j] * inv[r, c]
            out[j, c] = acc


@numba.njit(cache=True, inline="always")
def _min_eig_sym3(a):
    """The smallest eigenvalue of a symmetric 3x3 matrix (Smith 1961)."""
    p1 = a[0, 1] ** 2 + a[0, 2] ** 2 + a[1, 2] ** 2
    q = (a[0, 0] + a[1, 1] + a[2, 2]) / 3.0
    if p1 == 0.0:
        return min(a[0, 0], min(a[1, 1], a[2, 2]))
    p2 = (a[0, 0] - q) ** 2 + (a[1, 1] - q) ** 2 + (a[2, 2] - q) ** 2 + 2.0 * p1
    p = math.sqrt(p2 / 6.0)
    b00, b11, b22 = (a[0, 0] - q) / p, (a[1, 1] - q) / p, (a[2, 2] - q) / p
    b01, b02, b12 = a[0, 1] / p, a[0, 2] / p, a[1, 2] / p
    r = 0.5 * (b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02) + b02 * (b01 * b12 - b11 * b02))
    r = min(1.0, max(-1.0, r))
    phi = math.acos(r) / 3.0
    return q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)


@numba.njit(cache=True, inline="always")
def fk_jac(dh, q, rot, xyz, p, jac, frames):
    """Body-frame foot ``p`` (3,) and Jacobian ``jac`` (3, n) of one n-joint leg; frames (n + 1, 4, 4) scratch."""
    nj = dh.shape[0]
    for r in range(4):
        for c in range(4):
            frames[0, r, c] = rot[r, c] if (r < 3 and c < 3) else 0.0
        if r < 3:
            frames[0, r, 3] = xyz[r]
    frames[0, 3, 3] = 1.0
    for j in range(nj):
        d, a, alpha = dh[j, 0], dh[j, 1], dh[j, 2]
        ct, st, ca, sa = math.cos(q[j]), math.sin(q[j]), math.cos(alpha), math.sin(alpha)
        # A = Rz(theta) Tz(d) Tx(a) Rx(alpha)
        m00, m01, m02, m03 = ct, -st * ca, st * sa, a * ct
        m10, m11, m12, m13 = st, ct * ca, -ct * sa, a * st
        m21, m22, m23 = sa, ca, d
        for r in range(3):
            f0, f1, f2, f3 = frames[j, r, 0], frames[j, r, 1], frames[j, r, 2], frames[j, r, 3]
            frames[j + 1, r, 0] = f0 * m00 + f1 * m10
            frames[j + 1, r, 1] = f0 * m01 + f1 * m11 + f2 * m21
            frames[j + 1, r, 2] = f0 * m02 + f1 * m12 + f2 * m22
            frames[j + 1, r, 3] = f0 * m03 + f1 * m13 + f2 * m23 + f3
    for r in range(3):
        p[r] = frames[nj, r, 3]
    for j in range(nj):
        zx, zy, zz = frames[j, 0, 2], frames[j, 1, 2], frames[j, 2, 2]
        dx, dy, dz = p[0] - frames[j, 0, 3], p[1] - frames[j, 1, 3], p[2] - frames[j, 2, 3]
        jac[0, j] = zy * dz - zz * dy
        jac[1, j] = zz * dx - zx * dz
        jac[2, j] = zx * dy - zy * dx


class TickConstants(NamedTuple):
    """What a walker's tick reads but never changes (SI units, body frame).

    W (6, 6) CPG weights; P (6, 4) oscillator rows; cpg_dt s and substeps per tick;
    thr (6,) swing thresholds; lift (6,) m per unit output; swing_s, stance_s (6,) s;
    max_lifted, the most legs in the air at once; cosine: the swing profile; law: a
    :data:`LAW_CODES` value; K (3, 3) 1/s gain;
    k0 1/s null-space gain; eps, lam m: the damped law's band and damping; dt s, the
    tick; lower, upper (n,) rad and vmax (n,) rad/s, the joint limits; dh (n, 3) DH
    rows (d, a, alpha) of an n-joint leg (3 or 4); mount_rot (6, 3, 3), mount_xyz (6, 3) m; reach m.
    """

    W: np.ndarray
    P: np.ndarray
    cpg_dt: float
    substeps: int
    thr: np.ndarray
    lift: np.ndarray
    swing_s: np.ndarray
    stance_s: np.ndarray
    max_lifted: int
    cosine: bool
    law: int
    K: np.ndarray
    k0: float
    eps: float
    lam: float
    dt: float
    lower: np.ndarray
    upper: np.ndarray
    vmax: np.ndarray
    dh: np.ndarray
    mount_rot: np.ndarray
    mount_xyz: np.ndarray
    reach: float


class TickBuffers(NamedTuple):
    """The state a tick updates in place, and what it reports.

    In and out: swing (6,) bool; phase_start (6,) s; start_off, offset (6, 3) m; y_prev
    (6,); q (6, n) rad; target (6, 3) m. Out only: foot, err (6, 3) m; qdot (6, n) rad/s;
    flags (6, N_FLAGS) bool (columns ``FLAG_*``); y_now (6,), the outputs at the tick's start.
    """

    swing: np.ndarray
    phase_start: np.ndarray
    start_off: np.ndarray
    offset: np.ndarray
    y_prev: np.ndarray
    q: np.ndarray
    target: np.ndarray
    foot: np.ndarray
    err: np.ndarray
    qdot: np.ndarray
    flags: np.ndarray
    y_now: np.ndarray


@numba.njit(cache=True)
def tick_kernel(cpg, c, b, t, feet0, aep, pep, F):
    """Advance everything by one tick in place; returns the CPG state after the tick.

    ``cpg`` (6, 4) oscillator states; ``c`` :class:`TickConstants`; ``b``
    :class:`TickBuffers`, updated in place; ``t`` s, the tick's time; ``feet0`` (6, 3) m,
    P_0 of eq. 4.1; ``aep``, ``pep`` (6, 3) m, the stroke's ends; ``F`` (6, 2) the CPG's
    feed input.
    """
    W, P, cpg_dt, substeps = c.W, c.P, c.cpg_dt, c.substeps
    thr, lift, swing_s, stance_s, cosine = c.thr, c.lift, c.swing_s, c.stance_s, c.cosine
    max_lifted = c.max_lifted
    law, K, k0, eps, lam, dt = c.law, c.K, c.k0, c.eps, c.lam, c.dt
    lower, upper, vmax, dh, mount_rot, mount_xyz, reach = (
        c.lower,
        c.upper,
        c.vmax,
        c.dh,
        c.mount_rot,
        c.mount_xyz,
        c.reach,
    )
    swing, phase_start, start_off, offset, y_prev = b.swing, b.phase_start, b.start_off, b.offset, b.y_prev
    q, target, foot, err, qdot_out, flags, y_now = b.q, b.target, b.foot, b.err, b.qdot, b.flags, b.y_now
    n = q.shape[0]
    for i in range(n):
        y_now[i] = max(cpg[i, 2], 0.0) - max(cpg[i, 0], 0.0)
    x = euler_steps(cpg, W, P, F, cpg_dt, substeps)
    t_next = t + dt
    nj = dh.shape[0]
    frames = np.empty((nj + 1, 4, 4))
    jac = np.empty((3, nj))
    jjt = np.empty((3, 3))
    inv = np.empty((3, 3))
    pinv = np.empty((nj, 3))
    pt = np.empty(3)
    tnext = np.empty(3)
    prim = np.empty(nj)
    sec = np.empty(nj)
    v = np.empty(3)
    # --- mapping (hexcpg.locomotion.mapping.map_step): the phase changes of every leg first,
    # then the lift limit (mapping.limit_lifted), then each leg's target and tracking ---
    ys = np.empty(n)
    onsets = np.zeros(n, dtype=np.bool_)
    touchdowns = np.zeros(n, dtype=np.bool_)
    frac = np.empty(n)
    lifted = 0
    for i in range(n):
        y = max(x[i, 2], 0.0) - max(x[i, 0], 0.0)
        ys[i] = y
        above = math.isfinite(y) and y > thr[i]
        onsets[i] = math.isfinite(y) and (not swing[i]) and above and y_prev[i] <= thr[i]
        touchdowns[i] = swing[i] and not above
        if (swing[i] or onsets[i]) and not touchdowns[i]:
            lifted += 1
        frac[i] = (t_next - phase_start[i]) / swing_s[i] if swing[i] and not touchdowns[i] else -np.inf
    for _ in range(lifted - max_lifted):
        k = 0
        for i in range(1, n):
            if frac[i] > frac[k]:
                k = i
        if frac[k] == -np.inf:
            break
        touchdowns[k] = True
        frac[k] = -np.inf
    for i in range(n):
        y = ys[i]
        finite = math.isfinite(y)
        onset = onsets[i]
        touchdown = touchdowns[i]
        if onset or touchdown:
            phase_start[i] = t_next
            for c in range(3):
                start_off[i, c] = offset[i, c]
        sw = (swing[i] or onset) and not touchdown
        swing[i] = sw
        elapsed = t_next - phase_start[i]
        if sw:
            s = min(1.0, max(0.0, elapsed / swing_s[i]))
            h = 0.5 - 0.5 * math.cos(math.pi * s) if cosine else s
        else:
            h = min(1.0, max(0.0, elapsed / stance_s[i]))
        for c in range(3):
            goal = aep[i, c] if sw else pep[i, c]
            offset[i, c] = start_off[i, c] + (goal - start_off[i, c]) * h
        z = lift[i] * (y - thr[i]) if finite else 0.0
        if sw:
            offset[i, 2] += max(z, 0.0)
        if finite:
            y_prev[i] = y
        # --- tracking (hexcpg.locomotion.tracking) ---
        fk_jac(dh, q[i], mount_rot[i], mount_xyz[i], pt, jac, frames)
        valid = True
        dist2 = 0.0
        for c in range(3):
            tnext[c] = feet0[i, c] + offset[i, c]
            foot[i, c] = pt[c]
            err[i, c] = target[i, c] - pt[c]
            valid = valid and math.isfinite(target[i, c]) and math.isfinite(tnext[c])
            dist2 += (target[i, c] - mount_xyz[i, c]) ** 2
        unreachable = not (math.sqrt(dist2) <= reach)
        for r in range(3):
            for c in range(3):
                acc = 0.0
                for j in range(nj):
                    acc += jac[r, j] * jac[c, j]
                jjt[r, c] = acc
        _right_inverse(jac, jjt, inv, pinv)
        # secondary = (I - J+ J) qdot0, qdot0 = -k0 [0, 0, q3, 0]; a 3-joint leg has no null space
        if nj == 4:
            g3 = -k0 * q[i, 2]
            for j in range(nj):
                acc = 0.0
                for r in range(3):
                    acc += pinv[j, r] * jac[r, 2]
                sec[j] = ((1.0 if j == 2 else 0.0) - acc) * g3
        else:
            for j in range(nj):
                sec[j] = 0.0
        for r in range(3):
            e_r = 0.0
            for c in range(3):
                e_r += K[r, c] * (err[i, c] if valid else 0.0)
            v[r] = e_r
        if law == 0:
            for j in range(nj):
                acc = 0.0
                for r in range(3):
                    acc += jac[r, j] * v[r]
                prim[j] = acc
        else:
            for r in range(3):
                v[r] += (tnext[r] - target[i, r]) / dt if valid else 0.0
            if law == 2:
                sig = math.sqrt(max(_min_eig_sym3(jjt), 0.0))
                if sig < eps:
                    ratio = sig / max(eps, 1e-12)
                    lam2 = (1.0 - ratio * ratio) * lam * lam
                    for r in range(3):
                        jjt[r, r] += lam2
                    _right_inverse(jac, jjt, inv, pinv)
            for j in range(nj):
                acc = 0.0
                for r in range(3):
                    acc += pinv[j, r] * v[r]
                prim[j] = acc
        ok = valid
        for j in range(nj):
            ok = ok and math.isfinite(prim[j]) and math.isfinite(sec[j])
        if not ok:
            for j in range(nj):
                prim[j] = 0.0
                sec[j] = 0.0
        # --- limits (hexcpg.locomotion.tracking.task_scale / limited_step) ---
        vel_sat = False
        over = 0.0
        for j in range(nj):
            vel_sat = vel_sat or abs(prim[j] + sec[j]) > vmax[j]
            over = max(over, abs(sec[j]) / vmax[j])
        if over > 1.0:
            for j in range(nj):
                sec[j] /= over
        s = 1.0
        for j in range(nj):
            if prim[j] != 0.0:
                sgn = 1.0 if prim[j] > 0 else -1.0
                s = min(s, (vmax[j] - sgn * sec[j]) / abs(prim[j]))
        s = max(s, 0.0)
        pos_sat = False
        for j in range(nj):
            qn = q[i, j] + dt * (s * prim[j] + sec[j])
            qc = min(upper[j], max(lower[j], qn))
            pos_sat = pos_sat or qc != qn
            qdot_out[i, j] = (qc - q[i, j]) / dt
            q[i, j] = qc
        flags[i, FLAG_VELOCITY] = vel_sat
        flags[i, FLAG_POSITION] = pos_sat
        flags[i, FLAG_INVALID] = not ok
        flags[i, FLAG_UNREACHABLE] = unreachable
        flags[i, FLAG_SATURATED] = vel_sat or pos_sat
        for c in range(3):
            target[i, c] = tnext[c]
    return x


@numba.njit(cache=True)
def feet_kernel(dh, mount_rot, mount_xyz, q, out):
    """Body-frame feet (6, 3) at joint angles ``q`` (6, n), written to ``out``."""
    frames = np.empty((dh.shape[0] + 1, 4, 4))
    jac = np.empty((3, dh.shape[0]))
    p = np.empty(3)
    for i in range(q.shape[0]):
        fk_jac(dh, q[i], mount_rot[i], mount_xyz[i], p, jac, frames)
        for c in range(3):
            out[i, c] = p[c]
    return out


@numba.njit(cache=True)
def stroke_ends_kernel(base, base_rate, yaw_rate, feet0, stance_s, centred, aep, pep):
    """The stroke's ends (6, 3) m into ``aep`` and ``pep``: the stroke ``base``, which turns at
    ``base_rate`` rad/s, turning at ``yaw_rate`` instead (``feedback._stroke``), then
    ``Walker._ends`` (centred: +-half the stroke; else the stroke and 0); the same arithmetic."""
    turn = yaw_rate != base_rate
    for i in range(base.shape[0]):
        s0, s1, s2 = base[i, 0], base[i, 1], base[i, 2]
        if turn:
            k = (yaw_rate - base_rate) * stance_s[i]
            s0 = s0 - k * feet0[i, 1]
            s1 = s1 + k * feet0[i, 0]
        if centred:
            aep[i, 0], aep[i, 1], aep[i, 2] = 0.5 * s0, 0.5 * s1, 0.5 * s2
            pep[i, 0], pep[i, 1], pep[i, 2] = -0.5 * s0, -0.5 * s1, -0.5 * s2
        else:
            aep[i, 0], aep[i, 1], aep[i, 2] = s0, s1, s2
            pep[i, 0], pep[i, 1], pep[i, 2] = 0.0, 0.0, 0.0


@numba.njit(cache=True)
def lean_tick_kernel(
    cpg, c, b, t, feet0, stroke, stance_s, centred, aep, pep, F, yaw, yaw_ref, yaw_rate, heading, gain, max_rate
):
    """A tick with no feedback but the heading hold, in one compiled call: the turning (the
    commanded ``yaw_rate`` rad/s plus, where ``heading``, the hold's correction of the IMU's
    ``yaw`` towards ``yaw_ref``, rad, at ``gain`` 1/s, within +-``max_rate`` rad/s:
    ``feedback.heading_rate``), the ends of ``stroke`` turning at it into ``aep`` and ``pep``
    (:func:`stroke_ends_kernel`), then :func:`tick_kernel`; the same arithmetic as those three.
    Returns the CPG state after the tick and the turning applied."""
    rate = yaw_rate
    if heading:
        err = (yaw - yaw_ref + math.pi) % (2 * math.pi) - math.pi
        rate += max(-max_rate, min(max_rate, -gain * err))
    stroke_ends_kernel(stroke, 0.0, rate, feet0, stance_s, centred, aep, pep)
    return tick_kernel(cpg, c, b, t, feet0, aep, pep, F), rate
