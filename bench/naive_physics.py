"""Benchmark of the ``naive_physics`` source: full and incremental checks against raw fcl.

Scenes of N movable objects (boxes, cylinders, spheres, and boxes stacked on boxes) standing
on fixed tables, ten to a table, each resting within ±1.5 mm of the table top (perception
noise: some touch, some sink in a little, some hover).

*Full check*: a fresh source builds its contact model (broadphase over all bodies and the
floor, fcl narrow phase on every candidate pair) and measures every rule for every body (what
validating each expectation does). Making the expectation objects (``generate``, done when
bodies come or go) is timed apart as ``generate_ms``. *Incremental check*: after 1 % of the
objects moved (a few cm on their table), an :class:`kb_expect.ExpectationPool` holding every
expectation validates with the scene's changes (``pool.validate(view, t, changed=...)``, the
monitor's path: the hooks asked, the due expectations validated, the tree recombined;
``pool_incremental_ms``). The same step at the source level, without a pool (each of the
source's triggers asked once which bodies changed, as the pool asks them, and the due
expectations validated; the contact model updates the moved bodies only), is
``incremental_ms``. *Raw fcl*: in the same run, the same objects in a
bare ``DynamicAABBTreeCollisionManager`` (register, setup, then ``collide`` with fcl's default
callback and contacts on). Raw and full are timed in turn, run after run, so a change in the
machine's load between runs weighs on both (medians of each).

Run: ``python bench/naive_physics.py [--sizes 100,1000,5000] [--repeat R] [--quick]``;
prints one JSON line. ``scaling_1000_vs_100`` is full(1000) / full(100) (linear: 10);
``incremental_speedup`` is full / pool incremental (``incremental_speedup_source``: full /
source-level incremental) and ``overhead_vs_raw_fcl`` full / raw, all at the largest size.
Targets (issue 4): ≤ 12, ≥ 10, ≤ 3.
"""

from __future__ import annotations

import argparse
import gc
import json
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from kb_expect import ExpectationCategory, ExpectationPool
from kb_expect.scene import FLOOR_ID, Entity, SceneGraph
from kb_expect.shapes import Box, Cylinder, Shape, Sphere
from kb_expect.sources.naive_physics import NaivePhysicsSource
from kb_expect.sources.naive_physics.fcl_shapes import fcl_parts, fcl_transform
from kb_expect.sources.naive_physics.rules import RULES
from kb_expect.transforms import Pose

TABLE = Box((1.2, 0.8, 0.05))
TABLE_TOP = 0.75
CUBE = Box((0.08, 0.08, 0.08))
KINDS: list[tuple[Shape, float]] = [(CUBE, 0.04), (Cylinder(0.035, 0.1), 0.05),
                                     (Sphere(0.04), 0.04), (CUBE, 0.04), (CUBE, 0.12)]
"""Each slot's shape and the height of its centre above the table top (the last one stands
on the box of the slot before it)."""


def slot(i: int, rng: np.random.Generator) -> tuple[Shape, np.ndarray]:
    """Object ``i``'s shape and resting position: ten per table, tables in a 1.5 × 1 m grid."""
    table, k = divmod(i, 10)
    tx, ty = 1.5 * (table % 40), 1.0 * (table // 40)
    shape, up = KINDS[k % 5]
    x = tx - 0.4 + 0.2 * (k % 5 if k % 5 != 4 else 3)
    y = ty - 0.15 + 0.3 * (k // 5)
    noise = float(rng.uniform(-0.0015, 0.0015))
    return shape, np.array([x, y, TABLE_TOP + up + noise])


def build_scene(n: int, seed: int = 0) -> tuple[SceneGraph, list[str], list[np.ndarray]]:
    """A scene of ``n`` objects on ``ceil(n / 10)`` tables; the objects' ids and places."""
    rng = np.random.default_rng(seed)
    scene = SceneGraph(f"tables_{n}")
    for t in range((n + 9) // 10):
        scene.add_entity(Entity(f"table_{t:04d}", "Table",
                                Pose(np.array([1.5 * (t % 40), 1.0 * (t // 40), 0.725])),
                                TABLE, 0.0))
    ids, places = [], []
    for i in range(n):
        shape, p = slot(i, rng)
        id = f"obj_{i:05d}"
        scene.add_entity(Entity(id, "Box", Pose(p), shape, 0.2))
        ids.append(id)
        places.append(p)
    return scene, ids, places


def timed(fn: Callable[[], Any], repeat: int, least: float = 0.5) -> float:
    """Median wall time of ``fn`` in seconds, over ``repeat`` runs or as many more as fill
    ``least`` seconds (small scenes take milliseconds: one run would be mostly noise)."""
    times: list[float] = []
    while len(times) < repeat or sum(times) < least:
        gc.collect()  # each run starts from a collected heap, whatever ran before it
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def timed_pair(first: Callable[[], Any], second: Callable[[], Any], repeat: int,
               least: float = 0.5) -> tuple[float, float]:
    """Median wall times of ``first`` and ``second``, run in turn (as :func:`timed`, each
    from a collected heap), so that a change in the machine's load between runs weighs on
    both and their ratio."""
    a: list[float] = []
    b: list[float] = []
    while len(a) < repeat or sum(a) + sum(b) < least:
        for fn, times in ((first, a), (second, b)):
            gc.collect()
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
    return statistics.median(a), statistics.median(b)


def full_check(scene: SceneGraph) -> int:
    """A fresh source: its contact model, and every rule measured for every movable body."""
    analysis = NaivePhysicsSource().analysis(scene)
    bodies = analysis.model.bodies
    n = 0
    for id in sorted(bodies):
        if id == FLOOR_ID or bodies[id].fixed:
            continue
        for _, rule, _, _ in RULES.values():
            rule(analysis, id)
            n += 1
    return n


def raw_fcl(scene: SceneGraph, max_contacts: int) -> int:
    """The same bodies in a bare fcl manager: broadphase and narrow phase with contacts."""
    import fcl

    objects = []
    for e in scene.entities():
        if e.shape is None:
            continue
        for geom, local in fcl_parts(e.shape):
            pose = e.pose if local is None else e.pose.compose(local)
            objects.append(fcl.CollisionObject(geom, fcl_transform(pose)))
    manager = fcl.DynamicAABBTreeCollisionManager()
    manager.registerObjects(objects)
    manager.setup()
    request = fcl.CollisionRequest(num_max_contacts=max_contacts * len(objects),
                                   enable_contact=True)
    data = fcl.CollisionData(request, fcl.CollisionResult())
    manager.collide(data, fcl.defaultCollisionCallback)
    return len(data.result.contacts)


def measure(n: int, repeat: int, rounds: int, least: float) -> dict[str, Any]:
    scene, ids, places = build_scene(n)
    max_contacts = NaivePhysicsSource().config.max_contacts
    raw_fcl(scene, max_contacts)  # warm: the import, the shapes' fcl geometry
    raw, full = timed_pair(lambda: raw_fcl(scene, max_contacts), lambda: full_check(scene),
                           repeat, 2 * least)
    expectations = full_check(scene)
    generate = timed(lambda: list(NaivePhysicsSource().generate(scene.view())), 1, 0.0)

    # incremental: one source and its expectations, kept; 1 % of the objects move per round
    view = scene.view()
    source = NaivePhysicsSource()
    exps = list(source.generate(view))
    for e in exps:
        e.validate(view, scene.time)
    # what the pool does with OnTrigger hooks, without the pool: each trigger asked once
    by_trigger: dict[Any, dict[Any, list[Any]]] = {}
    for e in exps:
        for h in e.hooks:
            by_trigger.setdefault(h.trigger, {}).setdefault(h.key, []).append(e)
    tokens = {trigger: trigger.mark() for trigger in by_trigger}
    pool_scene, _, _ = build_scene(n)
    pool_view = pool_scene.view()
    pool_source = NaivePhysicsSource()
    pool = ExpectationPool(ExpectationCategory("situation"))
    for e in pool_source.generate(pool_view):
        pool.add(e, pool_source.category_of(e))
    pool.validate(pool_view, 0.0)
    rng = np.random.default_rng(1)
    k = max(1, n // 100)
    step_times, pool_times, due_counts = [], [], []
    for r in range(1, rounds + 1):
        t = float(r)
        chosen = sorted(rng.choice(n, size=k, replace=False).tolist())
        shifts = rng.uniform(-0.02, 0.02, size=(k, 2))
        pool_before = pool_scene.revision
        for i, (dx, dy) in zip(chosen, shifts):
            p = places[i] + np.array([dx, dy, 0.0])
            scene.set_pose(ids[i], Pose(p), t)
            pool_scene.set_pose(ids[i], Pose(p), t)
        scene.set_time(t)
        pool_scene.set_time(t)
        t0 = time.perf_counter()
        due_set: set[Any] = set()
        for trigger, by_key in by_trigger.items():
            keys = trigger.changed_since(tokens[trigger])
            tokens[trigger] = trigger.mark()
            for key in keys:
                due_set.update(by_key.get(key, ()))
        due = sorted(due_set, key=lambda e: e.id)
        for e in due:
            e.validate(view, t)
        step_times.append(time.perf_counter() - t0)
        due_counts.append(len(due))
        pool_changed = pool_scene.changes_since(pool_before)
        t0 = time.perf_counter()
        pool.validate(pool_view, t, changed=pool_changed)
        pool_times.append(time.perf_counter() - t0)
    incremental = statistics.median(step_times)
    pool_incremental = statistics.median(pool_times)
    return {"objects": n, "expectations": expectations, "full_ms": round(1000 * full, 2),
            "generate_ms": round(1000 * generate, 2),
            "incremental_ms": round(1000 * incremental, 3),
            "pool_incremental_ms": round(1000 * pool_incremental, 3),
            "raw_fcl_ms": round(1000 * raw, 2), "moved": k,
            "revalidated": int(statistics.median(due_counts)),
            "incremental_speedup": round(full / pool_incremental, 1),
            "incremental_speedup_source": round(full / incremental, 1),
            "overhead_vs_raw_fcl": round(full / raw, 2)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="100,1000,5000",
                        help="comma-separated object counts")
    parser.add_argument("--repeat", type=int, default=3,
                        help="least runs of each full timing (more for small scenes)")
    parser.add_argument("--rounds", type=int, default=20, help="incremental rounds")
    parser.add_argument("--quick", action="store_true",
                        help="a smoke run: sizes 100 and 1000, one run each, three rounds")
    args = parser.parse_args()
    sizes = [100, 1000] if args.quick else [int(s) for s in args.sizes.split(",")]
    repeat, rounds, least = (1, 3, 0.0) if args.quick else (args.repeat, args.rounds, 0.5)
    rows = [measure(n, repeat, rounds, least) for n in sizes]
    by_size = {r["objects"]: r for r in rows}
    largest = rows[-1]
    out: dict[str, Any] = {
        "scaling_1000_vs_100": round(by_size[1000]["full_ms"] / by_size[100]["full_ms"], 2)
        if 100 in by_size and 1000 in by_size else None,
        "incremental_speedup": largest["incremental_speedup"],
        "incremental_speedup_source": largest["incremental_speedup_source"],
        "overhead_vs_raw_fcl": largest["overhead_vs_raw_fcl"],
        "largest": largest["objects"],
        "sizes": rows,
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
