"""The 2-D geometry under the support rules: hulls, clipping, margins, grades, load splits.

Pure Python and numpy; checked against brute force (shapely is not a dependency) and with
hypothesis for the properties every caller relies on.
"""

from __future__ import annotations

import math
from fractions import Fraction

import pytest
from hypothesis import given
from hypothesis import strategies as st

from kb_expect.sources.naive_physics.support import (
    Face,
    centroid,
    clip,
    convex_hull,
    grade,
    margin,
    rectangle_margin,
    shared,
    split,
)

coord = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)
points = st.lists(st.tuples(coord, coord), min_size=0, max_size=25)


def cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def inside(p: tuple[float, float], hull: list[tuple[float, float]], eps: float = 1e-9) -> bool:
    n = len(hull)
    return all(cross(hull[i], hull[(i + 1) % n], p) >= -eps for i in range(n))


def square(x0: float, y0: float, size: float) -> list[tuple[float, float]]:
    return [(x0, y0), (x0 + size, y0), (x0 + size, y0 + size), (x0, y0 + size)]


def test_hull_drops_interior_and_collinear_points() -> None:
    pts = square(0, 0, 2) + [(1, 1), (1, 0), (2, 1)]
    assert convex_hull(pts) == [(0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (0.0, 2.0)]
    assert convex_hull([(1, 1), (1, 1)]) == [(1.0, 1.0)]
    assert convex_hull([(0, 0), (1, 1), (2, 2)]) == [(0.0, 0.0), (2.0, 2.0)]
    assert convex_hull([]) == []


@given(points)
def test_hull_contains_every_point_and_is_counter_clockwise(pts: list[tuple[float, float]]
                                                            ) -> None:
    hull = convex_hull(pts)
    if len(hull) >= 3:
        n = len(hull)
        assert all(cross(hull[i], hull[(i + 1) % n], hull[(i + 2) % n]) >= 0 for i in range(n))
        assert all(inside(p, hull, eps=1e-7) for p in pts)
    assert set(hull) <= {(float(x), float(y)) for x, y in pts}


def test_margin_inside_outside_and_degenerate() -> None:
    sq = square(0, 0, 1)
    assert margin((0.5, 0.5), sq) == pytest.approx(0.5)
    assert margin((0.9, 0.5), sq) == pytest.approx(0.1)
    assert margin((2.0, 0.5), sq) == pytest.approx(-1.0)
    assert margin((2.0, 2.0), sq) == pytest.approx(-math.sqrt(2))
    assert margin((1.0, 0.5), sq) == pytest.approx(0.0)
    assert margin((0.5, 0.0), [(0, 0), (1, 0)]) == 0.0         # on a segment
    assert margin((0.5, 1.0), [(0, 0), (1, 0)]) == pytest.approx(-1.0)
    assert margin((3.0, 4.0), [(0.0, 0.0)]) == pytest.approx(-5.0)
    assert margin((0.0, 0.0), []) == -math.inf


@given(points, st.tuples(coord, coord))
def test_margin_sign_agrees_with_containment(pts: list[tuple[float, float]],
                                             p: tuple[float, float]) -> None:
    hull = convex_hull(pts)
    m = margin(p, hull)
    if len(hull) < 3:
        assert m <= 0
    elif m > 1e-9:
        assert inside(p, hull)
    elif m < -1e-9:
        assert not inside(p, hull, eps=-1e-12)


def test_clip_two_squares_and_a_segment() -> None:
    a, b = square(0, 0, 2), square(1, 1, 2)
    assert convex_hull(clip(a, b)) == [(1.0, 1.0), (2.0, 1.0), (2.0, 2.0), (1.0, 2.0)]
    assert clip(square(5, 5, 1), a) == []
    seg = clip([(-1.0, 1.0), (3.0, 1.0)], a)
    assert sorted(seg) == [(0.0, 1.0), (2.0, 1.0)]


@given(points, points)
def test_clip_lies_in_both(pa: list[tuple[float, float]], pb: list[tuple[float, float]]) -> None:
    a, b = convex_hull(pa), convex_hull(pb)
    if len(a) < 3 or len(b) < 3:
        return
    for p in clip(a, b):
        assert inside(p, a, eps=1e-6) and inside(p, b, eps=1e-6)


# -- the clip's area, against two independent computations ------------------------------------
#
# "Every point of the clip lies in both polygons" holds for an empty clip too. The area
# pins it down: the clip of two convex polygons must cover exactly their intersection.

Exact = tuple[Fraction, Fraction]


def area(polygon: list[tuple[float, float]]) -> float:
    """The shoelace area of a polygon given in order (counter-clockwise: positive)."""
    n = len(polygon)
    return 0.5 * sum(polygon[i][0] * polygon[(i + 1) % n][1]
                     - polygon[(i + 1) % n][0] * polygon[i][1] for i in range(n))


def _xcross(o: Exact, a: Exact, b: Exact) -> Fraction:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def exact_intersection_area(pa: list[tuple[float, float]], pb: list[tuple[float, float]]
                            ) -> Fraction:
    """The area of the intersection of two convex counter-clockwise polygons, in exact
    rational arithmetic and by another method than Sutherland–Hodgman: the intersection is
    the convex hull of the corners of each polygon inside the other and of the points where
    their edges cross, so gather those, take their hull (monotone chain) and its area."""
    a = [(Fraction(x), Fraction(y)) for x, y in pa]
    b = [(Fraction(x), Fraction(y)) for x, y in pb]

    def within(p: Exact, poly: list[Exact]) -> bool:
        n = len(poly)
        return all(_xcross(poly[i], poly[(i + 1) % n], p) >= 0 for i in range(n))

    found = {p for p in a if within(p, b)} | {p for p in b if within(p, a)}
    for i in range(len(a)):
        p, r = a[i], a[(i + 1) % len(a)]
        for j in range(len(b)):
            q, s = b[j], b[(j + 1) % len(b)]
            rx, ry, sx, sy = r[0] - p[0], r[1] - p[1], s[0] - q[0], s[1] - q[1]
            denom = rx * sy - ry * sx
            if denom == 0:
                continue  # parallel edges: their overlap's ends are corners found above
            t = ((q[0] - p[0]) * sy - (q[1] - p[1]) * sx) / denom
            u = ((q[0] - p[0]) * ry - (q[1] - p[1]) * rx) / denom
            if 0 <= t <= 1 and 0 <= u <= 1:
                found.add((p[0] + t * rx, p[1] + t * ry))
    pts = sorted(found)
    if len(pts) < 3:
        return Fraction(0)
    hull: list[Exact] = []
    for chain in (pts, pts[::-1]):
        start = len(hull)
        for p in chain:
            while len(hull) >= start + 2 and _xcross(hull[-2], hull[-1], p) <= 0:
                hull.pop()
            hull.append(p)
        hull.pop()
    n = len(hull)
    return sum((hull[i][0] * hull[(i + 1) % n][1] - hull[(i + 1) % n][0] * hull[i][1]
                for i in range(n)), Fraction(0)) / 2


def test_exact_intersection_area_by_hand() -> None:
    # the reference itself: two squares overlapping in a unit square, a square inside
    # another, two apart, and a diamond (|x − 1| + |y − 1| <= 1.5) over the square
    # [0, 2]²: the square less four corner triangles with legs of 0.5, 4 − 4 · 1/8
    assert exact_intersection_area(square(0, 0, 2), square(1, 1, 2)) == 1
    assert exact_intersection_area(square(0, 0, 4), square(1, 1, 1)) == 1
    assert exact_intersection_area(square(0, 0, 1), square(3, 3, 1)) == 0
    diamond = [(1.0, -0.5), (2.5, 1.0), (1.0, 2.5), (-0.5, 1.0)]
    assert exact_intersection_area(square(0, 0, 2), diamond) == Fraction(7, 2)
    assert exact_intersection_area(diamond, square(0, 0, 2)) == Fraction(7, 2)


@given(points, points)
def test_clip_covers_exactly_the_intersection(pa: list[tuple[float, float]],
                                              pb: list[tuple[float, float]]) -> None:
    a, b = convex_hull(pa), convex_hull(pb)
    if len(a) < 3 or len(b) < 3:
        return
    expected = float(exact_intersection_area(a, b))
    got = clip(a, b)
    # in order, counter-clockwise as the subject: the shoelace of the clip itself, not of
    # its hull, so a clip with its corners out of order fails too
    assert area(got) == pytest.approx(expected, rel=1e-9, abs=1e-9)
    if expected > 1e-6:
        assert len(got) >= 3


rect = st.tuples(coord, coord, st.floats(0.01, 10.0), st.floats(0.01, 10.0))


@given(rect, rect)
def test_clip_of_two_rectangles_has_the_closed_form_area(
        r: tuple[float, float, float, float], s: tuple[float, float, float, float]) -> None:
    # axis-aligned rectangles overlap in [max lo, min hi] on each axis, or not at all
    def corners(x: float, y: float, w: float, h: float) -> list[tuple[float, float]]:
        return [(x, y), (x + w, y), (x + w, y + h), (x, y + h)]

    overlap = (max(0.0, min(r[0] + r[2], s[0] + s[2]) - max(r[0], s[0]))
               * max(0.0, min(r[1] + r[3], s[1] + s[3]) - max(r[1], s[1])))
    got = clip(corners(*r), corners(*s))
    assert area(got) == pytest.approx(overlap, rel=1e-9, abs=1e-9)
    got_face = shared(Face(corners(*r)), Face(corners(*s)))
    assert area(convex_hull(got_face)) == pytest.approx(overlap, rel=1e-9, abs=1e-9)


def test_clip_of_a_segment_keeps_the_part_inside() -> None:
    a = square(0, 0, 2)
    assert sorted(clip([(-1.0, 1.0), (3.0, 1.0)], a)) == [(0.0, 1.0), (2.0, 1.0)]
    assert sorted(clip([(0.5, 1.0), (3.0, 1.0)], a)) == [(0.5, 1.0), (2.0, 1.0)]  # one end in
    assert clip([(0.5, 0.5), (1.5, 1.5)], a) == [(0.5, 0.5), (1.5, 1.5)]          # all in
    assert clip([(-1.0, 3.0), (3.0, 3.0)], a) == []                                # all out
    assert clip([(1.0, 1.0)], a) == [(1.0, 1.0)] and clip([(5.0, 1.0)], a) == []  # points


def test_shared_face_fast_path_and_clip() -> None:
    table = Face(square(0, 0, 2))
    cup = Face(square(0.5, 0.5, 0.2))
    assert table.rectangle and cup.rectangle
    assert shared(cup, table) is cup.points  # inside: no clipping
    over = Face(square(1.9, 0.5, 0.2))
    assert convex_hull(shared(over, table)) == [(1.9, 0.5), (2.0, 0.5), (2.0, 0.7), (1.9, 0.7)]
    ring = Face(convex_hull([(math.cos(a) + 1, math.sin(a) + 1)
                             for a in [i * math.pi / 8 for i in range(16)]]))
    assert not ring.rectangle
    moved = cup.moved(1.0, -0.5)
    assert moved.lo == pytest.approx((1.5, 0.0)) and moved.points[0] == pytest.approx((1.5, 0.0))


def test_grade_is_linear_between_the_edge_and_the_full_margin() -> None:
    assert grade(0.02, full=0.01) == 1.0
    assert grade(0.01, full=0.01) == 1.0
    assert grade(0.0025, full=0.01) == pytest.approx(0.25)
    assert grade(0.0, full=0.01) == 0.0
    assert grade(-1.0, full=0.01) == 0.0


def test_split_follows_the_lever_rule() -> None:
    assert split((0.5, 0.0), [(0.0, 0.0), (1.0, 0.0)]) == [0.5, 0.5]
    assert split((0.9, 0.3), [(0.0, 0.0), (1.0, 0.0)]) == pytest.approx([0.1, 0.9])
    assert split((5.0, 0.0), [(0.0, 0.0), (1.0, 0.0)]) == [0.0, 1.0]  # clamped
    three = split((0.25, 0.25), [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)])
    assert sum(three) == pytest.approx(1.0)
    assert three == pytest.approx([0.5, 0.25, 0.25])
    assert split((1.0, 1.0), [(0.0, 0.0)]) == [1.0]


def test_split_between_two_supports_anywhere_in_the_plane() -> None:
    # the lever rule along the segment between the supports, wherever it lies: along y,
    # away from the origin (1/4 of the way from the first: it bears 3/4), and diagonally
    # (the point (2, 1) projects a quarter of the way from (1, 1) to (3, 3))
    assert split((1.0, 3.0), [(1.0, 2.0), (1.0, 6.0)]) == [0.75, 0.25]
    assert split((5.0, 3.0), [(1.0, 2.0), (1.0, 6.0)]) == [0.75, 0.25]  # off the segment
    assert split((2.0, 1.0), [(1.0, 1.0), (3.0, 3.0)]) == [0.75, 0.25]
    assert split((7.0, 3.0), [(4.0, 1.0), (8.0, 1.0)]) == [0.25, 0.75]
    # two supports at one point share equally, wherever the load acts
    assert split((4.0, 4.0), [(1.0, 1.0), (1.0, 1.0)]) == [0.5, 0.5]


def test_split_over_three_supports_drops_negative_weights() -> None:
    tri = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)]
    assert split((0.5, 0.25), tri) == pytest.approx([0.25, 0.5, 0.25])
    # outside the triangle the exact weights are (−1, 2, 0): the negative one is dropped and
    # the rest renormalised, so the support nearest the load bears all of it
    assert split((2.0, 0.0), tri) == pytest.approx([0.0, 1.0, 0.0])
    # three supports at one point and a load far on the other side: every least-squares
    # weight is negative, none is left, and they share equally
    assert split((-10.0, 0.0), [(1.0, 0.0)] * 3) == [1 / 3] * 3


def test_centroid_is_the_mean_of_each_coordinate() -> None:
    assert centroid([(0.0, 1.0), (2.0, 1.0), (4.0, 7.0)]) == (2.0, 3.0)
    assert centroid([(1.5, -2.0)]) == (1.5, -2.0)


def test_rectangle_margin_inside_on_the_edge_and_outside() -> None:
    lo, hi = (0.0, 0.0), (4.0, 2.0)
    assert rectangle_margin((1.0, 0.5), lo, hi) == 0.5      # nearest the bottom edge
    assert rectangle_margin((3.5, 1.0), lo, hi) == 0.5      # nearest the right edge
    assert rectangle_margin((2.0, 1.0), lo, hi) == 1.0      # the centre
    assert rectangle_margin((4.0, 1.0), lo, hi) == 0.0      # on the edge
    assert rectangle_margin((6.0, 1.0), lo, hi) == -2.0     # beside it
    assert rectangle_margin((7.0, 6.0), lo, hi) == -5.0     # off a corner: 3-4-5
    assert rectangle_margin((-3.0, -4.0), lo, hi) == -5.0
    for p in [(1.0, 0.5), (3.9, 1.9), (6.0, 1.0), (7.0, 6.0), (-1.0, 1.0)]:
        assert rectangle_margin(p, lo, hi) == pytest.approx(margin(p, square_of(lo, hi)))


def square_of(lo: tuple[float, float], hi: tuple[float, float]) -> list[tuple[float, float]]:
    return [lo, (hi[0], lo[1]), hi, (lo[0], hi[1])]

