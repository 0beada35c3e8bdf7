"""Support polygons and centre-of-mass margins: plain 2-D geometry in the ground plane.

Everything here works on ``(x, y)`` tuples of Python floats (the polygons are small: a few
corners, a ring of a cylinder, the bottom vertices of a mesh), without scipy (numpy only for
the least-squares split over three or more supports):

* :func:`convex_hull` — Andrew's monotone chain, counter-clockwise, collinear points dropped;
* :func:`clip` — Sutherland–Hodgman: a polygon (or a segment) clipped by a convex polygon,
  i.e. the footprint two bodies share;
* :func:`margin` — the signed distance of a point to a convex hull: positive inside (the
  distance to the nearest edge), negative outside (minus the distance to the hull), and for a
  degenerate hull (a segment or a point) never positive;
* :func:`grade` — the normality of a margin: 1 from ``full`` metres inside, falling linearly
  to 0 at the edge and staying 0 beyond;
* :func:`split` — how a weight acting at a point divides over supports at other points (the
  lever rule).

Examples
--------
>>> square = convex_hull([(0, 0), (1, 0), (1, 1), (0, 1), (0.5, 0.5)])
>>> square
[(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
>>> margin((0.5, 0.5), square), margin((2.0, 0.5), square)
(0.5, -1.0)
>>> clip([(0.5, 0.5), (1.5, 0.5), (1.5, 1.5), (0.5, 1.5)], square)
[(0.5, 0.5), (1.0, 0.5), (1.0, 1.0), (0.5, 1.0)]
>>> grade(0.005, full=0.01), grade(-0.2, full=0.01)
(0.5, 0.0)
>>> split((0.25, 0.0), [(0.0, 0.0), (1.0, 0.0)])
[0.75, 0.25]
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

__all__ = ["Point", "Face", "convex_hull", "clip", "shared", "margin", "rectangle_margin",
           "grade", "centroid", "split"]

Point = tuple[float, float]


def _cross(o: Point, a: Point, b: Point) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def convex_hull(points: Iterable[Sequence[float]]) -> list[Point]:
    """The convex hull of 2-D points, counter-clockwise from the lowest-leftmost point.

    Duplicates and collinear points are dropped: the result has 0, 1 or 2 points for a
    degenerate input (nothing, a point, a segment), else the corners of the polygon.
    """
    pts = sorted({(float(p[0]), float(p[1])) for p in points})
    if len(pts) <= 2:
        return pts
    lower: list[Point] = []
    for p in pts:
        while len(lower) >= 2 and _cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[Point] = []
    for p in reversed(pts):
        while len(upper) >= 2 and _cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    hull = lower[:-1] + upper[:-1]
    return hull if len(hull) >= 3 else [pts[0], pts[-1]]


def clip(subject: Sequence[Point], window: Sequence[Point]) -> list[Point]:
    """``subject`` (a polygon, a segment or points) clipped by the convex, counter-clockwise
    polygon ``window`` (at least 3 corners): Sutherland–Hodgman, one window edge at a time.
    Points on an edge count as inside."""
    out = list(subject)
    n = len(window)
    for i in range(n):
        if not out:
            break
        a, b = window[i], window[(i + 1) % n]
        ex, ey = b[0] - a[0], b[1] - a[1]
        kept: list[Point] = []
        m = len(out)
        for j in range(m):
            p, q = out[j], out[(j + 1) % m]
            sp = ex * (p[1] - a[1]) - ey * (p[0] - a[0])
            sq = ex * (q[1] - a[1]) - ey * (q[0] - a[0])
            if sp >= 0:
                kept.append(p)
            if (sp >= 0) != (sq >= 0) and m > 1:
                t = sp / (sp - sq)
                kept.append((p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])))
        out = kept
    return list(dict.fromkeys(out))  # drop repeats, keep the order


class Face:
    """A convex polygon (counter-clockwise, from :func:`convex_hull`) with its bounds, and
    whether it is exactly its bounding rectangle (the face of a box that is not turned), so
    containment in it is four comparisons."""

    __slots__ = ("points", "lo", "hi", "rectangle")

    def __init__(self, points: list[Point]) -> None:
        self.points = points
        if points:
            xs, ys = [p[0] for p in points], [p[1] for p in points]
            self.lo, self.hi = (min(xs), min(ys)), (max(xs), max(ys))
        else:
            self.lo, self.hi = (math.inf, math.inf), (-math.inf, -math.inf)
        self.rectangle = len(points) == 4 and all(
            p[0] in (self.lo[0], self.hi[0]) and p[1] in (self.lo[1], self.hi[1])
            for p in points)

    def moved(self, dx: float, dy: float) -> Face:
        """This face shifted by ``(dx, dy)``."""
        face = Face.__new__(Face)
        face.points = [(x + dx, y + dy) for x, y in self.points]
        face.lo = (self.lo[0] + dx, self.lo[1] + dy)
        face.hi = (self.hi[0] + dx, self.hi[1] + dy)
        face.rectangle = self.rectangle
        return face

    def within(self, other: Face) -> bool:
        """Whether this face lies inside ``other`` (checked exactly only for a rectangle)."""
        return other.rectangle and other.lo[0] <= self.lo[0] and other.lo[1] <= self.lo[1] \
            and self.hi[0] <= other.hi[0] and self.hi[1] <= other.hi[1]


def shared(a: Face, b: Face) -> list[Point]:
    """The part of face ``a`` inside face ``b`` (or, when ``b`` is too thin to clip by, the
    part of ``b`` inside ``a``): the footprint two bodies share; empty when neither can clip
    the other."""
    if a.within(b):
        return a.points
    if b.within(a):
        return b.points
    if len(b.points) >= 3 and a.points:
        return clip(a.points, b.points)
    if len(a.points) >= 3 and b.points:
        return clip(b.points, a.points)
    return []


def _segment_distance(p: Point, a: Point, b: Point) -> float:
    dx, dy = b[0] - a[0], b[1] - a[1]
    length2 = dx * dx + dy * dy
    t = 0.0 if length2 == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy)
                                              / length2))
    return math.hypot(p[0] - a[0] - t * dx, p[1] - a[1] - t * dy)


def margin(point: Point, hull: Sequence[Point]) -> float:
    """Signed distance of ``point`` to the convex, counter-clockwise ``hull`` (metres):
    positive inside, negative outside; ``-inf`` for an empty hull; for a point or a segment
    minus the distance to it (0 on it)."""
    n = len(hull)
    if n == 0:
        return -math.inf
    if n == 1:
        return -math.hypot(point[0] - hull[0][0], point[1] - hull[0][1])
    if n == 2:
        return -_segment_distance(point, hull[0], hull[1])
    px, py = point
    inside = math.inf
    for i in range(n):  # inside, the distance to the boundary is the nearest edge line's
        ax, ay = hull[i - 1]
        bx, by = hull[i]
        ex, ey = bx - ax, by - ay
        if ex == 0.0 and ey == 0.0:
            continue
        d = (ex * (py - ay) - ey * (px - ax)) / math.hypot(ex, ey)
        if d < 0:
            return -min(_segment_distance(point, hull[j - 1], hull[j]) for j in range(n))
        if d < inside:
            inside = d
    return inside


def rectangle_margin(point: Point, lo: Point, hi: Point) -> float:
    """:func:`margin` of ``point`` to the axis-aligned rectangle from ``lo`` to ``hi`` (with a
    positive area): the same distance (to rounding) from four differences instead of a walk
    round the corners."""
    px, py = point
    inside = min(px - lo[0], hi[0] - px, py - lo[1], hi[1] - py)
    if inside >= 0.0:
        return inside
    return -math.hypot(max(lo[0] - px, 0.0, px - hi[0]), max(lo[1] - py, 0.0, py - hi[1]))


def grade(m: float, *, full: float) -> float:
    """Normality of a margin ``m``: 1 for ``m >= full``, linear down to 0 at ``m = 0``,
    0 below."""
    if m >= full:
        return 1.0
    if m <= 0.0:
        return 0.0
    return m / full


def centroid(points: Sequence[Point]) -> Point:
    """The mean of some points (for a load that acts across a contact patch)."""
    n = len(points)
    return (sum(p[0] for p in points) / n, sum(p[1] for p in points) / n)


def split(point: Point, supports: Sequence[Point]) -> list[float]:
    """Fractions (summing to 1) of a weight acting at ``point`` borne by each of
    ``supports``: for two, the lever rule along the segment between them (the point
    projected on it and clamped to its ends); for more, the least-norm weights whose
    weighted mean is the point, negative ones dropped and the rest renormalised; equal
    fractions where that leaves nothing."""
    n = len(supports)
    if n == 1:
        return [1.0]
    if n == 2:
        (ax, ay), (bx, by) = supports
        dx, dy = bx - ax, by - ay
        length2 = dx * dx + dy * dy
        t = 0.5 if length2 == 0 else max(0.0, min(1.0, ((point[0] - ax) * dx +
                                                       (point[1] - ay) * dy) / length2))
        return [1.0 - t, t]
    a = np.array([[p[0] for p in supports], [p[1] for p in supports], [1.0] * n])
    w = np.linalg.lstsq(a, np.array([point[0], point[1], 1.0]), rcond=None)[0]
    w = np.clip(w, 0.0, None)
    total = float(w.sum())
    return [float(x) / total for x in w] if total > 0 else [1.0 / n] * n
