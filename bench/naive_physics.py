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

*Shared and distinct shapes*: in the scenes above the N objects share the three shapes of
:data:`KINDS` (a cube, a cylinder, a sphere; the tables share one), and shapes are values
(equal sizes are one cache entry), so every per-shape cache of the source (the fcl
geometries, the local bounds and faces, the centre of mass margin; least-recently-used,
4,096 shapes each) holds all of them after the first check: those figures are of warm shape
caches, as in a monitor whose bodies keep their shapes. The *distinct* variant gives every
object its own shape (its sizes jittered by up to ±10 %, its height above the table
following them) and builds a new scene for each timed run, so that no run finds its shapes
cached: ``full_ms``, ``raw_fcl_ms`` and ``generate_ms`` of ``distinct_shapes`` are of cold
shape caches, what one ``kb-expect check`` of a new world with N different objects pays
(building the scene is not timed). Its incremental step is not timed: a moved body keeps its
shape, so after the first check it is the shared case's (up to 4,096 shapes).

Where the figures do not hold: the shared figures understate a scene of many different
shapes (``distinct_full_vs_shared`` says by how much); with more than 4,096 distinct shapes
in a scene the caches cannot hold them all, so a monitor's later full checks miss too (the
distinct variant times the all-cold case, not that partly warm one); meshes and compound
shapes are not timed at all (their fcl geometry is a BVH model and their faces come from a
hull, unlike the primitives here); and every object stands still, apart from the others,
at most two high: denser scenes (many contacts between movable bodies, higher stacks) have
more pairs and loads to work out per body and are not measured here. Times are wall times
of this machine under its load at the time; the ratios, from runs in turn, are steadier
than the times.

Run: ``python bench/naive_physics.py [--sizes 100,1000,5000] [--repeat R] [--quick]``;
prints one JSON line. ``scaling_1000_vs_100`` is full(1000) / full(100) (linear: 10);
``incremental_speedup`` is full / pool incremental (``incremental_speedup_source``: full /
source-level incremental) and ``overhead_vs_raw_fcl`` full / raw, all at the largest size,
with shared shapes. ``distinct_shapes`` has a row per size of the distinct variant,
``distinct_full_vs_shared`` its full / the shared full and ``distinct_scaling_1000_vs_100``
its scaling. Targets (issue 4, shared shapes): ≤ 12, ≥ 10, ≤ 3.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import itertools
import json
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from kb_expect import ExpectationCategory, ExpectationPool
from kb_expect.scene.graph import FLOOR_ID, Entity, SceneGraph
from kb_expect.scene.shapes import Box, Cylinder, Shape, Sphere
from kb_expect.scene.transforms import Pose
from kb_expect.sources.naive_physics import NaivePhysicsSource
from kb_expect.sources.naive_physics.fcl_shapes import fcl_parts, fcl_transform
from kb_expect.sources.naive_physics.rules import RULES

TABLE = Box((1.2, 0.8, 0.05))
TABLE_TOP = 0.75
CUBE = Box((0.08, 0.08, 0.08))
KINDS: list[tuple[Shape, float]] = [(CUBE, 0.04), (Cylinder(0.035, 0.1), 0.05),
                                     (Sphere(0.04), 0.04), (CUBE, 0.04), (CUBE, 0.12)]
"""Each slot's shape and the height of its centre above the table top (the last one stands
on the box of the slot before it)."""


def height(shape: Shape) -> float:
    """The full height of a box, cylinder or sphere standing upright."""
    if isinstance(shape, Box):
        return float(shape.size[2])
    if isinstance(shape, Cylinder):
        return float(shape.height)
    assert isinstance(shape, Sphere)
    return 2.0 * float(shape.radius)


def jittered(shape: Shape, rng: np.random.Generator) -> Shape:
    """A shape of its own: every size of ``shape`` times a factor in [0.9, 1.1]."""
    def f() -> float:
        return float(rng.uniform(0.9, 1.1))

    if isinstance(shape, Box):
        return Box(tuple(float(v) * f() for v in shape.size))  # type: ignore[arg-type]
    if isinstance(shape, Cylinder):
        return dataclasses.replace(shape, radius=float(shape.radius) * f(),
                                   height=float(shape.height) * f())
    assert isinstance(shape, Sphere)
    return Sphere(float(shape.radius) * f())


def slot(i: int, rng: np.random.Generator, jitter: np.random.Generator | None = None,
         below: Shape | None = None) -> tuple[Shape, np.ndarray]:
    """Object ``i``'s shape and resting position: ten per table, tables in a 1.5 × 1 m grid.

    With ``jitter``, the shape is the slot's :func:`jittered` and its centre's height
    follows its own height (and, for the box stacked on the slot before it, ``below``'s:
    that object's shape).
    """
    table, k = divmod(i, 10)
    tx, ty = 1.5 * (table % 40), 1.0 * (table // 40)
    shape, up = KINDS[k % 5]
    if jitter is not None:
        shape = jittered(shape, jitter)
        up = height(shape) / 2 + (height(below) if k % 5 == 4 and below is not None else 0.0)
    x = tx - 0.4 + 0.2 * (k % 5 if k % 5 != 4 else 3)
    y = ty - 0.15 + 0.3 * (k // 5)
    noise = float(rng.uniform(-0.0015, 0.0015))
    return shape, np.array([x, y, TABLE_TOP + up + noise])


_JITTER_SEEDS = itertools.count(1)
"""A new seed for every scene of distinct shapes this run builds: no two share a shape."""


def build_scene(n: int, seed: int = 0, *, distinct: bool = False,
                ) -> tuple[SceneGraph, list[str], list[np.ndarray]]:
    """A scene of ``n`` objects on ``ceil(n / 10)`` tables; the objects' ids and places.

    ``distinct``: every object has its own shape, never seen before in this process
    (:func:`jittered`, with a new seed each call); else the objects share the 5 of
    :data:`KINDS`. The perception noise is the same either way.
    """
    rng = np.random.default_rng(seed)
    jitter = np.random.default_rng([seed, next(_JITTER_SEEDS)]) if distinct else None
    scene = SceneGraph(f"tables_{n}")
    for t in range((n + 9) // 10):
        scene.add_entity(Entity(f"table_{t:04d}", "Table",
                                Pose(np.array([1.5 * (t % 40), 1.0 * (t // 40), 0.725])),
                                TABLE, 0.0))
    ids, places = [], []
    below: Shape | None = None
    for i in range(n):
        shape, p = slot(i, rng, jitter, below)
        below = shape
        id = f"obj_{i:05d}"
        scene.add_entity(Entity(id, "Box", Pose(p), shape, 0.2))
        ids.append(id)
        places.append(p)
    return scene, ids, places


def timed(fn: Callable[[], Any], repeat: int, least: float = 0.5) -> float:
    """Median wall time of ``fn`` in seconds, over ``repeat`` runs or as many more as fill
    ``least`` seconds (small scenes take milliseconds: one run would be mostly noise).

    The ``least`` seconds are of the whole loop, the untimed heap collection before each
    run included: it takes tens of milliseconds, longer than checking a small scene, and
    counting only the timed part made a run of sizes 20 and 100 last half a minute."""
    times: list[float] = []
    start = time.perf_counter()
    while len(times) < repeat or time.perf_counter() - start < least:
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
    start = time.perf_counter()
    while len(a) < repeat or time.perf_counter() - start < least:
        for fn, times in ((first, a), (second, b)):
            gc.collect()
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
    return statistics.median(a), statistics.median(b)


def timed_fresh(make: Callable[[], Any], fns: list[Callable[[Any], Any]], repeat: int,
                least: float = 0.5) -> list[float]:
    """Median wall times of each of ``fns``, run in turn, each on a new scene from
    ``make`` (built untimed): so that no run finds what an earlier one cached.

    At least ``repeat`` runs, or more until ``least`` seconds have passed, building
    included (building a small scene takes longer than checking it)."""
    times: list[list[float]] = [[] for _ in fns]
    start = time.perf_counter()
    while len(times[0]) < repeat or time.perf_counter() - start < least:
        for fn, out in zip(fns, times, strict=True):
            scene = make()
            gc.collect()
            t0 = time.perf_counter()
            fn(scene)
            out.append(time.perf_counter() - t0)
    return [statistics.median(t) for t in times]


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


def measure_distinct(n: int, repeat: int, least: float, shared: dict[str, Any],
                     ) -> dict[str, Any]:
    """The distinct-shapes variant at ``n`` objects: full, raw and generate with cold shape
    caches (a new scene of new shapes for every timed run), beside the ``shared`` row."""
    max_contacts = NaivePhysicsSource().config.max_contacts
    scene, _, _ = build_scene(n, distinct=True)
    expectations = full_check(scene)
    raw, full = timed_fresh(lambda: build_scene(n, distinct=True)[0],
                            [lambda s: raw_fcl(s, max_contacts), full_check], repeat,
                            2 * least)
    (generate,) = timed_fresh(lambda: build_scene(n, distinct=True)[0],
                              [lambda s: list(NaivePhysicsSource().generate(s.view()))], 1,
                              0.0)
    return {"objects": n, "expectations": expectations, "full_ms": round(1000 * full, 2),
            "generate_ms": round(1000 * generate, 2), "raw_fcl_ms": round(1000 * raw, 2),
            "overhead_vs_raw_fcl": round(full / raw, 2),
            "full_vs_shared": round(1000 * full / shared["full_ms"], 2)}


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
    distinct = [measure_distinct(row["objects"], repeat, least, row) for row in rows]
    largest = rows[-1]

    def scaling(table: list[dict[str, Any]]) -> float | None:
        by_size = {r["objects"]: r for r in table}
        if 100 in by_size and 1000 in by_size:
            return round(by_size[1000]["full_ms"] / by_size[100]["full_ms"], 2)
        return None

    out: dict[str, Any] = {
        "scaling_1000_vs_100": scaling(rows),
        "incremental_speedup": largest["incremental_speedup"],
        "incremental_speedup_source": largest["incremental_speedup_source"],
        "overhead_vs_raw_fcl": largest["overhead_vs_raw_fcl"],
        "largest": largest["objects"],
        "distinct_full_vs_shared": distinct[-1]["full_vs_shared"],
        "distinct_overhead_vs_raw_fcl": distinct[-1]["overhead_vs_raw_fcl"],
        "distinct_scaling_1000_vs_100": scaling(distinct),
        "sizes": rows,
        "distinct_shapes": distinct,
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
