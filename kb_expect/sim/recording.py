"""What a simulated scenario recorded: the world, the robot's perception, its moments.

A :class:`Recording` is plain data (JSON-able world and events, numpy frames): the harness fills
it while it simulates, and the demo runner (:mod:`kb_expect.scenarios`) writes it out and
replays it. Writing is deterministic: the same recording gives the same bytes.

Examples
--------
>>> rec = Recording(world={"format": "kb-expect/world@1", "name": "tiny", "entities": []})
>>> rec.add_event({"t": 0.0, "seen": []})
>>> rec.add_event({"t": 2.0})
>>> rec.mark("bump", 1.5)
>>> rec.events[-1]["t"], rec.moments
(2.0, {'bump': 1.5})
>>> rec.add_event({"t": 1.0})
Traceback (most recent call last):
...
kb_expect.errors.InputError: events[2].t: 1.0 is before the previous event's 2.0
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from kb_expect.errors import InputError

__all__ = ["Recording"]


@dataclass
class Recording:
    """A scenario's simulated run, as the robot perceived it.

    Attributes
    ----------
    world:
        The SPEC §2 world, as JSON data (what ``world.yaml`` holds).
    events:
        The SPEC §3 events, ``t`` never decreasing (what ``events.jsonl`` holds).
    moments:
        Scenario time (s) of each of the scenario's moments, by the name SPEC §5 gives it
        (kitchen ``bump``, ``turn``; patrol ``door_opened``, ``tv_taken``, ``blocked``; morning
        ``interrupted``).
    frames:
        Camera pictures by name (``frames/<name>.png``): ``H×W×3`` ``uint8`` arrays.
    facts:
        Whatever else the scenario wants in ``summary.json`` (JSON-able), e.g. which objects
        fell.
    """

    world: dict[str, Any]
    events: list[dict[str, Any]] = field(default_factory=list)
    moments: dict[str, float] = field(default_factory=dict)
    frames: dict[str, Any] = field(default_factory=dict)
    facts: dict[str, Any] = field(default_factory=dict)

    def add_event(self, event: dict[str, Any]) -> None:
        """Append one SPEC §3 event; its ``t`` must be finite and not before the last one's."""
        t = event.get("t")
        where = f"events[{len(self.events)}].t"
        if not isinstance(t, (int, float)) or isinstance(t, bool) or not math.isfinite(t):
            raise InputError(f"expected a finite number, got {t!r}", field=where)
        if self.events and t < self.events[-1]["t"]:
            raise InputError(f"{t!r} is before the previous event's {self.events[-1]['t']!r}",
                             field=where)
        self.events.append(event)

    def mark(self, moment: str, t: float) -> None:
        """Record the time of a moment (the first time it is marked wins)."""
        self.moments.setdefault(moment, float(t))

    def write_world(self, path: str | Path) -> Path:
        """Write :attr:`world` as YAML (keys in the order given) and return the path."""
        path = Path(path)
        path.write_text(yaml.safe_dump(self.world, sort_keys=False, default_flow_style=None,
                                       width=100), encoding="utf-8")
        return path

    def write_events(self, path: str | Path) -> Path:
        """Write :attr:`events` as JSON Lines (one compact object a line) and return the
        path."""
        path = Path(path)
        with path.open("w", encoding="utf-8") as out:
            for event in self.events:
                out.write(json.dumps(event, separators=(", ", ": ")) + "\n")
        return path
