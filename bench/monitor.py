"""Benchmark of the monitor: replaying many pose events through the geometry source.

Builds a world of ``--entities`` bodies (cups on 10 tables in a kitchen, with one person)
and a stream of ``--events`` pose observations at 100 Hz (``--poses-per-line`` of them in
each event line, default 1), each one noisy perception of one random cup (3 mm noise; one
observation in ``--push-every`` a real 10 cm push with nobody near, which stays violated).
It then runs ``kb-expect replay`` in-process (the real command:
parsing, checking, scene updates, regeneration, incremental validation, the SQLite history
in a file, the JSON lines) with ``--period`` seconds between validations.

Run: ``python bench/monitor.py [--entities 1000] [--events 100000] [--period 0.1]
[--repeat 3]``; prints one JSON line: ``events_per_s`` from the median of the repeated
replays (``events_per_s_best`` from the fastest), and whether every replay printed the same
lines. Target (issue 3): ``events_per_s`` ≥ 20,000 on one core.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from kb_expect.cli import main as cli_main


def make_world(folder: Path, entities: int) -> Path:
    """A kitchen with 10 tables and ``entities - 10`` cups spread over them."""
    tables = [{"id": f"table_{i}", "type": "Table", "mass": 0,
               "pose": {"position": [1.0 + 2.0 * (i % 5), 1.0 + 3.0 * (i // 5), 0.725]},
               "shape": {"box": {"size": [1.6, 1.0, 0.05]}}} for i in range(10)]
    cups = []
    for j in range(entities - 10):
        t = tables[j % 10]["pose"]["position"]  # type: ignore[index]
        k = j // 10
        cups.append({"id": f"cup_{j}", "type": "Cup", "mass": 0.2,
                     "pose": {"position": [t[0] - 0.7 + 0.07 * (k % 20),
                                           t[1] - 0.4 + 0.08 * (k // 20 % 10), 0.8]},
                     "shape": {"cylinder": {"radius": 0.03, "height": 0.1}}})
    world = {"format": "kb-expect/world@1", "name": "bench_monitor",
             "regions": [{"id": "kitchen", "type": "Kitchen",
                          "box": {"center": [5.0, 3.0, 1.25], "size": [12.0, 8.0, 2.5]}}],
             "entities": tables + cups,
             "agents": [{"id": "person_1", "type": "Person", "position": [0.0, 0.0, 0.0]}]}
    path = folder / "world.json"
    path.write_text(json.dumps(world))
    return path


def make_events(folder: Path, world: Path, events: int, seed: int,
                push_every: int = 5000, per_line: int = 1) -> Path:
    """``events`` pose observations at 100 Hz, ``per_line`` of them in each line (a frame).

    Each observation is one random cup's true position plus Gaussian noise of 3 mm. One
    observation in ``push_every`` is a real move: the cup is pushed 10 cm with nobody near,
    which the geometry source must flag (and which stays violated).
    """
    rng = np.random.default_rng(seed)
    cups = [e for e in json.loads(world.read_text())["entities"] if e["type"] == "Cup"]
    true = {c["id"]: list(c["pose"]["position"]) for c in cups}
    ids = list(true)
    path = folder / "events.jsonl"
    with path.open("w") as f:
        n = 0
        line = 0
        while n < events:
            poses = {}
            for _ in range(min(per_line, events - n)):
                cid = ids[int(rng.integers(len(ids)))]
                p = true[cid]
                if n % push_every == push_every - 1:
                    p[0] += 0.10
                x, y = p[0] + float(rng.normal(0, 0.003)), p[1] + float(rng.normal(0, 0.003))
                poses[cid] = {"position": [round(x, 4), round(y, 4), p[2]]}
                n += 1
            f.write(json.dumps({"t": round(line * 0.01 * per_line, 2), "pose": poses,
                                "seen": list(poses)}) + "\n")
            line += 1
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--entities", type=int, default=1000)
    parser.add_argument("--events", type=int, default=100_000)
    parser.add_argument("--period", type=float, default=0.1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--poses-per-line", type=int, default=1,
                        help="pose observations per event line (1: every observation its own "
                             "line, the strictest reading; more: perception frames)")
    parser.add_argument("--push-every", type=int, default=5000,
                        help="one event in this many is a real push (a lasting violation)")
    parser.add_argument("--repeat", type=int, default=3,
                        help="replays of the same input; the median wall time is reported "
                             "(this machine's timing varies by tens of percent run to run)")
    args = parser.parse_args()
    walls: list[float] = []
    cpus: list[float] = []  # this process's CPU time: what other processes do not disturb
    outputs = set()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        world = make_world(folder, args.entities)
        events = make_events(folder, world, args.events, args.seed, args.push_every,
                             args.poses_per_line)
        for k in range(max(1, args.repeat)):
            out = folder / f"stdout{k}.jsonl"
            t0, c0 = time.perf_counter(), time.process_time()
            with out.open("w") as f, contextlib.redirect_stdout(f):
                status = cli_main(["replay", str(world), str(events), "--format", "json",
                                   "--period", str(args.period),
                                   "--db", str(folder / f"h{k}.sqlite"), "--source", "geometry"])
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
            text = out.read_text()
            outputs.add(text)
            lines = text.splitlines()
            last = json.loads(lines[-1]) if lines else {}
    wall = statistics.median(walls)
    print(json.dumps({"bench": "monitor", "entities": args.entities, "events": args.events,
                      "period_s": args.period, "push_every": args.push_every,
                      "poses_per_line": args.poses_per_line,
                      "validations": len(lines), "status": status, "repeat": len(walls),
                      "identical_outputs": len(outputs) == 1,
                      "wall_s": round(wall, 3), "walls_s": [round(w, 3) for w in walls],
                      "events_per_s": round(args.events / wall),
                      "events_per_s_best": round(args.events / min(walls)),
                      "events_per_cpu_s": round(args.events / statistics.median(cpus)),
                      "final_normality": last.get("normality")}))


if __name__ == "__main__":
    main()
