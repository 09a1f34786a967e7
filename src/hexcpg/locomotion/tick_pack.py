"""The lean tick's arguments packed into a few flat arrays (issue 29).

Numba unboxes every array it is given, one by one: the ~35 arrays of
:func:`~.tick_kernel.lean_tick_kernel`'s arguments (its :class:`~.tick_kernel.TickConstants` and
:class:`~.tick_kernel.TickBuffers` among them) cost more than a quarter of a controller's tick. So a
walker packs its constants into one float64 array (:func:`constants_packing`), and a controller keeps
its tick state in one float64 and one bool array (:class:`PackedTick`), whose fields Python reads and
writes as the usual views; :func:`packed_tick_kernel` takes those three arrays and cuts the same views
out of them (:func:`unpack_constants`, :func:`unpack_buffers`) before the same lean tick.

Each base array's fields lie end to end in the order of its :class:`Packing`; the two unpacking
functions cut them in that order (``tests/test_tick_pack.py`` holds them to it).

Numba's cache notices edits only to the file a compiled function lives in: a kernel elsewhere that
inlines these unpackers (``sim/batch.py``'s) could keep cutting an older layout after this file
changed. So the constants carry :data:`LAYOUT_VERSION`, a checksum of the layouts, and
:func:`packed_tick_kernel` refuses constants whose checksum is not the one it was compiled with.
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cache
from types import MappingProxyType
from typing import NamedTuple

import numba
import numpy as np

from ..legs import N_LEGS
from .tick_kernel import (
    FLAG_INVALID,
    FLAG_SATURATED,
    FLAG_UNREACHABLE,
    N_FLAGS,
    TickBuffers,
    TickConstants,
    lean_tick_kernel,
)

# The oscillator's state columns (u_e, v_e, u_f, v_f) and the CPG's rows of P (eq. 3.2).
N_STATE, N_P_ROWS = 4, 5
# The walker's scalars, at the head of its packed constants (as float64: the whole numbers exactly).
CONST_SCALARS = (
    "layout",
    "n_joints",
    "cpg_dt",
    "substeps",
    "max_lifted",
    "cosine",
    "law",
    "k0",
    "eps",
    "lam",
    "dt",
    "reach",
    "centred",
)
N_CONST_SCALARS = len(CONST_SCALARS)
(C_LAYOUT, C_N_JOINTS, C_CPG_DT, C_SUBSTEPS, C_MAX_LIFTED, C_COSINE, C_LAW, C_K0, C_EPS, C_LAM, C_DT, C_REACH,
 C_CENTRED) = range(N_CONST_SCALARS)  # fmt: skip


@dataclass(frozen=True)
class Packing:
    """Named arrays laid end to end in one flat base array: each field's shape, in order
    (``()`` for a scalar); ``offsets`` and ``size`` follow from them."""

    fields: tuple[tuple[str, tuple[int, ...]], ...]
    offsets: Mapping[str, int] = field(init=False, repr=False, compare=False)
    size: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        offsets, o = {}, 0
        for name, shape in self.fields:
            offsets[name] = o
            o += int(np.prod(shape, dtype=np.int64))
        object.__setattr__(self, "offsets", MappingProxyType(offsets))
        object.__setattr__(self, "size", o)

    def views(self, base: np.ndarray) -> dict[str, np.ndarray]:
        """Each field as a view of ``base`` (a 0-d view for a scalar)."""
        out = {}
        for name, shape in self.fields:
            o = self.offsets[name]
            out[name] = base[o : o + int(np.prod(shape, dtype=np.int64))].reshape(shape)
        return out

    def pack(self, values: Mapping[str, object], dtype: type = np.float64) -> np.ndarray:
        """A new base array holding ``values``, one for each field, each of its field's shape
        (ValueError otherwise: nothing is broadcast)."""
        base: np.ndarray = np.zeros(self.size, dtype=dtype)
        for name, view in self.views(base).items():
            value = np.asarray(values[name])
            if value.shape != view.shape:
                raise ValueError(f"packing {name}: shape {value.shape}, the layout's is {view.shape}")
            view[...] = value
        return base


@cache
def constants_packing(n_joints: int) -> Packing:
    """Where a walker's packed constants lie: :data:`CONST_SCALARS`, then the arrays of
    :class:`~.tick_kernel.TickConstants` and feet0 (6, 3) m, P_0, for legs of ``n_joints``."""
    n, nj = N_LEGS, n_joints
    return Packing(
        (
            *((name, ()) for name in CONST_SCALARS),
            ("W", (n, n)),
            ("P", (N_P_ROWS, n)),
            ("thr", (n,)),
            ("lift", (n,)),
            ("swing_s", (n,)),
            ("stance_s", (n,)),
            ("K", (3, 3)),
            ("mount_rot", (n, 3, 3)),
            ("mount_xyz", (n, 3)),
            ("feet0", (n, 3)),
            ("lower", (nj,)),
            ("upper", (nj,)),
            ("vmax", (nj,)),
            ("dh", (nj, 3)),
        )
    )


@cache
def float_packing(n_joints: int) -> Packing:
    """Where a controller's float tick state lies: the CPG's state, the float fields of
    :class:`~.tick_kernel.TickBuffers` and the stroke's ends (aep, pep)."""
    n, nj = N_LEGS, n_joints
    return Packing(
        (
            ("cpg", (n, N_STATE)),
            ("phase_start", (n,)),
            ("start_off", (n, 3)),
            ("offset", (n, 3)),
            ("y_prev", (n,)),
            ("q", (n, nj)),
            ("target", (n, 3)),
            ("foot", (n, 3)),
            ("err", (n, 3)),
            ("qdot", (n, nj)),
            ("y_now", (n,)),
            ("aep", (n, 3)),
            ("pep", (n, 3)),
        )
    )


# The fields of TickConstants and TickBuffers, in order.
CONSTANT_FIELDS = tuple(TickConstants.__annotations__)
BUFFER_FIELDS = tuple(TickBuffers.__annotations__)
BOOL_PACKING = Packing((("swing", (N_LEGS,)), ("flags", (N_LEGS, N_FLAGS))))
# A checksum of every layout (3- and 4-joint legs), exact in a float64; kept in the constants.
LAYOUT_VERSION = float(
    zlib.crc32(repr([p.fields for nj in (3, 4) for p in (constants_packing(nj), float_packing(nj))]).encode())
    ^ zlib.crc32(repr(BOOL_PACKING.fields).encode())
)


def pack_constants(c: TickConstants, feet0: np.ndarray, centred: bool) -> np.ndarray:
    """A walker's constants ``c``, P_0 ``feet0`` and its strokes' centring, packed (:func:`constants_packing`)."""
    n_joints = c.dh.shape[0]
    return constants_packing(n_joints).pack(
        {
            **dict(zip(CONSTANT_FIELDS, c)),
            "feet0": feet0,
            "centred": centred,
            "n_joints": n_joints,
            "layout": LAYOUT_VERSION,
        }
    )


class PackedTick(NamedTuple):
    """A controller's tick state: the two base arrays the lean tick takes (``floats``,
    :func:`float_packing`; ``bools``, :data:`BOOL_PACKING`) and views of them: ``buffers`` the
    :class:`~.tick_kernel.TickBuffers`, ``cpg`` (6, 4) the CPG's state, ``aep`` and ``pep`` (6, 3) m
    the stroke's ends (rewritten each lean tick)."""

    floats: np.ndarray
    bools: np.ndarray
    buffers: TickBuffers
    cpg: np.ndarray
    aep: np.ndarray
    pep: np.ndarray

    @classmethod
    def of(cls, n_joints: int, floats: np.ndarray | None = None, bools: np.ndarray | None = None) -> PackedTick:
        """Views of ``floats`` and ``bools`` (default: new ones, zero) for legs of ``n_joints``."""
        fp = float_packing(n_joints)
        floats = np.zeros(fp.size) if floats is None else floats
        bools = np.zeros(BOOL_PACKING.size, dtype=np.bool_) if bools is None else bools
        views = {**fp.views(floats), **BOOL_PACKING.views(bools)}
        buffers = TickBuffers(*(views[name] for name in BUFFER_FIELDS))
        return cls(floats, bools, buffers, views["cpg"], views["aep"], views["pep"])

    def copy(self) -> PackedTick:
        """Another state, equal to this one."""
        return PackedTick.of(self.buffers.q.shape[1], self.floats.copy(), self.bools.copy())

    def clear_outputs(self) -> None:
        """The fields a tick only writes (foot, err, qdot, y_now, the flags) and the stroke's ends
        zero, as :meth:`of` makes them, in place: the views stay valid, and the state a tick reads
        (the CPG's, the phases, offsets, q and the targets) is left as it is."""
        b = self.buffers
        for a in (b.foot, b.err, b.qdot, b.y_now, self.aep, self.pep):
            a[...] = 0.0
        b.flags[...] = False


@numba.njit(cache=True, inline="always")
def _cut(base, o, size):
    """``base[o : o + size]`` and the offset after it."""
    return base[o : o + size], o + size


@numba.njit(cache=True, inline="always")
def unpack_constants(cf):
    """The :class:`~.tick_kernel.TickConstants`, feet0 and centring packed in ``cf`` (views of it)."""
    n, nj = N_LEGS, int(cf[C_N_JOINTS])
    o = N_CONST_SCALARS
    W, o = _cut(cf, o, n * n)
    P, o = _cut(cf, o, N_P_ROWS * n)
    thr, o = _cut(cf, o, n)
    lift, o = _cut(cf, o, n)
    swing_s, o = _cut(cf, o, n)
    stance_s, o = _cut(cf, o, n)
    K, o = _cut(cf, o, 9)
    mount_rot, o = _cut(cf, o, n * 9)
    mount_xyz, o = _cut(cf, o, n * 3)
    feet0, o = _cut(cf, o, n * 3)
    lower, o = _cut(cf, o, nj)
    upper, o = _cut(cf, o, nj)
    vmax, o = _cut(cf, o, nj)
    dh, o = _cut(cf, o, nj * 3)
    c = TickConstants(
        W.reshape((n, n)),
        P.reshape((N_P_ROWS, n)),
        cf[C_CPG_DT],
        int(cf[C_SUBSTEPS]),
        thr,
        lift,
        swing_s,
        stance_s,
        int(cf[C_MAX_LIFTED]),
        cf[C_COSINE] != 0.0,
        int(cf[C_LAW]),
        K.reshape((3, 3)),
        cf[C_K0],
        cf[C_EPS],
        cf[C_LAM],
        cf[C_DT],
        lower,
        upper,
        vmax,
        dh.reshape((nj, 3)),
        mount_rot.reshape((n, 3, 3)),
        mount_xyz.reshape((n, 3)),
        cf[C_REACH],
    )
    return c, feet0.reshape((n, 3)), cf[C_CENTRED] != 0.0


@numba.njit(cache=True, inline="always")
def unpack_buffers(nj, bf, bb):
    """The :class:`~.tick_kernel.TickBuffers`, the CPG's state, aep and pep packed in ``bf`` and
    ``bb`` (views of them), for legs of ``nj`` joints."""
    n = N_LEGS
    cpg, o = _cut(bf, 0, n * N_STATE)
    phase_start, o = _cut(bf, o, n)
    start_off, o = _cut(bf, o, n * 3)
    offset, o = _cut(bf, o, n * 3)
    y_prev, o = _cut(bf, o, n)
    q, o = _cut(bf, o, n * nj)
    target, o = _cut(bf, o, n * 3)
    foot, o = _cut(bf, o, n * 3)
    err, o = _cut(bf, o, n * 3)
    qdot, o = _cut(bf, o, n * nj)
    y_now, o = _cut(bf, o, n)
    aep, o = _cut(bf, o, n * 3)
    pep, o = _cut(bf, o, n * 3)
    swing, o = _cut(bb, 0, n)
    flags, o = _cut(bb, o, n * N_FLAGS)
    b = TickBuffers(
        swing,
        phase_start,
        start_off.reshape((n, 3)),
        offset.reshape((n, 3)),
        y_prev,
        q.reshape((n, nj)),
        target.reshape((n, 3)),
        foot.reshape((n, 3)),
        err.reshape((n, 3)),
        qdot.reshape((n, nj)),
        flags.reshape((n, N_FLAGS)),
        y_now,
    )
    return b, cpg.reshape((n, N_STATE)), aep.reshape((n, 3)), pep.reshape((n, 3))


@numba.njit(cache=True)
def packed_tick_kernel(cf, bf, bb, stroke, F, t, yaw, yaw_ref, yaw_rate, heading, gain, max_rate):
    """:func:`~.tick_kernel.lean_tick_kernel` on a walker's packed constants ``cf`` and a
    controller's packed state ``bf``, ``bb`` (:class:`PackedTick`), whose CPG state it advances in
    place; ``stroke`` (6, 3) m, ``F`` (6, 2) and the scalars as there. Returns the turning applied.
    Constants packed to another layout than the one compiled here are refused (ValueError)."""
    if cf[C_LAYOUT] != LAYOUT_VERSION:
        raise ValueError("packed constants of another layout than this kernel's: clear numba's cache")
    c, feet0, centred = unpack_constants(cf)
    b, cpg, aep, pep = unpack_buffers(int(cf[C_N_JOINTS]), bf, bb)
    x, rate = lean_tick_kernel(
        cpg, c, b, t, feet0, stroke, c.stance_s, centred, aep, pep, F, yaw, yaw_ref, yaw_rate, heading, gain, max_rate
    )
    for i in range(cpg.shape[0]):
        for j in range(cpg.shape[1]):
            cpg[i, j] = x[i, j]
    return rate


# TickView's copies of a controller's packed state, in the order it keeps them.
BEFORE_FLOATS, BEFORE_BOOLS, AFTER_FLOATS, AFTER_BOOLS = range(4)


@cache
def _tick_fields(n_joints: int) -> dict[str, tuple[int, slice, tuple[int, ...] | None]]:
    """Where each :class:`~.walker.Tick` array field lies in a controller's packed state: which
    copy (``BEFORE_*``, ``AFTER_*``), the slice of it, and the shape (None: the slice's own)."""
    fp, bools, n = float_packing(n_joints), BOOL_PACKING.offsets, N_LEGS
    shapes = dict(fp.fields)
    out: dict[str, tuple[int, slice, tuple[int, ...] | None]] = {}
    for name, packed, copy in (
        ("y", "y_now", AFTER_FLOATS),
        ("q", "q", BEFORE_FLOATS),
        ("qdot", "qdot", AFTER_FLOATS),
        ("foot", "foot", AFTER_FLOATS),
        ("target", "target", BEFORE_FLOATS),
        ("error", "err", AFTER_FLOATS),
    ):
        o = fp.offsets[packed]
        out[name] = (copy, slice(o, o + int(np.prod(shapes[packed]))), shapes[packed])
    out["swing"] = (BEFORE_BOOLS, slice(bools["swing"], bools["swing"] + n), None)
    for name, column in (("saturated", FLAG_SATURATED), ("unreachable", FLAG_UNREACHABLE), ("invalid", FLAG_INVALID)):
        o = bools["flags"] + column  # a column of the (6, N_FLAGS) flags
        out[name] = (AFTER_BOOLS, slice(o, o + (n - 1) * N_FLAGS + 1, N_FLAGS), None)
    return out


class TickView:
    """What a controller's tick computed: :class:`~.walker.Tick`'s fields (the same names,
    shapes and values), cut on demand from copies of the controller's packed state taken before
    and after the tick (:class:`PackedTick`; the swing, q and target are those at the tick's
    start, as a ``Tick``'s). Four copies a tick where a ``Tick`` takes nine, and a field nobody
    reads is never cut (issue 29). Each read of a field is a new view of the same copy."""

    __slots__ = ("t", "_copies", "_n_joints")

    def __init__(
        self, t: float, before: tuple[np.ndarray, np.ndarray], after: tuple[np.ndarray, np.ndarray], n_joints: int
    ) -> None:
        self.t = t
        self._copies = (*before, *after)  # BEFORE_FLOATS, BEFORE_BOOLS, AFTER_FLOATS, AFTER_BOOLS
        self._n_joints = n_joints

    def _field(self, name: str) -> np.ndarray:
        copy, cut, shape = _tick_fields(self._n_joints)[name]
        view = self._copies[copy][cut]
        return view if shape is None else view.reshape(shape)

    y = property(lambda self: self._field("y"), doc="(6,) the CPG outputs at the tick's start")
    swing = property(lambda self: self._field("swing"), doc="(6,) bool")
    q = property(lambda self: self._field("q"), doc="(6, n) rad, the joint angles at ``t``")
    qdot = property(lambda self: self._field("qdot"), doc="(6, n) rad/s, the velocity applied")
    foot = property(lambda self: self._field("foot"), doc="(6, 3) m, where ``q`` puts the feet")
    target = property(lambda self: self._field("target"), doc="(6, 3) m")
    error = property(lambda self: self._field("error"), doc="(6, 3) m")
    saturated = property(lambda self: self._field("saturated"), doc="(6,) bool, a velocity or position limit acted")
    unreachable = property(lambda self: self._field("unreachable"), doc="(6,) bool, the target is beyond reach")
    invalid = property(lambda self: self._field("invalid"), doc="(6,) bool, the target was not finite")
