"""How much of a planned path is left: the robot's place projected onto the path.

A path is a polyline of 2-D points (SPEC §3). The part left is measured from the point of
the path nearest to the robot (its projection onto the nearest segment) to the path's end,
so a robot that drifts a little beside its path still counts the path's length, not the
straight line to the goal.

Examples
--------
>>> path = Polyline([(0.0, 0.0), (4.0, 0.0), (4.0, 3.0)])
>>> path.length
7.0
>>> path.remaining((1.0, 0.2))  # 3 m to the corner, then 3 m
(6.0, 0.2)
>>> path.remaining((6.0, 3.0))  # beyond the end: nothing left, 2 m off the path
(0.0, 2.0)
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["Polyline"]


class Polyline:
    """A planned path: its points, segments and the length of each remaining part.

    Parameters
    ----------
    points:
        At least one ``(x, y)`` point; one point is a path of length 0 (the robot is at
        the goal).
    """

    __slots__ = ("_starts", "_steps", "_step_sq", "_lengths", "_after", "length")

    def __init__(self, points: Sequence[tuple[float, float]]) -> None:
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        if len(pts) == 0:
            raise ValueError("a path has at least one point")
        if len(pts) == 1:
            pts = np.vstack([pts, pts])  # one segment of length 0
        self._starts = pts[:-1]
        self._steps = pts[1:] - pts[:-1]
        self._step_sq = np.einsum("ij,ij->i", self._steps, self._steps)
        self._lengths = np.sqrt(self._step_sq)
        # _after[i]: the length of the segments after segment i
        self._after = np.concatenate([np.cumsum(self._lengths[::-1])[::-1][1:], [0.0]])
        self.length = float(np.sum(self._lengths))
        """The whole path's length in metres."""

    def remaining(self, point: Sequence[float]) -> tuple[float, float]:
        """``(left, off)``: the length of the path from the point nearest to ``point`` (x,
        y; a z is ignored) to the end, and how far ``point`` is from the path (metres).
        Where two segments are equally near, the earlier counts."""
        q = np.asarray(point, dtype=float)[:2]
        rel = q - self._starts
        dots = np.einsum("ij,ij->i", rel, self._steps)
        with np.errstate(invalid="ignore", divide="ignore"):
            u = np.where(self._step_sq > 0, dots / self._step_sq, 0.0)
        u = np.clip(u, 0.0, 1.0)
        nearest = self._starts + u[:, None] * self._steps
        gaps = np.hypot(*(q - nearest).T)
        i = int(np.argmin(gaps))
        left = (1.0 - float(u[i])) * float(self._lengths[i]) + float(self._after[i])
        return left, float(gaps[i])
