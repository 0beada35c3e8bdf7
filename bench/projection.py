"""Benchmark of the ``projection`` source: its cost against one plain rollout, the parallel
speed-up, and its accuracy on the labelled block stacks.

Prints one JSON object with

``cost``
    For three kinds of scene, the CPU time of one projection divided by that of one plain
    PyBullet rollout of the same scene, both in this process, in the same run:

    * ``rest``: a 1.6 m × 1.0 m table with 20 objects resting on it (cups, plates, tall
      and cubic boxes, two cubes on cubes): nothing moves;
    * ``fall``: the same table with one more cup whose bottom is 30 cm above the table
      top: it falls, bounces and settles, the other 20 stay;
    * ``topple``: three 10 cm cubes on the floor, each 4.5 cm beside the one below: the
      top two topple.

    *The projection* is :func:`~kb_expect.sources.projection.rollout.project_scene` at the
    source's defaults (``ProjectionConfig()``: at most 16 samples over 2 s, 1/480 s, 35
    solver iterations, pose noise; sequential sampling, per-body settling, copies), which
    is what ``kb-expect project WORLD`` does for each world in its worker, less reading the
    file and starting the process: building the PyBullet world(s), every rollout and the
    summary are timed. *The plain rollout* is a fresh PyBullet DIRECT world with the same
    bodies at PyBullet's defaults (1/240 s, 50 solver iterations), built and stepped for
    the full 2 s (480 steps, no early stop) and disconnected. Neither includes loading the
    world file or importing PyBullet. Each is timed with ``time.process_time`` (CPU time,
    so other work on the machine does not count, the cache and scheduler effects of it
    do), ``--repeat`` times interleaved; the ratio is that of the medians. ``before`` is
    the same ratio for the rules this replaced, run in the same code: 16 samples always,
    one world per sample, a sample ending only once all of its bodies rest together,
    PyBullet's solver residual (``min_samples=16, copies=1, settle="scene",
    solver_residual=1e-7``); it is close to the code before issue 13, not the same (fixed
    bodies sleep). Targets: ≤ 2 at rest, ≤ 3 where something falls or topples.

    **Where the figure does not hold.** The cost of a projection is that of the motion it
    has to simulate, the plain rollout's that of 480 steps whatever happens. So the ratio
    grows (up to about 16 × 2 × 0.75 ≈ 24: 16 samples of twice the steps, each about
    three quarters of a default step's price) for scenes in which bodies keep moving
    through the whole horizon (something rolling or sliding for 2 s, a long chain
    reaction), for scenes near a decision (a body whose ``p_moved`` is neither near 0 nor
    near 1 needs all 16 samples), and for large scenes of cylinders (PyBullet builds each
    cylinder as a convex hull, about 0.5 ms a body, and copies of small scenes multiply
    that). The three scenes here settle within about 0.7 s. Wall time on a busy machine is
    larger than the CPU time, for both sides.
``jobs2_speedup``
    The wall time of ``kb-expect project`` on stacks (``--jobs-stacks`` of each class;
    100) with ``--jobs 1`` divided by that with ``--jobs 2`` (the same lines are checked to
    come out). Both run in worker processes (``--jobs 1`` in one). Target ≥ 1.7. It
    depends on the machine being otherwise idle: the one-minute load average before and
    after, the CPU time of both runs (their ratio is the cost of the parallelism) and the
    cores each run got (CPU time / wall time) are printed beside it.
``stacks_agreement``
    The agreement with the upstream labels over the first ``--per-class`` (300) stacks of
    each class, per class, with the confusion matrix (rows: label, columns: projection).
    The stacks are projected with the upstream criterion: a box *moved* when it went more
    than 0.1 m (squared displacement > 0.01 m²), its turn not counted, over 500 steps of
    1/240 s (2.0833 s), and a stack is *unstable* when ``p_any_moved`` ≥ 0.5. The labels
    come from one noise-free simulation, so the noise is off and one sample is enough; the
    engine settings are the source's (1/480 s, 35 iterations, per-body settling). Target:
    ≥ 98 % in each class. A stack the projection refuses (its boxes start deep inside one
    another) is counted under ``refused``, not in the agreement. The figure is that of the
    engine settings on tall box stacks; it says nothing of the noise or of the sampling
    (one sample, no noise: sequential sampling never starts), nor of other shapes.
``stacks_sequential``
    With the source's default noise and up to 16 samples, the first ``--sequential-stacks``
    (40) stacks of each class projected twice: with sequential sampling (the default) and
    with all 16 samples always. Per class: how often the two verdicts agree, each one's
    agreement with the labels (the labels are noise-free, so a stack near the edge may
    honestly differ) and the mean ``samples_used``. Forty stacks a class show a
    disagreement of a few per cent at best; the stopping rule's own bound is tested in
    ``tests/sources/projection/test_sequential.py``.

Run: ``python bench/projection.py [--data DIR] [--per-class N] [--repeat R]`` (several
minutes on two idle cores); ``python bench/projection.py --quick`` is the smoke run (10
stacks a class, 2 for the sequential comparison, no speed-up, three repeats; under half a
minute on an idle machine).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

BENCH = Path(__file__).resolve().parent
sys.path.insert(0, str(BENCH))

from stacks_worlds import write_worlds  # noqa: E402

from kb_expect.errors import InputError  # noqa: E402
from kb_expect.io.world import load_world  # noqa: E402
from kb_expect.scene.graph import Entity  # noqa: E402
from kb_expect.sources.projection import ProjectionConfig  # noqa: E402
from kb_expect.sources.projection.rollout import Projection, project_scene  # noqa: E402
from kb_expect.sources.projection.world import BulletWorld, load_pybullet  # noqa: E402
from kb_expect.testing import shared_data  # noqa: E402

STACK_OPTIONS = ["--samples", "1", "--position-noise", "0", "--yaw-noise", "0",
                 "--moved-distance", "0.1", "--moved-angle", "180",
                 "--horizon", str(500 / 240)]
SPEEDUP_OPTIONS = ["--samples", "4"]
TARGETS = {"rest": 2.0, "fall": 3.0, "topple": 3.0}
BEFORE = {"min_samples": 16, "copies": 1, "settle": "scene", "solver_residual": 1e-7}
"""The rules the defaults replaced: 16 samples always, one world per sample, a sample
ending only once all of its bodies rest together, PyBullet's solver residual."""
HORIZON = 2.0
T = TypeVar("T")
DEFAULT_STEPS = 480  # 2 s at PyBullet's default 1/240 s


def _write(folder: Path, name: str, entities: list[dict[str, Any]]) -> Path:
    path = folder / f"{name}.json"
    path.write_text(json.dumps({"format": "kb-expect/world@1", "name": name,
                                "entities": entities}), encoding="utf-8")
    return path


def tabletop_entities() -> list[dict[str, Any]]:
    """A table with 20 objects resting on it: cups, plates, tall and cubic boxes, and two
    small stacks (a cube on a cube)."""
    entities: list[dict[str, Any]] = [
        {"id": "table", "type": "Table", "pose": {"position": [0.0, 0.0, 0.725]},
         "shape": {"box": {"size": [1.6, 1.0, 0.05]}}, "mass": 0}]
    top = 0.75
    kinds = [({"cylinder": {"radius": 0.04, "height": 0.1}}, 0.1, 0.2, "Cup"),
             ({"cylinder": {"radius": 0.1, "height": 0.02}}, 0.02, 0.4, "Plate"),
             ({"box": {"size": [0.08, 0.06, 0.2]}}, 0.2, 0.5, "Box"),
             ({"box": {"size": [0.1, 0.1, 0.1]}}, 0.1, 0.3, "Box")]
    k = 0
    for i in range(5):
        for j in range(4):
            if k >= 18:
                break
            shape, h, m, type_ = kinds[k % 4]
            x, y = -0.6 + 0.3 * i, -0.36 + 0.24 * j
            entities.append({"id": f"obj_{k:02d}", "type": type_,
                             "pose": {"position": [x, y, top + h / 2]}, "shape": shape,
                             "mass": m, "friction": 0.5})
            k += 1
    for base in ("obj_03", "obj_07"):  # a cube on two of the cubes
        below = next(e for e in entities if e["id"] == base)
        x, y, z = below["pose"]["position"]
        entities.append({"id": f"{base}_top", "type": "Box",
                         "pose": {"position": [x, y, z + 0.1]},
                         "shape": {"box": {"size": [0.1, 0.1, 0.1]}}, "mass": 0.3,
                         "friction": 0.5})
    return entities


def tabletop_world(folder: Path) -> Path:
    """The table of :func:`tabletop_entities` as a world file (``rest``)."""
    return _write(folder, "tabletop", tabletop_entities())


def falling_cup_world(folder: Path) -> Path:
    """The same table and one more cup, its bottom 30 cm above the table top at a free
    place (``fall``)."""
    cup = {"id": "cup_falling", "type": "Cup", "pose": {"position": [0.6, 0.36, 1.10]},
           "shape": {"cylinder": {"radius": 0.04, "height": 0.1}}, "mass": 0.2,
           "friction": 0.5}
    return _write(folder, "falling_cup", [*tabletop_entities(), cup])


def toppling_tower_world(folder: Path) -> Path:
    """Three 10 cm cubes on the floor, each 4.5 cm beside the one below: past the critical
    offset of 1/30 m, so the top two topple (``topple``)."""
    boxes = [{"id": f"box_{i}", "type": "Box",
              "pose": {"position": [0.045 * i, 0.0, 0.05 + 0.1 * i]},
              "shape": {"box": {"size": [0.1, 0.1, 0.1]}}, "mass": 0.2, "friction": 0.5}
             for i in range(3)]
    return _write(folder, "toppling_tower", boxes)


def default_rollout(entities: Sequence[Entity]) -> None:
    """One plain PyBullet rollout: a fresh DIRECT world of the same bodies at PyBullet's
    defaults (1/240 s, 50 solver iterations), stepped for the whole horizon, closed."""
    with BulletWorld(entities, time_step=1 / 240, solver_iterations=50,
                     overlap_fraction=None) as world:
        for _ in range(DEFAULT_STEPS):
            world.step()


def _cpu(fn: Callable[..., T], *args: Any) -> tuple[float, T]:
    """The CPU time of ``fn(*args)`` in this process, and what it returned."""
    t0 = time.process_time()
    out = fn(*args)
    return time.process_time() - t0, out


def time_scenes(paths: dict[str, Path], repeat: int) -> dict[str, dict[str, Any]]:
    """Per scene: the median CPU times of the projection (defaults and ``BEFORE``) and of
    the plain rollout, interleaved ``repeat`` times, and their ratios."""
    load_pybullet()
    scenes = {name: load_world(path).entities() for name, path in paths.items()}
    configs = {"after": ProjectionConfig(horizon=HORIZON),
               "before": ProjectionConfig(horizon=HORIZON, **BEFORE)}
    times: dict[str, dict[str, list[float]]] = {
        name: {"baseline": [], "after": [], "before": []} for name in scenes}
    results: dict[str, Projection] = {}
    for entities in scenes.values():  # warm-up: first calls pay for imports
        default_rollout(entities)
        project_scene(entities, configs["after"])
    for _ in range(repeat):
        for name, entities in scenes.items():
            times[name]["baseline"].append(_cpu(default_rollout, entities)[0])
            for kind, config in configs.items():
                elapsed, projection = _cpu(project_scene, entities, config)
                times[name][kind].append(elapsed)
                results[f"{name}/{kind}"] = projection
    out = {}
    for name, t in times.items():
        base = statistics.median(t["baseline"])
        after, before = results[f"{name}/after"], results[f"{name}/before"]
        out[name] = {
            "ratio": round(statistics.median(t["after"]) / base, 3),
            "before_ratio": round(statistics.median(t["before"]) / base, 3),
            "target": TARGETS[name],
            "projection_cpu_s": round(statistics.median(t["after"]), 4),
            "before_cpu_s": round(statistics.median(t["before"]), 4),
            "default_rollout_cpu_s": round(base, 4),
            "samples_used": after.samples_used, "steps": after.steps,
            "before_steps": before.steps, "p_any_moved": after.p_any_moved,
            "before_p_any_moved": before.p_any_moved,
            "p_moved_nonzero": {k: v for k, v in after.p_moved.items() if v},
            "runs": {k: [round(x, 4) for x in v] for k, v in t.items()}}
    return out


def run_project(files: list[Path], options: list[str], jobs: int
                ) -> tuple[float, list[str], float]:
    """Run ``kb-expect project`` on ``files``; (wall time, output lines, CPU time of the
    command and its workers). Status 2 (a world refused) is fine; its line says why."""
    command = [sys.executable, "-m", "kb_expect", "project", *map(str, files), *options,
               "--jobs", str(jobs), "--format", "json"]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(command, capture_output=True, text=True, check=False)
    elapsed = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode not in (0, 2) or not proc.stdout:
        raise SystemExit(f"kb-expect project failed ({proc.returncode}): {proc.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return elapsed, proc.stdout.splitlines(), cpu


def agreement(lines: list[str], labels: list[str]) -> dict[str, Any]:
    """Per-class agreement and the confusion matrix of 'p_any_moved ≥ 0.5' vs the labels.
    A stack the projection refuses (two boxes that start deep inside one another: one of
    the first 300 stable ones) is counted apart, not as agreeing."""
    matrix = {"stable": {"stable": 0, "unstable": 0}, "unstable": {"stable": 0, "unstable": 0}}
    refused = {"stable": 0, "unstable": 0}
    threshold = ProjectionConfig().expect_move_at
    for line, label in zip(lines, labels, strict=True):
        result = json.loads(line)
        if "error" in result:
            refused[label] += 1
            continue
        judged = "unstable" if result["p_any_moved"] >= threshold else "stable"
        matrix[label][judged] += 1
    return {"stable": round(matrix["stable"]["stable"] / max(1, sum(matrix["stable"].values())),
                            4),
            "unstable": round(matrix["unstable"]["unstable"]
                              / max(1, sum(matrix["unstable"].values())), 4),
            "stacks_per_class": labels.count("stable"), "refused": refused,
            "confusion": {f"label_{k}": {f"judged_{j}": n for j, n in v.items()}
                          for k, v in matrix.items()}}


def speedup(files: list[Path]) -> dict[str, Any]:
    """``kb-expect project`` on ``files`` with ``--jobs 1`` and ``--jobs 2`` (see the module
    docstring)."""
    load_before = os.getloadavg()[0]
    t1, out1, cpu1 = run_project(files, SPEEDUP_OPTIONS, jobs=1)
    t2, out2, cpu2 = run_project(files, SPEEDUP_OPTIONS, jobs=2)
    if out1 != out2:
        raise SystemExit("--jobs 1 and --jobs 2 printed different lines")
    return {"speedup": round(t1 / t2, 3), "stacks": len(files), "options": SPEEDUP_OPTIONS,
            "jobs1_s": round(t1, 2), "jobs2_s": round(t2, 2),
            "cpu_s": [round(cpu1, 2), round(cpu2, 2)],
            "cores_used": [round(cpu1 / t1, 2), round(cpu2 / t2, 2)],
            "load_average_1min": [round(load_before, 2), round(os.getloadavg()[0], 2)]}


def sequential_on_stacks(written: list[tuple[Path, str]], per_class: int
                         ) -> dict[str, dict[str, float]]:
    """Sequential against fixed sampling on the first ``per_class`` stacks of each class,
    with the default noise and the upstream criterion (see the module docstring)."""
    criterion = {"moved_distance": 0.1, "moved_angle": math.pi, "horizon": 500 / 240}
    adaptive = ProjectionConfig(**criterion)
    fixed = ProjectionConfig(min_samples=16, **criterion)
    out: dict[str, dict[str, float]] = {}
    for label in ("stable", "unstable"):
        files = [p for p, lab in written if lab == label][:per_class]
        same = right_a = right_f = used = 0
        refused = 0
        for path in files:
            entities = load_world(path).entities()
            try:
                a, f = project_scene(entities, adaptive), project_scene(entities, fixed)
            except InputError:  # refused (boxes deep inside one another)
                refused += 1
                continue
            ja, jf = a.p_any_moved >= 0.5, f.p_any_moved >= 0.5
            same += ja == jf
            right_a += ja == (label == "unstable")
            right_f += jf == (label == "unstable")
            used += a.samples_used
        n = max(1, len(files) - refused)
        out[label] = {"stacks": len(files) - refused, "verdicts_agree": round(same / n, 4),
                      "sequential_vs_label": round(right_a / n, 4),
                      "fixed16_vs_label": round(right_f / n, 4),
                      "mean_samples_used": round(used / n, 2)}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--data", type=Path, default=shared_data())
    parser.add_argument("--per-class", type=int, default=300)
    parser.add_argument("--jobs-stacks", type=int, default=100)
    parser.add_argument("--sequential-stacks", type=int, default=40)
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--quick", action="store_true",
                        help="the smoke run: 10 stacks a class, 2 for the sequential "
                             "comparison, no speed-up, 3 repeats")
    args = parser.parse_args()
    if args.quick:
        args.per_class, args.jobs_stacks, args.sequential_stacks, args.repeat = 10, 0, 2, 3
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        cost = time_scenes({"rest": tabletop_world(folder),
                            "fall": falling_cup_world(folder),
                            "topple": toppling_tower_world(folder)}, args.repeat)
        load_mid = os.getloadavg()[0]
        written = write_worlds(folder / "stacks", args.data,
                               max(args.per_class, args.jobs_stacks, args.sequential_stacks))
        stacks = {label: [p for p, lab in written if lab == label]
                  for label in ("stable", "unstable")}
        files = stacks["stable"][:args.per_class] + stacks["unstable"][:args.per_class]
        labels = ["stable"] * len(stacks["stable"][:args.per_class]) + \
            ["unstable"] * len(stacks["unstable"][:args.per_class])
        t_stacks, lines, _ = run_project(files, STACK_OPTIONS, jobs=2)
        agree = agreement(lines, labels)
        sequential = sequential_on_stacks(written, args.sequential_stacks)
        subset = stacks["stable"][:args.jobs_stacks] + stacks["unstable"][:args.jobs_stacks]
        jobs = speedup(subset) if subset else None
        load_after = os.getloadavg()[0]
    print(json.dumps({
        "cost": cost,
        "cost_targets_met": all(c["ratio"] <= c["target"] for c in cost.values()),
        "jobs2_speedup": jobs["speedup"] if jobs else None,
        "stacks_agreement": agree,
        "stacks_agreement_target_met": min(agree["stable"], agree["unstable"]) >= 0.98,
        "stacks_sequential": sequential,
        "jobs": jobs,
        "machine": {"cpus": os.cpu_count(), "repeat": args.repeat,
                    "load_average_1min": {"before": round(load_before, 2),
                                          "after_cost": round(load_mid, 2),
                                          "end": round(load_after, 2)}},
        "stacks_run_s": round(t_stacks, 2),
    }))


if __name__ == "__main__":
    main()
