"""Benchmark of the ``human_activity`` source: the paper's section 4.2 on synthetic tracking.

The paper tracked a person's morning routine in a kitchen with a Kinect (its Table 1: the
average normality of each routine day, 0.80 on average) and people cleaning the kitchen, a
task the routine model does not contain (Table 2: 0.51 on average), and plotted normality
over time for a normal, an interrupted and a cleaning run (Figure 10). Here the tracking is
synthetic, from two generators of routine days, and the runs are replayed through the real
monitor on ``worlds/kitchen_morning.yaml`` with the model file
``worlds/morning_routine.activities.yaml``.

**Two evaluations of routine days**, reported side by side:

- ``routine`` (:mod:`kb_expect.sources.human_activity.generator`): *partly circular*. Its
  days follow the model file's own ten location sequences, its start probabilities
  (coffee 0.6, water 0.4) and most of its transitions (after a meal water 0.2, else
  clearing the table; then work; then the end); what the model does not know is the true
  dwell times (10 to 35 % off), their spread, a reordered drink (0.15) and the
  misdetection rate; the generator's docstring lists every shared and differing number.
  ``evaluations.routine.sequences_in_model`` is ``8 of 8`` (the three meals' one-step
  sequences are one), and its days are as predictable to the model as the model's own
  samples (``perplexity`` 1.9-2.3 over seeds 0-4, the samples' 2.1-3.1): this is the
  model's best case, an upper bound, not a test of it.
- ``foreign`` (:mod:`kb_expect.sources.human_activity.foreign`): another household's
  mornings, written not to know the model: other orders, steps and whole activities the
  model lacks, locations it has no name for (a dishwasher the tracker reads as the sink,
  a bin and a window where the source sees no location), a grammar of its own
  probabilities and gamma dwells. Only eating at the table is a sequence the model also
  has (``1 of 11``).

**Set beside the paper's Table 1: the foreign evaluation** (``table1`` in the JSON). The
paper's routine days were recorded from a person, not drawn from its model; of the two,
only the foreign days are not drawn from (a perturbation of) the model, so only they test
the recogniser on behaviour it was not written from. It is the harder test, not the same
one: the paper's model was written for the person it tracked, so its days lie somewhere
between our two sets, and neither of our figures reproduces Table 1. The routine figure
stays as the best case, and for the targets of issue 7 below.

**What each run is and what is measured:**

- 14 routine days (seed ``[seed, 0, day]``), 14 foreign days (``[seed, 4, day]``), 9
  cleaning runs (``[seed, 1, run]``) and one interrupted routine (``[seed, 2]``), each
  written as a SPEC §3 events file under ``--out`` and replayed through a real
  :class:`kb_expect.Monitor` with the ``human_activity`` source alone, as ``kb-expect
  replay --period 1`` does (every line fed, a validation every second of stream time, one
  more at the end; no history database).
- A run's *average normality* is the mean of the root's normality over its validations
  where it is known (before the second stop nothing can be judged).
- ``separation`` = the smallest routine day − the largest cleaning run; ``gap`` = the mean
  of the routine days − the mean of the cleaning runs; ``foreign_separation`` and
  ``foreign_gap`` the same for the foreign days. Targets (issue 7): separation > 0 and
  gap ≥ 0.2 in both modes, ``raw`` and ``pvalue``. They are met on the routine days only:
  they hold where the days follow the model's sequences, and do not where they do not.
- ``evaluations.<kind>.predictions`` (:func:`predictions`): the model's own forecasts,
  visit by visit, against the generated stops as the source would see them (each at the
  model location of its stand point, stops at no location left out, repeats merged): how
  often the most probable next location is right (``next_top1``), the mean probability
  given to the actual next location (``next_p``), the share of visits within the
  expected maximum dwell (``dwell_within``), the median relative error of the expected
  dwell (``dwell_error``) and the model's perplexity per visit. ``model_samples`` is the
  same on days sampled from the model itself (seed ``[seed, 5, day]``): the fully circular
  reference.
- ``interrupted``: from the moment the final visit to the table outlasts its expected
  maximum, the root's normality never rises and falls by ``drop`` to ``final``
  (``falls_steadily``: non-increasing, and lower at the end by at least 0.25).
- ``update_ms``: the source's per-stop update (:meth:`HumanActivitySource.visit`: the
  forward filter, P(activity), the next-location forecast and the expected dwell) on a
  random model of 10 activities × 10 steps over 10 locations (100 flattened states), the
  median over 2,000 stops. Target: ≤ 1 ms.
- A Figure-10-like plot, ``--out``/``figure10.png`` (matplotlib, extra ``plots``): the
  root's normality over time in ``pvalue`` mode for the median routine day, the median
  foreign day, the interrupted routine and the median cleaning run.

Where the figures do not hold: the tracking is synthetic (straight walks, Gaussian jitter,
dropouts), not a Kinect's; both generators were written by this project, the foreign one
with the model in view (to differ from it), so its distance from the model is designed,
not observed; the cleaning runs are one generator's idea of cleaning.

Run: ``python bench/activity.py [--out DIR] [--seed K] [--quick]``; prints one JSON line.
``--quick`` (CI) runs 3 routine days, 3 foreign days, 2 cleaning runs and 200 timed stops,
without the plot.

Measured (seed 0, 2 shared cores, ~45 s). Routine days: 0.850 on average in ``raw`` mode
(0.64-0.92) and 0.948 in ``pvalue`` (0.71-1.00); forecasts: next_top1 0.733, next_p 0.623,
dwell_within 0.933, perplexity 2.10. Foreign days (beside Table 1's 0.80): 0.536 in
``raw`` (0.40-0.69) and 0.620 in ``pvalue`` (0.45-0.82); next_top1 0.214, next_p 0.209,
dwell_within 0.700, perplexity 11.8. The model's own samples: next_top1 0.730, next_p
0.586, dwell_within 0.951, perplexity 2.42. Cleaning runs: 0.404 (0.32-0.51; the paper's
Table 2: 0.51) and 0.478 (0.35-0.61). Routine separation 0.129 (raw) and 0.097 (pvalue),
gap 0.447 and 0.470; foreign separation −0.114 and −0.166, gap 0.132 and 0.142: half the
foreign days (7 of 14, in both modes) score below the best cleaning run, the worst (0.400
raw) as low as the median cleaning run. Seeds 1-4, routine: separation 0.016-0.157, gap
0.39-0.47, in both modes; foreign: 0.43-0.52 in ``raw``, 0.51-0.58 in ``pvalue``,
separation −0.31 to −0.12, gap 0.01-0.12, perplexity 10.7-13.3 (the routine days'
1.9-2.3, the model's samples' 2.1-3.1). The interrupted routine falls without a rise
from 0.91 (raw) to 0.41 once the stay at the table outlasts its expected maximum (359 s).
``update_ms`` 0.015-0.023.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from kb_expect.io.bundled import bundled_file
from kb_expect.io.events import read_events
from kb_expect.io.world import load_world
from kb_expect.runtime.monitor import Monitor
from kb_expect.runtime.replay import validations
from kb_expect.sources.human_activity import (
    DEFAULT_MODEL,
    HumanActivityConfig,
    HumanActivitySource,
)
from kb_expect.sources.human_activity.foreign import (
    FOREIGN_ACTIVITIES,
    FOREIGN_POINTS,
    ForeignNoise,
    foreign_plan,
    foreign_stops,
)
from kb_expect.sources.human_activity.generator import (
    TRUE_ACTIVITIES,
    Noise,
    Tracking,
    cleaning_stops,
    interrupted_stops,
    morning_plan,
    routine_stops,
    stand_points,
    trajectory,
    write_events,
)
from kb_expect.sources.human_activity.hmm import FlatHMM, ForwardFilter
from kb_expect.sources.human_activity.locations import LocationMap
from kb_expect.sources.human_activity.model import Activity, ActivityModel, Step, load_model

WORLD = bundled_file("kitchen_morning.yaml")
MODES = ("raw", "pvalue")
PAPER_TABLE1 = 0.80
"""The paper's Table 1: the mean of the routine days' average normality."""
TABLE1_EVALUATION = "foreign"
"""The evaluation set beside Table 1 (see the module docstring)."""

Stops = list[tuple[str, float]]


def replay(events: Path, mode: str, period: float = 1.0
           ) -> tuple[list[tuple[float, float | None]], HumanActivitySource]:
    """Feed ``events`` through a monitor as ``kb-expect replay --period`` does
    (:func:`kb_expect.runtime.replay.validations`, without the history database); the root's
    normality at each validation, and the source."""
    scene = load_world(WORLD)
    source = HumanActivitySource(HumanActivityConfig(mode=mode))
    monitor = Monitor(scene, [source])
    monitor.expectations()
    with events.open(encoding="utf-8") as stream:
        out = [(snap.t, snap.normality) for snap in validations(
            monitor, read_events(stream, scene, file=events), period)]
    return out, source


def average(series: list[tuple[float, float | None]]) -> float:
    known = [n for _, n in series if n is not None]
    return float(np.mean(known)) if known else float("nan")


def make_runs(out: Path, seed: int, days: int, cleaners: int, foreign: int
              ) -> tuple[dict[str, list[Path]], dict[str, list[Stops]]]:
    """Write the runs' events files; the paths and the generated stops, by kind."""
    points = stand_points(load_world(WORLD).regions())
    tracking, noise = Tracking(), Noise()
    runs: dict[str, list[Path]] = {"routine": [], "foreign": [], "cleaning": [],
                                   "interrupted": []}
    stops: dict[str, list[Stops]] = {k: [] for k in runs}
    out.mkdir(parents=True, exist_ok=True)

    def add(kind: str, name: str, day: Stops, rng: np.random.Generator,
            where: Mapping[str, tuple[float, float]] = points) -> None:
        stops[kind].append(day)
        runs[kind].append(write_events(out / name, trajectory(day, where, rng, tracking)))

    for d in range(days):
        rng = np.random.default_rng([seed, 0, d])
        add("routine", f"routine_{d:02d}.jsonl", routine_stops(morning_plan(rng, noise), rng,
                                                               noise), rng)
    for c in range(cleaners):
        rng = np.random.default_rng([seed, 1, c])
        add("cleaning", f"cleaning_{c}.jsonl", cleaning_stops(rng), rng)
    rng = np.random.default_rng([seed, 2])
    add("interrupted", "interrupted.jsonl", interrupted_stops(rng, noise), rng)
    for d in range(foreign):
        rng = np.random.default_rng([seed, 4, d])
        add("foreign", f"foreign_{d:02d}.jsonl",
            foreign_stops(foreign_plan(rng), rng, ForeignNoise()), rng,
            {**points, **FOREIGN_POINTS})
    return runs, stops


def seen_visits(stops: Stops, where: Callable[[str], str | None]) -> Stops:
    """The visits the source would see in ``stops``: each stop at the model location of its
    stand point (``where``), stops at no location left out, consecutive visits to one
    location merged (their dwells added: the time spent there, not counting the walk)."""
    out: Stops = []
    for loc, dwell in stops:
        seen = where(loc)
        if seen is None:
            continue
        if out and out[-1][0] == seen:
            out[-1] = (seen, out[-1][1] + dwell)
        else:
            out.append((seen, dwell))
    return out


def stop_map(model: ActivityModel) -> Callable[[str], str | None]:
    """A generator's location name → the model location its stand point is at
    (:class:`LocationMap` over the kitchen's regions), or ``None``."""
    regions = load_world(WORLD).regions()
    where = LocationMap.from_regions(model.locations, regions)
    points = {**stand_points(regions), **FOREIGN_POINTS}
    return lambda loc: where(*points[loc])


def predictions(days: Sequence[Stops], model: ActivityModel,
                where: Callable[[str], str | None]) -> dict[str, Any]:
    """The model's forecasts against each day's own next visit and dwell, visit by visit
    (:meth:`HumanActivitySource.visit` on :func:`seen_visits`, a fresh source a day):

    - ``next_top1``: the share of visits after which the most probable next location
      (the forecast, the current location left out) is where the person went next;
    - ``next_p``: the mean probability the forecast gave the next location (the mean
      ``raw``-mode normality of ``next_location``);
    - ``dwell_within``: the share of visits no longer than the expected maximum (the
      ``dwell`` expectation met);
    - ``dwell_error``: the median of |dwell − expected dwell| / expected dwell;
    - ``perplexity``: exp(−log P(the visits' locations) / their number) under the model's
      filter, detection noise included: how many equally likely locations the model is
      choosing among at each visit, on average over the days' visits.
    """
    hmm = FlatHMM.from_model(model)
    index = {x: i for i, x in enumerate(model.locations)}
    n_next = hits = 0
    p_next: list[float] = []
    within = 0
    errors: list[float] = []
    log_p = 0.0
    for day in days:
        source = HumanActivitySource(model=hmm)
        likelihood = ForwardFilter(hmm)
        visits = seen_visits(day, where)
        t = 0.0
        for i, (loc, dwell) in enumerate(visits):
            belief = source.visit("person_1", loc, t)
            likelihood.update(index[loc])
            t += dwell
            within += dwell <= belief.expected_max
            errors.append(abs(dwell - belief.expected_dwell) / belief.expected_dwell)
            if i + 1 < len(visits):
                actual = visits[i + 1][0]
                forecast = belief.next_location
                n_next += 1
                hits += max(forecast, key=lambda x: forecast[x]) == actual
                p_next.append(forecast.get(actual, 0.0))
        log_p += likelihood.log_likelihood
    n = len(errors)
    return {"days": len(days), "visits": n,
            "next_top1": round(hits / n_next, 4) if n_next else None,
            "next_p": round(float(np.mean(p_next)), 4) if p_next else None,
            "dwell_within": round(within / n, 4) if n else None,
            "dwell_error": round(float(np.median(errors)), 4) if errors else None,
            "perplexity": round(math.exp(-log_p / n), 3) if n else None}


def model_samples(model: ActivityModel, seed: int, days: int) -> list[Stops]:
    """Days sampled from the model itself (:meth:`ActivityModel.sample`, seed
    ``[seed, 5, day]``): the reference a fully circular evaluation would use."""
    return [[(s.location, s.dwell) for s in model.sample(np.random.default_rng([seed, 5, d]))]
            for d in range(days)]


def sequences_in_model(activities: Mapping[str, Sequence[tuple[str, float]]],
                       model: ActivityModel) -> str:
    """How many of a generator's distinct activity location sequences are also a model
    activity's: ``"8 of 8"``."""
    ours = {tuple(x for x, _ in steps) for steps in activities.values()}
    theirs = {tuple(s.location for s in a.steps) for a in model.activities}
    return f"{len(ours & theirs)} of {len(ours)}"


def interrupted_check(series: list[tuple[float, float | None]],
                      source: HumanActivitySource) -> dict[str, Any]:
    belief = source.belief("person_1")
    assert belief is not None and belief.location == "table"
    exceeded = belief.since + belief.expected_max
    after = [n for t, n in series if t >= exceeded and n is not None]
    rises = sum(1 for a, b in zip(after, after[1:]) if b > a + 1e-12)
    drop = after[0] - after[-1] if after else 0.0
    return {"exceeded_at": round(exceeded, 2), "expected_max_s": round(belief.expected_max, 1),
            "at_exceeded": round(after[0], 4) if after else None,
            "final": round(after[-1], 4) if after else None, "drop": round(drop, 4),
            "rises": rises, "falls_steadily": bool(after) and rises == 0 and drop >= 0.25}


def random_model(rng: np.random.Generator, n_act: int = 10, n_steps: int = 10,
                 n_loc: int = 10) -> ActivityModel:
    """A random activity model of ``n_act`` activities × ``n_steps`` steps."""
    locs = tuple(f"loc{i}" for i in range(n_loc))
    acts = []
    names = [f"act{i}" for i in range(n_act)]
    for name in names:
        steps, prev = [], -1
        for _ in range(n_steps):
            k = int(rng.integers(n_loc - 1))
            k = k + 1 if k >= prev and prev >= 0 else k  # never the same location twice
            steps.append(Step(locs[k], float(rng.uniform(5, 60)), float(rng.uniform(1, 10))))
            prev = k
        p = rng.dirichlet(np.ones(n_act))
        acts.append(Activity(name, tuple(steps), dict(zip(names, p.tolist()))))
    start = rng.dirichlet(np.ones(n_act))
    return ActivityModel("random", locs, tuple(acts), dict(zip(names, start.tolist())),
                         0.9, 0.05)


def update_ms(stops: int, seed: int) -> float:
    rng = np.random.default_rng([seed, 3])
    model = random_model(rng)
    source = HumanActivitySource(model=model)
    sequence = [s.location for s in model.sample(rng, max_activities=stops)]
    while len(sequence) < stops:
        sequence += [s.location for s in model.sample(rng, max_activities=stops)]
    times = []
    for i, loc in enumerate(sequence[:stops]):
        t0 = time.perf_counter()
        source.visit("person_1", loc, float(i))
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e3


def plot(path: Path, curves: dict[str, list[tuple[float, float | None]]], mode: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4))
    for label, series in curves.items():
        ts = [t / 60 for t, n in series if n is not None]
        ns = [n for _, n in series if n is not None]
        ax.step(ts, ns, where="post", label=label)
    ax.set_xlabel("time (min)")
    ax.set_ylabel("normality")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(f"human activity: normality over time ({mode} mode)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def mode_figures(routine: list[float], foreign: list[float], cleaning: list[float]
                 ) -> dict[str, Any]:
    """One mode's figures from the runs' average normalities."""
    return {
        "routine": [round(x, 4) for x in routine],
        "foreign": [round(x, 4) for x in foreign],
        "cleaning": [round(x, 4) for x in cleaning],
        "routine_mean": round(float(np.mean(routine)), 4),
        "foreign_mean": round(float(np.mean(foreign)), 4),
        "cleaning_mean": round(float(np.mean(cleaning)), 4),
        "separation": round(min(routine) - max(cleaning), 4),
        "gap": round(float(np.mean(routine) - np.mean(cleaning)), 4),
        "foreign_separation": round(min(foreign) - max(cleaning), 4),
        "foreign_gap": round(float(np.mean(foreign) - np.mean(cleaning)), 4),
    }


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="/tmp/kb-expect-activity",
                        help="folder for the events files and the plot")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help="a CI smoke size")
    args = parser.parse_args(argv)
    out = Path(args.out)
    days, cleaners, stops = (3, 2, 200) if args.quick else (14, 9, 2000)
    runs, generated = make_runs(out / "runs", args.seed, days, cleaners, days)
    result: dict[str, Any] = {"days": days, "foreign_days": days, "cleaning_runs": cleaners}
    figure: dict[str, list[tuple[float, float | None]]] = {}
    for mode in MODES:
        series = {k: [replay(p, mode)[0] for p in runs[k]]
                  for k in ("routine", "foreign", "cleaning")}
        means = {k: [average(x) for x in v] for k, v in series.items()}
        interrupted, source = replay(runs["interrupted"][0], mode)
        result[mode] = {**mode_figures(means["routine"], means["foreign"], means["cleaning"]),
                        "interrupted": interrupted_check(interrupted, source)}
        if mode == "pvalue":  # the figure: the median run of each kind
            day, other, run = (int(np.argsort(means[k])[len(means[k]) // 2])
                               for k in ("routine", "foreign", "cleaning"))
            figure = {f"routine (day {day}, the median)": series["routine"][day],
                      f"foreign routine (day {other}, the median)": series["foreign"][other],
                      "interrupted": interrupted,
                      f"cleaning (run {run}, the median)": series["cleaning"][run]}
    result["separation"] = min(result[m]["separation"] for m in MODES)
    model = load_model(DEFAULT_MODEL)
    where = stop_map(model)
    result["evaluations"] = {
        kind: {mode: result[mode][f"{kind}_mean"] for mode in MODES}
        | {"sequences_in_model": sequences_in_model(table, model),
           "predictions": predictions(generated[kind], model, where)}
        for kind, table in (("routine", TRUE_ACTIVITIES), ("foreign", FOREIGN_ACTIVITIES))}
    result["evaluations"]["model_samples"] = {
        "predictions": predictions(model_samples(model, args.seed, days), model, where)}
    result["table1"] = {"paper": PAPER_TABLE1, "evaluation": TABLE1_EVALUATION,
                        **{mode: result[mode][f"{TABLE1_EVALUATION}_mean"] for mode in MODES}}
    result["update_ms"] = round(update_ms(stops, args.seed), 4)
    if not args.quick:
        plot(out / "figure10.png", figure, "pvalue")
        result["plot"] = str(out / "figure10.png")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
