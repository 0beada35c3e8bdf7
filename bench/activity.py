"""Benchmark of the ``human_activity`` source: the paper's section 4.2 on synthetic tracking.

The paper tracked a person's morning routine in a kitchen with a Kinect (its Table 1: the
average normality of each routine day, 0.80 on average) and people cleaning the kitchen, a
task the routine model does not contain (Table 2: 0.51 on average), and plotted normality
over time for a normal, an interrupted and a cleaning run (Figure 10). Here the tracking is
synthetic (:mod:`kb_expect.sources.human_activity.generator`: the generator's own true
routine and noise, not the recogniser's model file, turned into 15 Hz trajectories):

- 14 routine days (seed ``[seed, 0, day]``), 9 cleaning runs (``[seed, 1, run]``) and one
  interrupted routine (``[seed, 2]``), each written as a SPEC §3 events file under
  ``--out`` and replayed through a real :class:`kb_expect.Monitor` on
  ``worlds/kitchen_morning.yaml`` with the ``human_activity`` source alone, as
  ``kb-expect replay --period 1`` does (every line fed, a validation every second of
  stream time, one more at the end; no history database).
- A run's *average normality* is the mean of the root's normality over its validations
  where it is known (before the second stop nothing can be judged).
- ``separation`` = the smallest routine day − the largest cleaning run; ``gap`` = the mean
  of the routine days − the mean of the cleaning runs. Targets (issue 7): separation > 0 and
  gap ≥ 0.2 in both modes, ``raw`` and ``pvalue``.
- ``interrupted``: from the moment the final visit to the table outlasts its expected
  maximum, the root's normality never rises and falls by ``drop`` to ``final``
  (``falls_steadily``: non-increasing, and lower at the end by at least 0.25).
- ``update_ms``: the source's per-stop update (:meth:`HumanActivitySource.visit`: the
  forward filter, P(activity), the next-location forecast and the expected dwell) on a
  random model of 10 activities × 10 steps over 10 locations (100 flattened states), the
  median over 2,000 stops. Target: ≤ 1 ms.
- A Figure-10-like plot, ``--out``/``figure10.png`` (matplotlib, extra ``plots``): the
  root's normality over time in ``pvalue`` mode for the median routine day, the
  interrupted routine and the median cleaning run.

Run: ``python bench/activity.py [--out DIR] [--seed K] [--quick]``; prints one JSON line.
``--quick`` (CI) runs 3 days, 2 cleaning runs and 200 timed stops, without the plot.

Measured (seed 0, 2 shared cores, ~15 s): routine days 0.850 on average in ``raw`` mode
(0.64-0.92; the paper: 0.80) and 0.948 in ``pvalue`` (0.71-1.00); cleaning runs 0.404
(0.32-0.51; the paper: 0.51) and 0.478 (0.35-0.61); separation 0.129 and 0.097, gap 0.447
and 0.470. Seeds 1-4: separation 0.016-0.157, gap 0.39-0.47, in both modes. The
interrupted routine falls without a rise from 0.91 (raw) to 0.41 once the stay at the
table outlasts its expected maximum (359 s). ``update_ms`` 0.015-0.023.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np

from kb_expect.events import read_events
from kb_expect.monitor import Monitor
from kb_expect.replay import validations
from kb_expect.sources.human_activity import HumanActivityConfig, HumanActivitySource
from kb_expect.sources.human_activity.generator import (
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
from kb_expect.sources.human_activity.model import Activity, ActivityModel, Step
from kb_expect.world import PROJECT_WORLDS, load_world

WORLD = PROJECT_WORLDS / "kitchen_morning.yaml"
MODES = ("raw", "pvalue")


def replay(events: Path, mode: str, period: float = 1.0
           ) -> tuple[list[tuple[float, float | None]], HumanActivitySource]:
    """Feed ``events`` through a monitor as ``kb-expect replay --period`` does
    (:func:`kb_expect.replay.validations`, without the history database); the root's
    normality at each validation, and the source."""
    scene = load_world(WORLD)
    source = HumanActivitySource(HumanActivityConfig(mode=mode))
    monitor = Monitor(scene, [source])
    monitor.expectations()
    with events.open(encoding="utf-8") as stream:
        out = [(snap.t, snap.normality) for snap in validations(
            monitor, read_events(stream, scene, file=events, apply=False), period)]
    return out, source


def average(series: list[tuple[float, float | None]]) -> float:
    known = [n for _, n in series if n is not None]
    return float(np.mean(known)) if known else float("nan")


def make_runs(out: Path, seed: int, days: int, cleaners: int) -> dict[str, list[Path]]:
    """Write the runs' events files; the paths by kind."""
    points = stand_points(load_world(WORLD).regions())
    tracking, noise = Tracking(), Noise()
    runs: dict[str, list[Path]] = {"routine": [], "cleaning": [], "interrupted": []}
    out.mkdir(parents=True, exist_ok=True)
    for d in range(days):
        rng = np.random.default_rng([seed, 0, d])
        stops = routine_stops(morning_plan(rng, noise), rng, noise)
        runs["routine"].append(write_events(out / f"routine_{d:02d}.jsonl",
                                            trajectory(stops, points, rng, tracking)))
    for c in range(cleaners):
        rng = np.random.default_rng([seed, 1, c])
        runs["cleaning"].append(write_events(out / f"cleaning_{c}.jsonl",
                                             trajectory(cleaning_stops(rng), points, rng,
                                                        tracking)))
    rng = np.random.default_rng([seed, 2])
    runs["interrupted"].append(write_events(out / "interrupted.jsonl", trajectory(
        interrupted_stops(rng, noise), points, rng, tracking)))
    return runs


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="/tmp/kb-expect-activity",
                        help="folder for the events files and the plot")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help="a CI smoke size")
    args = parser.parse_args()
    out = Path(args.out)
    days, cleaners, stops = (3, 2, 200) if args.quick else (14, 9, 2000)
    runs = make_runs(out / "runs", args.seed, days, cleaners)
    result: dict[str, Any] = {"days": days, "cleaning_runs": cleaners}
    figure: dict[str, list[tuple[float, float | None]]] = {}
    for mode in MODES:
        routine_series = [replay(p, mode)[0] for p in runs["routine"]]
        cleaning_series = [replay(p, mode)[0] for p in runs["cleaning"]]
        routine = [average(x) for x in routine_series]
        cleaning = [average(x) for x in cleaning_series]
        series, source = replay(runs["interrupted"][0], mode)
        result[mode] = {
            "routine": [round(x, 4) for x in routine],
            "cleaning": [round(x, 4) for x in cleaning],
            "routine_mean": round(float(np.mean(routine)), 4),
            "cleaning_mean": round(float(np.mean(cleaning)), 4),
            "separation": round(min(routine) - max(cleaning), 4),
            "gap": round(float(np.mean(routine) - np.mean(cleaning)), 4),
            "interrupted": interrupted_check(series, source),
        }
        if mode == "pvalue":  # the figure: the median routine day and cleaning run
            day = int(np.argsort(routine)[len(routine) // 2])
            run = int(np.argsort(cleaning)[len(cleaning) // 2])
            figure = {f"normal (day {day}, the median)": routine_series[day],
                      "interrupted": series,
                      f"cleaning (run {run}, the median)": cleaning_series[run]}
    result["separation"] = min(result[m]["separation"] for m in MODES)
    result["update_ms"] = round(update_ms(stops, args.seed), 4)
    if not args.quick:
        plot(out / "figure10.png", figure, "pvalue")
        result["plot"] = str(out / "figure10.png")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
