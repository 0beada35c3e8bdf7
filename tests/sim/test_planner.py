"""The planner: A* on the occupancy grid finds a way round furniture, and none through a
wall."""

from __future__ import annotations

import math

import pytest

from kb_expect.errors import InputError, PlanningError
from kb_expect.sim.planner import occupancy_grid, path_length, plan_path

from .conftest import box, world

BOUNDS = ((0.0, 0.0), (6.0, 4.0))


def _clearance(path: list[tuple[float, float]], lo: tuple[float, float],
               hi: tuple[float, float]) -> float:
    """The least distance from the path (sampled every cm) to a footprint."""
    best = math.inf
    for a, b in zip(path, path[1:]):
        n = max(1, int(math.dist(a, b) / 0.01))
        for k in range(n + 1):
            x = a[0] + (b[0] - a[0]) * k / n
            y = a[1] + (b[1] - a[1]) * k / n
            dx = max(lo[0] - x, 0.0, x - hi[0])
            dy = max(lo[1] - y, 0.0, y - hi[1])
            best = min(best, math.hypot(dx, dy))
    return best


def test_a_path_goes_round_the_table_keeping_the_robots_radius() -> None:
    table = box("table", "Table", [3.0, 2.0, 0.4], [1.2, 0.8, 0.8])
    grid = occupancy_grid(world(table), bounds=BOUNDS, radius=0.3)
    path = plan_path(grid, (1.0, 2.0), (5.0, 2.0))
    assert path[0] == (1.0, 2.0) and path[-1] == (5.0, 2.0)
    assert len(path) >= 3  # the straight line crosses the table: it turns
    assert _clearance(path, (2.4, 1.6), (3.6, 2.4)) >= 0.3 - 0.05  # within a cell
    assert path_length(path) < 4.0 + 2 * 0.8  # no long detour either


def test_no_path_through_a_wall_across_the_room() -> None:
    wall = box("wall", "Wall", [3.0, 2.0, 1.0], [0.1, 4.0, 2.0])
    grid = occupancy_grid(world(wall), bounds=BOUNDS, radius=0.2)
    with pytest.raises(PlanningError) as err:
        plan_path(grid, (1.0, 2.0), (5.0, 2.0))
    assert err.value.field == "goal" and "no path" in str(err.value)


def test_a_goal_inside_an_obstacle_is_refused_naming_it() -> None:
    table = box("table", "Table", [3.0, 2.0, 0.4], [1.2, 0.8, 0.8])
    grid = occupancy_grid(world(table), bounds=BOUNDS, radius=0.3)
    with pytest.raises(PlanningError) as err:
        plan_path(grid, (1.0, 2.0), (3.0, 2.0))
    assert err.value.field == "goal"
    assert isinstance(err.value, InputError)


def test_movable_bodies_and_high_shelves_are_no_obstacle_by_default() -> None:
    cup = box("cup", "Cup", [3.0, 2.0, 0.05], [0.1, 0.1, 0.1], mass=0.2)
    shelf = box("shelf", "Shelf", [3.0, 1.0, 1.9], [0.4, 4.0, 0.05])
    grid = occupancy_grid(world(cup, shelf), bounds=BOUNDS, radius=0.3, height=1.5)
    assert plan_path(grid, (1.0, 2.0), (5.0, 2.0)) == [(1.0, 2.0), (5.0, 2.0)]


def test_a_bad_resolution_names_its_field() -> None:
    with pytest.raises(PlanningError) as err:
        occupancy_grid(world(), bounds=BOUNDS, resolution=0.0)
    assert err.value.field == "resolution"
