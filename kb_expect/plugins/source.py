"""Knowledge sources: the plug-in point that turns a scene into expectations.

A knowledge source has a registered name, declares what it reads, and generates
expectations from a read-only scene. It never writes the scene and knows nothing of the
normality tree. Sources are found through the entry-point group ``kb_expect.sources``
(see :mod:`kb_expect.plugins.registry`); the built-in ones register the same way.

A source's module must import without its heavy dependencies: it lists them in
``requires`` and imports them inside its methods, so the registry can say "not available:
install kb-expect[physics]" instead of failing.

Examples
--------
>>> from kb_expect import LogicalExpectation
>>> class Lights(KnowledgeSource):
...     name = "lights"
...     reads = Reads(context=frozenset({"phase"}))
...     def generate(self, scene):
...         yield LogicalExpectation("lights:off", "the lights are off at night", holds=True)
>>> [e.id for e in Lights().generate(None)]
['lights:off']
"""

from __future__ import annotations

import importlib.util
from abc import ABC, abstractmethod
from collections.abc import Iterable
from dataclasses import dataclass
from typing import ClassVar

from kb_expect.expectations.expectation import Expectation, SceneView
from kb_expect.scene.relations import RelationProvider

__all__ = ["KnowledgeSource", "Reads", "by_rule"]


@dataclass(frozen=True, slots=True)
class Reads:
    """What a source reads from the scene, so the monitor regenerates its expectations only
    when one of these changed.

    Attributes
    ----------
    entity_types:
        Ontology classes of the entities it reads (``"*"`` for every entity).
    relations:
        Derived relations it reads (``supported_by``, ``in_region``, ``near``).
    agents:
        Whether it reads people and robots.
    context:
        Context keys it reads (``phase``).
    """

    entity_types: frozenset[str] = frozenset()
    relations: frozenset[str] = frozenset()
    agents: bool = False
    context: frozenset[str] = frozenset()

    def to_dict(self) -> dict[str, object]:
        """A JSON-ready form."""
        return {"entity_types": sorted(self.entity_types), "relations": sorted(self.relations),
                "agents": self.agents, "context": sorted(self.context)}


class KnowledgeSource(ABC):
    """Base class of knowledge sources.

    Class attributes
    ----------------
    name:
        The registered name; every expectation id it raises begins with ``name:``.
    reads:
        What it reads (:class:`Reads`).
    requires:
        ``(module, extra)`` pairs it needs at run time, e.g. ``(("fcl", "physics"),)``.
    description:
        One line for ``kb-expect sources``.
    """

    name: ClassVar[str]
    reads: ClassVar[Reads] = Reads()
    requires: ClassVar[tuple[tuple[str, str], ...]] = ()
    description: ClassVar[str] = ""

    @abstractmethod
    def generate(self, scene: SceneView) -> Iterable[Expectation]:
        """The expectations this source holds about ``scene``, unvalidated."""

    def observe(self, scene: SceneView, t: float) -> bool:
        """Look at the scene after an event was applied; ``True`` asks to be regenerated.

        The monitor calls this after *every* event it is fed (every line of a replay, not
        only at validations), for the sources that override it, so an online source can
        keep a belief that needs every sample (a stop detector reading each tracked
        position). It reads the scene, never writes it, and should be quick: it runs on
        the monitor's thread, so it cannot be cut short as :meth:`generate` is; a call
        that takes longer than the monitor's timeout makes the source a failure that is
        not asked again (a call that never returns blocks the monitor). Returning ``True``
        means "my expectations changed": the monitor calls :meth:`generate` at the next
        validation and adapts (:meth:`kb_expect.tree.pool.ExpectationPool.adapt`) the
        expectations whose content changed (see :func:`kb_expect.runtime.monitor.signature`). If
        it raises, the source's expectations become one ``<source>:source`` failure at
        the next validation, as when :meth:`generate` raises, and the monitor goes on
        calling it. The default does nothing and returns ``False``; a source that does not
        override it costs the monitor nothing per event.
        """
        return False

    def relation_provider(self) -> RelationProvider | None:
        """The provider of derived relations this source computes for everyone (see
        :mod:`kb_expect.scene.relations`), attached to the scene by the monitor; ``None`` (the
        default) for a source that only generates expectations."""
        return None

    @classmethod
    def unavailable_reason(cls) -> str | None:
        """Why this source cannot run here (a missing dependency), or ``None``."""
        for module, extra in cls.requires:
            if importlib.util.find_spec(module) is None:
                return f"needs the Python module {module!r}: pip install 'kb-expect[{extra}]'"
        return None


def by_rule(source: KnowledgeSource, expectation: Expectation) -> tuple[str, ...]:
    """The tree path ``<source>/<rule>`` of an expectation named ``<rule>(<subject>)``: a
    source that groups its expectations by rule sets ``category_of = by_rule`` (the monitor
    asks a source's ``category_of``, and puts them under ``<source>`` without one).

    >>> class Lamps(KnowledgeSource):
    ...     name = "lamps"
    ...     category_of = by_rule
    ...     def generate(self, scene):
    ...         return ()
    >>> from kb_expect import LogicalExpectation
    >>> Lamps().category_of(LogicalExpectation("lamps:off(hall)", "the hall lamp is off",
    ...                                        holds=True))
    ('lamps', 'off')
    """
    return (source.name, expectation.name.split("(", 1)[0])
