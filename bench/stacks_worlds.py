"""Turn the block stacks of ``../shared/data/stacks/stacks.npz`` into kb-expect world files.

Each stack becomes one JSON world, as upstream labelled it (``../shared/data/README.md``):
the implicit floor (friction 1 in the projection, as ``plane.urdf``), a fixed ground
cylinder ``ground`` (radius 5 m, height 0.1 m, friction 1, centred at the origin, so the
lowest boxes rest at z = 0.05 m) and ten boxes ``box_0`` ... ``box_9`` of mass 0.2 kg and
friction 0.5 at the recorded centres, with the recorded sizes. The label goes into the
world's context (``context: {label: stable|unstable}``); the data are never copied into
the repository, only read.

Run: ``python bench/stacks_worlds.py OUT_DIR [--data DIR] [--per-class N] [--sets
main|pretest]``; writes ``stable_0000.json`` ... and ``unstable_0000.json`` ... (the
first N stacks of each class) and prints one JSON line with the counts. Then, for example,
``kb-expect project OUT_DIR/*.json --samples 1 --position-noise 0 --yaw-noise 0
--moved-distance 0.1 --moved-angle 180 --horizon 2.0833333333 --jobs 2`` projects them
with the upstream criterion (see ``bench/projection.py``, which does both).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from kb_expect.testing import shared_data

BOX_MASS = 0.2
BOX_FRICTION = 0.5
GROUND_FRICTION = 1.0
SETS = {"main": ("stable_configurations_info", "unstable_configurations_info"),
        "pretest": ("stable_configurations_info_pretest",
                    "unstable_configurations_info_pretest")}


def stack_world(name: str, label: str, positions: np.ndarray, boxidx: np.ndarray,
                sizes: np.ndarray) -> dict[str, object]:
    """One stack as a SPEC §2 world document."""
    entities: list[dict[str, object]] = [
        {"id": "ground", "type": "Floor", "pose": {"position": [0.0, 0.0, 0.0]},
         "shape": {"cylinder": {"radius": 5.0, "height": 0.1}}, "mass": 0,
         "friction": GROUND_FRICTION}]
    for i, (p, k) in enumerate(zip(positions, boxidx)):
        entities.append({"id": f"box_{i}", "type": "Box",
                         "pose": {"position": [float(x) for x in p]},
                         "shape": {"box": {"size": [float(s) for s in sizes[int(k)]]}},
                         "mass": BOX_MASS, "friction": BOX_FRICTION})
    return {"format": "kb-expect/world@1", "name": name, "context": {"label": label},
            "entities": entities}


def write_worlds(out: Path, data: Path, per_class: int | None,
                 sets: tuple[str, str] = SETS["main"]) -> list[tuple[Path, str]]:
    """Write the worlds; return (file, label) pairs, stable ones first."""
    arrays = np.load(data / "stacks" / "stacks.npz", allow_pickle=False)
    sizes = arrays["boxsize"]
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for set_name, label in zip(sets, ("stable", "unstable")):
        positions = arrays[f"{set_name}__position"]
        boxidx = arrays[f"{set_name}__boxidx"]
        n = len(positions) if per_class is None else min(per_class, len(positions))
        for i in range(n):
            name = f"{label}_{i:04d}"
            path = out / f"{name}.json"
            path.write_text(json.dumps(stack_world(name, label, positions[i], boxidx[i],
                                                   sizes)), encoding="utf-8")
            written.append((path, label))
    return written


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("out", type=Path, help="the folder to write the worlds into")
    parser.add_argument("--data", type=Path, default=shared_data())
    parser.add_argument("--per-class", type=int, default=None,
                        help="the first N stacks of each class (default: all)")
    parser.add_argument("--sets", choices=sorted(SETS), default="main")
    args = parser.parse_args()
    written = write_worlds(args.out, args.data, args.per_class, SETS[args.sets])
    print(json.dumps({"folder": str(args.out), "worlds": len(written),
                      "unstable": sum(label == "unstable" for _, label in written)}))


if __name__ == "__main__":
    main()
