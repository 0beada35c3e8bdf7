"""The 2-D geometry under the support rules: hulls, clipping, margins, grades, load splits.

Pure Python and numpy; checked against brute force (shapely is not a dependency) and with
hypothesis for the properties every caller relies on.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from kb_expect.sources.naive_physics.support import (
    Face,
    clip,
    convex_hull,
    grade,
    margin,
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
