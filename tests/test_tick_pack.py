"""The lean tick's packed arguments (tick_pack): the compiled unpacking cuts what Python packed, and
the packed tick is the lean tick, bit for bit."""

import numba
import numpy as np
import pytest

from hexcpg.locomotion.config import WalkConfig
from hexcpg.locomotion.controller import Controller
from hexcpg.locomotion.feedback import HEADING_MAX_RATE_RAD_S
from hexcpg.locomotion.tick_kernel import TickBuffers, TickConstants, lean_tick_kernel
from hexcpg.locomotion.tick_pack import (
    BOOL_PACKING,
    PackedTick,
    constants_packing,
    float_packing,
    packed_tick_kernel,
    unpack_buffers,
    unpack_constants,
)
from hexcpg.shipped_robots import shipped_robot

ROBOTS = [None, "phantomx-ax12a"]  # the shipped 4-joint robot, a 3-joint one


@numba.njit
def _constants(cf):
    return unpack_constants(cf)


@numba.njit
def _buffers(nj, bf, bb):
    return unpack_buffers(nj, bf, bb)


def _controller(robot, **kw):
    return Controller(WalkConfig(**kw), None if robot is None else shipped_robot(robot))


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_compiled_unpacking_gives_the_walkers_constants(robot):
    w = _controller(robot).walker
    c, feet0, centred = _constants(w.packed)
    assert isinstance(c, TickConstants)
    for name, got, want in zip(TickConstants._fields, c, w.consts, strict=True):
        if np.ndim(want) == 0:
            assert type(got) is type(want), name  # ints stay ints, bools bools
        else:
            assert got.dtype == want.dtype and got.shape == want.shape, name
        np.testing.assert_array_equal(got, want, err_msg=name)
    np.testing.assert_array_equal(feet0, w.feet0)
    assert centred == w.mapping.centred
    assert constants_packing(w.consts.dh.shape[0]).size == w.packed.size


@pytest.mark.parametrize("nj", [3, 4])
def test_the_compiled_unpacking_cuts_the_views_python_reads(nj):
    p = PackedTick.of(nj)
    p.floats[:] = np.arange(p.floats.size)
    p.bools[:] = np.arange(p.bools.size) % 3 == 0
    b, cpg, aep, pep = _buffers(nj, p.floats, p.bools)
    for name, got, want in zip(TickBuffers._fields, b, p.buffers, strict=True):
        assert got.dtype == want.dtype and got.shape == want.shape, name
        np.testing.assert_array_equal(got, want, err_msg=name)
    for got, want in ((cpg, p.cpg), (aep, p.aep), (pep, p.pep)):
        np.testing.assert_array_equal(got, want)
    assert float_packing(nj).size == p.floats.size and BOOL_PACKING.size == p.bools.size
    # every view is of the two bases
    assert all(np.shares_memory(v, p.floats) or np.shares_memory(v, p.bools) for v in (*p.buffers, p.cpg, p.aep))


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("heading", [True, False])
def test_the_packed_tick_is_the_lean_tick(robot, heading):
    ctl = _controller(robot, yaw_rate_rad_s=0.2)
    lean, w = ctl.lean(), ctl.walker
    assert lean is not None
    p = ctl._packed.copy()
    cpg, b = lean.cpg.copy(), TickBuffers(*(a.copy() for a in lean.buffers))
    feed, aep, pep = np.zeros((6, 2)), np.empty((6, 3)), np.empty((6, 3))
    rng = np.random.default_rng(7)
    for k in range(200):
        t = lean.t_s + k * ctl.dt
        yaw, yaw_ref = rng.uniform(-np.pi, np.pi, 2)
        args = (float(yaw), float(yaw_ref), lean.yaw_rate_rad_s, heading, lean.heading_gain, HEADING_MAX_RATE_RAD_S)
        cpg, rate = lean_tick_kernel(
            cpg, lean.consts, b, t, lean.feet0, lean.stroke, lean.stance_s, lean.centred, aep, pep, feed, *args
        )
        assert packed_tick_kernel(w.packed, p.floats, p.bools, lean.stroke, feed, t, *args) == rate
        np.testing.assert_array_equal(p.cpg, cpg)
        np.testing.assert_array_equal(p.aep, aep)
        np.testing.assert_array_equal(p.pep, pep)
        for name, x, y in zip(TickBuffers._fields, p.buffers, b, strict=True):
            np.testing.assert_array_equal(x, y, err_msg=name)
