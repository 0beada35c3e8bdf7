"""The broadphase: candidate pairs from an fcl ``DynamicAABBTreeCollisionManager``.

The manager holds the bodies' own fcl collision objects (the ones the narrow phase queries)
and the floor's, a box of half-width ``floor_extent`` whose top face is z = 0. Two bodies are
a *candidate pair* when the axis-aligned bounding boxes fcl keeps for their objects lie less
than ``reach`` apart (the contact tolerance), so bodies a few millimetres apart, within
perception noise, still meet.

That question is put to fcl's own tree, with no grown copies of the bodies: the manager's
*distance* traversal visits a pair of tree nodes only while their boxes are closer than the
smallest distance its callback has reported so far, and the callback here always reports
``reach``. The traversal therefore calls it for every pair of objects whose boxes are closer
than ``reach`` (and, before its first call, for a few more: the narrow phase sorts those
out). A build registers every object and runs that traversal once over the whole tree; a
moved body's objects are updated in the manager alone (``manager.update``: fcl recomputed
their boxes when their transforms were set, and refits its tree) and the manager is asked for
their partners (a one-to-many traversal).

python-fcl hands its callback fresh wrappers of the objects, not the objects registered, so
an object is known by its translation (fcl keeps the doubles it is given, to the bit): the
bodies with an object at that translation are all taken as candidates, a superset the narrow
phase sorts out exactly.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

__all__ = ["Broadphase"]


class Broadphase:
    """Bodies' fcl objects in one manager, and the candidate pairs they give.

    Parameters
    ----------
    fcl:
        The ``fcl`` module (imported lazily by the caller).
    reach:
        Objects whose bounding boxes are closer than this (m) are candidates.
    """

    def __init__(self, fcl: Any, reach: float) -> None:
        self._manager = fcl.DynamicAABBTreeCollisionManager()
        self._reply = (False, float(reach))
        """What the callback answers: go on, and the distance that bounds the traversal."""
        self._objects: dict[str, Sequence[Any]] = {}
        self._keys: dict[str, tuple[bytes, ...]] = {}
        self._at: dict[bytes, list[str]] = {}  # translation -> the bodies with an object there
        self._found: list[tuple[Any, Any]] = []

    def __len__(self) -> int:
        return len(self._objects)

    # -- objects -------------------------------------------------------------------------------
    def _know(self, id: str, objects: Sequence[Any]) -> None:
        if len(objects) == 1:
            keys: tuple[bytes, ...] = (objects[0].getTranslation().tobytes(),)
        else:
            keys = tuple({_key(o): None for o in objects})  # a body's keys, each once
        self._objects[id], self._keys[id] = objects, keys
        at = self._at
        for k in keys:
            found = at.get(k)
            if found is None:
                at[k] = [id]
            else:
                found.append(id)

    def _forget(self, id: str) -> None:
        at = self._at
        for k in self._keys.pop(id):
            ids = at[k]
            ids.remove(id)
            if not ids:
                del at[k]

    def build(self, objects: Mapping[str, Sequence[Any]]) -> list[tuple[str, str]]:
        """Register each body's objects (``id -> objects``) and return every candidate pair
        ``(a, b)``, ``a < b``, sorted."""
        every: list[Any] = []
        for id, objs in objects.items():
            self._know(id, objs)
            every.extend(objs)
        self._manager.registerObjects(every)
        self._manager.setup()
        self._found = []
        self._manager.distance(self, _record)
        return self._pairs(self._found)

    def add(self, id: str, objects: Sequence[Any]) -> None:
        """Register a new body's objects."""
        self._know(id, objects)
        for o in objects:
            self._manager.registerObject(o)

    def remove(self, id: str) -> None:
        """Unregister a body's objects."""
        for o in self._objects.pop(id):
            self._manager.unregisterObject(o)
        self._forget(id)

    def move(self, moved: Iterable[str]) -> None:
        """Update the manager for the bodies whose objects' transforms were set."""
        objects: list[Any] = []
        for id in moved:
            self._forget(id)
            objs = self._objects[id]
            self._know(id, objs)
            objects.extend(objs)
        if objects:
            self._manager.update(objects)

    def partners(self, id: str) -> list[str]:
        """The bodies with an object whose box is closer than ``reach`` to one of ``id``'s,
        sorted, itself excluded."""
        found = self._found = []
        manager = self._manager
        for o in self._objects[id]:
            manager.distance(o, self, _record)
        out = {x for pair in self._pairs(found) for x in pair}
        out.discard(id)
        return sorted(out)

    def _pairs(self, found: list[tuple[Any, Any]]) -> list[tuple[str, str]]:
        at = self._at
        pairs = set()
        for k1, k2 in found:
            for a in at[k1]:
                for b in at[k2]:
                    if a != b:
                        pairs.add((a, b) if a < b else (b, a))
        return sorted(pairs)


def _record(o1: Any, o2: Any, broadphase: Broadphase) -> tuple[bool, float]:
    """The manager's callback: note the pair by its objects' translations, go on, and keep
    the traversal within ``reach``."""
    broadphase._found.append((o1.getTranslation().tobytes(), o2.getTranslation().tobytes()))
    return broadphase._reply


def _key(obj: Any) -> bytes:
    """What an object is known by in the callback: its translation's bytes."""
    return obj.getTranslation().tobytes()  # type: ignore[no-any-return]
