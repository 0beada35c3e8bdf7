"""Path planning for the mobile robot: A* on an occupancy grid of the world.

:func:`occupancy_grid` rasterises the footprints (axis-aligned bounds in x-y) of the bodies
that stand in the robot's way, at ``resolution`` (5 cm by default), each inflated by the
robot's ``radius``, so that the robot can be planned as a point: a free cell is a place where
the robot's centre may be. :func:`plan_path` searches that grid with A*
(:func:`networkx.astar_path`, 8-connected, Euclidean heuristic and edge lengths) and
simplifies the cell path to the few waypoints between which the straight line stays free.
No path is a :class:`~kb_expect.errors.PlanningError`.

Which bodies are obstacles is the caller's choice (``obstacles``): by default every fixed
body (furniture, walls) whose footprint rises above ``floor_clearance`` and starts below the
robot's ``height``. The grid is a snapshot: a body that moves later is not re-planned around.

Examples
--------
A wall across a 4 m × 2 m room with a gap at its north end:

>>> world = {"format": "kb-expect/world@1", "name": "gap", "entities": [
...     {"id": "wall", "type": "Wall", "pose": {"position": [2.0, 0.7, 1.0]},
...      "shape": {"box": {"size": [0.1, 1.4, 2.0]}}, "mass": 0}]}
>>> grid = occupancy_grid(world, bounds=((0, 0), (4, 2)), radius=0.2)
>>> path = plan_path(grid, (0.5, 0.5), (3.5, 0.5))
>>> path[0], path[-1]
((0.5, 0.5), (3.5, 0.5))
>>> all(p[1] > 1.4 for p in path[1:-1])         # through the gap, north of the wall
True
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import networkx as nx
import numpy as np

from kb_expect.errors import PlanningError
from kb_expect.io.world import parse_world
from kb_expect.scene.graph import FLOOR_ID, Entity

__all__ = ["OccupancyGrid", "occupancy_grid", "plan_path", "path_length"]

Point = tuple[float, float]


@dataclass(frozen=True)
class OccupancyGrid:
    """Free and blocked cells over a rectangle of the floor.

    Attributes
    ----------
    origin:
        World (x, y) of the centre of cell (0, 0).
    resolution:
        Cell size (m).
    blocked:
        ``blocked[i, j]`` is cell column ``i`` (x) and row ``j`` (y): True where the robot's
        centre may not be (an obstacle inflated by the robot's radius, or outside the
        bounds).
    """

    origin: tuple[float, float]
    resolution: float
    blocked: np.ndarray

    def cell(self, point: Sequence[float]) -> tuple[int, int]:
        """The cell holding a world point (clipped to the grid)."""
        nx_, ny = self.blocked.shape
        i = int(round((float(point[0]) - self.origin[0]) / self.resolution))
        j = int(round((float(point[1]) - self.origin[1]) / self.resolution))
        return min(max(i, 0), nx_ - 1), min(max(j, 0), ny - 1)

    def centre(self, cell: tuple[int, int]) -> Point:
        """The world point at a cell's centre."""
        return (self.origin[0] + cell[0] * self.resolution,
                self.origin[1] + cell[1] * self.resolution)

    def free(self, point: Sequence[float]) -> bool:
        """Whether the robot's centre may be at ``point``."""
        x, y = float(point[0]), float(point[1])
        i, j = self.cell((x, y))
        inside = (abs(self.centre((i, j))[0] - x) <= self.resolution
                  and abs(self.centre((i, j))[1] - y) <= self.resolution)
        return inside and not bool(self.blocked[i, j])

    def line_free(self, a: Sequence[float], b: Sequence[float]) -> bool:
        """Whether every cell on the straight segment from ``a`` to ``b`` is free (sampled
        every half cell)."""
        d = math.dist(a, b)
        n = max(1, int(math.ceil(d / (self.resolution / 2))))
        return all(self.free((a[0] + (b[0] - a[0]) * k / n, a[1] + (b[1] - a[1]) * k / n))
                   for k in range(n + 1))


def _default_obstacle(height: float, clearance: float) -> Callable[[Entity], bool]:
    def obstacle(e: Entity) -> bool:
        lo, hi = e.bounds()
        return e.fixed and float(hi[2]) > clearance and float(lo[2]) < height
    return obstacle


def occupancy_grid(world: Mapping[str, Any], *, bounds: tuple[Point, Point] | None = None,
                   radius: float = 0.25, resolution: float = 0.05, height: float = 1.5,
                   floor_clearance: float = 0.02,
                   obstacles: Callable[[Entity], bool] | Iterable[str] | None = None,
                   ) -> OccupancyGrid:
    """Rasterise a SPEC §2 world's obstacles, inflated by ``radius``.

    Parameters
    ----------
    world:
        The world data (checked as a world file is).
    bounds:
        ``((x_min, y_min), (x_max, y_max))`` of the floor to plan on; default: the bounds of
        every entity and region, less the floor.
    radius:
        The robot's radius (m): each obstacle grows by it.
    resolution:
        Cell size (m), at least 1 cm.
    height:
        The robot's height: bodies starting above it (a shelf over its head) are no obstacle.
    floor_clearance:
        Bodies whose top is below this (a rug) are no obstacle.
    obstacles:
        Which entities block: a predicate on :class:`~kb_expect.scene.graph.Entity`, or a
        collection of ids; default: fixed bodies between ``floor_clearance`` and
        ``height``.
    """
    if not (isinstance(resolution, (int, float)) and 0.01 <= resolution <= 1.0):
        raise PlanningError(f"must be in [0.01, 1] m, got {resolution!r}", field="resolution")
    if not (isinstance(radius, (int, float)) and 0 <= radius <= 5.0):
        raise PlanningError(f"must be in [0, 5] m, got {radius!r}", field="radius")
    scene = parse_world(dict(world))
    entities = [e for e in scene.entities() if e.id != FLOOR_ID and e.shape is not None]
    if obstacles is None:
        is_obstacle = _default_obstacle(height, floor_clearance)
    elif callable(obstacles):
        is_obstacle = obstacles
    else:
        ids = set(obstacles)
        is_obstacle = lambda e: e.id in ids  # noqa: E731
    if bounds is None:
        boxes = [e.bounds() for e in entities] + [
            (r.center - r.size / 2, r.center + r.size / 2) for r in scene.regions()]
        if not boxes:
            raise PlanningError("no entity or region to take the bounds from; give them",
                                field="bounds")
        lo = np.min([b[0][:2] for b in boxes], axis=0)
        hi = np.max([b[1][:2] for b in boxes], axis=0)
    else:
        lo, hi = np.asarray(bounds[0], float), np.asarray(bounds[1], float)
        if lo.shape != (2,) or hi.shape != (2,) or not np.all(hi > lo):
            raise PlanningError(f"expected ((x_min, y_min), (x_max, y_max)) with max > min, "
                                f"got {bounds!r}", field="bounds")
    n = np.floor((hi - lo) / resolution).astype(int) + 1
    if int(n[0]) * int(n[1]) > 4_000_000:
        raise PlanningError(f"{int(n[0])} × {int(n[1])} cells is too many; use a coarser "
                            "resolution", field="resolution")
    xs = lo[0] + np.arange(n[0]) * resolution
    ys = lo[1] + np.arange(n[1]) * resolution
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    blocked = np.zeros((int(n[0]), int(n[1])), bool)
    for e in entities:
        if not is_obstacle(e):
            continue
        blo, bhi = e.bounds()
        dx = np.maximum(np.maximum(float(blo[0]) - gx, gx - float(bhi[0])), 0.0)
        dy = np.maximum(np.maximum(float(blo[1]) - gy, gy - float(bhi[1])), 0.0)
        blocked |= dx * dx + dy * dy < radius * radius
    return OccupancyGrid((float(lo[0]), float(lo[1])), float(resolution), blocked)


_DIAGONAL = math.sqrt(2.0)


def _graph(grid: OccupancyGrid) -> nx.Graph:
    """The free cells, 8-connected, each edge weighted by its length in cells."""
    g = nx.Graph()
    free = ~grid.blocked
    nx_, ny = free.shape
    idx = np.argwhere(free)
    g.add_nodes_from((int(i), int(j)) for i, j in idx)
    for di, dj, w in ((1, 0, 1.0), (0, 1, 1.0), (1, 1, _DIAGONAL), (1, -1, _DIAGONAL)):
        ni, nj = idx[:, 0] + di, idx[:, 1] + dj
        ok = (ni >= 0) & (ni < nx_) & (nj >= 0) & (nj < ny)
        ok[ok] = free[ni[ok], nj[ok]]
        g.add_weighted_edges_from(
            ((int(i), int(j)), (int(i) + di, int(j) + dj), w) for i, j in idx[ok])
    return g


def plan_path(grid: OccupancyGrid, start: Sequence[float], goal: Sequence[float]
              ) -> list[Point]:
    """The robot's path from ``start`` to ``goal`` (world x, y) as waypoints.

    The first waypoint is ``start``, the last ``goal``; between them, the corners of the A*
    cell path that remain after shortcutting every run whose straight line is free. A
    :class:`~kb_expect.errors.PlanningError` (naming ``start`` or ``goal``) when either lies
    in an obstacle or no path joins them.
    """
    start_p = (float(start[0]), float(start[1]))
    goal_p = (float(goal[0]), float(goal[1]))
    for name, p in (("start", start_p), ("goal", goal_p)):
        if not grid.free(p):
            raise PlanningError(f"{p} is inside an obstacle (inflated by the robot's "
                                "radius) or outside the grid", field=name)
    g = _graph(grid)
    s, t = grid.cell(start_p), grid.cell(goal_p)
    res = grid.resolution

    def heuristic(a: tuple[int, int], b: tuple[int, int]) -> float:
        return math.hypot(a[0] - b[0], a[1] - b[1])
    try:
        cells = nx.astar_path(g, s, t, heuristic=heuristic, weight="weight")
    except nx.NetworkXNoPath:
        raise PlanningError(f"no path from {start_p} to {goal_p} on a {res:g} m grid",
                            field="goal") from None
    points = [start_p, *(grid.centre(c) for c in cells[1:-1]), goal_p]
    return _shortcut(grid, points)


def _shortcut(grid: OccupancyGrid, points: list[Point]) -> list[Point]:
    out = [points[0]]
    i = 0
    while i < len(points) - 1:
        j = len(points) - 1
        while j > i + 1 and not grid.line_free(points[i], points[j]):
            j -= 1
        out.append(points[j])
        i = j
    return [(round(x, 4), round(y, 4)) for x, y in out]


def path_length(path: Sequence[Sequence[float]]) -> float:
    """The length (m) of a polyline.

    >>> path_length([(0, 0), (3, 0), (3, 4)])
    7.0
    """
    return float(sum(math.dist(a, b) for a, b in zip(path, path[1:])))
