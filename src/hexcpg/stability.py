"""Static stability margins of a walking robot (McGhee & Frank's definitions, as in the thesis).

Everything lives in the horizontal (x, y) plane of the body frame: x forward, y left,
z up (right-handed). The support polygon is the convex hull of the feet on the ground;
the longitudinal centre line passes through the projected centre of gravity (COG)
along the walking direction ``u = (cos heading, sin heading)``::

            y (left)
            ^
            |    o-------------------o        o  foot on the ground
            |    |                   |        *  projected COG
            |    |<-- rear * front-->|  --u-> u = (cos h, sin h), h = heading_rad
            |    |                   |
            |    o-------------------o
            +----------------------------> x (forward)

    front margin = distance from the COG to where the centre line leaves the polygon
                   ahead (along +u); rear margin = the same behind (along -u);
    longitudinal margin = min(front, rear);
    gait stability margin = min over the ticks of the longitudinal margin;
    statically stable = gait stability margin > 0.

When the COG is not strictly inside the polygon, or the polygon is degenerate (fewer
than 3 feet on the ground, or all of them on one line to within
:data:`GEOMETRY_TOL_M`), the margin is minus the
Euclidean distance from the COG to the point, segment or polygon the feet span
(0 when the COG lies on it), and the front and rear margins report that same number.
With no foot on the ground the margin is minus infinity; it is reported as the finite
:data:`NO_SUPPORT_MARGIN_M` so that results stay JSON-safe and free of NaN.

Note that the longitudinal margin is discontinuous where the COG crosses a polygon edge
that is parallel to the heading: just inside, the margin is a chord's part; on or just
outside the edge, it is ~0. That is the definition, not a fault of this code.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .errors import ParameterError, ShapeError

# m, the margin reported for "no foot on the ground". The true margin is -inf (nothing
# supports the body); a finite sentinel keeps results JSON-safe and NaN-free. It is a
# flag, not a distance: check ``n_support == 0`` to tell it from a real -1 m margin.
NO_SUPPORT_MARGIN_M = -1.0

# A foot within this distance of the segment between its hull neighbours is dropped as
# collinear, and a COG within it of the polygon's boundary counts as on the boundary
# (margin 0). Far above float64 round-off at robot scale (~1e-17 m for 0.1-1 m
# coordinates), far below anything physical.
GEOMETRY_TOL_M = 1e-12

# :func:`stability_trace` solves this many ticks at a time: with six feet its arrays take
# about 3 kB a tick (30 pairs x 6 feet x 2 floats, and their products), so ~12 MB a chunk
# whatever the walk's length (``hexcpg sim`` records up to 500,000 ticks).
TRACE_CHUNK_TICKS = 4096
# ... and only up to this many feet: its arrays grow as n^3 (and beyond ~20 feet it is slower
# than a hull a tick); a robot with more legs takes the per-tick code.
AT_ONCE_MAX_FEET = 8


@dataclass(frozen=True)
class Margins:
    """Static stability margins of one stance.

    Attributes
    ----------
    front_m : m, COG to the polygon's front edge along the heading; if the COG is not
        strictly inside a non-degenerate polygon, equal to ``longitudinal_m`` (<= 0).
    rear_m : m, the same against the heading.
    longitudinal_m : m, ``min(front_m, rear_m)`` when the COG is inside; otherwise minus
        the COG's distance to the support set; :data:`NO_SUPPORT_MARGIN_M` with no foot
        on the ground.
    n_support : number of feet on the ground.
    """

    front_m: float
    rear_m: float
    longitudinal_m: float
    n_support: int


@dataclass(frozen=True, eq=False)
class StabilityTrace:
    """Static stability margins of a gait, tick by tick.

    Attributes
    ----------
    front_m, rear_m, longitudinal_m : (T,) float, m, as in :class:`Margins`; read-only.
    n_support : (T,) int, feet on the ground at each tick; read-only.
    margin_min_m : m, the gait stability margin, ``min(longitudinal_m)``.
    statically_stable : ``margin_min_m > 0``.
    argmin_tick : the first tick at which ``longitudinal_m`` reaches its minimum.
    """

    front_m: np.ndarray
    rear_m: np.ndarray
    longitudinal_m: np.ndarray
    n_support: np.ndarray
    margin_min_m: float
    statically_stable: bool
    argmin_tick: int

    def to_dict(self) -> dict[str, float | bool | int]:
        """JSON-safe summary: the gait margin, whether stable, where, and the mean support count."""
        return {
            "margin_min_m": float(self.margin_min_m),
            "statically_stable": bool(self.statically_stable),
            "argmin_tick": int(self.argmin_tick),
            "mean_n_support": float(np.mean(self.n_support)),
        }


Point = tuple[float, float]


def _cross(o: Point, a: Point, b: Point) -> float:
    """z of (a - o) x (b - o): > 0 when o -> a -> b turns left (counter-clockwise)."""
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _segment_distance(c: Point, a: Point, b: Point) -> float:
    """m, distance from ``c`` to the segment ``a -> b`` (a zero-length segment is its end point)."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    dd = dx * dx + dy * dy
    t = min(max(((c[0] - a[0]) * dx + (c[1] - a[1]) * dy) / dd, 0.0), 1.0) if dd > 0 else 0.0
    return math.hypot(c[0] - a[0] - t * dx, c[1] - a[1] - t * dy)


def _hull_points(points: Iterable[Point]) -> list[Point]:
    """The CCW convex hull of ``points`` by Andrew's monotone chain, in plain floats (a stance
    has a handful of feet: numpy's per-call cost was ~1 ms a tick of a 100 Hz loop's observers).

    The chain drops exactly collinear points; then, while any vertex lies within
    :data:`GEOMETRY_TOL_M` of the segment between its neighbours, the closest one is
    dropped, so nearly collinear feet give a 2-vertex segment. (Measuring to the
    segment, not its line, keeps the end points of a near-vertical line of feet, which
    the x-sorted chain does not meet in order along the line.) The first vertex is the
    lowest-x (then lowest-y) one.
    """
    pts = sorted(set(points))  # sorted by x, then y: the order the chain needs
    if len(pts) <= 2:
        return pts

    def chain(seq: Iterable[Point]) -> list[Point]:
        out: list[Point] = []
        for p in seq:
            while len(out) >= 2 and _cross(out[-2], out[-1], p) <= 0.0:
                out.pop()
            out.append(p)
        return out

    hull = chain(pts)[:-1] + chain(pts[::-1])[:-1]
    while len(hull) >= 3:
        m = len(hull)
        gaps = [_segment_distance(hull[i], hull[i - 1], hull[(i + 1) % m]) for i in range(m)]
        i = min(range(m), key=gaps.__getitem__)
        if gaps[i] > GEOMETRY_TOL_M:
            break
        hull.pop(i)
    first = min(range(len(hull)), key=hull.__getitem__)
    return hull[first:] + hull[:first]


def _as_points(xy: np.ndarray) -> list[Point]:
    """(k, 2) float points as Python float pairs (``tolist`` converts them)."""
    return [(x, y) for x, y in xy.tolist()]


def _hull(points: np.ndarray) -> np.ndarray:
    """(m, 2) :func:`_hull_points` of (k, 2) points."""
    return np.array(_hull_points(_as_points(points)), dtype=float).reshape(-1, 2)


def _check_feet_contact(
    feet_xy: np.ndarray, contact: np.ndarray, lead: tuple[int, ...] = ()
) -> tuple[np.ndarray, np.ndarray]:
    """Validated float feet ``lead + (n, 2)`` and bool contact ``lead + (n,)``."""
    dims = "T, " * len(lead)
    feet = _as_float("feet_xy", feet_xy, f"({dims}n, 2)")
    if feet.ndim != len(lead) + 2 or feet.shape[-1] != 2 or feet.shape[: len(lead)] != lead:
        raise ShapeError("feet_xy", np.shape(feet_xy), f"({dims}n, 2)")
    if not np.all(np.isfinite(feet)):
        raise ShapeError("feet_xy", feet.shape, f"({dims}n, 2) of finite numbers")
    raw = np.asarray(contact)
    if raw.shape != feet.shape[:-1]:
        raise ShapeError("contact", raw.shape, f"{feet.shape[:-1]} to match feet_xy")
    if raw.dtype != bool:
        if raw.dtype.kind not in "biuf" or not np.all((raw == 0) | (raw == 1)):
            raise ShapeError("contact", raw.shape, f"{feet.shape[:-1]} of booleans (or 0/1)")
    return feet, raw.astype(bool)


def _as_float(name: str, value: ArrayLike, expected: str) -> np.ndarray:
    """``value`` as a float array, or :class:`ShapeError` if it is ragged or not numeric."""
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ShapeError(name, np.shape(np.asarray(value, dtype=object)), expected) from None


def _check_heading(heading_rad: float) -> float:
    """``heading_rad`` as a finite float, or :class:`ParameterError`."""
    try:
        h = float(heading_rad) if np.ndim(heading_rad) == 0 else float("nan")
    except (TypeError, ValueError):
        h = float("nan")
    if not np.isfinite(h):
        raise ParameterError("heading_rad", heading_rad, "a finite number of radians")
    return h


def support_polygon(feet_xy: np.ndarray, contact: np.ndarray) -> np.ndarray:
    """Convex hull of the feet on the ground, projected on the body frame's (x, y) plane.

    Parameters
    ----------
    feet_xy : (n, 2) float, m, body frame; extra columns are not accepted (pass ``p[:, :2]``).
    contact : (n,) bool, True for a foot on the ground.

    Returns
    -------
    (m, 2) float, m: the hull's vertices counter-clockwise, starting at the lowest-x
    (then lowest-y) vertex; feet within :data:`GEOMETRY_TOL_M` of an edge and coincident
    feet dropped. ``m`` is 0 with no foot down, 1 when the feet coincide, 2 when they
    lie on one line.
    """
    feet, down = _check_feet_contact(feet_xy, contact)
    return _hull(feet[down])


def _distance_to_boundary(c: Point, hull: list[Point]) -> float:
    """m, Euclidean distance from point ``c`` to the closed polyline through ``hull``.

    One vertex is a point and two a segment (each edge has zero length or is traversed
    twice), so this is also the distance to a degenerate support set.
    """
    m = len(hull)
    return min(_segment_distance(c, hull[i], hull[(i + 1) % m]) for i in range(m))


def _margins(feet: np.ndarray, down: np.ndarray, c: np.ndarray, u: np.ndarray) -> Margins:
    """:func:`margins` on validated input; ``u`` is the unit heading vector."""
    n_support = int(np.count_nonzero(down))
    if n_support == 0:
        return Margins(NO_SUPPORT_MARGIN_M, NO_SUPPORT_MARGIN_M, NO_SUPPORT_MARGIN_M, 0)
    hull = _hull_points(_as_points(feet[down]))
    (cx, cy), (ux, uy) = (float(c[0]), float(c[1])), (float(u[0]), float(u[1]))
    m = len(hull)
    if m >= 3:
        slack, along = [], []  # per edge: the COG's distance inside its line, the heading along its outward normal
        for i in range(m):
            (x0, y0), (x1, y1) = hull[i], hull[(i + 1) % m]
            length = math.hypot(x1 - x0, y1 - y0)
            nx, ny = (y1 - y0) / length, -(x1 - x0) / length  # outward (CCW)
            slack.append(nx * (x0 - cx) + ny * (y0 - cy))
            along.append(nx * ux + ny * uy)
        if min(slack) > GEOMETRY_TOL_M:
            # The line c + t u leaves the half-plane of edge i at t = slack_i / (n_i . u)
            # when n_i . u > 0 (ahead) and at t = -slack_i / (n_i . u) when < 0 (behind).
            front = min(s / a for s, a in zip(slack, along) if a > 0)
            rear = min(s / -a for s, a in zip(slack, along) if a < 0)
            return Margins(front, rear, min(front, rear), n_support)
    dist = _distance_to_boundary((cx, cy), hull)
    neg = -dist if dist > GEOMETRY_TOL_M else 0.0
    return Margins(neg, neg, neg, n_support)


def _inside_margins(
    feet: np.ndarray, down: np.ndarray, c: np.ndarray, u: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Front and rear margins of every tick at once where the COG is strictly inside the
    support polygon: ``(front, rear, solved)``, each (T,); a tick not ``solved`` (fewer than
    3 feet down, the feet on one line, a foot within :data:`GEOMETRY_TOL_M` of an edge, the COG
    within it of the boundary or outside, more than :data:`AT_ONCE_MAX_FEET` feet) is left to
    :func:`_margins`.

    No hull is built. A line through two feet on the ground with every foot on the ground on
    its left (to within the tolerance) is a supporting line of the polygon: the polygon is the
    intersection of their left half-planes, and its edges are among them. So the COG is inside
    when it is inside every supporting line, and the centre line leaves the polygon ahead
    where it first leaves one of their half-planes (a supporting line that is not an edge is
    never met first). With n feet that is n (n - 1) ordered pairs a tick, in one array
    operation for all ticks rather than a hull a tick."""
    T, n = down.shape
    if not 3 <= n <= AT_ONCE_MAX_FEET:
        return np.zeros(T), np.zeros(T), np.zeros(T, dtype=bool)
    i, j = (a.ravel() for a in np.nonzero(~np.eye(n, dtype=bool)))
    others = (np.arange(n) != i[:, None]) & (np.arange(n) != j[:, None])  # (P, n): neither of the pair
    d = feet[:, j] - feet[:, i]  # (T, P, 2): each pair's direction
    length = np.hypot(d[..., 0], d[..., 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        e = d / length[..., None]  # unit directions (NaN for coincident feet, never support)
    rel = feet[:, None, :, :] - feet[:, i, None, :]  # (T, P, n, 2): every foot from the pair's first
    side = e[..., None, 0] * rel[..., 1] - e[..., None, 1] * rel[..., 0]  # (T, P, n), m: left > 0
    down_k = down[:, None, :] & others
    left = np.all(~down_k | (side >= -GEOMETRY_TOL_M), axis=2)
    support = down[:, i] & down[:, j] & (length > 0) & left
    # a foot on the ground within the tolerance on the wrong side of a supporting line: the hull
    # drops it as collinear, but this line would cut a sliver off the polygon; the hull decides
    sliver = np.any(support[..., None] & down_k & (side < 0.0), axis=(1, 2))
    to_c = c[:, None, :] - feet[:, i]
    slack = e[..., 0] * to_c[..., 1] - e[..., 1] * to_c[..., 0]  # m, the COG inside each line
    along = e[..., 1] * u[0] - e[..., 0] * u[1]  # the outward normal . u
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # the masked-out lines only
        ahead = np.where(support & (along > 0), slack / along, np.inf)
        behind = np.where(support & (along < 0), slack / -along, np.inf)
    inner = np.min(np.where(support, slack, np.inf), axis=1)
    front, rear = np.min(ahead, axis=1), np.min(behind, axis=1)
    solved = (
        (np.count_nonzero(down, axis=1) >= 3)
        & ~sliver
        & np.isfinite(inner)
        & (inner > GEOMETRY_TOL_M)
        & np.isfinite(front)
        & np.isfinite(rear)
    )
    return np.where(solved, front, 0.0), np.where(solved, rear, 0.0), solved


def margins(
    feet_xy: np.ndarray, contact: np.ndarray, cog_xy: ArrayLike = (0.0, 0.0), heading_rad: float = 0.0
) -> Margins:
    """Front, rear and longitudinal stability margins of one stance.

    Parameters
    ----------
    feet_xy : (n, 2) float, m, feet projected on the body frame's (x, y) plane.
    contact : (n,) bool, True for a foot on the ground.
    cog_xy : (2,) float, m, the projected centre of gravity, body frame.
    heading_rad : rad, walking direction from body x towards body y.

    Returns
    -------
    :class:`Margins`; see the module docstring for the negative and no-support cases.

    Raises
    ------
    ShapeError : an array has the wrong shape or a non-finite entry.
    ParameterError : ``heading_rad`` is not a finite number.
    """
    feet, down = _check_feet_contact(feet_xy, contact)
    c = _as_float("cog_xy", cog_xy, "(2,)")
    if c.shape != (2,) or not np.all(np.isfinite(c)):
        raise ShapeError("cog_xy", np.shape(cog_xy), "(2,) of finite numbers")
    h = _check_heading(heading_rad)
    return _margins(feet, down, c, np.array([np.cos(h), np.sin(h)]))


def stability_trace(
    feet_xy: np.ndarray, contact: np.ndarray, cog_xy: ArrayLike = (0.0, 0.0), heading_rad: float = 0.0
) -> StabilityTrace:
    """Stability margins at every tick of a gait, and the gait stability margin.

    Parameters
    ----------
    feet_xy : (T, n, 2) float, m, feet projected on the body frame's (x, y) plane; T >= 1.
    contact : (T, n) bool, True for a foot on the ground.
    cog_xy : (2,) float (fixed) or (T, 2) float (per tick), m, projected COG, body frame.
    heading_rad : rad, walking direction from body x towards body y, the same every tick.

    Returns
    -------
    :class:`StabilityTrace`.

    Raises
    ------
    ShapeError : an array has the wrong shape or a non-finite entry, or T is 0.
    ParameterError : ``heading_rad`` is not a finite number.
    """
    feet = _as_float("feet_xy", feet_xy, "(T, n, 2)")
    if feet.ndim != 3 or feet.shape[0] < 1 or feet.shape[2] != 2:
        raise ShapeError("feet_xy", np.shape(feet_xy), "(T, n, 2) with T >= 1")
    T = feet.shape[0]
    feet, down = _check_feet_contact(feet, contact, lead=(T,))
    c = _as_float("cog_xy", cog_xy, f"(2,) or ({T}, 2)")
    if c.shape == (2,):
        c = np.broadcast_to(c, (T, 2))
    if c.shape != (T, 2) or not np.all(np.isfinite(c)):
        raise ShapeError("cog_xy", np.shape(cog_xy), f"(2,) or ({T}, 2) of finite numbers")
    h = _check_heading(heading_rad)
    u = np.array([np.cos(h), np.sin(h)])
    parts = [
        _inside_margins(feet[s], down[s], c[s], u)
        for s in (slice(a, a + TRACE_CHUNK_TICKS) for a in range(0, T, TRACE_CHUNK_TICKS))
    ]
    front, rear, solved = (np.concatenate(p) for p in zip(*parts))
    n_support = np.count_nonzero(down, axis=1).astype(int)
    for t in np.flatnonzero(~solved):  # the COG on or outside the polygon, or a degenerate one
        m = _margins(feet[t], down[t], c[t], u)
        front[t], rear[t] = m.front_m, m.rear_m
    lon = np.minimum(front, rear)
    for arr in (front, rear, lon, n_support):
        arr.setflags(write=False)
    k = int(np.argmin(lon))
    return StabilityTrace(front, rear, lon, n_support, float(lon[k]), bool(lon[k] > 0), k)
