"""Relation providers: knowledge sources that compute derived relations for everyone.

Some relations need real reasoning, not a glance at bounding boxes: whether a cup is
*supported by* the table is a question of contacts and support polygons (the
``naive_physics`` source answers it with python-fcl). A :class:`RelationProvider` computes
such relations for the scene graph's *derived layer*. Once attached
(:meth:`kb_expect.scene.graph.SceneGraph.provide`), every source reads them the same way,
``scene.related("supported_by", "cup")``, and the answer is cached against the graph's
revision like the built-in relations. Without a provider, ``on`` / ``supported_by`` /
``resting_on`` fall back to the geometric placeholder :meth:`SceneGraph.on`.

A provider may keep incremental state (a collision manager) and bring it up to date with
``scene.changes_since(its_last_revision)`` when asked.

Examples
--------
>>> from kb_expect.scene.graph import SceneGraph
>>> class Mirror(RelationProvider):
...     names = frozenset({"mirrors"})
...     def related(self, scene, relation, id):
...         return (id,)
>>> g = SceneGraph()
>>> g.provide(Mirror())
>>> g.related("mirrors", "floor")
('floor',)
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, ClassVar

if TYPE_CHECKING:
    from kb_expect.scene.graph import SceneGraph

__all__ = ["RelationProvider", "PLACEHOLDER_RELATIONS"]

PLACEHOLDER_RELATIONS = frozenset({"on", "supported_by", "resting_on"})
"""Relations answered by the geometric placeholder :meth:`SceneGraph.on` while no provider
gives them."""


class RelationProvider(ABC):
    """Computes some derived relations of a scene graph.

    Class attributes
    ----------------
    names:
        The relations it provides (e.g. ``supported_by``, ``in_contact``, ``resting_on``).
    """

    names: ClassVar[frozenset[str]]

    @abstractmethod
    def related(self, scene: SceneGraph, relation: str, id: str) -> tuple[str, ...]:
        """The ids that ``id`` stands in ``relation`` to, in a deterministic order."""
