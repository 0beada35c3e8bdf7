"""Shared worlds of the harness's tests."""

from __future__ import annotations

from typing import Any

import pytest

pytest.importorskip("pybullet")


def box(id: str, type: str, position: list[float], size: list[float], mass: float = 0.0,
        **more: Any) -> dict[str, Any]:
    """A box entity of SPEC §2."""
    return {"id": id, "type": type, "pose": {"position": position},
            "shape": {"box": {"size": size}}, "mass": mass, **more}


def world(*entities: dict[str, Any], agents: tuple[str, ...] = ("robot",),
          people: tuple[str, ...] = ()) -> dict[str, Any]:
    """A SPEC §2 world of these entities, with a robot and people among the agents."""
    return {"format": "kb-expect/world@1", "name": "test", "entities": list(entities),
            "agents": [{"id": a, "type": "Robot", "position": [0, 0, 0]} for a in agents]
            + [{"id": p, "type": "Person", "position": [0, 0, 0]} for p in people]}
