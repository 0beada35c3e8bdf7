"""Benchmark of the core: full and incremental validation of a large normality tree.

A 3-level tree (root → 10 categories → 10 sub-categories → 100 leaves = 10,000 logical
expectations, each reading one key of a scene dict). *Full*: validate every leaf and combine
everything (``ExpectationCategory.validate``). *Incremental*: one key changes and the pool
revalidates that leaf and recombines only its ancestors.

Run: ``python bench/core.py [--leaves N] [--repeat R]``; prints one JSON line.
Targets (issue 2): ``full_us_per_leaf`` ≤ 10, ``incremental_speedup`` ≥ 100 at 10,000 leaves.

Where the figures do not hold: the leaves are the cheapest possible (a dict look-up and a
comparison), so the figures price the framework's traversal and combination, not any real
expectation; a knowledge source's own measurement (fcl contacts, a PyBullet projection, an
HMM forecast) costs far more per leaf. The tree is balanced and every category uses the
mean; a deep chain, weighted combiners or many critical leaves change the constant. The
runs are warm: the same process repeats them, with the interpreter's caches filled.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Callable

from kb_expect import ExpectationCategory, ExpectationPool, LogicalExpectation, OnChange


def build(leaves: int) -> tuple[ExpectationCategory, dict[str, bool]]:
    """The tree and its scene: ``leaves`` split evenly over 10 × 10 sub-categories."""
    scene: dict[str, bool] = {}
    root = ExpectationCategory("situation")
    per = max(1, leaves // 100)
    n = 0
    for i in range(10):
        cat = root.add(ExpectationCategory(f"c{i}"))
        for j in range(10):
            sub = cat.add(ExpectationCategory(f"c{i}_{j}"))  # type: ignore[union-attr]
            for _ in range(per):
                key = f"k{n}"
                scene[key] = True
                sub.add(LogicalExpectation(  # type: ignore[union-attr]
                    f"bench:e{n}", f"fact {n} holds", reads=[key], hooks=[OnChange()],
                    holds=lambda s, t, k=key: s[k]))
                n += 1
    return root, scene


def timed(fn: Callable[[], object], repeat: int) -> float:
    """Median wall time of ``fn`` in seconds."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--leaves", type=int, default=10_000)
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()

    root, scene = build(args.leaves)
    leaves = sum(1 for _ in root.expectations())
    full = timed(lambda: root.validate(scene, 0.0), args.repeat)

    pool = ExpectationPool(root)
    first = timed(lambda: pool.validate(scene, 0.0, changed=None), 1)
    keys = list(scene)
    step = iter(range(1, 10**9))

    def one_change() -> None:
        k = keys[next(step) * 7919 % len(keys)]
        scene[k] = not scene[k]
        pool.validate(scene, 1.0, changed=(k,))

    incremental = timed(one_change, args.repeat * 20)
    full_tree = root.validate(scene, 1.0)
    assert pool.snapshot is not None and abs(
        (pool.snapshot.normality or 0) - (full_tree.normality or 0)) < 1e-12
    print(json.dumps({
        "bench": "core", "leaves": leaves,
        "full_s": round(full, 6), "full_us_per_leaf": round(full / leaves * 1e6, 3),
        "pool_first_validation_s": round(first, 6),
        "incremental_us": round(incremental * 1e6, 2),
        "incremental_speedup": round(full / incremental, 1),
    }))


if __name__ == "__main__":
    main()
