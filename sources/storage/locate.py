"""Where an object is, as a storage question: which storage place it is in or on, if any.

:func:`locate` answers from the scene graph, in this order:

1. **A region it lies in** (``scene.regions_of(id)``, smallest first) whose type is a
   storage place of the rules (a region typed Refrigerator, a subclass of it, Drawer,
   ...): the object is *in* that place. Regions that are no storage place (a room) are
   passed over.
2. **What it rests on** (``scene.on(id)``: the ``resting_on`` relation of naive_physics
   when that source runs, the geometric placeholder otherwise, see
   :mod:`kb_expect.scene.relations`).
   An entity whose type is a surface storage place (a Shelf) puts the object *on* that
   place; one of another storage place (a hollow cupboard) only when the object's centre
   is within its bounds (on its bottom, not on its top). The floor (or an entity of a
   forbidden class) is that class. A movable body it rests on (a cup on a plate) is
   located in turn, up to ``depth`` bodies down. A fixed body that is no storage place (a
   table, a counter) is *elsewhere*.
3. **Nothing:** neither in a storage place nor resting on anything (held, in the air, no
   shape): *elsewhere*.

The answer is a :class:`Location`: the storage place class found (``place``), or the
forbidden class it stands on (``forbidden``), or neither (elsewhere), with a phrase saying
where (``in fridge_inside (Refrigerator)``).
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass

from kb_expect.expectations.expectation import SceneView
from kb_expect.scene.graph import FLOOR_ID

__all__ = ["Location", "locate"]


@dataclass(frozen=True, slots=True)
class Location:
    """Where :func:`locate` found an object.

    Attributes
    ----------
    place:
        The storage place class it is in or on, or ``None``.
    forbidden:
        The class of what it stands on when that is one of the ``forbidden`` classes
        (``Floor``), else ``None``.
    where:
        A phrase for the evidence: ``in fridge_inside (Refrigerator)``, ``on floor``.
    """

    place: str | None
    forbidden: str | None
    where: str


def _place_of(scene: SceneView, type: str, places: Sequence[str]) -> str | None:
    """The first storage place class (in ``places`` order) that ``type`` is a kind of."""
    for p in places:
        if scene.is_a(type, p):
            return p
    return None


def _inside(scene: SceneView, id: str, container: str) -> bool:
    """Whether the centre of ``id`` lies within the bounds of entity ``container``."""
    lo, hi = scene.entity(container).bounds()
    p = scene.entity(id).pose.position
    return bool(all(lo[i] <= p[i] <= hi[i] for i in range(3)))


def locate(scene: SceneView, id: str, places: Sequence[str],
           forbidden: Collection[str] = (), depth: int = 4,
           surfaces: Collection[str] = ("Shelf",)) -> Location:
    """Where entity ``id`` is, in terms of the storage places ``places`` (class names, the
    most specific first when they nest) and the ``forbidden`` classes it may stand on.

    Parameters
    ----------
    scene:
        The read-only scene view.
    id:
        The entity.
    places:
        Every storage place class the rules name.
    forbidden:
        Classes of what an object must not stand on (``Floor``).
    depth:
        How many movable bodies down a stack to follow (a cup on a plate on a shelf).
    surfaces:
        Storage place classes that things are put away *on* (a shelf). Resting on any
        other storage place (a cupboard, a fridge) counts only from inside it: a cup on
        top of a cupboard is not put away.
    """
    for region in scene.regions_of(id):
        r = scene.region(region)
        place = _place_of(scene, r.type, places)
        if place is not None:
            return Location(place, None, f"in {region} ({r.type})")
    supports = scene.on(id)
    for s in supports:
        stype = "Floor" if s == FLOOR_ID else scene.entity(s).type
        for cls in sorted(forbidden):
            if scene.is_a(stype, cls):
                return Location(None, cls, f"on {s} ({stype})")
        place = _place_of(scene, stype, places)
        if place is not None and s != FLOOR_ID:
            if any(scene.is_a(stype, c) for c in surfaces):
                return Location(place, None, f"on {s} ({stype})")
            if _inside(scene, id, s):
                return Location(place, None, f"inside {s} ({stype})")
    for s in supports:
        if s == FLOOR_ID:
            continue
        under = scene.entity(s)
        if not under.fixed and depth > 0:
            below = locate(scene, s, places, forbidden, depth - 1, surfaces)
            if below.place is not None or below.forbidden is not None:
                return Location(below.place, below.forbidden,
                                f"on {s} ({under.type}), {below.where}")
    if supports:
        names = ", ".join(f"{s} ({'Floor' if s == FLOOR_ID else scene.entity(s).type})"
                          for s in supports)
        return Location(None, None, f"on {names}, in no storage place")
    return Location(None, None, "in no storage place and resting on nothing")
