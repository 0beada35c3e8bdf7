"""The broadphase: candidate pairs from an fcl ``DynamicAABBTreeCollisionManager``.

Each body has a *proxy* in one manager: an fcl box the size of the body's world bounds
grown by ``contact_tolerance`` on every side (so bodies a few millimetres apart, within
perception noise, still meet as candidates), placed at the bounds' centre. The floor's proxy
is a box of half-width ``floor_extent`` whose top face is z = 0. A build registers every
proxy and asks the manager for all overlapping pairs at once; a moved body's proxy is
resized and moved, the manager updates that proxy alone (``manager.update`` on the moved
proxies: fcl recomputes their AABBs and refits its tree), and the manager is asked for that
proxy's partners.

python-fcl hands its callback fresh wrappers of the colliding objects, not the objects
registered, so a proxy is known by its centre (which this module sets, to the bit): the
bodies whose proxies share a centre are all taken as candidates, a superset the narrow
phase sorts out exactly.
"""

from __future__ import annotations

from typing import Any

__all__ = ["Broadphase"]

Corners = tuple[tuple[float, float, float], tuple[float, float, float]]


class Broadphase:
    """Proxies of bodies in one fcl manager, and the candidate pairs they give.

    Parameters
    ----------
    fcl:
        The ``fcl`` module (imported lazily by the caller).
    """

    def __init__(self, fcl: Any) -> None:
        self._fcl = fcl
        self._manager = fcl.DynamicAABBTreeCollisionManager()
        self._proxies: dict[str, tuple[Any, Any, tuple[float, float, float]]] = {}
        """Body id -> (its fcl box, its collision object, its centre)."""
        self._at: dict[tuple[float, float, float], list[str]] = {}  # centre -> body ids
        self._found: list[tuple[Any, Any]] = []

    def __len__(self) -> int:
        return len(self._proxies)

    # -- proxies -------------------------------------------------------------------------------
    def _make(self, id: str, corners: Corners) -> Any:
        fcl = self._fcl
        (ax, ay, az), (bx, by, bz) = corners
        centre = ((ax + bx) / 2, (ay + by) / 2, (az + bz) / 2)
        box = fcl.Box(bx - ax, by - ay, bz - az)
        obj = fcl.CollisionObject(box, fcl.Transform(_array(centre)))
        self._proxies[id] = (box, obj, centre)
        self._at.setdefault(centre, []).append(id)
        return obj

    def _forget_centre(self, id: str, centre: tuple[float, float, float]) -> None:
        ids = self._at[centre]
        ids.remove(id)
        if not ids:
            del self._at[centre]

    def build(self, corners: dict[str, Corners]) -> list[tuple[str, str]]:
        """Register a proxy per body (``id -> (lower, upper)`` corners of its proxy) and
        return every candidate pair ``(a, b)``, ``a < b``, sorted."""
        objects = [self._make(id, c) for id, c in corners.items()]
        self._manager.registerObjects(objects)
        self._manager.setup()
        self._found = []
        self._manager.collide(self, _record)
        return self._pairs(self._found)

    def add(self, id: str, corners: Corners) -> None:
        """Register a proxy for a new body."""
        self._manager.registerObject(self._make(id, corners))

    def remove(self, id: str) -> None:
        """Unregister a body's proxy."""
        _, obj, centre = self._proxies.pop(id)
        self._manager.unregisterObject(obj)
        self._forget_centre(id, centre)

    def move(self, moved: dict[str, Corners]) -> None:
        """Resize and move the proxies of the moved bodies; the manager updates them alone."""
        objects = []
        for id, ((ax, ay, az), (bx, by, bz)) in moved.items():
            box, obj, centre = self._proxies[id]
            new = ((ax + bx) / 2, (ay + by) / 2, (az + bz) / 2)
            box.side = _array((bx - ax, by - ay, bz - az))
            box.computeLocalAABB()
            obj.setTranslation(_array(new))
            if new != centre:
                self._forget_centre(id, centre)
                self._at.setdefault(new, []).append(id)
                self._proxies[id] = (box, obj, new)
            objects.append(obj)
        if objects:
            self._manager.update(objects)

    def partners(self, id: str) -> list[str]:
        """The bodies whose proxies touch or overlap ``id``'s, sorted, itself excluded."""
        self._found = []
        self._manager.collide(self._proxies[id][1], self, _record)
        out = {x for pair in self._pairs(self._found) for x in pair}
        out.discard(id)
        return sorted(out)

    def _pairs(self, found: list[tuple[Any, Any]]) -> list[tuple[str, str]]:
        at = self._at
        pairs = set()
        for o1, o2 in found:
            for a in at[_centre(o1)]:
                for b in at[_centre(o2)]:
                    if a != b:
                        pairs.add((a, b) if a < b else (b, a))
        return sorted(pairs)


def _record(o1: Any, o2: Any, broadphase: Broadphase) -> bool:
    """The manager's callback: note the pair, go on (``False``: do not stop)."""
    broadphase._found.append((o1, o2))
    return False


def _centre(obj: Any) -> tuple[float, float, float]:
    x, y, z = obj.getTranslation().tolist()
    return (x, y, z)


def _array(values: tuple[float, float, float]) -> Any:
    import numpy as np

    return np.array(values, dtype=float)
