"""The activity model: a hierarchical HMM of a person's routine, read from a YAML file.

A routine is a chain of *activities* (prepare cereals, eat cereals, ...); an activity is a
sequence of *steps*, each a visit to a named location (cupboard, fridge, drawer, ...) with a
dwell-time distribution. Between activities the person moves on by the activities'
transition probabilities, and the location of each stop is detected with some noise. The
file (``worlds/*.activities.yaml``)::

    format: kb-expect/activities@1
    name: morning_routine
    locations: [fridge, cupboard, drawer, table, sink, stove, door]
    detection: {accuracy: 0.9}   # P(a stop's location is detected right); a wrong one is
                                 # any other location, uniformly
    skip: 0.05                   # P(a step is left out); see below
    start: {prepare_drink: 0.6, drink_water: 0.4}
    activities:
      prepare_drink:
        steps:
          - {location: cupboard, dwell: {mean: 8, sd: 3}}   # seconds
          - {location: stove, dwell: {mean: 45, sd: 12}}
        next: {prepare_cereals: 0.4, prepare_bread: 0.3, prepare_curd_cheese: 0.3}
      prepare_for_work:
        steps: [{location: door, dwell: {mean: 20, sd: 6}}]
        next: {end: 1.0}         # `end`: the routine ends after this activity

Every field is checked on load (:func:`load_model`), like a world file: unknown fields,
unknown locations or activities, probabilities that are not in [0, 1] or do not sum to 1
(within 1e-6), non-positive dwell times and a missing ``format`` raise
:class:`~kb_expect.errors.InputError` naming the file, the line and the field.

**Skipping.** Each time the person moves on from a step (or enters an activity), the next
step is left out with probability ``skip``, where another step or the activity's end lies
beyond it; entering an activity never skips all of it. :meth:`.hmm.FlatHMM.from_model`
encodes exactly this, and :meth:`ActivityModel.sample` samples it.

**What depends on what.** This module is the model as data: reading, checking and sampling
it. It does not know the HMM: :mod:`.hmm` imports it (``FlatHMM.from_model(model)`` is the
one flattening), never the other way round.

**The end.** ``next: {end: p}`` is the probability that the routine ends after the activity.
The filter sees a routine that goes on after an end as a new routine: the end's probability
goes to the start distribution.

Examples
--------
>>> from kb_expect.io.bundled import bundled_file
>>> m = load_model(bundled_file("morning_routine.activities.yaml"))
>>> len(m.activities), m.locations[:3]
(10, ('fridge', 'cupboard', 'drawer'))
>>> [s.location for s in m.activity("prepare_cereals").steps]
['cupboard', 'fridge', 'drawer']
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from kb_expect.base.checks import (
    check_keys,
    check_limit,
    check_mapping,
    check_number,
    check_probability,
    line_of,
)
from kb_expect.base.tolerances import DEFAULT_TOLERANCES
from kb_expect.errors import InputError

__all__ = ["ActivityModel", "Activity", "Step", "LabelledStop", "load_model", "parse_model",
           "MODEL_FORMAT", "END"]

MODEL_FORMAT = "kb-expect/activities@1"
END = "end"
"""The pseudo-activity in ``next`` that ends the routine."""

_TOP = {"format", "name", "locations", "detection", "skip", "start", "activities"}


@dataclass(frozen=True, slots=True)
class Step:
    """One step of an activity: a visit to ``location`` lasting about ``dwell_mean`` ± ``dwell_sd``
    seconds (normal, cut at 1 s when sampled)."""

    location: str
    dwell_mean: float
    dwell_sd: float


@dataclass(frozen=True, slots=True)
class Activity:
    """An activity: its steps, and the probabilities of what comes after it (``end`` too)."""

    name: str
    steps: tuple[Step, ...]
    next: Mapping[str, float]


class LabelledStop(NamedTuple):
    """One stop of a sampled routine: the activity and step it belongs to (the labels), the
    location detected there and how long it lasted."""

    activity: str
    step: int
    location: str
    dwell: float


@dataclass(frozen=True)
class ActivityModel:
    """A hierarchical HMM of a routine (see the module docstring)."""

    name: str
    locations: tuple[str, ...]
    activities: tuple[Activity, ...]
    start: Mapping[str, float]
    accuracy: float
    skip: float

    def activity(self, name: str) -> Activity:
        """The activity called ``name``; KeyError if there is none."""
        for a in self.activities:
            if a.name == name:
                return a
        raise KeyError(name)

    @property
    def activity_names(self) -> tuple[str, ...]:
        """The activities' names, in file order."""
        return tuple(a.name for a in self.activities)

    def sample(self, rng: np.random.Generator, *, max_activities: int = 50,
               min_dwell: float = 1.0) -> list[LabelledStop]:
        """One routine sampled from the model itself: activities until ``end`` (or
        ``max_activities``), steps with skips, detected locations with the model's noise and
        normal dwell times cut at ``min_dwell``.

        Parameters
        ----------
        rng:
            The random generator that draws everything.
        max_activities:
            The most activities in one routine (a model whose ``end`` is unlikely still
            ends).
        min_dwell:
            The shortest dwell sampled, in seconds (1 s): a normal draw below it (a short
            step with a wide spread can draw a negative time) is raised to it.
        """
        names = self.activity_names
        out: list[LabelledStop] = []
        current = _draw(rng, self.start)
        for _ in range(max_activities):
            act = self.activity(current)
            for k in entered_steps(len(act.steps), self.skip, rng):
                step = act.steps[k]
                loc = step.location
                if rng.random() >= self.accuracy:
                    others = [x for x in self.locations if x != loc]
                    loc = others[int(rng.integers(len(others)))]
                dwell = max(min_dwell, float(rng.normal(step.dwell_mean, step.dwell_sd)))
                out.append(LabelledStop(current, k, loc, dwell))
            current = _draw(rng, act.next)
            if current == END:
                break
            assert current in names
        return out

    def to_dict(self) -> dict[str, Any]:
        """The model as a document :func:`parse_model` reads back (e.g. a learned model,
        written with ``yaml.safe_dump``)."""
        return {
            "format": MODEL_FORMAT, "name": self.name, "locations": list(self.locations),
            "detection": {"accuracy": self.accuracy}, "skip": self.skip,
            "start": dict(self.start),
            "activities": {a.name: {
                "steps": [{"location": s.location,
                           "dwell": {"mean": s.dwell_mean, "sd": s.dwell_sd}}
                          for s in a.steps],
                "next": dict(a.next)} for a in self.activities},
        }


def entered_steps(n_steps: int, skip: float, rng: np.random.Generator) -> list[int]:
    """The steps of an ``n_steps`` activity a person goes through: each move on (entering
    included) leaves the next step out with probability ``skip`` where something lies beyond
    it, and entering never leaves out every step."""
    steps: list[int] = []
    k = 0 if n_steps < 2 or rng.random() >= skip else 1
    while k < n_steps:
        steps.append(k)
        k += 2 if k + 2 <= n_steps and rng.random() < skip else 1
    return steps


def _draw(rng: np.random.Generator, dist: Mapping[str, float]) -> str:
    keys = list(dist)
    p = np.array([dist[k] for k in keys], dtype=float)
    return keys[int(rng.choice(len(keys), p=p / p.sum()))]


# -- loading ---------------------------------------------------------------------------------
def load_model(path: str | Path) -> ActivityModel:
    """Read and check an activity model file (YAML or JSON); errors name the file, line and
    field."""
    from kb_expect.io.world import read_document

    path = Path(path)
    doc = read_document(path)
    try:
        return parse_model(doc)
    except InputError as exc:
        raise exc.located(file=str(path)) from None


def _fail(message: str, field: str, obj: Any = None, key: str | None = None) -> InputError:
    return InputError(message, field=field,
                      line=line_of(obj, key) if obj is not None and key is not None else None)


def _distribution(value: Any, field: str, allowed: Sequence[str], what: str
                  ) -> dict[str, float]:
    dist = check_mapping(value, field)
    if not dist:
        raise InputError("must give at least one probability", field=field)
    out = {}
    for k, v in dist.items():
        if k not in allowed:
            raise _fail(f"unknown {what} {k!r}; expected one of {list(allowed)}",
                        f"{field}.{k}", dist, k)
        out[str(k)] = check_probability(v, f"{field}.{k}")
    total = math.fsum(out.values())
    if abs(total - 1.0) > DEFAULT_TOLERANCES.distribution_sum:
        raise InputError(f"probabilities must sum to 1, they sum to {total:.9g}", field=field)
    return out


def parse_model(doc: Any) -> ActivityModel:
    """Check a parsed model document and build the :class:`ActivityModel`."""
    root = check_mapping(doc, "model")
    check_keys(root, _TOP, "")
    fmt = root.get("format")
    if fmt != MODEL_FORMAT:
        raise _fail(f"must be {MODEL_FORMAT!r}, got {fmt!r}", "format", root, "format")
    name = root.get("name", "activities")
    if not isinstance(name, str) or not name:
        raise _fail(f"must be a non-empty string, got {name!r}", "name", root, "name")
    locs = root.get("locations")
    if not isinstance(locs, list) or not locs or not all(
            isinstance(x, str) and x for x in locs):
        raise _fail(f"must be a non-empty list of names, got {locs!r}", "locations", root,
                    "locations")
    if len(set(locs)) != len(locs):
        dup = next(x for x in locs if locs.count(x) > 1)
        raise _fail(f"location {dup!r} is listed twice", "locations", root, "locations")
    if len(locs) < 2:
        raise _fail("needs at least two locations", "locations", root, "locations")
    det = check_mapping(root.get("detection", {"accuracy": 1.0}), "detection")
    check_keys(det, {"accuracy"}, "detection")
    accuracy = check_probability(det.get("accuracy", 1.0), "detection.accuracy")
    skip = check_probability(root.get("skip", 0.0), "skip")
    if skip >= 1.0:
        raise _fail("must be below 1", "skip", root, "skip")
    acts_doc = check_mapping(root.get("activities"), "activities")
    if not acts_doc:
        raise InputError("must name at least one activity", field="activities")
    names = [str(k) for k in acts_doc]
    if END in names:
        raise _fail(f"{END!r} is reserved for the routine's end", f"activities.{END}",
                    acts_doc, END)
    activities = []
    for aname, adoc in acts_doc.items():
        f = f"activities.{aname}"
        try:
            activities.append(_activity(str(aname), adoc, f, locs, names))
        except InputError as exc:
            raise exc.located(line=line_of(acts_doc, aname)) from None
    try:
        start = _distribution(root.get("start"), "start", names, "activity")
    except InputError as exc:
        raise exc.located(line=line_of(root, "start")) from None
    return ActivityModel(name, tuple(locs), tuple(activities), start, accuracy, skip)


def _activity(name: str, doc: Any, f: str, locs: Sequence[str], names: Sequence[str]
              ) -> Activity:
    doc = check_mapping(doc, f)
    check_keys(doc, {"steps", "next"}, f)
    steps_doc = doc.get("steps")
    if not isinstance(steps_doc, list) or not steps_doc:
        raise _fail("must be a non-empty list of {location, dwell}", f"{f}.steps", doc,
                    "steps")
    steps: list[Step] = []
    for i, s in enumerate(steps_doc):
        sf = f"{f}.steps[{i}]"
        s = check_mapping(s, sf)
        check_keys(s, {"location", "dwell"}, sf)
        loc = s.get("location")
        if loc not in locs:
            raise _fail(f"unknown location {loc!r}; expected one of {list(locs)}",
                        f"{sf}.location", s, "location")
        dwell = check_mapping(s.get("dwell"), f"{sf}.dwell")
        check_keys(dwell, {"mean", "sd"}, f"{sf}.dwell")
        mean = check_number(dwell.get("mean"), f"{sf}.dwell.mean", positive=True)
        sd = check_number(dwell.get("sd"), f"{sf}.dwell.sd", positive=True)
        for value, key in ((mean, "mean"), (sd, "sd")):  # a dwell of 1e300 s is no dwell
            check_limit(value, f"{sf}.dwell.{key}", "time", unit=" s")
        if i and steps[-1].location == loc:
            raise _fail(f"repeats the location {loc!r} of the step before it (one visit is "
                        "one stop)", f"{sf}.location", s, "location")
        steps.append(Step(str(loc), mean, sd))
    nxt = _distribution(doc.get("next"), f"{f}.next", [*names, END], "activity")
    return Activity(name, tuple(steps), nxt)
