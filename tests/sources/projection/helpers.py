"""Shared helpers of the projection tests: small worlds written as files."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

TABLE = {"id": "table_1", "type": "Table", "pose": {"position": [1.0, 1.0, 0.725]},
         "shape": {"box": {"size": [1.2, 0.8, 0.05]}}, "mass": 0}
TABLE_TOP = 0.75
CUP = {"cylinder": {"radius": 0.04, "height": 0.10}}
CUBE = {"box": {"size": [0.1, 0.1, 0.1]}}


def body(id: str, type: str, position: list[float], shape: dict[str, Any], mass: float,
         friction: float | None = None) -> dict[str, Any]:
    out: dict[str, Any] = {"id": id, "type": type, "pose": {"position": position},
                           "shape": shape, "mass": mass}
    if friction is not None:
        out["friction"] = friction
    return out


def tower(offset: float) -> list[dict[str, Any]]:
    """Three 10 cm cubes on the floor, each shifted by ``offset`` in x from the one below:
    it topples once the centre of mass of the upper two passes the lowest cube's edge,
    1.5 · offset > 5 cm, i.e. beyond the critical offset of 1/30 m."""
    return [body(f"box_{i}", "Box", [offset * i, 0.0, 0.05 + 0.1 * i], CUBE, 0.2, 0.5)
            for i in range(3)]


def write_world(folder: Path, entities: list[dict[str, Any]], name: str = "w") -> Path:
    """A world file ``folder/<name>.json`` with these entities (and the implicit floor)."""
    path = folder / f"{name}.json"
    path.write_text(json.dumps({"format": "kb-expect/world@1", "name": name,
                                "entities": entities}), encoding="utf-8")
    return path
