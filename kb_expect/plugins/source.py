"""Knowledge sources: the plug-in point that turns a scene into expectations.

A knowledge source has a registered name, declares what it reads, and generates
expectations from a read-only scene. It never writes the scene and knows nothing of the
normality tree. Sources are found through the entry-point group ``kb_expect.sources``
(see :mod:`kb_expect.plugins.registry`); the built-in ones register the same way.

A source's module must import without its heavy dependencies: it lists them in
``requires`` and imports them inside its methods, so the registry can say "not available:
install kb-expect[physics]" instead of failing.

Everything the runtime asks of a source is declared on :class:`KnowledgeSource`, with a
default; the monitor (:class:`kb_expect.runtime.monitor.Monitor`) never probes for
anything else. Its life in a monitor, in order:

1. :meth:`~KnowledgeSource.relation_provider`, once, when the monitor is made: the derived
   relations it computes for everyone, attached to the scene.
2. :meth:`~KnowledgeSource.setup`, once, right after: preparation that needs the scene.
3. :meth:`~KnowledgeSource.observe` after every event (only if the source overrides it),
   :meth:`~KnowledgeSource.generate` whenever something it :class:`Reads` changed (or its
   ``observe`` asked), and :meth:`~KnowledgeSource.category_of` for each expectation it
   generated: where in the tree it goes.
4. :meth:`~KnowledgeSource.close`, once, when the monitor is closed: release what it holds.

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
>>> Lights().category_of(LogicalExpectation("lights:off", "the lights are off", holds=True))
('lights',)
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
    """Base class of knowledge sources: the whole contract between a source and the runtime.

    A new source subclasses this, sets :attr:`name`, and implements :meth:`generate`; every
    other member has a default that a source overrides only when it needs to. The monitor
    calls them in this order (see the module docstring): :meth:`relation_provider` and
    :meth:`setup` once, then :meth:`observe`, :meth:`generate` and :meth:`category_of` as
    the scene changes, and :meth:`close` once at the end.

    Class attributes
    ----------------
    name:
        The registered name; every expectation id it raises begins with ``name:``. A
        source must set it (the empty default stands for "not set": the registry and the
        monitor refuse such a source).
    reads:
        What it reads (:class:`Reads`): the monitor calls :meth:`generate` again only when
        one of these changed.
    requires:
        ``(module, extra)`` pairs it needs at run time, e.g. ``(("fcl", "physics"),)``.
    description:
        One line for ``kb-expect sources``.

    Notes
    -----
    A source runs on the monitor's behalf and must not take it down: when
    :meth:`setup`, :meth:`generate` or :meth:`observe` raises or takes longer than the
    monitor's timeout, its expectations become one ``<name>:source`` failure (unknown,
    status ``failed``, with the reason) and the other sources go on. An exception from
    :meth:`close` becomes a warning and does not stop the other sources closing.
    """

    name: ClassVar[str] = ""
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
        the monitor's watch thread while ``Monitor.feed`` waits, at most the monitor's
        timeout; a call that has not returned by then makes the source a failure that is
        not asked again, and its thread is abandoned. Returning ``True``
        means "my expectations changed": the monitor calls :meth:`generate` at the next
        validation and adapts (:meth:`kb_expect.tree.pool.ExpectationPool.adapt`) the
        expectations that changed (:func:`kb_expect.runtime.monitor.signature`, which
        includes :attr:`~kb_expect.expectations.expectation.Expectation.content`). If it
        raises, the source's expectations become one ``<source>:source`` failure at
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

    def setup(self, scene: SceneView) -> None:
        """Prepare for watching ``scene`` (its read-only view); the default does nothing.

        The monitor calls this once, when it is made (after attaching the relation
        providers), before any :meth:`observe` or :meth:`generate`. It is the place for
        one-off work that needs the scene: building a model of it that :meth:`generate`
        and the expectations then keep up to date (the naive-physics source builds its
        contact model here), or checking that the scene has what the source needs. Work
        that needs no scene belongs in ``__init__``. It runs under the same protection as
        :meth:`generate`: if it raises or takes longer than the monitor's timeout, the
        source's expectations are one ``<name>:source`` failure with the reason, and the
        source is not asked again in that monitor.
        """
        return None

    def category_of(self, expectation: Expectation) -> tuple[str, ...]:
        """The path of categories, below the tree's root, that one of this source's
        expectations goes into: ``(name,)`` by default, so each source has its own
        category. The monitor asks at each (re)generation; a changed path moves the
        expectation. A source that groups its expectations by rule sets
        ``category_of = by_rule`` (``<source>/<rule>``); any other grouping overrides this.
        """
        return (self.name,)

    def close(self) -> None:
        """Release what the source holds: worker processes or threads, files, connections.

        The default does nothing. :meth:`kb_expect.runtime.monitor.Monitor.close` calls it
        once, when the monitor is done; it must be safe to call again (a second call does
        nothing) and should not raise. A source is not used after it was closed; as the
        monitor that closes it owns it, one instance serves one monitor.
        """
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
    source that groups its expectations by rule sets ``category_of = by_rule`` (in place
    of the default :meth:`KnowledgeSource.category_of`, which gives ``<source>``).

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
