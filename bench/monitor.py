"""Benchmark of the monitor: replaying many pose events through the geometry source.

Builds a world of ``--entities`` bodies (cups on 10 tables in a kitchen, with one person)
and a stream of ``--events`` pose observations at 100 Hz (``--poses-per-line`` of them in
each event line, default 1), each one noisy perception of one random cup (3 mm noise; one
observation in ``--push-every`` a real 10 cm push with nobody near, which stays violated).
It then runs ``kb-expect replay`` on them (the real command: parsing, checking, scene
updates, regeneration, incremental validation, the SQLite history in a file, the JSON
lines) with ``--period`` seconds between validations and ``--source geometry``, in three
ways, because a user's one command and a long-running monitor pay different costs:

1. **As a user runs it**: a fresh ``kb-expect replay`` process, timed from its start to
   its exit (the interpreter, every import, the world and the ontology, the replay, the
   output). The first such process finds an empty ontology cache (``KB_EXPECT_CACHE`` is
   a new temporary folder): ``process_no_cache_wall_s``, what the first run after
   installing kb-expect or changing the ontology or rdflib pays. The next
   ``--process-repeat`` processes find the index that one wrote: ``process_wall_s`` (their
   median), what every later run pays. ``process_cpu_s`` is their median CPU time
   (user + system, the process and its children; ``process_no_cache_cpu_s`` the first's).
2. **The cold replay**: the first ``replay`` inside this process (``kb_expect.cli.main`` is
   imported already, the ontology cache is warm): ``cold_wall_s``. It pays what only the
   first replay of a process pays: the lazy imports of the replay's modules, the first
   load of the ontology (from the cache), the first world read and the first allocations.
3. **The warm replays**: ``--repeat`` replays of the same input in this process, the
   cold one included; ``warm_median_wall_s`` is the median of those after the first
   (``null`` with ``--repeat 1``), the monitor's steady cost. ``wall_s`` and
   ``events_per_s`` are the median of all of them (the cold one is one of three by
   default, so the median leaves it out), ``events_per_s_best`` the fastest,
   ``events_per_cpu_s`` from this process's CPU time.

And once more as a user runs the README's example, ``kb-expect replay
worlds/breakfast.yaml worlds/breakfast_bump.jsonl`` with every available source (the
ontology cache warm): ``breakfast_process_wall_s``, median of ``--process-repeat`` runs.

Where the figures do not hold:

- ``events_per_s`` is the geometry source's throughput on cups that stand still but for
  noise. Other sources do other work per validation (naive physics its contact model,
  projection simulated rollouts), not measured here; a scene where many bodies really
  move, or with people near them, regenerates more. It leaves out starting a process: for
  a short stream the process figures are the ones a user sees.
- ``cold_wall_s`` minus ``warm_median_wall_s`` is what the first replay of a process pays
  beyond the steady cost. It leaves out the interpreter's start and importing
  ``kb_expect.cli.main`` (``process_wall_s`` has them), and the ontology's parse (the cache is
  warm; ``process_no_cache_wall_s`` minus ``process_wall_s`` shows that).
- The process figures are wall times of this machine as it is: on a loaded machine they
  include waiting for a core (compare ``process_cpu_s``; ``load_avg_1m`` gives the load at
  the start and the end of the bench). They use a history file (``--db``), as the
  in-process replays do; a user's replay without ``--out`` keeps it in memory.
- ``breakfast_process_wall_s`` is mostly start-up (imports) and the projection source's
  rollouts in its worker processes, not events: the stream has 9 lines.
- A cache folder that cannot be written makes every run a no-cache run.

Run: ``python bench/monitor.py [--entities 1000] [--events 100000] [--period 0.1]
[--repeat 3] [--process-repeat N]`` (``N`` defaults to ``--repeat``; 0 skips the processes
but the first); prints one JSON line, with whether every replay printed the same lines
(``identical_outputs`` in this process, ``process_identical_outputs`` across processes and
this process). Target (issue 3): ``events_per_s`` ≥ 20,000 on one core.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from kb_expect.cli.main import main as cli_main

ROOT = Path(__file__).resolve().parents[1]
BREAKFAST = ["worlds/breakfast.yaml", "worlds/breakfast_bump.jsonl"]
"""The README's replay example, relative to the checkout."""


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


def kb_expect_command() -> list[str]:
    """The ``kb-expect`` command as a user runs it: this environment's console script,
    else ``python -m kb_expect``."""
    script = Path(sys.executable).with_name("kb-expect")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "kb_expect"]


def children_cpu_s() -> float:
    """CPU time (user + system) of this process's finished children so far."""
    try:
        import resource
    except ImportError:  # not POSIX: no CPU figure
        return float("nan")
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run_process(args: Sequence[str], out: Path, cache: Path) -> tuple[float, float, str]:
    """Run ``kb-expect <args>`` in a fresh process from the checkout with ``cache`` as its
    ontology cache, standard output to ``out``: its wall time from start to exit, its CPU
    time and its output. A failed command ends the bench (its figures would be of an
    error)."""
    env = os.environ | {"KB_EXPECT_CACHE": str(cache)}
    cpu0 = children_cpu_s()
    t0 = time.perf_counter()
    with out.open("w") as f:
        proc = subprocess.run([*kb_expect_command(), *args], stdout=f,
                              stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT,
                              check=False)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"kb-expect {' '.join(args)} failed ({proc.returncode}): "
                         f"{proc.stderr.strip()}")
    return wall, children_cpu_s() - cpu0, out.read_text()


def median_or_none(values: Sequence[float], digits: int = 3) -> float | None:
    return round(statistics.median(values), digits) if values else None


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
                        help="replays of the same input in this process; the median wall "
                             "time is reported (this machine's timing varies by tens of "
                             "percent run to run)")
    parser.add_argument("--process-repeat", type=int, default=None,
                        help="fresh kb-expect processes timed with a warm ontology cache, "
                             "for the bench's replay and for the breakfast example "
                             "(default: --repeat; 0: only the first, no-cache one)")
    args = parser.parse_args()
    process_repeat = max(0, args.repeat if args.process_repeat is None
                         else args.process_repeat)
    load_start = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    walls: list[float] = []
    cpus: list[float] = []  # this process's CPU time: what other processes do not disturb
    outputs = set()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        cache = folder / "cache"  # the ontology index cache of every run here, empty now
        os.environ["KB_EXPECT_CACHE"] = str(cache)
        world = make_world(folder, args.entities)
        events = make_events(folder, world, args.events, args.seed, args.push_every,
                             args.poses_per_line)

        def replay_args(k: object) -> list[str]:
            return ["replay", str(world), str(events), "--format", "json",
                    "--period", str(args.period), "--db", str(folder / f"h{k}.sqlite"),
                    "--source", "geometry"]

        # 1. as a user runs it: the first process with an empty cache, then warm ones
        first = run_process(replay_args("p0"), folder / "p0.jsonl", cache)
        runs = [run_process(replay_args(f"p{k}"), folder / f"p{k}.jsonl", cache)
                for k in range(1, process_repeat + 1)]
        breakfast = [run_process(["replay", *BREAKFAST, "--format", "json"],
                                 folder / f"b{k}.jsonl", cache) for k in range(process_repeat)]
        process_outputs = {first[2]} | {run[2] for run in runs}

        # 2. and 3. in this process: the cold replay, then the warm ones
        for k in range(max(1, args.repeat)):
            out = folder / f"stdout{k}.jsonl"
            t0, c0 = time.perf_counter(), time.process_time()
            with out.open("w") as f, contextlib.redirect_stdout(f):
                status = cli_main(replay_args(k))
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
            text = out.read_text()
            outputs.add(text)
            lines = text.splitlines()
            last = json.loads(lines[-1]) if lines else {}
    wall = statistics.median(walls)
    load_end = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    print(json.dumps({"bench": "monitor", "entities": args.entities, "events": args.events,
                      "period_s": args.period, "push_every": args.push_every,
                      "poses_per_line": args.poses_per_line,
                      "validations": len(lines), "status": status, "repeat": len(walls),
                      "identical_outputs": len(outputs) == 1,
                      "wall_s": round(wall, 3), "walls_s": [round(w, 3) for w in walls],
                      "events_per_s": round(args.events / wall),
                      "events_per_s_best": round(args.events / min(walls)),
                      "events_per_cpu_s": round(args.events / statistics.median(cpus)),
                      "final_normality": last.get("normality"),
                      "cold_wall_s": round(walls[0], 3),
                      "warm_median_wall_s": median_or_none(walls[1:]),
                      "process_no_cache_wall_s": round(first[0], 3),
                      "process_no_cache_cpu_s": round(first[1], 3),
                      "process_wall_s": median_or_none([run[0] for run in runs]),
                      "process_walls_s": [round(run[0], 3) for run in runs],
                      "process_cpu_s": median_or_none([run[1] for run in runs]),
                      "process_repeat": process_repeat,
                      "process_identical_outputs": process_outputs == outputs,
                      "breakfast_process_wall_s": median_or_none([b[0] for b in breakfast]),
                      "breakfast_process_walls_s": [round(b[0], 3) for b in breakfast],
                      "breakfast_process_cpu_s": median_or_none([b[1] for b in breakfast]),
                      "cpus": os.cpu_count(),
                      "load_avg_1m": [None if x is None else round(x, 2)
                                      for x in (load_start, load_end)]}))


if __name__ == "__main__":
    main()
