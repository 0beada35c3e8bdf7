"""Support, loads and what changed: the naive-physics reading of a :class:`ContactModel`.

Support of a body X (:meth:`Analysis.support`)
    X's *carriers* are the partners that carry it from below (see :mod:`.contacts`), and,
    for a movable X, the fixed bodies it leans on from the side (a contact above the fixed
    body's lowest level by more than ``support_band``: a wall, a cupboard; not a shelf board
    it only touches from underneath). Each carrier gives a *patch* of support points:

    * from below: X's bottom face and the carrier's top face (the 2-D convex hull of the hull
      points within ``support_band`` of the body's lowest, or highest, point; of those
      within ``support_band`` of the contact height when the contact is not at that face),
      clipped one by the other: the footprint they share (on the floor, X's bottom face
      alone); when neither is wide enough to clip by, the contact points;
    * from the side: the contact points (or, for an exact touch without points, X's hull
      points inside the carrier's bounds grown by ``contact_tolerance``).

    The *support polygon* is the convex hull of all patches in the ground plane; the
    *margin* is the signed distance of X's centre of mass, projected, to it (positive inside).
Load on a body Y (:meth:`Analysis.load`)
    The mass Y bears and where it acts: Y itself at its centre of mass, plus for every body Z
    that Y carries from below, Z's own load: all of it at its centre of mass if Y is Z's only
    carrier, else the share the lever rule gives Y (:func:`~.support.split` of Z's load
    over the centroids of its patches), acting at the centroid of Z's patch on Y.
What changed (:attr:`Analysis.stamps`)
    Each sync stamps with the scene revision the bodies whose contacts changed (moved, or a
    partner moved, came or went), those whose load may have changed (every movable body under
    one of those, recursively), and those with such a body somewhere under them.
Cost
    A sync grades at once every movable body whose load may have changed (their
    ``supported`` is due; support and loads are worked out on the way and cached), with the
    cyclic garbage collector paused for the contacts and the grades. A body standing unturned
    on one carrier, at its bottom face and inside the carrier's rectangular top (a box not
    turned) or on the floor, takes a shortcut (:meth:`Analysis._standing`): its shape's
    bottom face shifted is its patch and polygon, and its margin the one of its shape's own
    frame (:func:`own_margin`); the tests check it against the general computation.
"""

from __future__ import annotations

import functools
import math
import weakref
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, NamedTuple

from kb_expect.errors import SourceError
from kb_expect.scene.graph import FLOOR_ID, SceneGraph, SceneKey, SceneView
from kb_expect.scene.shapes import Shape
from kb_expect.scene.transforms import IDENTITY_QUATERNION

from .contacts import Body, Contact, ContactModel, local_face, paused_gc
from .fcl_shapes import shape_frame
from .support import (
    Face,
    Point,
    centroid,
    convex_hull,
    grade,
    margin,
    rectangle_margin,
    shared,
    split,
)

if TYPE_CHECKING:
    from . import NaivePhysicsConfig

__all__ = ["Analysis", "Support", "Load", "key_of", "own_margin"]

_tuple_new = tuple.__new__  # a named tuple made without its Python-level __new__
_NOT_A_RECTANGLE = (math.nan, math.nan, math.nan, math.nan)
"""What :meth:`Analysis._top_rectangle` gives for a top face that is not a rectangle."""


class Support:
    """How a body is supported (see the module docstring); read-only by convention.

    For a body that takes the standing shortcut (:meth:`Analysis._standing`) its one patch,
    which is also its polygon, is its shape's bottom face shifted, made when first read (most
    checks need only the margin and the number of corners)."""

    __slots__ = ("id", "carriers", "from_below", "com", "margin", "_patches", "_polygon",
                 "_shifted")

    id: str
    carriers: tuple[str, ...]
    """Every carrier, sorted: the relation ``supported_by``."""
    from_below: tuple[str, ...]
    """The carriers from below, sorted."""
    com: tuple[float, float]
    """The centre of mass projected on the ground plane."""
    margin: float
    """Signed distance of ``com`` to :attr:`polygon` in metres (positive inside)."""
    _patches: tuple[tuple[str, tuple[Point, ...]], ...] | None
    _polygon: tuple[Point, ...] | None
    _shifted: tuple[Sequence[Point], float, float] | None

    def __init__(self, id: str, carriers: tuple[str, ...], from_below: tuple[str, ...],
                 patches: tuple[tuple[str, tuple[Point, ...]], ...],
                 polygon: tuple[Point, ...], com: tuple[float, float], margin: float) -> None:
        self.id, self.carriers, self.from_below = id, carriers, from_below
        self._patches, self._polygon, self._shifted = patches, polygon, None
        self.com, self.margin = com, margin

    @classmethod
    def shifted(cls, id: str, carrier: str, face: Sequence[Point], dx: float, dy: float,
                com: tuple[float, float], margin: float) -> Support:
        """One carrier from below whose patch and polygon are ``face`` shifted by
        ``(dx, dy)``, made when first read."""
        s = cls.__new__(cls)
        s.id = id
        s.carriers = s.from_below = (carrier,)
        s._patches = s._polygon = None
        s._shifted = (face, dx, dy)
        s.com, s.margin = com, margin
        return s

    @property
    def polygon(self) -> tuple[Point, ...]:
        """The support polygon (counter-clockwise; fewer than 3 points when degenerate)."""
        found = self._polygon
        if found is None:
            assert self._shifted is not None
            face, dx, dy = self._shifted
            found = self._polygon = tuple([(px + dx, py + dy) for px, py in face])
        return found

    @property
    def patches(self) -> tuple[tuple[str, tuple[Point, ...]], ...]:
        """Each carrier's support points, by carrier id."""
        found = self._patches
        if found is None:
            found = self._patches = ((self.carriers[0], self.polygon),)
        return found

    @property
    def corners(self) -> int:
        """The number of corners of :attr:`polygon` (without making it)."""
        if self._polygon is None and self._shifted is not None:
            return len(self._shifted[0])
        return len(self.polygon)

    def patch(self, carrier: str) -> tuple[Point, ...]:
        """The support points ``carrier`` gives."""
        for id, points in self.patches:
            if id == carrier:
                return points
        return ()

    def _fields(self) -> tuple[object, ...]:
        return (self.id, self.carriers, self.from_below, self.patches, self.polygon, self.com,
                self.margin)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Support):
            return NotImplemented
        return self is other or self._fields() == other._fields()

    def __hash__(self) -> int:
        return hash(self._fields())

    def __repr__(self) -> str:
        return (f"Support(id={self.id!r}, carriers={self.carriers!r}, "
                f"from_below={self.from_below!r}, patches={self.patches!r}, "
                f"polygon={self.polygon!r}, com={self.com!r}, margin={self.margin!r})")


class Load(NamedTuple):
    """The mass a body bears, itself included, and the point (x, y) it acts at."""

    mass: float
    at: Point
    above: tuple[str, ...]
    """The bodies whose weight it bears, sorted."""


@functools.lru_cache(maxsize=4096)
def own_margin(shape: Shape, band: float) -> float:
    """The margin of a shape's centre of mass over its own bottom face (the face of the hull
    points within ``band`` of its lowest), in its own frame (cached): for a body that is not
    turned and stands on its whole bottom face, its margin, without the rounding of world
    coordinates."""
    face = local_face(shape, False, band)
    cx, cy, _ = shape_frame(shape)[2]
    if face.rectangle:
        return rectangle_margin((cx, cy), face.lo, face.hi)
    return margin((cx, cy), face.points)


def key_of(scene: SceneGraph | SceneView) -> SceneKey:
    """The identity of a scene graph or of its read-only view (the same for both:
    :class:`~kb_expect.scene.graph.SceneKey`), which an analysis follows and the source
    keys its analyses on; raises :class:`~kb_expect.errors.SourceError` for anything else."""
    if not isinstance(scene, SceneGraph | SceneView):
        raise SourceError(f"naive_physics needs a kb_expect scene graph, got "
                          f"{type(scene).__name__}")
    return scene.key


class Analysis:
    """A :class:`ContactModel` with the support and load of every body, cached until a
    sync touches them, and the revision stamps the pool's hooks read."""

    def __init__(self, scene: SceneGraph | SceneView, config: NaivePhysicsConfig) -> None:
        self.config = config
        self.model = ContactModel(scene, config)
        self._key: weakref.ref[SceneKey] = weakref.ref(key_of(scene))
        """The identity of the scene followed, held weakly: the analysis is kept under it."""
        self._support: dict[str, Support] = {}
        self._load: dict[str, Load] = {}
        self._grade: dict[str, tuple[float, float, float]] = {}
        self._tops: dict[str, tuple[float, float, float, float]] = {}
        """Carriers' top rectangles (:meth:`_top_rectangle`), until they move."""
        self._own: dict[int, tuple[Shape, Face, float]] = {}
        """By ``id(shape)``: the shape (held, so the id stays its own), its bottom face and
        its own margin (:meth:`_standing`)."""
        self.stamps: dict[str, dict[str, int]] = {"touched": self.model.touched,
                                                  "loaded": {}, "stacked": {}}
        """For each body, the scene revision at which, ``touched``: its contacts changed;
        ``loaded``: its load may have (it, or a movable body it carries, recursively, was
        touched); ``stacked``: a movable body under it, recursively, was loaded."""
        self.triggers: dict[str, Any] = {}
        """The pool's batch questions about :attr:`stamps`, one per kind
        (:func:`.rules.trigger_of`): kept here, so they live and die with the analysis."""

    # -- keeping up ----------------------------------------------------------------------------
    def sync(self, scene: SceneGraph | SceneView | None = None) -> None:
        """Bring the contacts up to the scene's revision, forget what they touched, and stamp
        the bodies whose verdicts may have changed (see :attr:`stamps`). ``scene`` is the
        scene followed, when the caller has it (:meth:`check`); without it (a trigger asked
        by the pool) it is read through the key, and nothing happens once it is gone."""
        if scene is None:
            key = self._key()
            scene = None if key is None else key.view()
            if scene is None:
                return
        if scene.revision == self.model.revision:
            return
        with paused_gc(promote=self.model.revision < 0):  # one pause: contacts and grades
            self._sync(scene)

    def _sync(self, scene: SceneGraph | SceneView) -> None:
        touched = self.model.sync(scene)
        if not touched:
            return
        bodies = self.model.bodies
        rev = self.model.revision
        if touched >= bodies.keys():  # every body (a build): no closure can add any
            loaded = stacked = touched
            self._support.clear()
            self._load.clear()
            self._grade.clear()
            self._tops.clear()
            for name in ("loaded", "stacked"):
                self.stamps[name].clear()
                self.stamps[name].update(dict.fromkeys(bodies, rev))
        else:
            loaded = self._closure(touched, down=True)
            stacked = self._closure(loaded, down=False)
            for id in touched:
                self._support.pop(id, None)
                self._tops.pop(id, None)
            for id in loaded:
                self._load.pop(id, None)
                self._grade.pop(id, None)
            for name, ids in (("loaded", loaded), ("stacked", stacked)):
                stamps = self.stamps[name]
                for id in ids:
                    if id in bodies:
                        stamps[id] = rev
                    else:
                        stamps.pop(id, None)
        # every movable body whose load may have changed is graded now, in one pass with the
        # garbage collector paused (its ``supported`` is due; the support and loads under it
        # are worked out on the way and cached); after a build, in the order the bodies were
        # made, which is the order of their records in memory
        if loaded is touched and len(loaded) == len(bodies):
            for id, made in bodies.items():
                if not made.fixed:
                    self.load_grade(id)
            return
        for id in loaded:
            body = bodies.get(id)
            if body is not None and not body.fixed:
                self.load_grade(id)

    def _closure(self, start: set[str], *, down: bool) -> set[str]:
        """``start`` and every movable body below (``down``) or above it, recursively."""
        contacts, bodies = self.model.contacts, self.model.bodies
        seen = set(start)
        todo = sorted(i for i in start if i in bodies and not bodies[i].fixed)
        while todo:
            id = todo.pop()
            for other, c in contacts.get(id, {}).items():
                if other in seen or bodies[other].fixed:
                    continue
                if (c.below == other) if down else (c.below == id):
                    seen.add(other)
                    todo.append(other)
        return seen

    def check(self, scene: SceneGraph | SceneView) -> Analysis:
        """Sync for ``scene``, which must be the scene this analysis follows (the graph or
        a view of it: the same :class:`~kb_expect.scene.graph.SceneKey`)."""
        if key_of(scene) is not self._key():
            raise SourceError("this naive_physics analysis follows another scene graph")
        self.sync(scene)
        return self

    # -- support -----------------------------------------------------------------------------
    def support(self, id: str) -> Support:
        """How body ``id`` is supported (cached until its contacts change)."""
        hit = self._support.get(id)
        if hit is not None:
            return hit
        result = None
        alone = self.sole_carrier(id)
        if alone is not None:  # the common case first: a body standing on one carrier
            bodies, carrier = self.model.bodies, alone.below
            assert carrier is not None
            result = self._standing(bodies[id], bodies[carrier], alone)
        if result is None:
            result = self._support_of(id)
        self._support[id] = result
        return result

    def sole_carrier(self, id: str) -> Contact | None:
        """The contact of body ``id`` with its one carrier when that is the only partner that
        gives it a patch (no other carrier from below, no fixed body it leans on; the bodies it
        carries give none), else ``None``."""
        model = self.model
        found = None
        fixed = None
        for other, c in model.contacts[id].items():
            if c.below == other:
                if found is not None:
                    return None
                found = c
            elif c.below != id:
                if fixed is None:
                    fixed = model.bodies[id].fixed
                partner = model.bodies[other]
                if partner.fixed and not fixed and \
                        c.height > partner.lo[2] + self.config.support_band:
                    return None  # a side patch
        return found

    def _support_of(self, id: str) -> Support:
        """:meth:`support`, computed for any body (uncached)."""
        model = self.model
        body = model.bodies[id]
        cfg = self.config
        patches: list[tuple[str, tuple[Point, ...]]] = []
        from_below: list[str] = []
        contacts = model.contacts[id]
        for other in sorted(contacts):
            c = contacts[other]
            partner = model.bodies[other]
            if c.below == other:
                from_below.append(other)
                points = self._below_patch(body, partner, c)
            elif partner.fixed and not body.fixed and c.below != id and \
                    c.height > partner.lo[2] + cfg.support_band:
                points = self._side_patch(body, partner, c)
            else:
                continue
            patches.append((other, tuple(points)))
        # one patch is convex already (a face, a clipped face or a hull)
        polygon = list(patches[0][1]) if len(patches) == 1 else \
            convex_hull(p for _, pts in patches for p in pts)
        com = (body.com[0], body.com[1])
        return Support(id, tuple(k for k, _ in patches), tuple(from_below), tuple(patches),
                       tuple(polygon), com, margin(com, polygon))

    def _standing(self, body: Body, carrier: Body, c: Contact) -> Support | None:
        """:meth:`_support_of` for a body that is not turned and has one carrier
        (:meth:`sole_carrier`), from below, at its bottom face, on the floor or inside the top
        face of a carrier whose top is an axis-aligned rectangle (a box not turned): its
        bottom face, shifted from its shape's, is the patch and the polygon, and the margin of
        its centre of mass is the one in its shape's own frame (:func:`own_margin`, cached per
        shape). ``None`` for any other case."""
        entity = body.entity
        if entity is None or entity.pose.orientation is not IDENTITY_QUATERNION:
            return None
        band = self.config.support_band
        height = c.height
        if abs(height - body.lo[2]) > band:
            return None
        shape = entity.shape
        own = self._own.get(id(shape))
        if own is None or own[0] is not shape:  # the shape's bottom face and own margin
            assert shape is not None
            own = self._own[id(shape)] = (shape, local_face(shape, False, band),
                                          own_margin(shape, band))
        face = own[1]
        x, y, _ = entity.pose.position.tolist()
        if carrier.id != FLOOR_ID:
            if abs(height - carrier.hi[2]) > band:
                return None
            top = self._tops.get(carrier.id)
            if top is None:
                top = self._tops[carrier.id] = self._top_rectangle(carrier)
            if top is _NOT_A_RECTANGLE:
                return None
            ax, ay, bx, by = top
            (lx, ly), (hx, hy) = face.lo, face.hi
            if not (ax <= lx + x and ay <= ly + y and hx + x <= bx and hy + y <= by):
                return None
        return Support.shifted(body.id, carrier.id, face.points, x, y,
                               (body.com[0], body.com[1]), own[2])

    def _top_rectangle(self, carrier: Body) -> tuple[float, float, float, float]:
        """The corners ``(lx, ly, hx, hy)`` of a carrier's top face when it is an
        axis-aligned rectangle, else :data:`_NOT_A_RECTANGLE`: for a carrier not turned, its
        shape's top face shifted (as :meth:`Body.face` would shift it, without making it)."""
        band = self.config.support_band
        entity = carrier.entity
        if entity is not None and entity.shape is not None and \
                entity.pose.orientation is IDENTITY_QUATERNION:
            face = local_face(entity.shape, True, band)
            x, y, _ = entity.pose.position.tolist()
            (lx, ly), (hx, hy) = face.lo, face.hi
            lx, ly, hx, hy = lx + x, ly + y, hx + x, hy + y
        else:
            face = carrier.face(top=True, band=band)
            (lx, ly), (hx, hy) = face.lo, face.hi
        return (lx, ly, hx, hy) if face.rectangle else _NOT_A_RECTANGLE

    def _face(self, body: Body, height: float, *, top: bool) -> Face:
        """The body's face at a contact of ``height``: its top (``top``) or bottom face when
        the contact lies within ``support_band`` of it, else the band around ``height``."""
        band = self.config.support_band
        edge = body.hi[2] if top else body.lo[2]
        if abs(height - edge) <= band:
            return body.face(top=top, band=band)
        return body.band(height, band)

    def _below_patch(self, body: Body, carrier: Body, c: Contact) -> list[Point]:
        mine = self._face(body, c.height, top=False)
        if carrier.id == FLOOR_ID:
            return mine.points
        points = shared(mine, self._face(carrier, c.height, top=True))
        return points or convex_hull((p[0], p[1]) for p in c.points)

    def _side_patch(self, body: Body, carrier: Body, c: Contact) -> list[Point]:
        if c.points:
            return convex_hull((p[0], p[1]) for p in c.points)
        tol = self.config.contact_tolerance
        lo, hi = carrier.lo, carrier.hi
        return convex_hull((x, y) for x, y, z in body.hull().tolist()
                           if lo[0] - tol <= x <= hi[0] + tol and lo[1] - tol <= y <= hi[1] + tol
                           and lo[2] - tol <= z <= hi[2] + tol)

    # -- loads -------------------------------------------------------------------------------
    def carried(self, id: str) -> list[str]:
        """The bodies ``id`` carries from below, sorted."""
        contacts = self.model.contacts.get(id)
        found = [other for other, c in contacts.items() if c.below == id] if contacts else []
        if len(found) > 1:
            found.sort()
        return found

    def load(self, id: str) -> Load:
        """The load body ``id`` bears (cached until something above it changes)."""
        hit = self._load.get(id)
        if hit is not None:
            return hit
        body = self.model.bodies[id]
        mass = body.mass
        mx, my = mass * body.com[0], mass * body.com[1]
        carried = self.carried(id)
        if not carried:  # carrying nothing: itself alone
            result = _tuple_new(Load, (mass, (mx / mass, my / mass) if mass > 0 else
                                       (body.com[0], body.com[1]), ()))
            self._load[id] = result
            return result
        above: set[str] = set()
        for other in carried:
            share, at = self.share(other, id)
            mass += share
            mx += share * at[0]
            my += share * at[1]
            above.add(other)
            above.update(self.load(other).above)
        result = Load(mass, (mx / mass, my / mass) if mass > 0 else (body.com[0], body.com[1]),
                      tuple(sorted(above)))
        self._load[id] = result
        return result

    def share(self, id: str, carrier: str) -> tuple[float, Point]:
        """The part of body ``id``'s load that ``carrier`` bears, and where it acts: all of
        it at the load's centre of mass for a sole carrier; else the split of
        :func:`~.support.split` over the carriers' patch centroids, acting at each one's."""
        sup = self.support(id)
        load = self.load(id)
        if len(sup.carriers) == 1:
            return load.mass, load.at
        centres = [centroid(sup.patch(c)) if sup.patch(c) else load.at for c in sup.carriers]
        fractions = split(load.at, centres)
        i = sup.carriers.index(carrier)
        return load.mass * fractions[i], centres[i]

    def beneath(self, id: str) -> list[str]:
        """The movable bodies under body ``id``, recursively, sorted."""
        bodies = self.model.bodies
        for c in self.support(id).from_below:
            if not bodies[c].fixed:
                return sorted(self._closure({id}, down=True) - {id})
        return []

    def load_grade(self, id: str) -> tuple[float, float, float]:
        """``(normality, margin, full margin)`` of body ``id``'s load over its support
        polygon (cached with the load). The full margin is ``com_margin``, or half the depth
        of the polygon (the margin of its centroid) if that is less, so a thin body (a knife)
        lying square is not graded down for its thinness; it is only worked out when the
        margin is below ``com_margin``."""
        hit = self._grade.get(id)
        if hit is not None:
            return hit
        support = self.support(id)
        load = self.load(id)
        m = margin(load.at, support.polygon) if load.above else support.margin
        full = self.config.com_margin
        if m < full and len(support.polygon) >= 3:
            full = min(full, 0.5 * margin(centroid(support.polygon), support.polygon))
        result = (grade(m, full=full), m, full)
        self._grade[id] = result
        return result

    def deepest(self, id: str) -> tuple[float, str | None]:
        """The deepest penetration of body ``id`` into another, and which."""
        best, who = 0.0, None
        contacts = self.model.contacts.get(id)
        if contacts:
            for other, c in contacts.items():  # the deepest; of equals, the first by id
                depth = c.depth
                if depth > best or (depth == best and who is not None and other < who):
                    best, who = depth, other
        return best, who

    def partners(self, id: str) -> Sequence[str]:
        """The bodies ``id`` is in contact with, sorted (the relation ``in_contact``)."""
        return sorted(self.model.contacts.get(id, {}))
