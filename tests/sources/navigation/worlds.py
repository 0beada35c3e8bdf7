"""The small worlds and streams the navigation tests share: a hallway with two waypoint
regions and a robot (speed given or left to the default), and a person."""

from __future__ import annotations

import copy
from typing import Any

WP_1 = {"id": "wp_1", "type": "Hallway", "box": {"center": [1.0, 2.0, 1.0],
                                                  "size": [0.6, 0.6, 2.0]}}
WP_2 = {"id": "wp_2", "type": "Hallway", "box": {"center": [3.0, 5.0, 1.0],
                                                  "size": [0.6, 0.6, 2.0]}}

PATH = [[1.0, 2.0], [3.0, 2.0], [3.0, 5.0]]
"""wp_1 to wp_2: 2 m east, then 3 m north (5 m)."""


def world(speed: float | None = None, **context: Any) -> dict[str, Any]:
    """The hallway world; the robot's ``speed`` only when given."""
    robot: dict[str, Any] = {"id": "robot", "type": "Robot", "position": [1.0, 2.0, 0.0]}
    if speed is not None:
        robot["speed"] = speed
    return {"format": "kb-expect/world@1", "name": "hallway", "context": dict(context),
            "regions": [copy.deepcopy(WP_1), copy.deepcopy(WP_2)],
            "agents": [robot, {"id": "person_1", "type": "Person",
                               "position": [0.0, 0.0, 0.0]}]}


def start(t: float, path: list[list[float]] = PATH, goal: Any = "wp_2",
          position: list[float] | None = None) -> dict[str, Any]:
    """The robot reports a navigation (planned at ``t``)."""
    entry: dict[str, Any] = {"navigation": {"goal": goal, "path": path}}
    if position is not None:
        entry["position"] = position
    return {"t": t, "agents": {"robot": entry}}


def end(t: float, position: list[float] | None = None) -> dict[str, Any]:
    """The robot reports its navigation ended."""
    entry: dict[str, Any] = {"navigation": None}
    if position is not None:
        entry["position"] = position
    return {"t": t, "agents": {"robot": entry}}
