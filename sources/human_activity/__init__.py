"""The ``human_activity`` knowledge source: where a person goes next, and how long they stay.

After the paper's real-world evaluation (a morning routine in a kitchen, tracked with a
Kinect): a hierarchical-HMM activity recogniser turns a tracked person's stops into
expectations. It needs only numpy.

The pipeline, one module each:

1. :mod:`.stops` — every ``agents`` sample of a person (10 to 30 Hz) goes into an online stop
   detector: standing still is moving no more than 0.25 m within 0.5 s; jitter and brief
   dropouts do not split a stop.
2. :mod:`.locations` — a stop is at the location whose region contains its centre, else the
   nearest within 0.5 m, else nowhere (ignored). Consecutive stops at the same location are
   one *visit*.
3. :mod:`.model` and :mod:`.hmm` — the activity model (a YAML file, checked on load; by
   default the bundled :data:`DEFAULT_MODEL`), flattened into an HMM, is filtered over the
   visits' locations: after each visit the source knows P(activity), P(next location) and
   the expected dwell at the current one (:meth:`HumanActivitySource.belief`).
4. :mod:`.expectations` — per person, ``human_activity:next_location(P)`` (probabilistic,
   ready once the person stops somewhere new) and ``human_activity:dwell(P)`` (temporal,
   linear decay after the expected maximum, validated continually), in the tree's category
   ``human activity/<P>``.
5. :mod:`.learn` — the model learned from stop sequences: supervised (counts with additive
   smoothing) or unsupervised (Baum-Welch on the flattened HMM).
6. :mod:`.generator` and :mod:`.foreign` — synthetic routines (the model's own sequences,
   and another household's that the model does not describe) and 15 Hz trajectories for
   the benchmark (``python bench/activity.py``).

**Online.** The source overrides :meth:`kb_expect.plugins.source.KnowledgeSource.observe`, so the
monitor hands it the scene after every event, not only at validations; it answers ``True``
when a visit began, merged or ended, and the monitor then regenerates it and adapts the
pool's expectations whose content changed.

**Probabilistic modes** (``HumanActivityConfig.mode``): ``pvalue`` (the default) scores an
observed next location by the probability of all outcomes no likelier than it, so the most
likely location always scores 1; ``raw`` scores it by its probability, as in the paper,
so even a routine day stays below 1 where the routine branches. ``relative`` (P / max P) is
accepted too. The benchmark reports both ``raw`` and ``pvalue``.

Examples
--------
>>> from kb_expect.testing import start, step
>>> from kb_expect.io.bundled import bundled_file
>>> source = HumanActivitySource()
>>> scene, monitor, first = start(bundled_file("kitchen_morning.yaml"), source)
>>> first.normality is None  # nobody has stopped anywhere yet
True
>>> for i in range(15):  # person_1 stands 1 s at the cupboard
...     snap = step(monitor, {"t": i / 15, "agents": {"person_1": {"position": [1.8, 3.3, 0]}}})
>>> b = source.belief("person_1")
>>> b.location, max(b.activities, key=b.activities.get)
('cupboard', 'prepare_drink')
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import ClassVar

import numpy as np

from kb_expect.errors import InputError
from kb_expect.expectations.expectation import Expectation, SceneView
from kb_expect.expectations.hooks import Always
from kb_expect.expectations.probabilistic import check_mode
from kb_expect.io.bundled import bundled_file
from kb_expect.plugins.source import KnowledgeSource, Reads

from .expectations import DwellExpectation, NextLocationExpectation
from .hmm import FlatHMM, ForwardFilter
from .locations import MAX_DISTANCE, LocationMap
from .model import ActivityModel, load_model
from .stops import StopDetector, StopParameters

__all__ = ["HumanActivitySource", "HumanActivityConfig", "Belief", "DEFAULT_MODEL"]

DEFAULT_MODEL = bundled_file("morning_routine.activities.yaml")
"""The morning-routine model that ships inside the package (a bundled file, see
:mod:`kb_expect.io.bundled`), used when the configuration names none."""

CATEGORY = "human activity"


@dataclass(frozen=True)
class HumanActivityConfig:
    """The source's settings.

    Attributes
    ----------
    model:
        The activity model file (default :data:`DEFAULT_MODEL`).
    mode:
        How the next location is judged: ``pvalue`` (default), ``raw`` or ``relative``.
    stops:
        The stop rule (0.25 m within 0.5 s, see :mod:`.stops`).
    max_distance:
        How far (m) a stop outside every location's region may be from the nearest one
        (0.5 m, :data:`.locations.MAX_DISTANCE`, the default of
        :meth:`.LocationMap.from_regions` too).
    regions:
        Location name → region id, where the world's region is not called like the location.
    dwell_z:
        The expected maximum dwell is mean + ``dwell_z`` · sd (2).
    """

    model: str | Path | None = None
    mode: str = "pvalue"
    stops: StopParameters = field(default_factory=StopParameters)
    max_distance: float = MAX_DISTANCE
    regions: Mapping[str, str] = field(default_factory=dict)
    dwell_z: float = 2.0

    def __post_init__(self) -> None:
        check_mode(self.mode)


@dataclass(frozen=True)
class Belief:
    """What the source believes about a person after their latest visit began."""

    location: str
    """Where they are (or were last)."""
    since: float
    """When that visit began."""
    until: float | None
    """When they left it (``None`` while there)."""
    activities: dict[str, float]
    """P(activity | visits so far)."""
    next_location: dict[str, float]
    """P(the next visit's location | visits so far), the current location left out."""
    expected_dwell: float
    """The posterior mean dwell at the current visit, seconds."""
    expected_max: float
    """The expected maximum dwell (mean + z·sd, averaged over the posterior), seconds."""


@dataclass
class _Visit:
    location: str
    since: float
    until: float | None = None


class _Track:
    """One person's detector, filter and latest forecasts."""

    __slots__ = ("detector", "filter", "last_t", "visit", "forecast", "judged", "belief",
                 "visits")

    def __init__(self, hmm: FlatHMM, params: StopParameters) -> None:
        self.detector = StopDetector(params)
        self.filter = ForwardFilter(hmm)
        self.last_t = -np.inf
        self.visit: _Visit | None = None
        self.forecast: dict[str, float] | None = None
        self.judged: tuple[dict[str, float], str, dict[str, float]] | None = None
        self.belief: Belief | None = None
        self.visits: deque[tuple[str, float]] = deque(maxlen=256)


class HumanActivitySource(KnowledgeSource):
    """Expectations about a person's routine from a hierarchical HMM (see the module
    docstring).

    Parameters
    ----------
    config:
        The settings; the model file is read (and checked) here.
    model:
        Instead of the configured file, an :class:`~.model.ActivityModel` or a flattened
        (e.g. Baum-Welch-learned) :class:`~.hmm.FlatHMM` with its states' dwell times.
    """

    name: ClassVar[str] = "human_activity"
    description: ClassVar[str] = ("where a tracked person stops next and how long they stay, "
                                  "from a hierarchical HMM of their routine")
    reads: ClassVar[Reads] = Reads(agents=True)

    def __init__(self, config: HumanActivityConfig | None = None, *,
                 model: ActivityModel | FlatHMM | None = None) -> None:
        self.config = config or HumanActivityConfig()
        if model is None:
            model = load_model(self.config.model or DEFAULT_MODEL)
        if isinstance(model, ActivityModel):
            self.model_name = model.name
            self.hmm = FlatHMM.from_model(model)
        else:
            if model.dwell_mean.shape != (model.n_states,):
                raise InputError("a flattened model needs every state's dwell time",
                                 field="model")
            self.model_name = "learned"
            self.hmm = model
        self.mode = check_mode(self.config.mode)
        self._loc_index = {x: i for i, x in enumerate(self.hmm.locations)}
        self._dwell_max = self.hmm.dwell_mean + self.config.dwell_z * self.hmm.dwell_sd
        self._tracks: dict[str, _Track] = {}
        self._where: LocationMap | None = None

    # -- the framework's hooks -------------------------------------------------------------
    def category_of(self, expectation: Expectation) -> tuple[str, ...]:
        """Where an expectation goes in the tree: ``human activity/<person>`` (a failure
        placeholder, which has no subject: ``human activity``)."""
        return (CATEGORY, *expectation.subjects[:1])

    def observe(self, scene: SceneView, t: float) -> bool:
        """Feed every person's new position to their stop detector; ``True`` when a visit
        began, merged or ended."""
        changed = False
        for a in scene.agents():
            track = self._tracks.get(a.id)
            if track is None:
                if not scene.is_a(a.type, "Person"):
                    continue
                track = self._tracks[a.id] = _Track(self.hmm, self.config.stops)
            seen = a.last_seen
            if seen <= track.last_t:
                continue
            track.last_t = seen
            happened = track.detector.push(seen, float(a.position[0]), float(a.position[1]))
            if happened and self._on_stop(scene, track, happened):
                changed = True
        return changed

    def generate(self, scene: SceneView) -> Iterator[Expectation]:
        self._where = None  # the regions may have changed with the structure
        people = [a.id for a in scene.agents() if scene.is_a(a.type, "Person")]
        for gone in [p for p in self._tracks if p not in people]:
            del self._tracks[gone]
        for pid in people:
            track = self._tracks.get(pid)
            if track is None:
                track = self._tracks[pid] = _Track(self.hmm, self.config.stops)
            yield from self._expectations(pid, track)

    # -- the belief ------------------------------------------------------------------------
    def belief(self, person: str) -> Belief | None:
        """The source's belief about ``person`` after their latest visit, or ``None``."""
        track = self._tracks.get(person)
        return None if track is None else track.belief

    def visits(self, person: str) -> list[tuple[str, float]]:
        """The person's latest visits (up to 256), oldest first: ``(location, since)``."""
        track = self._tracks.get(person)
        return [] if track is None else list(track.visits)

    def visit(self, person: str, location: str, since: float) -> Belief:
        """Record that ``person`` began a visit at ``location`` at time ``since`` (what
        :meth:`observe` does when a stop begins somewhere new) and return the new belief:
        the filter's update, the forecast of the next location and the expected dwell. The
        expectations follow at the next :meth:`generate`."""
        if location not in self._loc_index:
            raise InputError(f"unknown location {location!r}; expected one of "
                             f"{list(self.hmm.locations)}", field="location")
        track = self._tracks.get(person)
        if track is None:
            track = self._tracks[person] = _Track(self.hmm, self.config.stops)
        self._new_visit(track, _Visit(location, float(since)))
        assert track.belief is not None
        return track.belief

    def _locations(self, scene: SceneView) -> LocationMap:
        if self._where is None:
            self._where = LocationMap.from_regions(
                self.hmm.locations, scene.regions(), names=self.config.regions,
                max_distance=self.config.max_distance)
        return self._where

    def _on_stop(self, scene: SceneView, track: _Track, happened: tuple[str, ...]) -> bool:
        changed = False
        for kind in happened:
            visit = track.visit
            if kind == "end":
                stop = track.detector.finished[-1]
                if visit is not None and visit.until is None and stop.end is not None:
                    visit.until = stop.end
                    self._left(track, stop.end)
                    changed = True
                continue
            current = track.detector.current
            assert current is not None
            loc = self._locations(scene)(current.x, current.y)
            if loc is None:
                continue  # a pause away from every location: no step of any activity
            if visit is not None and visit.location == loc:  # the same visit goes on
                if visit.until is not None:
                    visit.until = None
                    self._left(track, None)
                    changed = True
                continue
            self._new_visit(track, _Visit(loc, current.start))
            changed = True
        return changed

    @staticmethod
    def _left(track: _Track, until: float | None) -> None:
        if track.belief is not None:
            track.belief = replace(track.belief, until=until)

    def _new_visit(self, track: _Track, visit: _Visit) -> None:
        f = track.filter
        previous = track.forecast
        f.update(self._loc_index[visit.location])
        p_next = f.next_symbol_probabilities()
        names = self.hmm.locations
        here = self._loc_index[visit.location]
        rest = float(p_next.sum() - p_next[here])
        forecast = {names[i]: (float(p) / rest if rest > 0 else 1.0 / (len(names) - 1))
                    for i, p in enumerate(p_next) if i != here}
        if previous is not None:
            track.judged = (previous, visit.location, forecast)
        track.forecast = forecast
        track.visit = visit
        track.visits.append((visit.location, visit.since))
        acts = f.activity_probabilities()
        track.belief = Belief(
            visit.location, visit.since, None,
            {a: float(p) for a, p in zip(self.hmm.activities, acts)}, forecast,
            f.expected(self.hmm.dwell_mean), f.expected(self._dwell_max))

    # -- the expectations ------------------------------------------------------------------
    def _expectations(self, pid: str, track: _Track) -> Iterator[Expectation]:
        routine = f"the routine model {self.model_name!r}"
        next_id = f"{self.name}:next_location({pid})"
        next_statement = f"{pid} stops next where {routine} expects"
        if track.judged is not None:
            before, outcome, after = track.judged
            yield NextLocationExpectation(next_id, next_statement, distribution=before,
                                          observed=outcome, forecast=after, mode=self.mode,
                                          subjects=(pid,), hooks=())
        else:
            initial = track.forecast or _first_forecast(self.hmm)
            yield NextLocationExpectation(next_id, next_statement, distribution=initial,
                                          observed=None, mode=self.mode, subjects=(pid,),
                                          hooks=())
        dwell_id = f"{self.name}:dwell({pid})"
        visit, belief = track.visit, track.belief
        if visit is None or belief is None:
            yield DwellExpectation(dwell_id, f"{pid} stays at each place no longer than "
                                   f"{routine} expects", duration=1.0, since=None, until=None,
                                   subjects=(pid,), hooks=(Always(),))
            return
        region = self.config.regions.get(visit.location, visit.location)
        yield DwellExpectation(
            dwell_id, f"{pid} stays at the {visit.location} at most "
            f"{belief.expected_max:.0f} s", duration=belief.expected_max, since=visit.since,
            until=visit.until, subjects=(pid, region), hooks=(Always(),))


def _first_forecast(hmm: FlatHMM) -> dict[str, float]:
    p = hmm.pi @ hmm.B
    return {x: float(q) for x, q in zip(hmm.locations, p / p.sum())}
