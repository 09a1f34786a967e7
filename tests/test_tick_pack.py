"""The lean tick's packed arguments (tick_pack): the compiled unpacking cuts what Python packed, and
the packed tick is the lean tick, bit for bit."""

from dataclasses import replace

import numba
import numpy as np
import pytest

from hexcpg.locomotion.config import WalkConfig
from hexcpg.locomotion.controller import Controller, Observation
from hexcpg.locomotion.feedback import HEADING_MAX_RATE_RAD_S
from hexcpg.locomotion.tick_kernel import (
    FLAG_INVALID,
    FLAG_SATURATED,
    FLAG_UNREACHABLE,
    TickBuffers,
    TickConstants,
    lean_tick_kernel,
)
from hexcpg.locomotion.tick_pack import (
    BOOL_PACKING,
    C_LAYOUT,
    PackedTick,
    TickView,
    constants_packing,
    float_packing,
    packed_tick_kernel,
    unpack_buffers,
    unpack_constants,
)
from hexcpg.locomotion.walker import Tick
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
    views = (*p.buffers, p.cpg, p.aep, p.pep)
    assert all(np.shares_memory(v, p.floats) or np.shares_memory(v, p.bools) for v in views)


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


def test_a_packing_refuses_a_value_of_another_shape():
    # a (3,) gain where the layout holds K (3, 3) would be broadcast into every row: refused
    w = _controller(None).walker
    p = constants_packing(4)
    values = {name: v for name, v in zip(TickConstants._fields, w.consts, strict=True)}
    values.update(feet0=w.feet0, centred=True, n_joints=4, layout=0.0)
    p.pack(values)  # as the walker packs them
    with pytest.raises(ValueError, match="K: shape \\(3,\\)"):
        p.pack({**values, "K": np.ones(3)})


def test_a_kernel_refuses_constants_of_another_layout():
    # what a kernel compiled (and cached) before the layout changed would meet
    ctl = _controller(None)
    cf, p = ctl.walker.packed.copy(), ctl._packed.copy()
    cf[C_LAYOUT] += 1.0
    # the argument types of the controller's own call (_lean_tick): the cached compilation, not a new one
    with pytest.raises(ValueError, match="another layout"):
        packed_tick_kernel(
            cf, p.floats, p.bools, np.zeros((6, 3)), np.zeros((6, 2)), 0.0, 0.0, 0.0, 0.0, False, 0.0, 1.0
        )


@pytest.mark.parametrize("robot", ROBOTS)
def test_a_load_refills_the_same_arrays_and_keeps_a_cpg_state_given_as_their_own_view(robot):
    # the touch feedback's touchdown loads a state whose CPG is the controller's own view
    from hexcpg.locomotion.controller import Observation

    ctl = _controller(robot)
    for k in range(60):
        ctl.step(Observation(k * ctl.dt, q=ctl.q_stand.copy()))
    floats, bools, cpg = ctl._packed.floats, ctl._packed.bools, ctl._cpg.copy()
    ws = ctl.state
    ctl._load(replace(ws, cpg=ctl._cpg))
    assert ctl._packed.floats is floats and ctl._packed.bools is bools  # no new arrays a touchdown
    assert np.shares_memory(ctl._buf.q, floats) and np.shares_memory(ctl._cpg, floats)
    np.testing.assert_array_equal(ctl._cpg, cpg)
    np.testing.assert_array_equal(ctl._buf.q, ws.q)
    np.testing.assert_array_equal(ctl._buf.swing, ws.mapper.swing)
    assert not ctl._buf.flags.any() and not ctl._buf.qdot.any()  # a tick's outputs zero, as a fresh state's


@pytest.mark.parametrize("robot", ROBOTS)
def test_a_controller_s_tick_view_holds_the_walker_s_tick(robot):
    """The controller's record of a tick (:class:`TickView`, views of two copies of its packed
    state) is the pure :meth:`Walker.tick`'s :class:`Tick` of the same state, field by field,
    and stays so while later ticks rewrite the controller's state."""
    ctl = _controller(robot)
    obs = Observation(0.0, q=ctl.q_stand.copy())  # no load, no IMU: the walker's plain tick
    kept = []
    for _ in range(150):  # through swing onsets and touchdowns
        ws = ctl.state
        _, want = ctl.walker.tick(ws)
        got = ctl.step(obs).tick
        assert isinstance(got, TickView)
        kept.append((got, want))
    assert any(w.swing.any() for _, w in kept) and any((~w.swing).any() for _, w in kept)
    for got, want in kept:  # every field, after 150 more ticks of the controller's state
        assert got.t == pytest.approx(want.t, abs=1e-12)  # k dt against the walker's sum of dt
        for name in Tick._fields[1:]:
            g, w = getattr(got, name), getattr(want, name)
            assert g.dtype == w.dtype and g.shape == w.shape, name
            np.testing.assert_array_equal(g, w, err_msg=name)
            assert not np.shares_memory(g, ctl._packed.floats) and not np.shares_memory(g, ctl._packed.bools)


@pytest.mark.parametrize("nj", [3, 4])
def test_a_tick_view_cuts_each_field_from_its_own_copy(nj):
    """Each field of a :class:`TickView` is its packed field, from the copy before the tick
    (swing, q, target) or after it (the rest; each flag its own column), on distinct values."""
    before, after = PackedTick.of(nj), PackedTick.of(nj)
    before.floats[:] = np.arange(before.floats.size)
    after.floats[:] = -np.arange(after.floats.size)
    before.bools[:] = np.arange(before.bools.size) % 2 == 0
    after.bools[:] = np.random.default_rng(nj).random(after.bools.size) < 0.5
    view = TickView(0.5, (before.floats, before.bools), (after.floats, after.bools), nj)
    bb, ab = before.buffers, after.buffers
    want = {
        "y": ab.y_now, "swing": bb.swing, "q": bb.q, "qdot": ab.qdot, "foot": ab.foot, "target": bb.target,
        "error": ab.err, "saturated": ab.flags[:, FLAG_SATURATED], "unreachable": ab.flags[:, FLAG_UNREACHABLE],
        "invalid": ab.flags[:, FLAG_INVALID],
    }  # fmt: skip
    assert set(want) == set(Tick._fields[1:]) and view.t == 0.5
    for name, w in want.items():
        np.testing.assert_array_equal(getattr(view, name), w, err_msg=name)
        assert getattr(view, name).shape == w.shape, name
