"""Benchmark of the ``projection`` source: speed, parallel speed-up, and accuracy on stacks.

Prints one JSON line with

``projection16_vs_default_rollout``
    The wall time of a 16-sample, 2-second projection of a 20-object tabletop scene (the
    source's settings: 1/480 s, 35 iterations, early stop at rest, pose noise) divided by
    that of one raw PyBullet rollout of the same scene at PyBullet's defaults (1/240 s, 50
    solver iterations, 480 steps, no early stop), both in this process, both including
    building the PyBullet world; the median of ``--repeat`` runs of each. Target ≤ 2.0.
``jobs2_speedup``
    The wall time of ``kb-expect project`` on 200 stacks (100 of each class) with
    ``--jobs 1`` divided by that with ``--jobs 2`` (the same lines are checked to come
    out). Both run in worker processes (``--jobs 1`` in one). Target ≥ 1.7. It depends on
    the machine being otherwise idle: the one-minute load average before and after, the CPU
    time of both runs (their ratio is the cost of the parallelism) and the cores each run
    got (CPU time / wall time) are printed beside it.
``stacks_agreement``
    The agreement with the upstream labels over the first ``--per-class`` (300) stacks of
    each class, per class, with the confusion matrix (rows: label, columns: projection).
    The stacks are projected with the upstream criterion: a box *moved* when it went more
    than 0.1 m (squared displacement > 0.01 m²), its turn not counted, over 500 steps of
    1/240 s (2.0833 s), and a stack is *unstable* when ``p_any_moved`` ≥ 0.5. The labels
    come from one noise-free simulation, so the noise is off and one sample is enough; the
    engine settings are the source's (1/480 s, 35 iterations, early stop).

Run: ``python bench/projection.py [--data DIR] [--per-class N] [--repeat R]`` (about three
minutes on two idle cores).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BENCH = Path(__file__).resolve().parent
sys.path.insert(0, str(BENCH))

from stacks_worlds import write_worlds  # noqa: E402

from kb_expect.sources.projection import ProjectionConfig  # noqa: E402
from kb_expect.sources.projection.rollout import project_scene  # noqa: E402
from kb_expect.sources.projection.world import BulletWorld  # noqa: E402
from kb_expect.testing import shared_data  # noqa: E402
from kb_expect.world import load_world  # noqa: E402

STACK_OPTIONS = ["--samples", "1", "--position-noise", "0", "--yaw-noise", "0",
                 "--moved-distance", "0.1", "--moved-angle", "180",
                 "--horizon", str(500 / 240)]
SPEEDUP_OPTIONS = ["--samples", "4"]


def tabletop_world(folder: Path) -> Path:
    """A table with 20 objects resting on it: cups, plates, tall and cubic boxes, and two
    small stacks (a cube on a cube)."""
    entities: list[dict[str, object]] = [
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
        x, y, z = below["pose"]["position"]  # type: ignore[index]
        entities.append({"id": f"{base}_top", "type": "Box",
                         "pose": {"position": [x, y, z + 0.1]},
                         "shape": {"box": {"size": [0.1, 0.1, 0.1]}}, "mass": 0.3,
                         "friction": 0.5})
    path = folder / "tabletop.json"
    path.write_text(json.dumps({"format": "kb-expect/world@1", "name": "tabletop",
                                "entities": entities}), encoding="utf-8")
    return path


def time_tabletop(path: Path, repeat: int) -> dict[str, float]:
    """Median wall times of the 16-sample projection and the one default rollout."""
    scene = load_world(path)
    entities = scene.entities()
    assert sum(not e.fixed for e in entities) == 20
    config = ProjectionConfig(samples=16, horizon=2.0)
    projected, raw = [], []
    p_any = 0.0
    for _ in range(repeat):
        t0 = time.perf_counter()
        p_any = project_scene(entities, config).p_any_moved
        projected.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        with BulletWorld(entities, time_step=1 / 240, solver_iterations=50) as world:
            for _ in range(480):
                world.step()
        raw.append(time.perf_counter() - t0)
    p, r = statistics.median(projected), statistics.median(raw)
    return {"projection16_s": round(p, 4), "default_rollout_s": round(r, 4),
            "ratio": round(p / r, 3), "tabletop_p_any_moved": p_any}


def run_project(files: list[Path], options: list[str], jobs: int
                ) -> tuple[float, list[str], float]:
    """Run ``kb-expect project`` on ``files``; (wall time, output lines, CPU time of the
    command and its workers)."""
    command = [sys.executable, "-m", "kb_expect", "project", *map(str, files), *options,
               "--jobs", str(jobs), "--format", "json"]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(command, capture_output=True, text=True, check=False)
    elapsed = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"kb-expect project failed ({proc.returncode}): {proc.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return elapsed, proc.stdout.splitlines(), cpu


def agreement(lines: list[str], labels: list[str]) -> dict[str, object]:
    """Per-class agreement and the confusion matrix of 'p_any_moved ≥ 0.5' vs the labels."""
    matrix = {"stable": {"stable": 0, "unstable": 0}, "unstable": {"stable": 0, "unstable": 0}}
    threshold = ProjectionConfig().expect_move_at
    for line, label in zip(lines, labels, strict=True):
        judged = "unstable" if json.loads(line)["p_any_moved"] >= threshold else "stable"
        matrix[label][judged] += 1
    return {"stable": round(matrix["stable"]["stable"] / sum(matrix["stable"].values()), 4),
            "unstable": round(matrix["unstable"]["unstable"]
                              / sum(matrix["unstable"].values()), 4),
            "stacks_per_class": sum(matrix["stable"].values()),
            "confusion": {f"label_{k}": {f"judged_{j}": n for j, n in v.items()}
                          for k, v in matrix.items()}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--data", type=Path, default=shared_data())
    parser.add_argument("--per-class", type=int, default=300)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        table = time_tabletop(tabletop_world(folder), args.repeat)
        written = write_worlds(folder / "stacks", args.data, args.per_class)
        files = [p for p, _ in written]
        labels = [label for _, label in written]
        t_stacks, lines, _ = run_project(files, STACK_OPTIONS, jobs=2)
        agree = agreement(lines, labels)
        subset = [p for p, label in written if label == "stable"][:100] + \
            [p for p, label in written if label == "unstable"][:100]
        load_before = os.getloadavg()[0]
        t1, out1, cpu1 = run_project(subset, SPEEDUP_OPTIONS, jobs=1)
        t2, out2, cpu2 = run_project(subset, SPEEDUP_OPTIONS, jobs=2)
        load_after = os.getloadavg()[0]
        if out1 != out2:
            raise SystemExit("--jobs 1 and --jobs 2 printed different lines")
    print(json.dumps({
        "projection16_vs_default_rollout": table["ratio"],
        "jobs2_speedup": round(t1 / t2, 3),
        "stacks_agreement": agree,
        "tabletop": table,
        "jobs": {"stacks": len(subset), "options": SPEEDUP_OPTIONS, "jobs1_s": round(t1, 2),
                 "jobs2_s": round(t2, 2), "cpus": os.cpu_count(),
                 "cpu_s": [round(cpu1, 2), round(cpu2, 2)],
                 "cores_used": [round(cpu1 / t1, 2), round(cpu2 / t2, 2)],
                 "load_average_1min": [round(load_before, 2), round(load_after, 2)]},
        "stacks_run_s": round(t_stacks, 2),
    }))


if __name__ == "__main__":
    main()
