"""A network of Kimura oscillators, one per leg, and its simulation.

:class:`CPGNetwork` is an immutable description (weights and parameters). Its
:meth:`~CPGNetwork.step` is the pure real-time step, ``state = net.step(state, dt)``;
:func:`simulate` runs it for a while, over a batch of initial states or of networks,
in one compiled array computation.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from types import ModuleType

import numpy as np

from ..errors import ParameterError, ShapeError, UnknownNameError
from .oscillator import DEFAULT_DT_S, INTEGRATORS, KimuraParams, check_weights, initial_state

PROGRESS_CHUNKS = 20


def _kernels() -> ModuleType:
    """The compiled kernels (:mod:`.kernels`), imported at their first use: numba's import took
    1.2-1.5 s of every ``hexcpg`` process's start, the emulator's and the scan's among them."""
    from . import kernels

    return kernels


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def param_rows(params: KimuraParams | Sequence[KimuraParams], n: int) -> np.ndarray:
    """Parameter rows of the kernels, shape (5, n, B) (B = 1 for one set)."""
    plist = [params] if isinstance(params, KimuraParams) else list(params)
    rows = np.empty((_kernels().N_PARAM_ROWS, n, len(plist)))
    for b, p in enumerate(plist):
        rows[:, :, b] = np.array([1.0 / p.tau_eff, 1.0 / p.tau_prime_eff, p.beta, p.u0, p.w_fe])[:, None]
    return rows


def _check_method(method: str) -> bool:
    if method not in INTEGRATORS:
        raise UnknownNameError("integrator", method, INTEGRATORS)
    return method == "rk4"


def _check_dt(dt: float, params: KimuraParams) -> float:
    if not np.isfinite(dt) or dt <= 0:
        raise ParameterError("dt", dt, "> 0")
    # Explicit Euler on du/dt = -u/tau is unstable past dt = 2 tau; stay well inside.
    if dt > 0.5 * params.tau_eff:
        raise ParameterError("dt", dt, f"<= tau_eff/2 = {0.5 * params.tau_eff:g} s for a stable fixed step")
    return float(dt)


@dataclass(frozen=True)
class CPGNetwork:
    """Six (or N) coupled oscillators.

    Attributes
    ----------
    weights : (N, N) float, w_ij from oscillator j to oscillator i (thesis 4.1). The
        diagonal acts like any other weight; principle (a) of 4.1 keeps it 0.
    params : oscillator parameters shared by all oscillators.
    u0 : (N,) float or None, a per-oscillator tonic input overriding ``params.u0``.
    """

    weights: np.ndarray
    params: KimuraParams = field(default_factory=KimuraParams)
    u0: np.ndarray | None = None
    # Derived in __post_init__: the kernel parameter rows and a writable copy of the weights.
    _rows: np.ndarray = field(init=False, repr=False, compare=False)
    _w: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "weights", _frozen(check_weights(self.weights)))
        if self.u0 is not None:
            u0 = np.asarray(self.u0, dtype=float)
            if u0.shape != (self.n,) or not np.all(np.isfinite(u0)):
                raise ShapeError("u0", u0.shape, f"({self.n},) finite")
            object.__setattr__(self, "u0", _frozen(u0))
        rows = param_rows(self.params, self.n)[:, :, 0]
        if self.u0 is not None:
            rows[3] = self.u0
        object.__setattr__(self, "_rows", rows)
        # A private writable copy, so the compiled step sees one array type.
        object.__setattr__(self, "_w", np.array(self.weights))

    @property
    def n(self) -> int:
        """Number of oscillators."""
        return len(self.weights)

    @property
    def rows(self) -> np.ndarray:
        """(5, N) kernel parameter rows."""
        return self._rows

    def with_weights(self, weights: np.ndarray) -> CPGNetwork:
        """The same network with other weights (e.g. a gait switch while running)."""
        return CPGNetwork(weights, self.params, self.u0)

    def with_params(self, **changes: float) -> CPGNetwork:
        """The same network with some :class:`KimuraParams` fields changed."""
        return CPGNetwork(self.weights, self.params.replace(**changes), self.u0)

    def with_period_scale(self, k: float) -> CPGNetwork:
        """The period multiplied by exactly ``k`` (scales tau and tau')."""
        return self.with_params(time_scale=self.params.time_scale * k)

    def step(
        self, state: np.ndarray, dt: float = DEFAULT_DT_S, method: str = "euler", feed: np.ndarray | None = None
    ) -> np.ndarray:
        """The next state after ``dt`` seconds.

        Parameters
        ----------
        state : (N, 4) float, columns u_e, v_e, u_f, v_f.
        feed : (N, 2) float [feed_e, feed_f] or None.

        Returns
        -------
        (N, 4) float, a new array.
        """
        rk4 = _check_method(method)
        _check_dt(dt, self.params)
        x = np.asarray(state, dtype=float)
        if x.shape != (self.n, 4):
            raise ShapeError("state", x.shape, f"({self.n}, 4)")
        f = np.zeros((self.n, 2)) if feed is None else np.asarray(feed, dtype=float)
        if f.shape != (self.n, 2):
            raise ShapeError("feed", f.shape, f"({self.n}, 2)")
        x_next: np.ndarray = _kernels().step_single(x, self._w, self.rows, f, dt, rk4)
        return x_next


@dataclass(frozen=True)
class Trajectory:
    """A simulated run.

    Attributes
    ----------
    t : (T,) float, s, sample times (t[0] = 0 is the initial state).
    y : (T, *batch, N) float, outputs y = y_f - y_e.
    final_state : (*batch, N, 4) float.
    dt : s, the integration step; ``record_dt`` the sample interval of ``y``.
    method : "euler" or "rk4".
    """

    t: np.ndarray
    y: np.ndarray
    final_state: np.ndarray
    dt: float
    record_dt: float
    method: str


def _integrate_in_chunks(
    X: np.ndarray,
    W: np.ndarray,
    P: np.ndarray,
    F: np.ndarray,
    dt: float,
    n_steps: int,
    rk4: bool,
    every: int,
    progress: Callable[[float, float], None],
) -> np.ndarray:
    """``kernels.integrate_soa`` in :data:`PROGRESS_CHUNKS` chunks, telling ``progress`` after each
    (``X`` advances in place; the samples are the unchunked run's)."""
    n_rec = n_steps // every
    chunk = max(1, n_rec // PROGRESS_CHUNKS) * every
    parts: list[np.ndarray] = []
    done = 0
    while done < n_rec * every:
        k = min(chunk, n_rec * every - done)
        part = _kernels().integrate_soa(X, W, P, F, dt, k, rk4, every)
        parts.append(part if not parts else part[1:])
        done += k
        progress(done * dt, n_steps * dt)
    return np.concatenate(parts)


def simulate(
    network: CPGNetwork | Sequence[CPGNetwork],
    duration_s: float,
    x0: np.ndarray | None = None,
    dt: float = DEFAULT_DT_S,
    method: str = "euler",
    record_dt: float | None = None,
    feed: np.ndarray | None = None,
    progress: Callable[[float, float], None] | None = None,
) -> Trajectory:
    """Integrate one network, or a batch, from ``x0`` for ``duration_s`` seconds.

    Parameters
    ----------
    network : one network, or a sequence of B networks of the same size N (a sweep).
    x0 : (N, 4) or (B, N, 4) float; default the thesis's Table 5.1 state (N = 6) for
        every member of the batch.
    dt : s, fixed integration step.  record_dt : s, sample interval of y (default dt;
        rounded to a whole number of steps).
    feed : (N, 2) or (B, N, 2) constant feedback, or None.
    progress : called as ``progress(t_done_s, duration_s)`` while it runs (the run is
        then split into chunks; the result is the same).

    Returns
    -------
    Trajectory; with one network and an (N, 4) ``x0`` the batch axes are dropped.
    """
    nets = [network] if isinstance(network, CPGNetwork) else list(network)
    if not nets:
        raise ParameterError("network", "[]", "at least one network")
    n = nets[0].n
    if any(nt.n != n for nt in nets):
        raise ShapeError("network", tuple(nt.n for nt in nets), "networks of one size")
    rk4 = _check_method(method)
    for nt in nets:
        _check_dt(dt, nt.params)
    if not np.isfinite(duration_s) or duration_s <= 0:
        raise ParameterError("duration_s", duration_s, "> 0")
    if x0 is None:
        x0 = initial_state(n)
    x0 = np.asarray(x0, dtype=float)
    if x0.shape[-2:] != (n, 4) or x0.ndim not in (2, 3) or not np.all(np.isfinite(x0)):
        raise ShapeError("x0", x0.shape, f"({n}, 4) or (B, {n}, 4), finite")
    single = isinstance(network, CPGNetwork) and x0.ndim == 2
    nb = max(len(nets), x0.shape[0] if x0.ndim == 3 else 1)
    if len(nets) not in (1, nb) or (x0.ndim == 3 and x0.shape[0] not in (1, nb)):
        raise ShapeError("x0", x0.shape, f"a batch matching {len(nets)} networks")
    X = np.array(np.broadcast_to(x0, (nb, n, 4)).transpose(2, 1, 0), order="C")
    if len(nets) == 1:
        W = np.array(np.broadcast_to(nets[0].weights[:, :, None], (n, n, nb)))
        P = np.array(np.broadcast_to(nets[0].rows[:, :, None], (5, n, nb)))
    else:
        W = np.stack([nt.weights for nt in nets], axis=-1)
        P = np.stack([nt.rows for nt in nets], axis=-1)
    if feed is None:
        F = np.zeros((2, n, nb))
    else:
        f = np.asarray(feed, dtype=float)
        if f.shape[-2:] != (n, 2) or not np.all(np.isfinite(f)):
            raise ShapeError("feed", f.shape, f"({n}, 2) or (B, {n}, 2), finite")
        F = np.ascontiguousarray(np.broadcast_to(f, (nb, n, 2)).transpose(2, 1, 0))  # C order: one compiled kernel
    n_steps = int(round(duration_s / dt))
    every = 1 if record_dt is None else max(1, int(round(record_dt / dt)))
    if progress is None:
        Y = _kernels().integrate_soa(X, W, P, F, float(dt), n_steps, rk4, every)
    else:
        Y = _integrate_in_chunks(X, W, P, F, float(dt), n_steps, rk4, every, progress)
    y = Y.transpose(0, 2, 1)  # (T, B, N)
    final = X.transpose(2, 1, 0).copy()
    t = np.arange(y.shape[0]) * every * dt
    if single:
        y, final = y[:, 0], final[0]
    return Trajectory(
        t=t, y=np.ascontiguousarray(y), final_state=final, dt=float(dt), record_dt=every * dt, method=method
    )
