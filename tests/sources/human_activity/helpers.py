"""A tiny activity model and world whose numbers the tests compute by hand."""

from __future__ import annotations

from pathlib import Path

TINY_MODEL = """\
format: kb-expect/activities@1
name: tiny
locations: [a, b, c]
detection: {accuracy: 0.8}
skip: 0.0
start: {X: 0.75, Y: 0.25}
activities:
  X:
    steps:
      - {location: a, dwell: {mean: 10, sd: 2}}
      - {location: b, dwell: {mean: 20, sd: 5}}
    next: {Y: 1.0}
  Y:
    steps:
      - {location: a, dwell: {mean: 4, sd: 1}}
      - {location: c, dwell: {mean: 30, sd: 10}}
    next: {X: 1.0}
"""
"""States s0 = (X, a), s1 = (X, b), s2 = (Y, a), s3 = (Y, c); pi = [0.75, 0, 0.25, 0];
s0 -> s1 -> s2 -> s3 -> s0 with P = 1; each emits its location with 0.8, the others 0.1."""

TINY_WORLD = """\
format: kb-expect/world@1
name: tiny
regions:
  - {id: a, type: Cupboard, box: {center: [0.0, 0.0, 1.0], size: [1.0, 1.0, 2.0]}}
  - {id: b, type: Sink, box: {center: [4.0, 0.0, 1.0], size: [1.0, 1.0, 2.0]}}
  - {id: c, type: Table, box: {center: [0.0, 4.0, 1.0], size: [1.0, 1.0, 2.0]}}
agents:
  - {id: person_1, type: Person, position: [2.0, 2.0, 0.0]}
  - {id: robot, type: Robot, position: [2.0, -2.0, 0.0]}
"""

CENTRES = {"a": (0.0, 0.0), "b": (4.0, 0.0), "c": (0.0, 4.0)}


def write(tmp: Path) -> tuple[Path, Path]:
    """The tiny model and world files in ``tmp``."""
    model = tmp / "tiny.activities.yaml"
    model.write_text(TINY_MODEL, encoding="utf-8")
    world = tmp / "tiny.yaml"
    world.write_text(TINY_WORLD, encoding="utf-8")
    return model, world


def stand(location: str, t0: float, t1: float, rate: float = 10.0) -> list[dict[str, object]]:
    """Event lines of person_1 standing still at ``location`` from t0 to t1 (inclusive)."""
    x, y = CENTRES[location]
    n = round((t1 - t0) * rate)
    return [{"t": round(t0 + k / rate, 6), "agents": {"person_1": {"position": [x, y, 0.0]}}}
            for k in range(n + 1)]
