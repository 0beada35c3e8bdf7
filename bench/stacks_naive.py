"""The naive 'it will fall' judgement on the block-stack benchmark (../shared/data/stacks).

Each stack of 10 boxes (0.2 kg each) is built as upstream labelled it: a fixed ground cylinder
(radius 5 m, height 0.1 m, centred at the origin, so the lowest boxes rest at z = 0.05 m) and
no other floor. The ``naive_physics`` source then judges it: the stack *will fall* when any
box's ``supported`` or ``stack_stable`` expectation is violated (normality below 1); the
stricter reading counts only normality 0 (a centre of mass at or past an edge). Against the
labels (``unstable`` = positive) this prints precision, recall and accuracy of both readings.

Run: ``python bench/stacks_naive.py [--data DIR] [--sets main|pretest|all] [--limit N]``;
prints one JSON line. The data folder defaults to ``$KB_EXPECT_DATA`` or ``../shared/data``
beside the checkout.

Where the figures do not hold: the stacks are boxes of one size and mass, placed exactly
(no perception noise), ten at a time on a flat fixed ground; the labels come from
PyBullet rollouts, so the figures measure agreement with one simulator, not with the world
(about 0.7 % of the labels are borderline, see ../shared/data/README.md). Meshes, friction
that matters, leaning bodies and noisy poses are not exercised here.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from stacks_worlds import BOX_MASS, SETS  # noqa: E402  (the stacks as upstream labelled them)

from kb_expect.scene.graph import Entity, SceneGraph  # noqa: E402
from kb_expect.scene.shapes import Box, Cylinder  # noqa: E402
from kb_expect.scene.transforms import Array, Pose  # noqa: E402
from kb_expect.sources.naive_physics import NaivePhysicsSource  # noqa: E402
from kb_expect.testing import shared_data  # noqa: E402

RULES = ("supported", "stack_stable")


def stack_scene(positions: Array, boxidx: Array, sizes: Array) -> SceneGraph:
    """One stack as a scene graph: the ground cylinder and ten boxes."""
    scene = SceneGraph("stack", floor=False)
    scene.add_entity(Entity("ground", "Floor", Pose(np.zeros(3)), Cylinder(5.0, 0.1), 0.0))
    for i, (p, k) in enumerate(zip(positions, boxidx)):
        shape = Box(tuple(float(s) for s in sizes[int(k)]))  # type: ignore[arg-type]
        scene.add_entity(Entity(f"box_{i}", "Box", Pose(np.array(p, dtype=float)), shape,
                                BOX_MASS))
    return scene


def judge(positions: Array, boxidx: Array, sizes: Array,
          source: NaivePhysicsSource | None = None) -> float:
    """The lowest normality of the stack's ``supported`` and ``stack_stable`` expectations."""
    source = source or NaivePhysicsSource()
    scene = stack_scene(positions, boxidx, sizes)
    view = scene.view()
    worst = 1.0
    for e in source.generate(view):
        if e.name.split("(", 1)[0] in RULES:
            v = e.validate(view, 0.0)
            if v.normality is not None:
                worst = min(worst, v.normality)
    return worst


def scores(falls: list[bool], unstable: list[bool]) -> dict[str, float | int]:
    """Confusion counts, precision, recall and accuracy of 'falls' against 'unstable'."""
    tp = sum(f and u for f, u in zip(falls, unstable))
    fp = sum(f and not u for f, u in zip(falls, unstable))
    fn = sum(u and not f for f, u in zip(falls, unstable))
    tn = len(falls) - tp - fp - fn
    return {"tp": tp, "fp": fp, "fn": fn, "tn": tn,
            "precision": round(tp / (tp + fp), 4) if tp + fp else 0.0,
            "recall": round(tp / (tp + fn), 4) if tp + fn else 0.0,
            "accuracy": round((tp + tn) / len(falls), 4) if falls else 0.0}


def run(data: Path, sets: tuple[str, ...], limit: int | None = None) -> dict[str, object]:
    """Judge every stack of ``sets`` (the first ``limit`` of each class) and score it."""
    arrays = np.load(data / "stacks" / "stacks.npz", allow_pickle=False)
    sizes = arrays["boxsize"]
    worst: list[float] = []
    unstable: list[bool] = []
    source = NaivePhysicsSource()
    t0 = time.perf_counter()
    for name in sets:
        positions, boxidx = arrays[f"{name}__position"], arrays[f"{name}__boxidx"]
        n = len(positions) if limit is None else min(limit, len(positions))
        for i in range(n):
            worst.append(judge(positions[i], boxidx[i], sizes, source))
            unstable.append(name.startswith("unstable"))
    seconds = time.perf_counter() - t0
    return {"stacks": len(worst), "unstable": sum(unstable),
            "violated": scores([w < 1.0 for w in worst], unstable),
            "zero": scores([w == 0.0 for w in worst], unstable),
            "ms_per_stack": round(1000 * seconds / max(1, len(worst)), 2)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=None)
    parser.add_argument("--sets", choices=("main", "pretest", "all"), default="main")
    parser.add_argument("--limit", type=int, default=None,
                        help="at most this many stacks of each class")
    args = parser.parse_args()
    sets = SETS["main"] + SETS["pretest"] if args.sets == "all" else SETS[args.sets]
    print(json.dumps(run(args.data or shared_data(), sets, args.limit)))


if __name__ == "__main__":
    main()
