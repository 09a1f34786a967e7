"""Compiled (numba) integrators of eq. 3.2 for long runs and the real-time step.

These kernels compute exactly what :func:`hexcpg.cpg.oscillator.step` computes, in fused
loops: the batch axis is innermost so the compiler vectorises across networks. They
take plain arrays; :mod:`hexcpg.cpg.network` prepares them. Parameters come per network
and per oscillator, ``P[k, i, b]`` with ``k`` = 1/tau_eff, 1/tau'_eff, beta, u0, w_fe.
"""

from __future__ import annotations

import numba
import numpy as np

N_PARAM_ROWS = 5  # 1/tau_eff, 1/tau'_eff, beta, u0, w_fe


@numba.njit(cache=True, inline="always")
def _deriv_soa(ue, ve, uf, vf, W, P, fe, ff, out, ws):
    """out[c] = d(state c)/dt; ws is a (4, N, B) workspace (y_e, y_f, sums)."""
    n, nb = ue.shape
    ye, yf = ws[0], ws[1]
    for j in range(n):
        for b in range(nb):
            ye[j, b] = max(ue[j, b], 0.0)
            yf[j, b] = max(uf[j, b], 0.0)
    for i in range(n):
        se, sf = ws[2, 0], ws[3, 0]
        for b in range(nb):
            se[b] = 0.0
            sf[b] = 0.0
        for j in range(n):
            for b in range(nb):
                se[b] += W[i, j, b] * ye[j, b]
                sf[b] += W[i, j, b] * yf[j, b]
        for b in range(nb):
            itau = P[0, i, b]
            itaup = P[1, i, b]
            beta = P[2, i, b]
            u0 = P[3, i, b]
            wfe = P[4, i, b]
            out[0, i, b] = (-ue[i, b] - wfe * yf[i, b] - beta * ve[i, b] + se[b] + u0 + fe[i, b]) * itau
            out[1, i, b] = (-ve[i, b] + ye[i, b]) * itaup
            out[2, i, b] = (-uf[i, b] - wfe * ye[i, b] - beta * vf[i, b] + sf[b] + u0 + ff[i, b]) * itau
            out[3, i, b] = (-vf[i, b] + yf[i, b]) * itaup


@numba.njit(cache=True)
def integrate_soa(X, W, P, F, dt, n_steps, rk4, record_every):
    """Integrate ``n_steps`` fixed steps in place.

    Parameters
    ----------
    X : (4, N, B) float, the state [u_e, v_e, u_f, v_f]; overwritten with the final state.
    W : (N, N, B) float, weights w_ij per network.
    P : (5, N, B) float, parameter rows (module docstring).
    F : (2, N, B) float, feed_e and feed_f.
    dt : s.  n_steps : int.  rk4 : bool (else Euler).  record_every : int >= 1.

    Returns
    -------
    Y : (n_steps // record_every + 1, N, B) float, y = y_f - y_e, starting with the
        initial state.
    """
    _, n, nb = X.shape
    n_rec = n_steps // record_every + 1
    Y = np.empty((n_rec, n, nb))
    ue, ve, uf, vf = X[0], X[1], X[2], X[3]
    fe, ff = F[0], F[1]
    k = np.empty((4, 4, n, nb))
    tmp = np.empty((4, n, nb))
    ws = np.empty((4, n, nb))
    for i in range(n):
        for b in range(nb):
            Y[0, i, b] = max(uf[i, b], 0.0) - max(ue[i, b], 0.0)
    r = 1
    for s in range(n_steps):
        if not rk4:
            _deriv_soa(ue, ve, uf, vf, W, P, fe, ff, k[0], ws)
            for c in range(4):
                for i in range(n):
                    for b in range(nb):
                        X[c, i, b] += dt * k[0, c, i, b]
        else:
            _deriv_soa(ue, ve, uf, vf, W, P, fe, ff, k[0], ws)
            for stage in range(1, 4):
                h = dt if stage == 3 else 0.5 * dt
                for c in range(4):
                    for i in range(n):
                        for b in range(nb):
                            tmp[c, i, b] = X[c, i, b] + h * k[stage - 1, c, i, b]
                _deriv_soa(tmp[0], tmp[1], tmp[2], tmp[3], W, P, fe, ff, k[stage], ws)
            for c in range(4):
                for i in range(n):
                    for b in range(nb):
                        X[c, i, b] += (dt / 6.0) * (
                            k[0, c, i, b] + 2.0 * k[1, c, i, b] + 2.0 * k[2, c, i, b] + k[3, c, i, b]
                        )
        if (s + 1) % record_every == 0:
            for i in range(n):
                for b in range(nb):
                    Y[r, i, b] = max(uf[i, b], 0.0) - max(ue[i, b], 0.0)
            r += 1
    return Y


@numba.njit(cache=True, inline="always")
def _rates(x, W, P, F, i):
    """d/dt of oscillator ``i``'s state (u_e, v_e, u_f, v_f) in the network's state ``x`` (N, 4), eq. 3.2."""
    n = x.shape[0]
    se = 0.0
    sf = 0.0
    for j in range(n):
        se += W[i, j] * max(x[j, 0], 0.0)
        sf += W[i, j] * max(x[j, 2], 0.0)
    ye = max(x[i, 0], 0.0)
    yf = max(x[i, 2], 0.0)
    return (
        (-x[i, 0] - P[4, i] * yf - P[2, i] * x[i, 1] + se + P[3, i] + F[i, 0]) * P[0, i],
        (-x[i, 1] + ye) * P[1, i],
        (-x[i, 2] - P[4, i] * ye - P[2, i] * x[i, 3] + sf + P[3, i] + F[i, 1]) * P[0, i],
        (-x[i, 3] + yf) * P[1, i],
    )


@numba.njit(cache=True, inline="always")
def euler_steps(x, W, P, F, dt, steps):
    """``steps`` of :func:`step_single`'s Euler step from ``x`` (N, 4) (not modified), the same
    numbers bit for bit, in two buffers for all of them where each ``step_single`` allocates
    three: the control tick's CPG substeps. Returns the new state."""
    n = x.shape[0]
    cur = x.copy()
    nxt = np.empty_like(cur)
    for _ in range(steps):
        for i in range(n):
            k0, k1, k2, k3 = _rates(cur, W, P, F, i)
            nxt[i, 0] = cur[i, 0] + dt * k0
            nxt[i, 1] = cur[i, 1] + dt * k1
            nxt[i, 2] = cur[i, 2] + dt * k2
            nxt[i, 3] = cur[i, 3] + dt * k3
        cur, nxt = nxt, cur
    return cur


@numba.njit(cache=True)
def step_single(x, W, P, F, dt, rk4):
    """One step of one network, for the real-time loop.

    Parameters
    ----------
    x : (N, 4) float state, columns u_e, v_e, u_f, v_f (not modified).
    W : (N, N) float.  P : (5, N) float.  F : (N, 2) float.

    Returns
    -------
    (N, 4) float, the next state.
    """
    n = x.shape[0]
    out = x.copy()
    nstage = 4 if rk4 else 1
    kk = np.empty((4, n, 4))
    cur = x.copy()
    for stage in range(nstage):
        if stage > 0:
            h = dt if stage == 3 else 0.5 * dt
            for i in range(n):
                for c in range(4):
                    cur[i, c] = x[i, c] + h * kk[stage - 1, i, c]
        for i in range(n):
            kk[stage, i, 0], kk[stage, i, 1], kk[stage, i, 2], kk[stage, i, 3] = _rates(cur, W, P, F, i)
    for i in range(n):
        for c in range(4):
            if rk4:
                out[i, c] = x[i, c] + (dt / 6.0) * (kk[0, i, c] + 2.0 * kk[1, i, c] + 2.0 * kk[2, i, c] + kk[3, i, c])
            else:
                out[i, c] = x[i, c] + dt * kk[0, i, c]
    return out
