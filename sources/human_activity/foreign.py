"""A second routine generator that does not know the routine model: another household's
mornings.

:mod:`.generator` builds its routine days from the model file's own ten location sequences
and most of its probabilities (its docstring says exactly which), so an evaluation on them
measures the recogniser on its own assumptions. This module is written to share none of
that. Its days have the same broad purpose (a hot drink, a breakfast, tidying, leaving the
house) but are made by a different grammar, from different steps, with different
probabilities and dwell distributions. Nothing here reads the model file.

**Activities** (:data:`FOREIGN_ACTIVITIES`, the location and mean dwell of each step):

- Other orders: tea begins at the sink (the kettle), then the stove, then the cupboard (the
  model's drink: cupboard, stove); muesli is fridge, cupboard, drawer (no model activity
  has that order); tidying goes table, sink, dishwasher, fridge (the model: fridge, sink,
  table); leaving takes the lunch from the fridge, not the keys from the drawer.
- Steps the model does not have: toast on the stove (100 s) and fried eggs (200 s);
  milk fetched again from the fridge in the middle of the muesli; whole activities the
  model lacks (emptying the dishwasher, watering the plants, taking out the rubbish, which
  goes to the door in the middle of the morning).
- Locations the model does not have, with stand points of their own
  (:data:`FOREIGN_POINTS`): the ``dishwasher`` right of the sink, within 0.5 m of the
  sink's region, so the tracker sees it as the sink; the ``bin`` and the ``window`` (the
  plants), more than 0.5 m from every region, so the source sees no location there and
  ignores the stop.

Only one location sequence is also a model activity's: eating toast or eggs is one stop
at the table, as the model's three meals are.

**The day** (:func:`foreign_plan`, probabilities of its own): first, the dishwasher
emptied (0.25) or the plants watered (0.15) or neither; then breakfast, skipped on one day
in ten, else toast 0.45, muesli 0.35 or eggs 0.2; the tea before preparing it (0.5),
between preparing and eating (0.3) or after eating (0.2); the table tidied after the
meal (0.7); the rubbish taken out (0.3); then leaving.

**Noise** (:class:`ForeignNoise`): each dwell is drawn from a gamma distribution with the
step's mean and shape ``dwell_shape`` (4: a coefficient of variation of 0.5; the model
assumes normal dwells with an sd of about a third of the mean), cut at 1 s; a standing
stop is placed at another of :data:`SEEN_PLACES`, uniformly, with ``misdetect`` (0.05, as
in :mod:`.generator`: it is the tracker's, not the household's). No step is skipped.
Consecutive stops at one location become one.

The stops become 15 Hz trajectories with :func:`.generator.trajectory`, given the world's
stand points together with :data:`FOREIGN_POINTS`.

Examples
--------
>>> import numpy as np
>>> rng = np.random.default_rng(5)
>>> plan = foreign_plan(rng)
>>> plan[-1]
'leave'
>>> stops = foreign_stops(plan, rng, ForeignNoise())
>>> all(d > 0 for _, d in stops), stops[-1][0]
(True, 'door')
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .generator import _merge

__all__ = ["FOREIGN_ACTIVITIES", "FOREIGN_POINTS", "SEEN_PLACES", "ForeignNoise",
           "foreign_plan", "foreign_stops"]

FOREIGN_ACTIVITIES: Mapping[str, tuple[tuple[str, float], ...]] = {
    "make_tea": (("sink", 15.0), ("stove", 80.0), ("cupboard", 10.0)),
    "empty_dishwasher": (("dishwasher", 60.0), ("cupboard", 25.0), ("drawer", 15.0)),
    "water_plants": (("sink", 12.0), ("window", 45.0)),
    "prepare_toast": (("cupboard", 12.0), ("stove", 100.0), ("fridge", 8.0), ("drawer", 5.0)),
    "prepare_muesli": (("fridge", 10.0), ("cupboard", 10.0), ("drawer", 4.0)),
    "prepare_eggs": (("fridge", 8.0), ("stove", 200.0), ("cupboard", 6.0)),
    "eat_toast": (("table", 170.0),),
    "eat_muesli": (("table", 250.0), ("fridge", 8.0), ("table", 150.0)),
    "eat_eggs": (("table", 280.0),),
    "tidy_up": (("table", 20.0), ("sink", 45.0), ("dishwasher", 25.0), ("fridge", 6.0)),
    "take_out_rubbish": (("bin", 15.0), ("door", 40.0)),
    "leave": (("fridge", 5.0), ("door", 15.0)),
}
"""The other household's activities: each step's location and mean dwell (s)."""

SEEN_PLACES: tuple[str, ...] = ("cupboard", "door", "drawer", "fridge", "sink", "stove",
                                "table")
"""The places ``worlds/kitchen_morning.yaml`` has a region for: where a misdetected stop
is placed."""

FOREIGN_POINTS: Mapping[str, tuple[float, float]] = {
    "dishwasher": (4.95, 1.6),  # 0.25 m right of the sink's region: seen as the sink
    "bin": (3.7, 0.25),         # 0.83 m from the table's region: no location
    "window": (0.2, 2.0),       # 0.9 m from the fridge's, 1.1 m from the door's: none
}
"""Stand points (x, y) of the locations the kitchen world has no region for. The
trajectory stands within 0.15 m of them, which keeps the dishwasher within 0.5 m of the
sink's region (0.1 to 0.4 m) and the bin and the window farther than 0.5 m from every
region (0.63 and 0.75 m at the least)."""

_MEALS = ("toast", "muesli", "eggs")


@dataclass(frozen=True)
class ForeignNoise:
    """How the other household's stops vary (see the module docstring)."""

    misdetect: float = 0.05
    dwell_shape: float = 4.0


def _pick(rng: np.random.Generator, options: Sequence[str], p: Sequence[float]) -> str:
    return options[int(rng.choice(len(options), p=np.asarray(p, float)))]


def foreign_plan(rng: np.random.Generator) -> list[str]:
    """One morning's activities in order (the grammar of the module docstring)."""
    plan: list[str] = []
    u = rng.random()
    if u < 0.25:
        plan.append("empty_dishwasher")
    elif u < 0.40:
        plan.append("water_plants")
    if rng.random() < 0.1:  # no breakfast: only the tea
        plan.append("make_tea")
    else:
        meal = _pick(rng, _MEALS, (0.45, 0.35, 0.2))
        breakfast = [f"prepare_{meal}", f"eat_{meal}"]
        breakfast.insert(int(rng.choice(3, p=[0.5, 0.3, 0.2])), "make_tea")
        plan += breakfast
        if rng.random() < 0.7:
            plan.append("tidy_up")
    if rng.random() < 0.3:
        plan.append("take_out_rubbish")
    plan.append("leave")
    return plan


def foreign_stops(plan: Sequence[str], rng: np.random.Generator, noise: ForeignNoise
                  ) -> list[tuple[str, float]]:
    """The stops ``(location, dwell s)`` of the activities in ``plan``: gamma dwells (cut
    at 1 s, so the tracker can see every stop), misdetections among :data:`SEEN_PLACES`
    (never at the table, where a seated person stays inside its large region),
    consecutive stops at one location merged."""
    stops = []
    for name in plan:
        for loc, mean in FOREIGN_ACTIVITIES[name]:
            if loc in SEEN_PLACES and loc != "table" and rng.random() < noise.misdetect:
                others = [x for x in SEEN_PLACES if x != loc]
                loc = others[int(rng.integers(len(others)))]
            k = noise.dwell_shape
            stops.append((loc, max(1.0, float(rng.gamma(k, mean / k)))))
    return _merge(stops)
