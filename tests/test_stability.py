"""Static stability margins (McGhee & Frank): golden stances computed by hand, the
degenerate and no-support cases, and properties (rigid-motion invariance, chord length).

Unless said otherwise, tolerances are 1e-12 m: every golden value is a few float64
operations on coordinates of at most 0.5 m, so round-off is ~1e-16 m.
"""

import json
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from hexcpg.errors import ParameterError, ShapeError
from hexcpg.stability import (
    GEOMETRY_TOL_M,
    NO_SUPPORT_MARGIN_M,
    TRACE_CHUNK_TICKS,
    Margins,
    StabilityTrace,
    _inside_margins,
    margins,
    stability_trace,
    support_polygon,
)

TOL = 1e-12

# A 0.4 m x 0.3 m rectangle of four feet (front-left, front-right, rear-right, rear-left)
# plus two feet in the middle, in swing for the rectangle cases.
RECT = np.array([[0.2, 0.15], [0.2, -0.15], [-0.2, -0.15], [-0.2, 0.15], [0.0, 0.2], [0.0, -0.2]])
RECT_DOWN = np.array([True, True, True, True, False, False])
# Tripod L1, L3, R2 with R2 0.05 m ahead of the centre. The line y = 0 cuts the front edge
# L1 (0.2, 0.15) -> R2 (0.05, -0.2) at s = 0.15/0.35 = 3/7: x = 0.2 - 0.15 * 3/7 = 0.95/7;
# and the rear edge L3 (-0.2, 0.15) -> R2 at x = -0.2 + 0.25 * 3/7 = -0.65/7.
TRIPOD = np.array([[0.2, 0.15], [-0.2, 0.15], [0.05, -0.2]])
TRIPOD_DOWN = np.ones(3, dtype=bool)


def signed_area(poly):
    x, y = poly.T
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def assert_margins(m, front, rear, lon, n):
    assert m.n_support == n
    assert m.front_m == pytest.approx(front, abs=TOL)
    assert m.rear_m == pytest.approx(rear, abs=TOL)
    assert m.longitudinal_m == pytest.approx(lon, abs=TOL)


# --- support polygon --------------------------------------------------------------------


def test_support_polygon_is_ccw_without_swing_interior_or_collinear_feet():
    feet = np.vstack([RECT[:4], [[0.0, 0.15], [0.2, 0.0], [0.05, 0.02]], [[0.9, 0.9]]])
    down = np.array([True] * 7 + [False])  # two edge midpoints and an interior foot down
    hull = support_polygon(feet, down)
    np.testing.assert_array_equal(hull, [[-0.2, -0.15], [0.2, -0.15], [0.2, 0.15], [-0.2, 0.15]])
    assert signed_area(hull) == pytest.approx(0.12, abs=TOL)


def test_support_polygon_does_not_depend_on_foot_order(rng):
    perm = rng.permutation(len(RECT))
    np.testing.assert_array_equal(support_polygon(RECT[perm], RECT_DOWN[perm]), support_polygon(RECT, RECT_DOWN))


@pytest.mark.parametrize(
    "feet, down, expected",
    [
        (RECT, np.zeros(6, bool), np.zeros((0, 2))),
        (np.array([[0.1, 0.2], [0.1, 0.2], [0.1, 0.2]]), np.ones(3, bool), [[0.1, 0.2]]),
        (np.array([[0.2, 0.1], [0.0, 0.1], [-0.2, 0.1]]), np.ones(3, bool), [[-0.2, 0.1], [0.2, 0.1]]),
    ],
)
def test_support_polygon_degenerate(feet, down, expected):
    np.testing.assert_array_equal(support_polygon(feet, down), np.asarray(expected).reshape(-1, 2))


def test_nearly_vertical_line_of_feet_keeps_both_end_points():
    # Found by hypothesis: sorted by x, the chain meets these feet out of order along
    # their (near-vertical) line; a collinearity test against the line, not the segment,
    # dropped the end (0, 0) and left the segment (0, 0.25)-(0, 0.5).
    feet = np.array([[0.0, 0.25], [1.17778859e-113, 0.5], [3.56779313e-293, 0.0]])
    hull = support_polygon(feet, np.ones(3, bool))
    np.testing.assert_allclose(hull, [[0.0, 0.0], [0.0, 0.5]], atol=1e-100)
    assert_margins(margins(feet, np.ones(3, bool), cog_xy=(0.0, -0.1)), -0.1, -0.1, -0.1, 3)


# --- golden margins ---------------------------------------------------------------------


def test_rectangle_margins():
    assert_margins(margins(RECT, RECT_DOWN), 0.2, 0.2, 0.2, 4)
    assert_margins(margins(RECT, RECT_DOWN, cog_xy=(0.05, 0.1)), 0.15, 0.25, 0.15, 4)


def test_rectangle_heading_90_degrees_gives_the_lateral_half_width():
    assert_margins(margins(RECT, RECT_DOWN, heading_rad=np.pi / 2), 0.15, 0.15, 0.15, 4)
    assert_margins(margins(RECT, RECT_DOWN, (0.05, 0.03), np.pi / 2), 0.12, 0.18, 0.12, 4)


def test_square_heading_45_degrees_runs_to_the_corner():
    square = np.array([[0.1, 0.1], [0.1, -0.1], [-0.1, -0.1], [-0.1, 0.1]])
    d = 0.1 * math.sqrt(2)
    assert_margins(margins(square, np.ones(4, bool), heading_rad=np.pi / 4), d, d, d, 4)


def test_tripod_margins_by_hand():
    assert_margins(margins(TRIPOD, TRIPOD_DOWN), 0.95 / 7, 0.65 / 7, 0.65 / 7, 3)
    assert_margins(
        margins(TRIPOD, TRIPOD_DOWN, cog_xy=(0.02, 0.0)), 0.95 / 7 - 0.02, 0.65 / 7 + 0.02, 0.65 / 7 + 0.02, 3
    )


def test_turning_round_swaps_front_and_rear():
    m = margins(TRIPOD, TRIPOD_DOWN, heading_rad=np.pi)
    assert_margins(m, 0.65 / 7, 0.95 / 7, 0.65 / 7, 3)


@pytest.mark.parametrize(
    "cog, dist",
    [
        ((0.5, 0.0), 0.3),  # ahead of the front edge
        ((0.5, 0.3), math.hypot(0.3, 0.15)),  # beyond the front-left corner
        ((0.0, -0.25), 0.1),  # right of the right edge
    ],
)
def test_cog_outside_gives_minus_the_distance(cog, dist):
    assert_margins(margins(RECT, RECT_DOWN, cog_xy=cog), -dist, -dist, -dist, 4)


@pytest.mark.parametrize("cog", [(0.2, 0.0), (0.0, 0.15), (0.2, 0.15)])
def test_cog_on_the_boundary_gives_zero(cog):
    # Also on the edge y = 0.15, parallel to the heading: on the boundary is not stable.
    assert_margins(margins(RECT, RECT_DOWN, cog_xy=cog), 0.0, 0.0, 0.0, 4)


@pytest.mark.parametrize(
    "cog, dist",
    [
        ((0.0, 0.0), 0.15),  # perpendicular foot inside the segment
        ((0.3, 0.15), 0.1),  # beyond the L1 end, along the segment
        ((0.5, 0.55), 0.5),  # beyond the L1 end: hypot(0.3, 0.4)
        ((0.1, 0.15), 0.0),  # on the segment
    ],
)
def test_two_feet_give_minus_the_distance_to_the_segment(cog, dist):
    down = np.array([True, False, False, True, False, False])  # L1 (0.2, 0.15), L3 (-0.2, 0.15)
    assert_margins(margins(RECT, down, cog_xy=cog), -dist, -dist, -dist, 2)


def test_collinear_and_single_feet_are_degenerate():
    line = np.array([[0.2, 0.1], [0.0, 0.1], [-0.2, 0.1]])
    assert_margins(margins(line, np.ones(3, bool)), -0.1, -0.1, -0.1, 3)
    one = np.array([True, False, False, False, False, False])
    d = math.hypot(0.2, 0.15)
    assert_margins(margins(RECT, one), -d, -d, -d, 1)


def test_no_foot_down_gives_the_finite_no_support_margin():
    m = margins(RECT, np.zeros(6, bool))
    assert m == Margins(NO_SUPPORT_MARGIN_M, NO_SUPPORT_MARGIN_M, NO_SUPPORT_MARGIN_M, 0)
    assert math.isfinite(NO_SUPPORT_MARGIN_M) and NO_SUPPORT_MARGIN_M < 0
    assert margins(np.zeros((0, 2)), np.zeros(0, bool)).n_support == 0


def test_contact_may_be_0_or_1():
    assert margins(RECT, RECT_DOWN.astype(int)) == margins(RECT, RECT_DOWN)


def test_margins_are_frozen():
    with pytest.raises(AttributeError):
        margins(RECT, RECT_DOWN).front_m = 1.0


# --- properties -------------------------------------------------------------------------

coord = st.floats(-0.5, 0.5, allow_nan=False)
point = st.tuples(coord, coord).map(np.array)
angle = st.floats(-np.pi, np.pi, allow_nan=False)


def feet_and_contact(n):
    return st.tuples(
        st.lists(point, min_size=n, max_size=n).map(lambda p: np.array(p).reshape(-1, 2)),
        st.lists(st.booleans(), min_size=n, max_size=n).map(lambda c: np.array(c, bool)),
    )


def around_origin(n):
    """n feet at increasing angles around the origin (gaps < pi), so they span a polygon."""
    return st.tuples(
        st.lists(st.floats(-0.4, 0.4), min_size=n, max_size=n), st.lists(st.floats(0.05, 0.5), min_size=n, max_size=n)
    ).map(
        lambda jr: np.array(
            [
                [r * np.cos(2 * np.pi * i / n + j), r * np.sin(2 * np.pi * i / n + j)]
                for i, (j, r) in enumerate(zip(*jr))
            ]
        )
    )


def cog_inside(n):
    """(feet, all down, COG): the COG a convex combination of the feet, weights > 0."""
    return st.tuples(around_origin(n), st.lists(st.floats(0.1, 1.0), min_size=n, max_size=n)).map(
        lambda fw: (fw[0], np.ones(n, bool), np.array(fw[1]) @ fw[0] / sum(fw[1]))
    )


# Anything (mostly degenerate or COG outside: random points rarely enclose a random COG)...
any_stance = (
    st.integers(0, 6).flatmap(feet_and_contact).flatmap(lambda fd: st.tuples(st.just(fd[0]), st.just(fd[1]), point))
)
# ...and stances with the COG inside a polygon of 3 to 6 feet.
inside_stance = st.integers(3, 6).flatmap(cog_inside)


def distance_inside(hull, c):
    """Signed distance from c to the hull's edge lines, > 0 inside; by cross products, not
    by the module's half-plane code."""
    a, b = hull, np.roll(hull, -1, axis=0)
    e = b - a
    return float(np.min((e[:, 0] * (c[1] - a[:, 1]) - e[:, 1] * (c[0] - a[:, 0])) / np.hypot(*e.T)))


def well_posed(feet, down, cog):
    """No hull vertex nearly on its neighbours' chord and the COG not near the boundary:
    away from the cases where the definition itself is discontinuous (a sliver polygon
    against a segment; a COG on an edge parallel to the heading)."""
    hull = support_polygon(feet, down)
    if len(hull) < 3:
        return True
    prev, nxt = np.roll(hull, 1, axis=0), np.roll(hull, -1, axis=0)
    e, w = nxt - prev, hull - prev
    chord_dist = np.abs(e[:, 0] * w[:, 1] - e[:, 1] * w[:, 0]) / np.hypot(*e.T)
    return bool(np.min(chord_dist) > 1e-4 and abs(distance_inside(hull, cog)) > 1e-4)


@settings(max_examples=150, deadline=None)
@given(st.one_of(any_stance, inside_stance), angle, angle, point)
def test_margins_are_invariant_under_a_rigid_motion(stance, heading, phi, shift):
    # Coordinates stay below ~1.5 m, the motion adds ~1e-16 m of round-off, and the
    # front/rear ratio slack / (n . u) amplifies it by at most chord / slack <= 1.5 / 1e-4
    # (well_posed), so ~1e-11 m in the worst case: 1e-9 leaves room.
    feet, down, cog = stance
    assume(well_posed(feet, down, cog))
    rot = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
    before = margins(feet, down, cog, heading)
    after = margins(feet @ rot.T + shift, down, rot @ cog + shift, heading + phi)
    assert after.n_support == before.n_support == int(down.sum())
    for name in ("front_m", "rear_m", "longitudinal_m"):
        assert getattr(after, name) == pytest.approx(getattr(before, name), abs=1e-9)


def chord(hull, c, u):
    """(t_min, t_max) of the line c + t u inside the hull, by intersecting it with each edge."""
    ts = []
    for a, b in zip(hull, np.roll(hull, -1, axis=0)):
        e = b - a
        if abs(u[0] * e[1] - u[1] * e[0]) < 1e-15:  # parallel edge: no single crossing
            continue
        t, s = np.linalg.solve(np.column_stack([u, -e]), a - c)
        if -1e-12 <= s <= 1 + 1e-12:
            ts.append(t)
    return min(ts), max(ts)


@settings(max_examples=100, deadline=None)
@given(inside_stance, angle)
def test_front_plus_rear_is_the_chord_along_the_heading(stance, heading):
    # The COG is at least 1e-3 m inside every edge, so the exit edge meets the line at
    # n . u >= 1e-3 / 1 m and the 2x2 solve loses at most ~1e-13 m: 1e-9 is ample.
    feet, down, c = stance
    hull = support_polygon(feet, down)
    assume(len(hull) >= 3 and distance_inside(hull, c) > 1e-3)
    m = margins(feet, down, c, heading)
    t_min, t_max = chord(hull, c, np.array([np.cos(heading), np.sin(heading)]))
    assert m.front_m + m.rear_m == pytest.approx(t_max - t_min, abs=1e-9)
    assert m.front_m == pytest.approx(t_max, abs=1e-9)
    assert m.longitudinal_m == min(m.front_m, m.rear_m) > 0


@settings(max_examples=100, deadline=None)
@given(st.one_of(any_stance, inside_stance), angle)
def test_margin_is_positive_exactly_when_the_cog_is_inside(stance, heading):
    feet, down, c = stance
    hull = support_polygon(feet, down)
    m = margins(feet, down, c, heading)
    assert all(math.isfinite(v) for v in (m.front_m, m.rear_m, m.longitudinal_m))
    inside = len(hull) >= 3 and distance_inside(hull, c) > GEOMETRY_TOL_M
    assert (m.longitudinal_m > 0) == inside
    if not inside:
        assert m.front_m == m.rear_m == m.longitudinal_m <= 0


# --- trace ------------------------------------------------------------------------------


def test_trace_min_argmin_and_stability():
    feet = np.stack([RECT, RECT, RECT, RECT])
    down = np.stack(
        [
            RECT_DOWN,
            [True, True, False, True, False, True],  # a kite; margin 0.15 ahead
            RECT_DOWN,
            [True, False, False, True, False, False],
        ]
    )  # only L1 and L3: unstable
    cog = np.array([[0.0, 0.0], [0.05, 0.0], [0.0, 0.0], [0.0, 0.0]])
    tr = stability_trace(feet, down, cog)
    assert isinstance(tr, StabilityTrace)
    for k in range(4):
        m = margins(feet[k], down[k], cog[k])
        assert (tr.front_m[k], tr.rear_m[k], tr.longitudinal_m[k], tr.n_support[k]) == (
            m.front_m,
            m.rear_m,
            m.longitudinal_m,
            m.n_support,
        )
    assert tr.margin_min_m == pytest.approx(-0.15, abs=TOL) and tr.argmin_tick == 3
    assert not tr.statically_stable
    stable = stability_trace(feet[:3], down[:3], cog[:3])
    assert stable.statically_stable and stable.margin_min_m > 0
    assert stable.argmin_tick == int(np.argmin(stable.longitudinal_m)) == 1
    assert stable.to_dict() == {
        "margin_min_m": stable.margin_min_m,
        "statically_stable": True,
        "argmin_tick": 1,
        "mean_n_support": 4.0,
    }
    json.dumps(tr.to_dict())


def test_trace_ties_take_the_first_tick_and_a_fixed_cog_broadcasts():
    feet, down = np.stack([RECT] * 3), np.stack([RECT_DOWN] * 3)
    tr = stability_trace(feet, down, (0.05, 0.0))
    assert tr.argmin_tick == 0
    np.testing.assert_allclose(tr.longitudinal_m, 0.15, atol=TOL)


def test_trace_with_no_support_is_finite_and_json_safe():
    tr = stability_trace(np.stack([RECT, RECT]), np.stack([RECT_DOWN, np.zeros(6, bool)]))
    assert tr.margin_min_m == NO_SUPPORT_MARGIN_M and tr.argmin_tick == 1
    d = json.loads(json.dumps(tr.to_dict(), allow_nan=False))
    assert d["mean_n_support"] == 2.0 and d["statically_stable"] is False


def test_trace_arrays_are_read_only():
    tr = stability_trace(RECT[None], RECT_DOWN[None])
    with pytest.raises(ValueError):
        tr.longitudinal_m[0] = 1.0


# --- validation -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(feet_xy=np.zeros((6, 3))), "feet_xy"),
        (dict(feet_xy=np.zeros(12)), "feet_xy"),
        (dict(feet_xy=np.where(np.eye(6, 2) > 0, np.nan, RECT)), "feet_xy"),
        (dict(feet_xy=[[0.0, 0.0], [1.0]]), "feet_xy"),
        (dict(contact=RECT_DOWN[:5]), "contact"),
        (dict(contact=np.full(6, 2)), "contact"),
        (dict(contact=np.full(6, np.nan)), "contact"),
        (dict(cog_xy=(0.0, 0.0, 0.0)), "cog_xy"),
        (dict(cog_xy=(np.inf, 0.0)), "cog_xy"),
    ],
)
def test_margins_bad_arrays_raise_shape_error_naming_the_argument(kwargs, name):
    args = dict(feet_xy=RECT, contact=RECT_DOWN) | kwargs
    with pytest.raises(ShapeError) as err:
        margins(**args)
    assert err.value.name == name


@pytest.mark.parametrize("heading", [np.nan, np.inf, "north", [0.0, 1.0], None])
def test_bad_heading_raises_parameter_error(heading):
    with pytest.raises(ParameterError) as err:
        margins(RECT, RECT_DOWN, heading_rad=heading)
    assert err.value.name == "heading_rad"
    with pytest.raises(ParameterError):
        stability_trace(RECT[None], RECT_DOWN[None], heading_rad=heading)


@pytest.mark.parametrize(
    "feet, down, cog, name",
    [
        (np.zeros((0, 6, 2)), np.zeros((0, 6), bool), (0.0, 0.0), "feet_xy"),
        (RECT, RECT_DOWN, (0.0, 0.0), "feet_xy"),
        (np.stack([RECT] * 2), np.stack([RECT_DOWN] * 3), (0.0, 0.0), "contact"),
        (np.stack([RECT] * 2), np.stack([RECT_DOWN] * 2), np.zeros((3, 2)), "cog_xy"),
        (np.stack([RECT] * 2), np.stack([RECT_DOWN] * 2), [[0.0, 0.0], [np.nan, 0.0]], "cog_xy"),
    ],
)
def test_trace_bad_arrays_raise_shape_error(feet, down, cog, name):
    with pytest.raises(ShapeError) as err:
        stability_trace(feet, down, cog)
    assert err.value.name == name


def test_the_printed_quadruped_matrix_is_unstable_through_the_default_mapping_too():
    """Notes S1, S2: the printed quadruped pairing lifts both rear legs together, so even
    hexcpg's duty-factor mapping leaves it unstable (-15.6 mm when written); the printed
    wave matrix, through the same mapping, is stable. The mapping is not the cause of S1."""
    from hexcpg.experiments.kinematic_walk import printed_weights_walk

    quad, wave = printed_weights_walk("quadruped"), printed_weights_walk("wave")
    assert not quad.stability.statically_stable
    assert -0.025 < quad.stability.margin_min_m < -0.005  # the COG a centimetre or two outside
    assert wave.stability.statically_stable and wave.stability.margin_min_m > 0.02
    assert max(abs(d - 5 / 6) for d in wave.duty_factor.values()) <= 0.03


six_feet_stance = st.one_of(
    feet_and_contact(6).flatmap(lambda fd: st.tuples(st.just(fd[0]), st.just(fd[1]), point)),
    cog_inside(6),
    # the COG inside a polygon of some of the six feet, the others in the air anywhere
    st.tuples(cog_inside(4), st.lists(point, min_size=2, max_size=2)).map(
        lambda s: (np.vstack([s[0][0], s[1]]), np.array([True] * 4 + [False] * 2), s[0][2])
    ),
)


@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
@settings(max_examples=200, deadline=None)
@given(st.lists(six_feet_stance, min_size=1, max_size=6), angle)
def test_the_trace_of_all_ticks_at_once_is_the_margins_tick_by_tick(stances, heading):
    # stability_trace solves the ticks whose COG is strictly inside without building hulls;
    # margins() builds each hull. Tolerance as in the rigid-motion test (well-posed stances).
    assume(all(well_posed(f, d, c) for f, d, c in stances))
    feet = np.stack([f for f, _, _ in stances])
    down = np.stack([d for _, d, _ in stances])
    cog = np.stack([c for _, _, c in stances])
    tr = stability_trace(feet, down, cog, heading)
    for k, (f, d, c) in enumerate(stances):
        m = margins(f, d, c, heading)
        assert tr.n_support[k] == m.n_support
        for got, want in ((tr.front_m, m.front_m), (tr.rear_m, m.rear_m), (tr.longitudinal_m, m.longitudinal_m)):
            assert got[k] == pytest.approx(want, abs=1e-9), (k, f, d, c)


def test_the_trace_of_a_walk_and_its_degenerate_ticks_are_the_margins_tick_by_tick():
    # a real walk's stances (3 to 6 feet down), then the cases the fast path must leave to
    # margins(): two feet, three in a line, the COG on an edge, coincident feet, none down
    from hexcpg.experiments.kinematic_walk import kinematic_walk

    for gait in ("tripod", "quadruped", "wave"):
        log = kinematic_walk(gait, cycles=2).log
        feet, down = log.foot[:, :, :2], ~log.swing
        tr = stability_trace(feet, down, (0.0, 0.0), 0.0)
        want = np.array([margins(feet[k], down[k]).longitudinal_m for k in range(len(down))])
        assert np.max(np.abs(tr.longitudinal_m - want)) < 1e-12, gait
        reps = TRACE_CHUNK_TICKS // len(down) + 2  # the same walk again and again, over a chunk's end
        long = stability_trace(np.tile(feet, (reps, 1, 1)), np.tile(down, (reps, 1)))
        assert np.array_equal(long.longitudinal_m, np.tile(tr.longitudinal_m, reps))
        # statically stable at every tick, so every tick is one the hull-free path solves
        assert (
            tr.margin_min_m > 1e-3
            and _inside_margins(feet, down, np.zeros((len(down), 2)), np.array([1.0, 0]))[2].all()
        )
    line = RECT.copy()
    line[:3] = [[0.2, 0.0], [0.0, 0.0], [-0.2, 0.0]]  # three feet down on the centre line
    odd = [
        (RECT, np.array([True, True, False, False, False, False]), (0.0, 0.0)),
        (line, np.array([True, True, True, False, False, False]), (0.0, 0.0)),
        (line, np.array([True, True, True, False, False, False]), (0.0, 0.1)),
        (RECT, RECT_DOWN, (0.2, 0.0)),  # on the front edge
        (RECT, RECT_DOWN, (0.3, 0.05)),  # outside
        (np.repeat(RECT[:1], 6, axis=0), np.ones(6, bool), (0.0, 0.0)),  # all six feet at one point
        (RECT, np.zeros(6, bool), (0.0, 0.0)),
        # a foot 4e-13 m inside the edge between its neighbours (the hull drops it; a line
        # through it would cut a sliver off), the heading 1e-6 rad off that edge
        (np.array([[-1, 0], [0, 4e-13], [1, 0], [1, 1], [-1, 1], [0, 1]]), np.ones(6, bool), (0.5, 1e-7)),
    ]
    heading = -1e-6
    tr = stability_trace(
        np.stack([f for f, _, _ in odd]), np.stack([d for _, d, _ in odd]), [c for _, _, c in odd], heading
    )
    for k, (f, d, c) in enumerate(odd):
        m = margins(f, d, c, heading)
        assert (tr.front_m[k], tr.rear_m[k], tr.longitudinal_m[k]) == (m.front_m, m.rear_m, m.longitudinal_m), k
    solved = _inside_margins(
        np.stack([f for f, _, _ in odd]),
        np.stack([d for _, d, _ in odd]),
        np.array([c for _, _, c in odd]),
        np.array([np.cos(heading), np.sin(heading)]),
    )[2]
    assert not solved.any()  # each is left to margins()
