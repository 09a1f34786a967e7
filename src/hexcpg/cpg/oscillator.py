"""Kimura's two-neuron oscillator (thesis eq. 3.2), vectorised.

Each oscillator i has an extensor (e) and a flexor (f) neuron::

    tau  du_e = -u_e - w_fe y_f - beta v_e + sum_j w_ij y_ej + u0 + feed_e
    tau' dv_e = -v_e + y_e
    tau  du_f = -u_f - w_fe y_e - beta v_f + sum_j w_ij y_fj + u0 + feed_f
    tau' dv_f = -v_f + y_f
    y_{e,f} = max(u_{e,f}, 0),     output y_i = y_f - y_e

A state array has shape ``(..., N, 4)``; its last axis holds ``[u_e, v_e, u_f, v_f]``,
the column order of the thesis's initial-state matrix (Table 5.1). Leading axes are a
batch of independent networks. Every function here is pure: it returns a new state.

Two facts of eq. 3.2 are used throughout hexcpg and tested:

* Scaling ``tau`` and ``tau'`` by ``k`` scales every time course by ``k``: the period is
  ``k`` times longer. :attr:`KimuraParams.time_scale` is that ``k``.
* ``max(., 0)`` is positively homogeneous, so scaling ``u0`` and ``feed`` by ``c > 0``
  scales the whole state, and the amplitude, by ``c`` and leaves the period unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np
import numpy.typing as npt

from ..errors import ParameterError, ShapeError, UnknownNameError

# Thesis Table 5.1 (also the defaults of Ch. 3.2).
THESIS_TAU_S = 0.04
THESIS_TAU_PRIME_S = 0.6
THESIS_BETA = 5.0
THESIS_U0 = 2.0
THESIS_W_FE = 2.0

# Thesis Table 5.1, initial state; columns u_e, v_e, u_f, v_f; rows oscillators 1..6.
# (The printed row labels say "5" twice; the sixth row belongs to oscillator 6.)
THESIS_INITIAL_STATE = np.array(
    [
        [0.0139, 0.0243, 0.0211, 0.0026],
        [0.0265, 0.0049, 0.0167, 0.0130],
        [0.0132, 0.0115, 0.0135, 0.0107],
        [0.0236, 0.0153, 0.0131, 0.0089],
        [0.0090, 0.0021, 0.0134, 0.0022],
        [0.0272, 0.0003, 0.0206, 0.0057],
    ]
)

STATE_COLUMNS = ("u_e", "v_e", "u_f", "v_f")

INTEGRATORS = ("euler", "rk4")

# Default integration step. Euler at 1 ms changes the period by < 0.5 % against RK4 at
# 0.25 ms for the thesis parameters (tests/test_oscillator.py measures it).
DEFAULT_DT_S = 1e-3


@dataclass(frozen=True)
class KimuraParams:
    """Parameters of eq. 3.2, shared by every oscillator of a network.

    Attributes
    ----------
    tau : s, time constant of u (thesis Table 5.1: 0.04).
    tau_prime : s, time constant of the adaptation v (0.6).
    beta : self-inhibition gain (5).
    u0 : tonic input (2).
    w_fe : mutual inhibition between flexor and extensor (2).
    time_scale : k, multiplies both time constants; the period scales by exactly k.
    """

    tau: float = THESIS_TAU_S
    tau_prime: float = THESIS_TAU_PRIME_S
    beta: float = THESIS_BETA
    u0: float = THESIS_U0
    w_fe: float = THESIS_W_FE
    time_scale: float = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
                raise ParameterError(f.name, value, "a real number")
            if not math.isfinite(value):
                raise ParameterError(f.name, value, "finite")
        for name in ("tau", "tau_prime", "time_scale"):
            if getattr(self, name) <= 0:
                raise ParameterError(name, getattr(self, name), "> 0")
        for name in ("beta", "w_fe"):
            if getattr(self, name) < 0:
                raise ParameterError(name, getattr(self, name), ">= 0")

    @property
    def tau_eff(self) -> float:
        """s, the time constant of u after the time scale."""
        return self.tau * self.time_scale

    @property
    def tau_prime_eff(self) -> float:
        """s, the time constant of v after the time scale."""
        return self.tau_prime * self.time_scale

    def replace(self, **changes: float) -> KimuraParams:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)


def check_weights(weights: np.ndarray, n: int | None = None) -> np.ndarray:
    """Validate an inter-oscillator weight matrix ``w_ij`` (from j to i).

    Parameters
    ----------
    weights : (..., N, N) float.
    n : the expected N, if known.
    """
    w = np.asarray(weights, dtype=float)
    if w.ndim < 2 or w.shape[-1] != w.shape[-2] or (n is not None and w.shape[-1] != n):
        expected = f"(..., {n}, {n})" if n is not None else "(..., N, N)"
        raise ShapeError("weights", w.shape, expected)
    if not np.all(np.isfinite(w)):
        raise ShapeError("weights", w.shape, "finite entries (found NaN or inf)")
    return w


def initial_state(
    n: int, rng: np.random.Generator | None = None, batch: tuple[int, ...] = (), scale: float = 0.03
) -> np.ndarray:
    """A small random state like the thesis's Table 5.1 (entries uniform in [0, scale)).

    With ``rng=None`` and ``n == 6`` and no batch, it is the thesis's own matrix.
    """
    if rng is None:
        if n != 6 or batch:
            raise ParameterError("rng", None, "a numpy Generator unless n == 6 with no batch")
        return THESIS_INITIAL_STATE.copy()
    return rng.uniform(0.0, scale, size=(*batch, n, 4))


def derivative(
    state: np.ndarray, weights: np.ndarray, params: KimuraParams, feed: np.ndarray | None = None
) -> npt.NDArray[np.float64]:
    """d(state)/dt of eq. 3.2.

    Parameters
    ----------
    state : (..., N, 4) float, columns u_e, v_e, u_f, v_f.
    weights : (..., N, N) float, w_ij from oscillator j to oscillator i.
    params : the oscillator parameters.
    feed : (..., N, 2) float, [feed_e, feed_f], or None for no feedback.
    """
    ue, ve, uf, vf = (state[..., k] for k in range(4))
    ye = np.maximum(ue, 0.0)
    yf = np.maximum(uf, 0.0)
    se = np.einsum("...ij,...j->...i", weights, ye)  # same channel: e -> e
    sf = np.einsum("...ij,...j->...i", weights, yf)  # f -> f
    fe = 0.0 if feed is None else feed[..., 0]
    ff = 0.0 if feed is None else feed[..., 1]
    tau, taup = params.tau_eff, params.tau_prime_eff
    out = np.empty(np.broadcast_shapes(state.shape, se.shape + (4,)))
    out[..., 0] = (-ue - params.w_fe * yf - params.beta * ve + se + params.u0 + fe) / tau
    out[..., 1] = (-ve + ye) / taup
    out[..., 2] = (-uf - params.w_fe * ye - params.beta * vf + sf + params.u0 + ff) / tau
    out[..., 3] = (-vf + yf) / taup
    return out


def output(state: npt.NDArray[np.float64]) -> np.ndarray:
    """y = y_f - y_e for every oscillator, shape ``state.shape[:-1]``."""
    return np.maximum(state[..., 2], 0.0) - np.maximum(state[..., 0], 0.0)


def step(
    state: np.ndarray,
    weights: np.ndarray,
    params: KimuraParams,
    dt: float,
    method: str = "euler",
    feed: np.ndarray | None = None,
) -> np.ndarray:
    """One fixed step of length ``dt`` (s) with explicit Euler or classical RK4."""
    if method == "euler":
        return state + dt * derivative(state, weights, params, feed)
    if method == "rk4":
        k1 = derivative(state, weights, params, feed)
        k2 = derivative(state + 0.5 * dt * k1, weights, params, feed)
        k3 = derivative(state + 0.5 * dt * k2, weights, params, feed)
        k4 = derivative(state + dt * k3, weights, params, feed)
        return state + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    raise UnknownNameError("integrator", method, INTEGRATORS)
