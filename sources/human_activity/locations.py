"""Where a stop is: the rule that maps a stop's centre to a named location of the world.

The activity model speaks of named locations (``fridge``, ``cupboard``, ``drawer``,
``table``, ``sink``, ``stove``, ``door``); the world has *regions* (SPEC §2), boxes where a
person stands to use the fridge, the sink, and so on. :class:`LocationMap` links the two:

1. **Which regions.** A location is the region whose id is the location's name, unless the
   source's configuration names another region for it (``regions={"fridge": "fridge_area"}``).
   Locations without a region in the world are never found.
2. **Containing region.** A stop is at the location whose region contains the stop's
   centre on the floor plan (x and y, the region's yaw honoured; height ignored, since a
   person's position is their ground point). When several contain it, the smallest by floor
   area wins, then the first in the model's order.
3. **Else the nearest.** Otherwise it is at the location whose region is nearest (distance
   from the centre to the region's rectangle), if that is at most ``max_distance`` (0.5 m).
4. **Else nowhere.** A stop farther than that from every location is at no location
   (``None``): the person paused in the middle of the room, which is not a step of any
   activity, and the source ignores it.

Examples
--------
>>> import numpy as np
>>> from kb_expect.scene.graph import Region
>>> sink = Region("sink", "Sink", np.array([1.0, 0.0, 1.0]), np.array([0.6, 0.6, 2.0]))
>>> table = Region("table", "Table", np.array([3.0, 0.0, 1.0]), np.array([1.0, 1.0, 2.0]))
>>> where = LocationMap.from_regions(["sink", "table", "door"], [sink, table])
>>> where(1.1, 0.2), where(2.3, 0.0), where(2.0, 2.0)
('sink', 'table', None)
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from kb_expect.scene.graph import Region

__all__ = ["LocationMap"]


@dataclass(frozen=True, slots=True)
class _Rect:
    name: str
    cx: float
    cy: float
    hx: float  # half extents along the region's own axes
    hy: float
    cos: float
    sin: float

    def local(self, x: float, y: float) -> tuple[float, float]:
        dx, dy = x - self.cx, y - self.cy
        return self.cos * dx + self.sin * dy, -self.sin * dx + self.cos * dy

    def distance(self, x: float, y: float) -> float:
        """0 inside, else the distance to the rectangle."""
        u, v = self.local(x, y)
        return math.hypot(max(0.0, abs(u) - self.hx), max(0.0, abs(v) - self.hy))


MAX_DISTANCE = 0.5
"""How far (m) a stop outside every location's region may be from the nearest one and still
be at it: the default of :attr:`~kb_expect.sources.human_activity.HumanActivityConfig.max_distance`
and of :meth:`LocationMap.from_regions`."""


class LocationMap:
    """The stop → location rule (see the module docstring); call it with a centre."""

    __slots__ = ("_rects", "max_distance")

    def __init__(self, rects: Sequence[_Rect], max_distance: float) -> None:
        self._rects = tuple(rects)
        self.max_distance = float(max_distance)

    @classmethod
    def from_regions(cls, locations: Iterable[str], regions: Iterable[Region], *,
                     names: Mapping[str, str] | None = None,
                     max_distance: float | None = None) -> LocationMap:
        """The map for the model's ``locations`` over the world's ``regions``; ``names``
        gives a location's region id where it is not the location's own name.

        ``max_distance`` (m) defaults to
        :data:`MAX_DISTANCE` (0.5 m, also the source's
        :attr:`~kb_expect.sources.human_activity.HumanActivityConfig.max_distance`),
        the one place that number is written.

        >>> LocationMap.from_regions([], []).max_distance
        0.5
        """
        if max_distance is None:
            max_distance = MAX_DISTANCE
        by_id = {r.id: r for r in regions}
        rects = []
        for loc in locations:
            region = by_id.get((names or {}).get(loc, loc))
            if region is None:
                continue
            c, s = math.cos(region.yaw), math.sin(region.yaw)
            rects.append(_Rect(loc, float(region.center[0]), float(region.center[1]),
                               float(region.size[0]) / 2, float(region.size[1]) / 2, c, s))
        return cls(rects, max_distance)

    @property
    def locations(self) -> tuple[str, ...]:
        """The locations that have a region, in the model's order."""
        return tuple(r.name for r in self._rects)

    def __call__(self, x: float, y: float) -> str | None:
        """The location of a stop centred at ``(x, y)``, or ``None``."""
        best: tuple[float, int] | None = None
        nearest: tuple[float, int] | None = None
        for i, r in enumerate(self._rects):
            d = r.distance(x, y)
            if d == 0.0:
                area = r.hx * r.hy
                if best is None or area < best[0]:
                    best = (area, i)
            elif nearest is None or d < nearest[0]:
                nearest = (d, i)
        if best is not None:
            return self._rects[best[1]].name
        if nearest is not None and nearest[0] <= self.max_distance:
            return self._rects[nearest[1]].name
        return None
