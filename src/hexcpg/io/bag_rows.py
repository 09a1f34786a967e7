"""One tick's values into one row of floats, compiled: the loop's side of the bag recorder
(:mod:`hexcpg.io.bag_recorder`, whose recorder process does not import numba)."""

from __future__ import annotations

import numba

from .bag_layout import HEAD_WIDTH

_F1, _F2, _B1 = numba.float64[:], numba.float64[:, :], numba.boolean[:]
_ROW_SIGNATURE = numba.int64(
    numba.float64[:, ::1],
    numba.int64,
    numba.float64,
    numba.float64,
    numba.float64,
    numba.int64,
    numba.boolean,
    numba.boolean,
    numba.boolean,
    numba.boolean,
    _F1,
    _B1,
    _B1,
    _F2,
    _F2,
    _F2,
    _F1,
    _F2,
    _F1,
    _F1,
)


@numba.njit(_ROW_SIGNATURE, cache=True)
def pack_row(
    rows,
    n,
    t,
    heading,
    yaw_rate,
    gait,
    has_q,
    has_load,
    has_rpy,
    has_base,
    y,
    swing,
    touch,
    q_cmd,
    q_meas,
    load,
    rpy,
    foot,
    xyz,
    quat,
):
    """One tick's values into row ``n`` of ``rows``, in :func:`tick_layout`'s order; returns the
    number of values the tick has (a tick of another width than the rows' is not written), or -1
    where ``rows`` has no row ``n`` (nothing written)."""
    width = HEAD_WIDTH + y.size + swing.size + touch.size + q_cmd.size + q_meas.size + load.size
    width += rpy.size + foot.size + xyz.size + quat.size
    if width != rows.shape[1]:  # a tick of another shape writes nothing: the caller refuses it by the count
        return width
    if n < 0 or n >= rows.shape[0]:  # no row there (numba does not check): nothing written, refused
        return -1
    row = rows[n]
    row[0], row[1], row[2], row[3] = t, heading, yaw_rate, gait
    row[4], row[5], row[6], row[7] = has_q, has_load, has_rpy, has_base
    i = HEAD_WIDTH
    for k in range(y.shape[0]):
        row[i] = y[k]
        i += 1
    for k in range(swing.shape[0]):
        row[i] = swing[k]
        i += 1
    for k in range(touch.shape[0]):
        row[i] = touch[k]
        i += 1
    for m in (q_cmd, q_meas, load):
        for r in range(m.shape[0]):
            for c in range(m.shape[1]):
                row[i] = m[r, c]
                i += 1
    for k in range(rpy.shape[0]):
        row[i] = rpy[k]
        i += 1
    for r in range(foot.shape[0]):
        for c in range(foot.shape[1]):
            row[i] = foot[r, c]
            i += 1
    for v in (xyz, quat):  # one type: a tuple it can walk
        for k in range(v.shape[0]):
            row[i] = v[k]
            i += 1
    return i
