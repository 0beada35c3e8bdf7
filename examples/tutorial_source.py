"""The tutorial's knowledge source: at night, valuables stay where the map puts them.

``docs/tutorial.md`` ("Write your own knowledge source") walks through this file piece by
piece, and ``tests/docs/test_tutorial.py`` runs it and checks what it prints.

The bundled world ``patrol`` is an apartment at night; its event stream
``patrol_burglar.jsonl`` has the front door opened at t = 25 s, an intruder coming in at
26 s and the TV carried 0.81 m across the living room at 36 s. The built-in ``geometry``
source notices the door and the intruder, but not the TV: a person is near it and it stays
in its room. This source adds the missing piece of knowledge.

Run: ``python examples/tutorial_source.py``
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Sequence

from kb_expect import KnowledgeSource, LogicalExpectation, OnChange, Reads, render_text
from kb_expect.expectations.expectation import SceneView
from kb_expect.expectations.logical import Proposition
from kb_expect.io.bundled import bundled_file
from kb_expect.runtime.monitor import Snapshot
from kb_expect.runtime.session import Session

__all__ = ["VALUABLES", "ValuablesSource", "stays_put", "watch", "main"]

VALUABLES = frozenset({"TV"})
"""The ontology classes that count as valuables (their subclasses count too)."""


class ValuablesSource(KnowledgeSource):
    """At night, valuables stay within ``tolerance`` metres of where the map puts them.

    Parameters
    ----------
    tolerance:
        How far, in metres, a valuable may be from its place in the world file.
    """

    name = "valuables"
    description = "at night, valuables stay where the map puts them"
    reads = Reads(entity_types=VALUABLES, context=frozenset({"phase"}))

    def __init__(self, tolerance: float = 0.25) -> None:
        self.tolerance = tolerance

    def generate(self, scene: SceneView) -> Iterator[LogicalExpectation]:
        if scene.context.get("phase") != "night":
            return  # by day, valuables are moved about: expect nothing
        for entity in scene.entities():
            if entity.reference is None:
                continue  # added by an event: the map says nothing about it
            if not any(scene.is_a(entity.type, kind) for kind in VALUABLES):
                continue
            yield LogicalExpectation(
                f"valuables:stays_put({entity.id})",
                f"{entity.id} stays where the map puts it",
                subjects=[entity.id],
                holds=stays_put(entity.id, self.tolerance),
                reads=[f"pose:{entity.id}"],
                hooks=[OnChange()],
            )


def stays_put(id: str, tolerance: float) -> Proposition:
    """The proposition "``id`` is within ``tolerance`` m of its place in the map", read
    from the scene each time it is validated."""

    def holds(scene: SceneView, t: float) -> tuple[bool, str]:
        entity = scene.entity(id)
        moved, _turned = entity.reference.distance(entity.pose)
        return moved <= tolerance, f"{moved:.2f} m from its place in the map"

    return holds


def watch(world: str, events: str,
          sources: Sequence[str | KnowledgeSource]) -> list[Snapshot]:
    """Replay the bundled event stream ``events`` on the bundled ``world`` with
    ``sources`` (registered names or instances), validating after every line: the
    snapshots, first the one before any event."""
    with Session(world, sources) as session:
        snapshots = [session.validate()]
        for line in bundled_file(events).read_text().splitlines():
            session.feed(line)  # one SPEC event line, checked as the stream's lines are
            snapshots.append(session.validate())
    return snapshots


def main() -> list[Snapshot]:
    """Watch the burglary with the built-in geometry source and this one, and print each
    validation, the final normality tree and the worst violation."""
    # the built-in geometry source by its registered name, ours as an instance
    snapshots = watch("patrol", "patrol_burglar.jsonl", ["geometry", ValuablesSource()])

    for snap in snapshots[1:]:
        print(json.dumps(snap.to_line()))

    last = snapshots[-1]
    print()
    print(render_text(last.tree))

    worst = last.violations[0]  # worst first: the one whose repair lifts the root most
    entry = worst.to_dict()  # the SPEC's violation: id, source, subjects, evidence, ...
    print()
    print(f"worst: {entry['id']} from the {entry['source']!r} source, "
          f"normality {entry['normality']}, evidence: {entry['evidence']}; "
          f"it lowers the root by {worst.lowering:.2f}")
    return snapshots


if __name__ == "__main__":
    main()
