"""Synthetic tracking data: routines, cleaning runs and an interrupted routine, at 15 Hz.

The benchmark (``bench/activity.py``) needs what the paper had from its Kinect: days of a
person's morning routine, people doing something else in the same kitchen (cleaning it), and
a routine that is interrupted. This module makes them in two stages, each with its own
random generator passed in.

**1. Stops.** A list of ``(location, dwell seconds)``, from the generator's own tables
(:data:`TRUE_ACTIVITIES`, :func:`morning_plan`), not read from the recogniser's model file.
They are not independent of it, though: an evaluation on these days is *partly circular*,
and :mod:`.foreign` is the generator that does not know the model. Exactly what is shared:

- **the same:** the ten activities' location sequences (10 of 10 equal the model file's);
  the first drink (coffee 0.6, water 0.4: the model's ``start``); a meal prepared, then
  eaten; after the meal a glass of water with 0.2, else clearing the table (the model's
  ``eat_*`` → ``drink_water`` 0.2, ``clean_table`` 0.8); clearing the table, then
  preparing for work, then the end (the model's 1.0 and 1.0); a skipped step with 0.05,
  as the model's ``skip``.
- **close:** the meal after the drink is uniform (1/3 each), where the model gives 0.3,
  0.3 and 0.25 (coffee) or 0.15 (water) and keeps a little for eating straight away or
  clearing the table; a reordered drink (0.15) makes the day begin with preparing the
  meal, which the model's ``start`` never does, and puts the drink after preparing (the
  model: 0.1, prepared meal → drink, then 0.15 drink → that meal) or after eating (the
  model has only the glass of water there, 0.2); the glass of water after the meal is
  always followed by clearing the table (the model: 0.1, the rest to a meal).
- **different:** the true mean dwell times (10 to 35 % off the model's, both ways); their
  spread (log-normal, 0.25, where the model assumes normal with its own sd); the
  misdetection rate (0.05, the model assumes 0.1); one skipped step per activity at most.

So such a day differs from the model's own samples in timing, and in order only where the
drink is reordered or a location misdetected.

- :data:`TRUE_ACTIVITIES` — the location sequences of the ten activities and their true
  mean dwell times.
- :func:`morning_plan` — a day's activities: a drink (coffee 60 %, water 40 %), one of the
  three breakfasts (prepare, then eat), a glass of water after it on one day in five, then
  clean the table and prepare for work.
- :class:`Noise` — what makes a day unlike the plain routine: with ``reorder`` (0.15) the
  drink comes later (after the meal is prepared, or after the meal); a step is skipped
  with ``skip`` (0.05; one at most in an activity of several steps, so an activity is never
  left out whole); a standing stop lands at another location, uniformly, with ``misdetect``
  (0.05: the person stood where the tracker places them elsewhere; a seated person at the
  table, inside its large region, is not misplaced); each dwell is its true mean times a
  log-normal factor of spread ``dwell_jitter`` (0.25). Consecutive stops at one location
  become one (the person just stays).
- :func:`cleaning_stops` — someone cleaning the kitchen (not in the routine model): from the
  sink around every surface in a random order, back to the sink to rinse the cloth after
  every two or three, wiping 40 to 150 s each.
- :func:`interrupted_stops` — a routine day up to the meal; the person sits down at the
  table and stays (four times the true time of the meal).

**2. Trajectories.** :func:`trajectory` turns stops into ``(t, x, y)`` samples at ``rate``
(15 Hz): the person walks in a straight line between standing points (a random point within
0.15 m of the location region's centre; 0.3 m at the table) at 0.8 to 1.3 m/s, and stands
for the dwell; every sample has Gaussian tracking jitter (σ 2 cm), and with probability
``dropout`` (0.2) a stop loses 0.2 to 0.8 s of samples (the tracker lost the person). The
run starts walking in from the door. :func:`events` makes SPEC §3 event lines of them.

Examples
--------
>>> import numpy as np
>>> rng = np.random.default_rng(3)
>>> stops = routine_stops(morning_plan(rng, Noise()), rng, Noise())
>>> stops[0][0] in ("cupboard", "fridge"), all(d > 0 for _, d in stops)
(True, True)
>>> samples = trajectory([("sink", 2.0)], {"sink": (4.3, 1.6), "door": (0.4, 0.5)},
...                      np.random.default_rng(0), Tracking(dropout=0.0))
>>> round(samples[1][0] - samples[0][0], 4)   # 15 Hz
0.0667
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["TRUE_ACTIVITIES", "Noise", "Tracking", "morning_plan", "routine_stops",
           "cleaning_stops", "interrupted_stops", "trajectory", "events", "write_events",
           "stand_points"]

TRUE_ACTIVITIES: Mapping[str, tuple[tuple[str, float], ...]] = {
    "prepare_drink": (("cupboard", 10.0), ("stove", 55.0)),
    "drink_water": (("cupboard", 5.0), ("sink", 15.0)),
    "prepare_cereals": (("cupboard", 9.0), ("fridge", 10.0), ("drawer", 4.0)),
    "eat_cereals": (("table", 210.0),),
    "prepare_curd_cheese": (("fridge", 12.0), ("drawer", 4.0), ("cupboard", 9.0)),
    "eat_curd_cheese": (("table", 230.0),),
    "prepare_bread": (("cupboard", 14.0), ("drawer", 5.0), ("fridge", 8.0)),
    "eat_bread": (("table", 260.0),),
    "clean_table": (("fridge", 6.0), ("sink", 25.0), ("table", 25.0)),
    "prepare_for_work": (("drawer", 5.0), ("door", 15.0)),
}
"""The generator's truth: each activity's locations (the model file's own sequences) and
true mean dwell times (s, not the model's)."""

_MEALS = ("cereals", "bread", "curd_cheese")
_SURFACES = ("table", "stove", "fridge", "cupboard", "drawer", "door")


@dataclass(frozen=True)
class Noise:
    """How a generated day departs from the plain routine (see the module docstring)."""

    reorder: float = 0.15
    skip: float = 0.05
    misdetect: float = 0.05
    dwell_jitter: float = 0.25


@dataclass(frozen=True)
class Tracking:
    """How stops become tracked positions (see the module docstring)."""

    rate: float = 15.0
    speed: tuple[float, float] = (0.8, 1.3)
    jitter: float = 0.02
    dropout: float = 0.2
    dropout_length: tuple[float, float] = (0.2, 0.8)
    spread: float = 0.15
    table_spread: float = 0.3


def morning_plan(rng: np.random.Generator, noise: Noise) -> list[str]:
    """A day's activities, in order, with the reordering noise applied."""
    drink = "prepare_drink" if rng.random() < 0.6 else "drink_water"
    meal = _MEALS[int(rng.integers(len(_MEALS)))]
    plan = [drink, f"prepare_{meal}", f"eat_{meal}"]
    if rng.random() < 0.2:
        plan.append("drink_water")
    plan += ["clean_table", "prepare_for_work"]
    if rng.random() < noise.reorder:  # the drink later: after preparing, or after the meal
        plan.insert(int(rng.integers(1, 3)), plan.pop(0))
    return plan


def _merge(stops: Iterable[tuple[str, float]]) -> list[tuple[str, float]]:
    out: list[tuple[str, float]] = []
    for loc, dwell in stops:
        if out and out[-1][0] == loc:
            out[-1] = (loc, out[-1][1] + dwell)
        else:
            out.append((loc, dwell))
    return out


def routine_stops(plan: Sequence[str], rng: np.random.Generator, noise: Noise
                  ) -> list[tuple[str, float]]:
    """The stops of the activities in ``plan``, with skips, misdetections and dwell jitter."""
    locations = sorted({loc for steps in TRUE_ACTIVITIES.values() for loc, _ in steps})
    stops = []
    for name in plan:
        steps = TRUE_ACTIVITIES[name]
        skipped = False
        for loc, mean in steps:
            if len(steps) > 1 and not skipped and rng.random() < noise.skip:
                skipped = True  # one step at most: an activity is never left out whole
                continue
            if loc != "table" and rng.random() < noise.misdetect:
                others = [x for x in locations if x != loc]
                loc = others[int(rng.integers(len(others)))]
            stops.append((loc, mean * float(rng.lognormal(0.0, noise.dwell_jitter))))
    return _merge(stops)


def cleaning_stops(rng: np.random.Generator) -> list[tuple[str, float]]:
    """Someone cleaning the kitchen: every surface in a random order, rinsing at the sink
    after every two or three, 40 to 150 s a surface."""
    stops = [("sink", float(rng.uniform(10.0, 25.0)))]
    surfaces = list(_SURFACES)
    rng.shuffle(surfaces)
    since_rinse, due = 0, int(rng.integers(2, 4))
    for s in surfaces:
        stops.append((s, float(rng.uniform(40.0, 150.0))))
        since_rinse += 1
        if since_rinse >= due:
            stops.append(("sink", float(rng.uniform(15.0, 40.0))))
            since_rinse, due = 0, int(rng.integers(2, 4))
    return _merge(stops)


def interrupted_stops(rng: np.random.Generator, noise: Noise) -> list[tuple[str, float]]:
    """A routine up to the meal, then the person sits at the table and stays (four times
    the true time of the meal)."""
    plan = morning_plan(rng, Noise(reorder=0.0, skip=0.0, misdetect=0.0,
                                   dwell_jitter=noise.dwell_jitter))
    eat = next(i for i, a in enumerate(plan) if a.startswith("eat_"))
    stops = routine_stops(plan[:eat], rng, Noise(0.0, 0.0, 0.0, noise.dwell_jitter))
    return _merge([*stops, ("table", 4.0 * TRUE_ACTIVITIES[plan[eat]][0][1])])


def stand_points(regions: Iterable[Any]) -> dict[str, tuple[float, float]]:
    """Each region's centre on the floor plan (region id → (x, y))."""
    return {r.id: (float(r.center[0]), float(r.center[1])) for r in regions}


def trajectory(stops: Sequence[tuple[str, float]], points: Mapping[str, tuple[float, float]],
               rng: np.random.Generator, tracking: Tracking, *, start: str = "door",
               t0: float = 0.0) -> list[tuple[float, float, float]]:
    """``(t, x, y)`` samples of a person walking from ``start`` through ``stops`` (see the
    module docstring); times are multiples of 1/rate from ``t0``."""
    dt = 1.0 / tracking.rate
    out: list[tuple[float, float, float]] = []
    x, y = points[start]
    k = 0

    def sample(px: float, py: float) -> None:
        nonlocal k
        out.append((t0 + k * dt, px + float(rng.normal(0.0, tracking.jitter)),
                    py + float(rng.normal(0.0, tracking.jitter))))
        k += 1

    for loc, dwell in stops:
        spread = tracking.table_spread if loc == "table" else tracking.spread
        cx, cy = points[loc]
        tx = cx + float(rng.uniform(-spread, spread))
        ty = cy + float(rng.uniform(-spread, spread))
        speed = float(rng.uniform(*tracking.speed))
        n_walk = max(1, math.ceil(math.hypot(tx - x, ty - y) / speed / dt))
        for i in range(1, n_walk + 1):
            f = i / n_walk
            sample(x + f * (tx - x), y + f * (ty - y))
        n_stay = max(1, round(dwell / dt))
        lost: tuple[int, int] | None = None
        if rng.random() < tracking.dropout and n_stay > 30:
            length = round(float(rng.uniform(*tracking.dropout_length)) / dt)
            begin = int(rng.integers(10, max(11, n_stay - length - 10)))
            lost = (begin, begin + length)
        for i in range(n_stay):
            if lost is not None and lost[0] <= i < lost[1]:
                k += 1  # the tracker lost the person: no sample
                continue
            sample(tx, ty)
        x, y = tx, ty
    return out


def events(samples: Iterable[tuple[float, float, float]], person: str = "person_1"
           ) -> Iterable[dict[str, Any]]:
    """SPEC §3 event lines (``agents``) for the samples."""
    for t, x, y in samples:
        yield {"t": round(t, 4), "agents": {person: {"position": [round(x, 4), round(y, 4),
                                                                  0.0]}}}


def write_events(path: str | Path, samples: Iterable[tuple[float, float, float]],
                 person: str = "person_1") -> Path:
    """Write the samples' event lines to ``path`` (JSON Lines) and return it."""
    path = Path(path)
    with path.open("w", encoding="utf-8") as f:
        for e in events(samples, person):
            f.write(json.dumps(e, separators=(",", ":")) + "\n")
    return path
